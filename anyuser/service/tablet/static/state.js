// The page's state and its elements, shared by its modules.
import { PhotoView } from "./view.js";

export const $ = (id) => document.getElementById(id);
export const ui = Object.fromEntries(["robot", "status", "progress", "stage", "view", "photo", "ink", "legend", "fit",
  "undo", "clear", "cue", "submit", "cancel", "resume", "fresh", "estop", "nogo", "sweep", "own", "robotphoto",
  "policy", "camera", "more", "tools", "summary", "steps", "choices", "choice-list", "choices-close", "errbox",
  "errcode"].map((id) => [id.replace(/-(\w)/g, (_, c) => c.toUpperCase()), $(id)]));
// photo: the robot's (anyuser.photo/1); own: the user's photo {b64, media} once chosen, with its
// registration to the robot's photo (anyuser.registration/1) — sketches then go on the own photo.
// overrides: the macro the user chose per segment index, instead of the plan's; live: the tool's
// poses while a job runs; result: the finished job's record (anyuser.result/1).
export const st = { robot: null, photo: null, own: null, registration: null, strokes: [], times: [], kinds: [],
             nogo: false, sweep: false, drawing: null, plan: null, job: null, events: null, overrides: {},
             selected: null, current: null, live: [], result: null, pointers: new Map(), key: null };
export const OWN_MAX_SIDE = 1600;  // a phone's 12 MP photo is scaled down here: registration needs no more
export const NOGO = "rgba(214,48,49,.95)";  // keep-out strokes: red, as on the plan overlay
export const SWEEP = "rgba(22,160,133,.95)";
export const TAP_PX = 10, TAP_MS = 350, PICK_PX = 28;  // a tap on the plan picks the segment nearest it
export const view = new PhotoView(ui.stage, ui.view, () => { ui.fit.hidden = !view.zoomed; });
export const tell = (name, detail) => document.dispatchEvent(new CustomEvent(`anyuser:${name}`, { detail }));
export const macroOf = (seg) => st.overrides[seg.index] || seg.macro;
export const colorOf = (name) => ((st.plan && st.plan.macros.find((m) => m.name === name)) || {}).color || "#bbb";
