// AnyUser tablet page: pick a robot, draw on its photo, read back what it will do, Go, watch it
// on the photo, stop. Plain browser JavaScript modules: no build step. Talks to the bridge's JSON
// API (anyuser/service/tablet). Every text comes from the catalogue (i18n/en.json).
import { applyTo, loadCatalogue, t } from "./i18n.js";
import { planeToPhoto } from "./project.js";
import { startStudy } from "./study.js";
import { PhotoView } from "./view.js";
import { errorWords, outcomeWords, stepWords, summary } from "./words.js";

const $ = (id) => document.getElementById(id);
const ui = Object.fromEntries(["robot", "status", "progress", "stage", "view", "photo", "ink", "legend", "fit",
  "undo", "clear", "cue", "submit", "cancel", "resume", "fresh", "estop", "nogo", "sweep", "own", "robotphoto",
  "policy", "camera", "more", "tools", "summary", "steps", "choices", "choice-list", "choices-close", "errbox",
  "errcode"].map((id) => [id.replace(/-(\w)/g, (_, c) => c.toUpperCase()), $(id)]));
// photo: the robot's (anyuser.photo/1); own: the user's photo {b64, media} once chosen, with its
// registration to the robot's photo (anyuser.registration/1) — sketches then go on the own photo.
// overrides: the macro the user chose per segment index, instead of the plan's; live: the tool's
// poses while a job runs; result: the finished job's record (anyuser.result/1).
const st = { robot: null, photo: null, own: null, registration: null, strokes: [], times: [], kinds: [],
             nogo: false, sweep: false, drawing: null, plan: null, job: null, events: null, overrides: {},
             selected: null, current: null, live: [], result: null, pointers: new Map(), key: null };
const OWN_MAX_SIDE = 1600;  // a phone's 12 MP photo is scaled down here: registration needs no more
const NOGO = "rgba(214,48,49,.95)";  // keep-out strokes: red, as on the plan overlay
const SWEEP = "rgba(22,160,133,.95)";
const TAP_PX = 10, TAP_MS = 350, PICK_PX = 28;  // a tap on the plan picks the segment nearest it
const view = new PhotoView(ui.stage, ui.view, () => { ui.fit.hidden = !view.zoomed; });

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
const tell = (name, detail) => document.dispatchEvent(new CustomEvent(`anyuser:${name}`, { detail }));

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

// -- drawing -----------------------------------------------------------------------------
function fitCanvas() {  // the canvas covers the photo as laid out (object-fit: contain), unzoomed
  const W = ui.photo.offsetWidth, H = ui.photo.offsetHeight;
  const ar = (ui.photo.naturalWidth || 4) / (ui.photo.naturalHeight || 3);
  let w = W, h = W / ar;
  if (h > H) { h = H; w = h * ar; }
  Object.assign(ui.ink.style, { left: `${(W - w) / 2}px`, top: `${(H - h) / 2}px`, width: `${w}px`, height: `${h}px` });
  const dpr = window.devicePixelRatio || 1;
  ui.ink.width = Math.round(w * dpr); ui.ink.height = Math.round(h * dpr);
  redraw();
}

function toImage(ev) {  // a screen point → photo pixels (the job's coordinates), through any zoom
  const r = ui.ink.getBoundingClientRect();
  const w = ui.photo.naturalWidth, h = ui.photo.naturalHeight;
  const x = Math.min(w, Math.max(0, (ev.clientX - r.left) * w / r.width));
  const y = Math.min(h, Math.max(0, (ev.clientY - r.top) * h / r.height));
  return [Math.round(x * 100) / 100, Math.round(y * 100) / 100];
}

const macroOf = (seg) => st.overrides[seg.index] || seg.macro;
const colorOf = (name) => ((st.plan && st.plan.macros.find((m) => m.name === name)) || {}).color || "#bbb";

function redraw() {
  const g = ui.ink.getContext("2d"), s = ui.ink.width / (ui.photo.naturalWidth || 1);
  const dpr = window.devicePixelRatio || 1;
  g.clearRect(0, 0, ui.ink.width, ui.ink.height);
  g.lineCap = "round"; g.lineJoin = "round";
  const path = (pts) => { g.beginPath(); pts.forEach(([x, y], i) => (i ? g.lineTo(x * s, y * s) : g.moveTo(x * s, y * s))); };
  const line = (pts, color, width) => {
    if (pts.length < 2) return;
    g.strokeStyle = color; g.lineWidth = width; path(pts); g.stroke();
  };
  const outline = st.registration && st.registration.robot_outline_px;
  if (outline && outline.length > 2) {  // the robot's view of the plane, in the user's photo
    g.fillStyle = "rgba(46,204,113,.12)"; path(outline); g.closePath(); g.fill();
    line([...outline, outline[0]], "rgba(39,174,96,.95)", 3 * dpr);
  }
  if (st.plan) {
    for (const k of st.plan.keepouts || []) {  // hatched red, never entered (as on the plan overlay)
      g.fillStyle = hatch(g, dpr); path(k); g.closePath(); g.fill(); line([...k, k[0]], NOGO, 5 * dpr);
    }
    for (const seg of st.plan.segments) {
      if (seg.index === st.current || seg.index === st.selected) line(seg.points, "#fff", 13 * dpr);
      line(seg.points, colorOf(macroOf(seg)), 7 * dpr);
    }
    for (const h of st.plan.arrowheads || []) {  // a direction mark: a filled head at the path's end
      g.fillStyle = "rgba(20,20,20,.85)"; path([h.barbs[0], h.tip, h.barbs[1]]); g.closePath(); g.fill();
    }
    // each step's number on the photo, as in the read-back: colour is never the only cue
    g.font = `bold ${Math.round(13 * dpr)}px system-ui, sans-serif`; g.textAlign = "center"; g.textBaseline = "middle";
    st.plan.segments.forEach((seg, i) => {
      const [x, y] = seg.points[Math.floor(seg.points.length / 2)];
      g.fillStyle = "rgba(0,0,0,.75)"; g.beginPath(); g.arc(x * s, y * s, 10 * dpr, 0, 2 * Math.PI); g.fill();
      g.fillStyle = "#fff"; g.fillText(String(i + 1), x * s, y * s);
    });
  } else {
    st.strokes.forEach((pts, i) => line(pts, st.kinds[i] === "keepout" ? NOGO : st.kinds[i] === "sweep" ? SWEEP
      : "rgba(255,255,255,.9)", 5 * dpr));
  }
  drawExecuted(g, s, dpr, line);
  if (st.drawing) line(st.drawing.pts, st.nogo ? NOGO : st.sweep ? SWEEP : "#fdcb6e", 5 * dpr);
  if (st.key && document.activeElement === ui.ink) {  // the keyboard pen's cross-hair
    const [x, y] = st.key.at, r = 9 * dpr;
    g.strokeStyle = "#fdcb6e"; g.lineWidth = 2 * dpr; g.beginPath();
    g.moveTo(x * s - r, y * s); g.lineTo(x * s + r, y * s); g.moveTo(x * s, y * s - r); g.lineTo(x * s, y * s + r); g.stroke();
  }
}

/** Where the robot has been and is now, projected onto the photo through its grounding. */
function drawExecuted(g, s, dpr, line) {
  const poses = st.result ? st.result.trajectory : st.live;
  const proj = planeToPhoto(st.photo && st.photo.camera, st.own ? st.registration : null);
  if (!proj || !poses.length) return;
  const px = poses.map((p) => proj(p)).filter(Boolean);
  line(px, "rgba(0,0,0,.8)", 5 * dpr); line(px, "rgba(255,255,255,.95)", 2.5 * dpr);
  if (st.result || !px.length) return;
  const [x, y] = px[px.length - 1], p = poses[poses.length - 1];
  const ahead = proj([p[0] + 0.1 * Math.cos(p[2]), p[1] + 0.1 * Math.sin(p[2])]);
  g.fillStyle = "#fdcb6e"; g.strokeStyle = "#000"; g.lineWidth = 2 * dpr;
  g.beginPath(); g.arc(x * s, y * s, 9 * dpr, 0, 2 * Math.PI); g.fill(); g.stroke();
  if (ahead) { g.beginPath(); g.moveTo(x * s, y * s); g.lineTo(ahead[0] * s, ahead[1] * s); g.stroke(); }
}

function hatch(g, dpr) {  // a red diagonal hatch: keep-outs read apart from a red cover_area
  const c = document.createElement("canvas"), n = Math.round(10 * dpr);
  c.width = c.height = n;
  const h = c.getContext("2d");
  h.fillStyle = "rgba(214,48,49,.18)"; h.fillRect(0, 0, n, n);
  h.strokeStyle = "rgba(214,48,49,.9)"; h.lineWidth = Math.max(1, dpr * 1.5);
  h.beginPath(); h.moveTo(0, n); h.lineTo(n, 0); h.stroke();
  return g.createPattern(c, "repeat");
}

// -- the read-back: the plan in words, each step a button that offers the other macros ----
function showPlan() {
  const seen = new Map();
  for (const seg of st.plan ? st.plan.segments : []) seen.set(macroOf(seg), colorOf(macroOf(seg)));
  ui.legend.replaceChildren(...[...seen].map(([macro, color]) => {
    const li = document.createElement("li");
    li.textContent = stepWords({}, macro, st.plan.macros);  // plain words, never the token
    li.style.setProperty("--c", color); li.dataset.macro = macro;
    return li;
  }));
  if (!st.plan) { ui.summary.textContent = t("readback.empty"); ui.steps.replaceChildren(); ui.choices.hidden = true; return; }
  const res = st.result && new Map(st.result.segments.map((r) => [r.index, r]));
  const words = st.plan.segments.map((seg) => stepWords(seg, macroOf(seg), st.plan.macros));
  ui.summary.textContent = res ? t("result.title")
    : `${summary(words, (st.plan.keepouts || []).length > 0)}${st.job ? "" : ` ${t("readback.tap")}`}`;
  ui.steps.replaceChildren(...st.plan.segments.map((seg, i) => {
    const li = document.createElement("li");
    const sw = document.createElement("span"); sw.className = "swatch"; sw.style.setProperty("--c", colorOf(macroOf(seg)));
    const text = document.createElement("span");
    text.textContent = t("readback.step", { n: i + 1, words: words[i] }) + (st.overrides[seg.index] ? ` ${t("readback.chosen")}` : "");
    if (res) {  // after the job: done, or not done and why (words to read, not a button)
      const o = outcomeWords(res.get(seg.index));
      const state = document.createElement("span"); state.className = "state"; state.textContent = o.text;
      li.className = o.done ? "done" : "not-done"; li.append(sw, text, state);
      return li;
    }
    const b = document.createElement("button");
    b.type = "button"; b.dataset.index = seg.index; b.append(sw, text);
    if (seg.index === st.current) b.setAttribute("aria-current", "step");
    b.onclick = () => choose(seg.index);
    li.append(b);
    return li;
  }), ...detourWords());
}

function detourWords() {
  if (!st.result) return [];
  return (st.result.detours || []).filter((d) => d.status !== "approach").map((d) => {
    const li = document.createElement("li");
    li.className = "detour";
    li.textContent = d.status === "no_way" ? t("result.detour_no_way", { n: d.after_segment + 1 })
      : t("result.detour", { m: Number(d.driven_m || d.length_m).toFixed(1) });
    return li;
  });
}

/** The other macros for one segment: a path's path, turn and interaction macros, an area's area ones. */
function choose(index) {
  if (st.job || !st.plan) return;
  const seg = st.plan.segments.find((x) => x.index === index);
  st.selected = index;
  const fits = (m) => (seg.is_area ? m.category === "area" : m.category !== "area");
  const planned = seg.macro;
  const option = (name, label) => {
    const l = document.createElement("label"), r = document.createElement("input");
    r.type = "radio"; r.name = "macro"; r.value = name; r.checked = macroOf(seg) === name;
    r.onchange = () => {
      if (name === planned) delete st.overrides[index]; else st.overrides[index] = name;
      tell("step_changes");
      showPlan(); redraw();
    };
    const sw = document.createElement("span"); sw.className = "swatch"; sw.style.setProperty("--c", colorOf(name));
    l.append(r, sw, document.createTextNode(label));
    return l;
  };
  ui.choiceList.replaceChildren(
    option(planned, t("choices.planned", { words: stepWords(seg, planned, st.plan.macros) })),
    ...st.plan.macros.filter((m) => fits(m) && m.name !== planned && !m.regressed)
      .map((m) => option(m.name, stepWords(seg, m.name, st.plan.macros))));
  ui.choices.hidden = false;
  ui.choiceList.querySelector("input:checked").focus();
  redraw();
}
ui.choicesClose.onclick = () => { ui.choices.hidden = true; st.selected = null; redraw(); };

function nearestSegment(pt) {  // the plan's segment nearest a tap, within PICK_PX on screen
  const k = ui.photo.naturalWidth / ui.ink.getBoundingClientRect().width;
  let best = null, bestD = PICK_PX * k;
  for (const seg of st.plan.segments) {
    for (let i = 0; i + 1 < seg.points.length || i === 0; i++) {
      const a = seg.points[i], b = seg.points[Math.min(i + 1, seg.points.length - 1)];
      const dx = b[0] - a[0], dy = b[1] - a[1], L = dx * dx + dy * dy;
      const u = L ? Math.max(0, Math.min(1, ((pt[0] - a[0]) * dx + (pt[1] - a[1]) * dy) / L)) : 0;
      const d = Math.hypot(pt[0] - a[0] - u * dx, pt[1] - a[1] - u * dy);
      if (d < bestD) { bestD = d; best = seg.index; }
      if (i + 1 >= seg.points.length) break;
    }
  }
  return best;
}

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

async function previewPlan() {
  st.pendingId = null;  // the sketch changed: a new job
  st.overrides = {}; st.selected = null; st.result = null; st.live = []; st.current = null; ui.choices.hidden = true;
  if (!st.strokes.length) { st.plan = null; showPlan(); redraw(); return; }
  try {
    const grounding = st.own ? { registration: st.registration } : { camera: st.photo.camera };
    st.plan = await api("POST", "/api/plan", { sketch: sketch(), robot: st.robot, policy: ui.policy.value,
                                               text: ui.cue.value.trim() || null, ...grounding });
    setStatus(t(st.own ? "state.planned_own" : "state.planned"), "ready");
  } catch (e) { st.plan = null; setError(e, "ready", "state.planning_failed"); }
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
  let ack;
  try { ack = await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/jobs`, job); }
  catch (e) { tell("refused"); setError(e, "refused"); return; }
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
    else if (ev.type === "moved") { st.live.push(d.pose); ui.stage.dataset.poses = st.live.length; redraw(); }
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
ui.robot.onchange = () => { tell("restart"); selectRobot(ui.robot.value); };

/** The study's task names its robot (an id or a type): take that one, with a fresh photo. */
async function selectRobotFor(name) {
  const r = name && (st.robots || []).find((x) => x.robot_id === name || x.robot === name);
  if (r) { ui.robot.value = r.robot_id; setCameras(r); }
  if (st.robot && !st.job) await selectRobot(r ? r.robot_id : st.robot);
}
ui.policy.onchange = () => previewPlan();
ui.cue.addEventListener("focus", () => setTimeout(() => ui.cue.scrollIntoView({ block: "nearest" }), 300));
ui.cue.addEventListener("keydown", (ev) => { if (ev.key === "Enter") ui.submit.click(); });
window.addEventListener("resize", fitCanvas);
ui.photo.addEventListener("load", fitCanvas);

await loadCatalogue();
applyTo(document);
setStatus(t("state.looking"));
showPlan();
await loadRobots();
startStudy(api, selectRobotFor, query);
