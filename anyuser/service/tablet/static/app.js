// AnyUser tablet page: pick a robot, draw on its photo, read back what it will do, Go, watch it
// on the photo, stop. Plain browser JavaScript modules: no build step. Talks to the bridge's JSON
// API (anyuser/service/tablet). Every text comes from the catalogue (i18n/en.json).
import { applyTo, loadCatalogue, t } from "./i18n.js";
import { planeToPhoto } from "./project.js";
import { startStudy } from "./study.js";
import { errorWords, stepWords } from "./words.js";
import { fitCanvas, redraw, toImage } from "./draw.js";
import { choose, nearestSegment, showPlan } from "./readback.js";
import { macroOf, OWN_MAX_SIDE, st, TAP_MS, TAP_PX, tell, ui, view } from "./state.js";

let cueTimer = null;  // the words' read-back again, once typing pauses

// The pens: no-go (a keep-out outline) or sweep (wipe the band a stroke spans, its way); one at a time.
function setPen(nogo, sweep) {
  st.nogo = nogo; st.sweep = sweep;
  ui.nogo.setAttribute("aria-pressed", String(nogo)); ui.sweep.setAttribute("aria-pressed", String(sweep));
}
ui.nogo.onclick = () => setPen(!st.nogo, false);
ui.sweep.onclick = () => setPen(false, !st.sweep);
ui.more.onclick = () => {
  ui.tools.hidden = !ui.tools.hidden; ui.more.setAttribute("aria-expanded", String(!ui.tools.hidden));
};

function setStatus(text, state) {
  ui.status.textContent = text;
  if (state) document.body.dataset.state = state;
  ui.errbox.hidden = true;
}

/** A refusal in words, its code and the server's message in the details below the status. */
function setError(err, state, prefix) {
  setStatus(prefix ? t(prefix, { message: errorWords(err) }) : errorWords(err), state || "refused");
  ui.errcode.textContent = `${err.code || "error"}: ${err.message}${err.field ? ` (${err.field})` : ""}`;
  ui.errbox.hidden = false;
}

// The session token the server printed came in the page's URL: the server put it into this page's
// cookie (sent with every API call, event streams too); it leaves the address bar and history now.
// (the study's participant code and group may come in it too: read first)
const query = new URLSearchParams(location.search);
if (location.search) history.replaceState(null, "", location.pathname);

async function api(method, path, body) {
  const headers = body ? { "Content-Type": "application/json" } : {};
  const res = await fetch(path, { method, headers, body: body ? JSON.stringify(body) : undefined });
  const data = await res.json();
  if (!res.ok || data.schema === "anyuser.error/1") {
    const err = new Error(data.message || res.statusText);
    err.code = data.code; err.field = data.field;
    throw err;
  }
  return data;
}

// -- robots and photos -------------------------------------------------------------------
async function loadRobots() {
  let robots = [];
  try { robots = await api("GET", "/api/robots"); } catch (e) { setStatus(t("state.bridge", { message: e.message })); }
  st.robots = robots.filter((r) => !r.error);
  const ids = st.robots.map((r) => r.robot_id);
  const current = ui.robot.value;
  ui.robot.replaceChildren(...ids.map((id) => new Option(id, id)));
  if (!ids.length) { setStatus(t("state.no_robots")); setTimeout(loadRobots, 2000); return; }
  ui.robot.value = ids.includes(current) ? current : ids[0];
  const r = robots.find((x) => x.robot_id === ui.robot.value);
  const policies = (r && r.policies && r.policies.length) ? r.policies : ["rules"];
  if ([...ui.policy.options].map((o) => o.value).join() !== policies.join()) {
    const keep = ui.policy.value;
    ui.policy.replaceChildren(...policies.map((p) => new Option(p === "learned" ? t("policy.learned") : p, p)));
    ui.policy.value = policies.includes(keep) ? keep : "rules";
  }
  setCameras(r);
  document.body.dataset.estopped = String(Boolean(r && r.estopped));
  ui.resume.hidden = !(r && r.estopped);
  if (st.robot !== ui.robot.value) await selectRobot(ui.robot.value);
}

// The cameras a robot serves now, each named with the work plane its photos are grounded on (a
// robot parked at, or standing at, a table serves its head camera looking down at it).
function setCameras(r) {
  const cams = (r && r.cameras) || [];
  const plane = (c) => ((r.work_planes || []).find((w) => w.cameras.includes(c)) || {}).name;
  const label = (c) => plane(c) ? `${c} (${plane(c)})` : c;
  if ([...ui.camera.options].map((o) => o.textContent).join() === cams.map(label).join()) return;
  const keep = ui.camera.value;
  ui.camera.replaceChildren(...cams.map((c) => new Option(label(c), c)));
  ui.camera.value = cams.includes(keep) ? keep : (cams[0] || "");
  ui.camera.hidden = cams.length < 2;
}

async function selectRobot(id) {
  st.robot = id;
  setStatus(t("state.photo", { robot: id }));
  // a robot with one camera: its photo route; with several, the one chosen in the menu
  const cam = (!ui.camera.hidden && ui.camera.value) ? `/${encodeURIComponent(ui.camera.value)}` : "";
  try {
    st.photo = await api("GET", `/api/robots/${encodeURIComponent(id)}/photo${cam}`);
  } catch (e) { setError(e, "refused"); return; }
  showRobotPhoto();
  await ui.photo.decode().catch(() => {});
  clearAll();
  setStatus(t("state.draw"), "ready");
}

function showRobotPhoto() {
  st.own = null; st.registration = null; ui.robotphoto.hidden = true;
  ui.photo.src = `data:${st.photo.image.media_type || "image/png"};base64,${st.photo.image.data_b64}`;
}

// -- your own photo: scaled down, registered to the robot's photo, shown before Go ----------
ui.own.onchange = async () => {
  const file = ui.own.files && ui.own.files[0];
  ui.own.value = "";
  if (!file || !st.photo) return;
  tell("restart");
  setStatus(t("state.reading_photo"));
  const img = new Image();
  img.src = URL.createObjectURL(file);
  try { await img.decode(); } catch (e) { setStatus(t("state.not_a_photo")); return; }
  const k = Math.min(1, OWN_MAX_SIDE / Math.max(img.naturalWidth, img.naturalHeight));
  const c = document.createElement("canvas");
  c.width = Math.round(img.naturalWidth * k); c.height = Math.round(img.naturalHeight * k);
  c.getContext("2d").drawImage(img, 0, 0, c.width, c.height);
  URL.revokeObjectURL(img.src);
  const media = file.type === "image/png" ? "image/png" : "image/jpeg";
  const url = c.toDataURL(media, 0.92);
  st.own = { b64: url.slice(url.indexOf(",") + 1), media };
  st.registration = null;
  ui.photo.src = url; ui.robotphoto.hidden = false;
  await ui.photo.decode().catch(() => {});
  clearAll();
  setStatus(t("state.registering"), "registering");
  try {
    st.registration = await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/register`, {
      image: { data_b64: st.own.b64, media_type: media },
      snapshot: { camera: st.photo.camera_name, id: st.photo.id } });
    const q = st.registration.quality;
    const err = q.rms_m != null ? `${(q.rms_m * 100).toFixed(1)} cm` : `${q.rms_px} px`;
    setStatus(t("state.registered", { inliers: q.inliers, err }), "ready");
  } catch (e) { setError(e, "refused"); }
  redraw();
};
ui.robotphoto.onclick = () => { tell("restart"); showRobotPhoto(); clearAll(); setStatus(t("state.draw"), "ready"); };

// -- pointers: one finger (or the mouse) draws, two pinch-zoom and pan, a tap picks a step ----
ui.stage.addEventListener("pointerdown", (ev) => {
  if (ev.target.closest("button")) return;  // Fit, over the photo: a button, not a finger on the photo
  st.pointers.set(ev.pointerId, [ev.clientX, ev.clientY]);
  ui.stage.setPointerCapture(ev.pointerId);
  if (st.pointers.size === 2) {  // a second finger: a pinch, not a line (the first one's is dropped)
    st.drawing = null; st.tap = null;
    view.start(...st.pointers.values()); redraw(); return;
  }
  if (st.pointers.size > 2 || !st.photo || st.job || ev.target !== ui.ink) return;
  st.tap = { x: ev.clientX, y: ev.clientY, t: ev.timeStamp };
  st.drawing = { id: ev.pointerId, t0: ev.timeStamp, pts: [toImage(ev)], t: [0] };
});
ui.stage.addEventListener("pointermove", (ev) => {
  if (!st.pointers.has(ev.pointerId)) return;
  st.pointers.set(ev.pointerId, [ev.clientX, ev.clientY]);
  if (view.gesture) { view.move(...st.pointers.values()); return; }
  const d = st.drawing;
  if (!d || ev.pointerId !== d.id) return;
  for (const e of ev.getCoalescedEvents ? ev.getCoalescedEvents() : [ev]) {  // every raw point
    d.pts.push(toImage(e)); d.t.push(Math.max(d.t[d.t.length - 1], Math.round(e.timeStamp - d.t0)));
  }
  if (st.plan && st.tap && Math.hypot(ev.clientX - st.tap.x, ev.clientY - st.tap.y) > TAP_PX) {
    st.plan = null; st.overrides = {}; st.selected = null; st.result = null; st.tap = null; showPlan();
  }
  redraw();
});
function pointerEnd(ev) {
  if (!st.pointers.delete(ev.pointerId)) return;
  if (view.gesture) { if (st.pointers.size < 2) view.end(); return; }
  const d = st.drawing;
  if (!d || ev.pointerId !== d.id) return;
  st.drawing = null;
  const tap = st.tap && ev.timeStamp - st.tap.t < TAP_MS && Math.hypot(ev.clientX - st.tap.x, ev.clientY - st.tap.y) <= TAP_PX;
  st.tap = null;
  if (tap) {  // a tap is no line; on the plan, it changes the step tapped
    const i = st.plan ? nearestSegment(toImage(ev)) : null;
    if (i !== null) choose(i);
    return;
  }
  addStroke(d.pts, d.t);
}
ui.stage.addEventListener("pointerup", pointerEnd);
ui.stage.addEventListener("pointercancel", pointerEnd);
ui.fit.onclick = () => view.reset();

function addStroke(pts, times) {
  if (pts.length >= 2) {
    st.strokes.push(pts); st.times.push(times); st.kinds.push(st.nogo ? "keepout" : st.sweep ? "sweep" : "path");
  }
  redraw(); previewPlan();
}

// The keyboard pen: arrows move a cross-hair (Shift: five times as far), Enter starts and ends a
// line, Escape drops the line being drawn.
ui.ink.addEventListener("keydown", (ev) => {
  if (!st.photo || st.job) return;
  const w = ui.photo.naturalWidth, h = ui.photo.naturalHeight;
  st.key = st.key || { at: [w / 2, h / 2], line: null, t0: ev.timeStamp };
  const step = (ev.shiftKey ? 5 : 1) * 0.02 * Math.max(w, h);
  const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] };
  const k = st.key;
  if (moves[ev.key]) {
    k.at = [Math.min(w, Math.max(0, k.at[0] + moves[ev.key][0])), Math.min(h, Math.max(0, k.at[1] + moves[ev.key][1]))];
    if (k.line) { k.line.pts.push([...k.at]); k.line.t.push(Math.round(ev.timeStamp - k.line.t0)); st.drawing = k.line; }
  } else if (ev.key === "Enter" || ev.key === " ") {
    if (k.line) { st.drawing = null; const l = k.line; k.line = null; addStroke(l.pts, l.t); }
    else { st.plan = null; st.overrides = {}; st.result = null; showPlan(); k.line = { pts: [[...k.at]], t: [0], t0: ev.timeStamp }; st.drawing = k.line; }
  } else if (ev.key === "Escape" && k.line) { k.line = null; st.drawing = null; }
  else return;
  ev.preventDefault(); redraw();
});
ui.ink.addEventListener("focus", redraw);
ui.ink.addEventListener("blur", redraw);

function sketch() {
  return { schema: "anyuser.sketch/1", width: ui.photo.naturalWidth, height: ui.photo.naturalHeight,
           strokes: st.strokes, t_ms: st.times,
           ...(st.kinds.some((k) => k !== "path") ? { kinds: st.kinds } : {}) };
}

async function previewPlan(keepChoices = false) {
  st.pendingId = null;  // the sketch changed: a new job
  // (new words only: the steps the user changed stay changed if the plan keeps its steps)
  const kept = keepChoices && st.plan ? { n: st.plan.segments.length, overrides: st.overrides } : null;
  st.overrides = {}; st.selected = null; st.result = null; st.live = []; st.current = null; ui.choices.hidden = true;
  if (!st.strokes.length) { st.plan = null; showPlan(); redraw(); return; }
  const seq = st.planSeq = (st.planSeq || 0) + 1;
  try {
    const grounding = st.own ? { registration: st.registration } : { camera: st.photo.camera };
    const plan = await api("POST", "/api/plan", { sketch: sketch(), robot: st.robot, policy: ui.policy.value,
                                                  text: ui.cue.value.trim() || null, ...grounding });
    // a plan asked for before the last change, or before Go was pressed, is not this one's
    if (seq !== st.planSeq || st.job || st.submitting) return;
    st.plan = plan;
    if (kept && kept.n === plan.segments.length) st.overrides = kept.overrides;
    setStatus(t(st.own ? "state.planned_own" : "state.planned"), "ready");
  } catch (e) {
    if (seq !== st.planSeq || st.job || st.submitting) return;
    st.plan = null; setError(e, "ready", "state.planning_failed");
  }
  showPlan(); redraw();
}

function newJobId() {  // 16 hex digits; getRandomValues works on plain http too (randomUUID does not)
  const b = new Uint8Array(8);
  crypto.getRandomValues(b);
  return Array.from(b, (x) => x.toString(16).padStart(2, "0")).join("");
}

function clearAll() {
  st.strokes = []; st.times = []; st.kinds = []; st.plan = null; st.pendingId = null; st.overrides = {};
  st.result = null; st.live = []; st.current = null; st.selected = null; st.key = null;
  view.reset(); showPlan(); fitCanvas();
}
ui.undo.onclick = () => { tell("undo"); st.strokes.pop(); st.times.pop(); st.kinds.pop(); previewPlan(); };
ui.clear.onclick = () => { tell("clear"); clearAll(); };

// -- jobs ----------------------------------------------------------------------------------
ui.submit.onclick = async () => {
  if (!st.strokes.length) { setStatus(t("state.draw_first")); return; }
  if (st.own && !st.registration) { setStatus(t("state.not_registered")); return; }
  const job = { schema: "anyuser.job/1", sketch: sketch(),
                snapshot: { camera: st.photo.camera_name, id: st.photo.id } };
  if (st.own) job.image = { data_b64: st.own.b64, media_type: st.own.media };  // registered to the snapshot
  if (ui.cue.value.trim()) job.text = ui.cue.value.trim();
  if (ui.policy.value && ui.policy.value !== "rules") job.policy = ui.policy.value;
  const chosen = Object.entries(st.overrides).map(([segment, macro]) => ({ segment: Number(segment), macro }));
  if (chosen.length) job.macro_overrides = chosen;  // the steps the user changed in the read-back
  // The page makes the job id and keeps it until the sketch changes or a job is accepted: a
  // press again after a lost reply resubmits the same job, which the robot accepts only once.
  st.pendingId = st.pendingId || newJobId();
  job.job_id = st.pendingId;
  clearTimeout(cueTimer);
  let ack;
  st.submitting = true;
  try { ack = await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/jobs`, job); }
  catch (e) { tell("refused"); setError(e, "refused"); return; }
  finally { st.submitting = false; }
  st.pendingId = null;
  tell("accepted", { job_id: ack.job_id, robot: st.robot, words: job.text || null, strokes: st.strokes,
    plan_px: st.plan ? st.plan.segments.map((g) => g.points) : [], keepouts_px: (st.plan && st.plan.keepouts) || [],
    photo_b64: st.own ? st.own.b64 : st.photo.image.data_b64,
    photo_media: st.own ? st.own.media : (st.photo.image.media_type || "image/png"),
    photo_size: [ui.photo.naturalWidth, ui.photo.naturalHeight] });
  watch(ack.job_id, ack.queue_position);
};

function stepText(index) {
  const seg = st.plan && st.plan.segments.find((x) => x.index === index);
  if (!seg) return "";
  const n = st.plan.segments.indexOf(seg) + 1;
  return t("state.step", { n, total: st.plan.segments.length, words: stepWords(seg, macroOf(seg), st.plan.macros) });
}

// A job's story replayed on a page's first look holds its every pose: drawn once per frame the
// browser paints, not once per pose (the canvas redrawn per pose made the replay cost its square)
let redrawDue = false;
function redrawSoon() {
  if (redrawDue) return;
  redrawDue = true;
  requestAnimationFrame(() => { redrawDue = false; redraw(); ui.stage.dataset.poses = st.live.length; });
}

function watch(jobId, position) {
  st.job = jobId; document.body.dataset.job = jobId;
  st.live = []; st.result = null; st.current = null; ui.choices.hidden = true; st.selected = null;
  ui.submit.disabled = true; ui.cancel.hidden = false; ui.progress.value = 0; ui.progress.hidden = false;
  setStatus(position ? t("state.queued", { n: position }) : t("state.accepted"), "accepted");
  const es = new EventSource(`/api/robots/${encodeURIComponent(st.robot)}/jobs/${encodeURIComponent(jobId)}/events`);
  st.events = es;
  es.onmessage = (m) => {
    const ev = JSON.parse(m.data), d = ev.data || {};
    if (ev.type === "progress") ui.progress.value = d.percent;
    else if (ev.type === "moved") { st.live.push(d.pose); redrawSoon(); }  // (poses: the count drawn)
    else if (ev.type === "started") setStatus(t("state.running"), "running");
    else if (ev.type === "work_plane") setStatus(t("state.moving_plane", { plane: d.plane }), "running");
    else if (ev.type === "segment_started") {
      st.current = d.index; setStatus(stepText(d.index), "running"); showPlan(); redraw();
    } else if (ev.type === "check_under") {
      setStatus(d.clearance_m == null ? t("state.check_under_unknown") : t("state.check_under", { m: d.clearance_m.toFixed(2) }), "running");
    } else if (ev.type === "detour") {
      setStatus(d.status === "no_way" ? t("state.detour_no_way") : t("state.detour", { m: Number(d.length_m).toFixed(1) }), "running");
    } else if (["finished", "failed", "cancelled", "interrupted"].includes(ev.type)) finish(jobId, ev);
  };
  es.onerror = () => { if (st.job === jobId) setStatus(t("state.reconnecting")); };
}

async function finish(jobId, ev) {
  st.events && st.events.close();
  st.job = null; st.events = null; st.current = null;
  ui.submit.disabled = false; ui.cancel.hidden = true;
  const state = ev.type === "finished" ? ev.data.state : ev.type;
  if (state === "completed") ui.progress.value = 100;
  try {  // the record: per segment done or not and why, the detours, the whole executed path
    const rec = await api("GET", `/api/robots/${encodeURIComponent(st.robot)}/jobs/${encodeURIComponent(jobId)}`);
    st.result = rec.result || null;
  } catch (e) { st.result = null; }
  const words = {
    completed: t("state.done"), partial: t("state.partial"), interrupted: t("state.interrupted"),
    cancelled: ev.data && ev.data.reason === "e-stop" ? t("state.estop_cancelled") : t("state.cancelled"),
  }[state];
  if (state === "failed") setError({ code: ev.data.code, message: ev.data.reason, field: ev.data.field }, "failed", "state.failed");
  else setStatus(`${words} ${t("state.next")}`, state);
  showPlan(); redraw();
  const proj = planeToPhoto(st.photo && st.photo.camera, st.own ? st.registration : null);
  tell("finished", { job_id: jobId, state,
    segments: ((st.result && st.result.segments) || []).map((r) => ({ index: r.index, macro: r.macro, status: r.status,
                                                                        success: r.success })),
    executed_px: proj && st.result ? st.result.trajectory.map((p) => proj(p)).filter(Boolean)
      .map(([u, v]) => [Math.round(u * 10) / 10, Math.round(v * 10) / 10]) : [] });
  loadRobots();  // the cameras it serves may have changed (a table in front of it now)
}

// The next job of a chain ("go there, then wipe this") is drawn on a photo taken after the last one
// ended: the robot has moved, and so has what its camera sees.
ui.fresh.onclick = () => { tell("restart"); if (st.robot) selectRobot(st.robot); };
ui.camera.onchange = () => { tell("restart"); if (st.robot) selectRobot(st.robot); };

ui.cancel.onclick = () => st.job && api("POST", `/api/robots/${encodeURIComponent(st.robot)}/control`,
                                         { command: "cancel", job_id: st.job }).catch((e) => setError(e));
ui.estop.onclick = async () => {
  try {
    await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/control`, { command: "estop" });
    document.body.dataset.estopped = "true"; ui.resume.hidden = false;
    setStatus(t("state.estopped"));
  } catch (e) { setStatus(t("state.estop_failed", { message: errorWords(e) })); }
};
ui.resume.onclick = async () => {
  try {
    await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/control`, { command: "resume" });
    document.body.dataset.estopped = "false"; ui.resume.hidden = true; setStatus(t("state.ready"));
  } catch (e) { setError(e); }
};
ui.robot.onchange = () => {
  tell("restart");
  setCameras((st.robots || []).find((x) => x.robot_id === ui.robot.value));  // that robot's cameras
  selectRobot(ui.robot.value);
};

/** The study's task names its robot (an id or a type): take that one, with a fresh photo. */
async function selectRobotFor(name) {
  const r = name && (st.robots || []).find((x) => x.robot_id === name || x.robot === name);
  if (r) { ui.robot.value = r.robot_id; setCameras(r); }
  if (st.robot && !st.job) await selectRobot(r ? r.robot_id : st.robot);
}
ui.policy.onchange = () => previewPlan();
ui.cue.addEventListener("focus", () => setTimeout(() => ui.cue.scrollIntoView({ block: "center" }), 300));
ui.cue.addEventListener("keydown", (ev) => { if (ev.key === "Enter") ui.submit.click(); });
// the words may change what the robot does (the learned policy reads them): read back again
ui.cue.addEventListener("input", () => {
  clearTimeout(cueTimer);
  cueTimer = setTimeout(() => { if (st.strokes.length && !st.job) previewPlan(true); }, 600);
});
window.addEventListener("resize", fitCanvas);
ui.photo.addEventListener("load", fitCanvas);

await loadCatalogue();
applyTo(document);
setStatus(t("state.looking"));
showPlan();
await loadRobots();
startStudy(api, selectRobotFor, query);
