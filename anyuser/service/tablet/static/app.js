// AnyUser tablet page: pick a robot, draw on its photo, submit, watch, stop.
// Plain browser JavaScript: no build step. Talks to the bridge's JSON API (anyuser/tablet).
"use strict";

const $ = (id) => document.getElementById(id);
const ui = {
  robot: $("robot"), status: $("status"), progress: $("progress"), photo: $("photo"), ink: $("ink"),
  legend: $("legend"), undo: $("undo"), clear: $("clear"), cue: $("cue"), submit: $("submit"),
  cancel: $("cancel"), resume: $("resume"), fresh: $("fresh"), estop: $("estop"), nogo: $("nogo"), sweep: $("sweep"), own: $("own"),
  robotphoto: $("robotphoto"), policy: $("policy"), camera: $("camera"),
};
// photo: the robot's (anyuser.photo/1); own: the user's photo {b64, media} once chosen, with its
// registration to the robot's photo (anyuser.registration/1) — sketches then go on the own photo.
const st = { robot: null, photo: null, own: null, registration: null, strokes: [], times: [], kinds: [],
             nogo: false, sweep: false, drawing: null, plan: null, job: null, events: null };
const OWN_MAX_SIDE = 1600;  // a phone's 12 MP photo is scaled down here: registration needs no more
const NOGO = "rgba(214,48,49,.95)";  // keep-out strokes: red, as on the plan overlay
// The pens: no-go (a keep-out outline) or sweep (wipe the band a stroke spans, its way); one at a time.
function setPen(nogo, sweep) {
  st.nogo = nogo; st.sweep = sweep;
  ui.nogo.setAttribute("aria-pressed", String(nogo)); ui.sweep.setAttribute("aria-pressed", String(sweep));
}
ui.nogo.onclick = () => setPen(!st.nogo, false);
ui.sweep.onclick = () => setPen(false, !st.sweep);
const SWEEP = "rgba(22,160,133,.95)";

function setStatus(text, state) {
  ui.status.textContent = text;
  if (state) document.body.dataset.state = state;
}

// The session token the server printed came in the page's URL: the server put it into this page's
// cookie (sent with every API call, event streams too); it leaves the address bar and history now.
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
  try { robots = await api("GET", "/api/robots"); } catch (e) { setStatus(`bridge: ${e.message}`); }
  const ids = robots.filter((r) => !r.error).map((r) => r.robot_id);
  const current = ui.robot.value;
  ui.robot.replaceChildren(...ids.map((id) => new Option(id, id)));
  if (!ids.length) { setStatus("no robots are serving; retrying…"); setTimeout(loadRobots, 2000); return; }
  ui.robot.value = ids.includes(current) ? current : ids[0];
  const r = robots.find((x) => x.robot_id === ui.robot.value);
  const policies = (r && r.policies && r.policies.length) ? r.policies : ["rules"];
  if ([...ui.policy.options].map((o) => o.value).join() !== policies.join()) {
    const keep = ui.policy.value;
    ui.policy.replaceChildren(...policies.map((p) => new Option(p === "learned" ? "learned (AnyUser net)" : p, p)));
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
  setStatus(`${id}: taking a photo…`);
  // a robot with one camera: its photo route; with several, the one chosen in the menu
  const cam = (!ui.camera.hidden && ui.camera.value) ? `/${encodeURIComponent(ui.camera.value)}` : "";
  try {
    st.photo = await api("GET", `/api/robots/${encodeURIComponent(id)}/photo${cam}`);
  } catch (e) { setStatus(`${id}: ${e.message}`); return; }
  showRobotPhoto();
  await ui.photo.decode().catch(() => {});
  clearAll();
  setStatus(`${id}: draw on the photo`, "ready");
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
  setStatus("reading your photo…");
  const img = new Image();
  img.src = URL.createObjectURL(file);
  try { await img.decode(); } catch (e) { setStatus("that file is not a photo this browser can read"); return; }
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
  setStatus("registering your photo to the robot's view…", "registering");
  try {
    st.registration = await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/register`, {
      image: { data_b64: st.own.b64, media_type: media },
      snapshot: { camera: st.photo.camera_name, id: st.photo.id } });
    const q = st.registration.quality;
    setStatus(`registered: ${q.inliers} matches agree, ${q.rms_px} px` +
              (q.rms_m != null ? ` (${(q.rms_m * 100).toFixed(1)} cm)` : "") +
              " — the green outline is what the robot sees; draw inside it", "ready");
  } catch (e) {
    setStatus(`your photo does not register to the robot's view: ${e.message}`, "refused");
  }
  redraw();
};
ui.robotphoto.onclick = () => { showRobotPhoto(); clearAll(); setStatus(`${st.robot}: draw on the photo`, "ready"); };

// -- drawing -----------------------------------------------------------------------------
function fitCanvas() {  // the canvas covers the photo as displayed (object-fit: contain, scaled up)
  const m = ui.photo.getBoundingClientRect(), ar = (ui.photo.naturalWidth || 4) / (ui.photo.naturalHeight || 3);
  let w = m.width, h = m.width / ar;
  if (h > m.height) { h = m.height; w = h * ar; }
  Object.assign(ui.ink.style, { left: `${(m.width - w) / 2}px`, top: `${(m.height - h) / 2}px`,
                                width: `${w}px`, height: `${h}px` });
  const dpr = window.devicePixelRatio || 1;
  ui.ink.width = Math.round(w * dpr); ui.ink.height = Math.round(h * dpr);
  redraw();
}

function toImage(ev) {  // pointer position → photo pixels (the job's coordinates)
  const r = ui.ink.getBoundingClientRect();
  const w = ui.photo.naturalWidth, h = ui.photo.naturalHeight;
  const x = Math.min(w, Math.max(0, (ev.clientX - r.left) * w / r.width));
  const y = Math.min(h, Math.max(0, (ev.clientY - r.top) * h / r.height));
  return [Math.round(x * 100) / 100, Math.round(y * 100) / 100];
}

function redraw() {
  const g = ui.ink.getContext("2d"), s = ui.ink.width / (ui.photo.naturalWidth || 1);
  g.clearRect(0, 0, ui.ink.width, ui.ink.height);
  g.lineCap = "round"; g.lineJoin = "round";
  const line = (pts, color, width) => {
    if (pts.length < 2) return;
    g.strokeStyle = color; g.lineWidth = width; g.beginPath();
    pts.forEach(([x, y], i) => (i ? g.lineTo(x * s, y * s) : g.moveTo(x * s, y * s)));
    g.stroke();
  };
  const dpr = window.devicePixelRatio || 1;
  const outline = st.registration && st.registration.robot_outline_px;
  if (outline && outline.length > 2) {  // the robot's view of the plane, in the user's photo
    g.fillStyle = "rgba(46,204,113,.12)"; g.beginPath();
    outline.forEach(([x, y], i) => (i ? g.lineTo(x * s, y * s) : g.moveTo(x * s, y * s)));
    g.closePath(); g.fill(); line([...outline, outline[0]], "rgba(39,174,96,.95)", 3 * dpr);
  }
  if (st.plan) {
    for (const k of st.plan.keepouts || []) {  // hatched red, never entered (as on the plan overlay)
      g.fillStyle = hatch(g, dpr); g.beginPath();
      k.forEach(([x, y], i) => (i ? g.lineTo(x * s, y * s) : g.moveTo(x * s, y * s)));
      g.closePath(); g.fill(); line([...k, k[0]], NOGO, 5 * dpr);
    }
    for (const seg of st.plan.segments) line(seg.points, seg.color, 7 * dpr);
    for (const h of st.plan.arrowheads || []) {  // a direction mark: a filled head at the path's end
      g.fillStyle = "rgba(20,20,20,.85)"; g.beginPath();
      [h.barbs[0], h.tip, h.barbs[1]].forEach(([x, y], i) => (i ? g.lineTo(x * s, y * s) : g.moveTo(x * s, y * s)));
      g.closePath(); g.fill();
    }
  } else {
    st.strokes.forEach((pts, i) => line(pts, st.kinds[i] === "keepout" ? NOGO : st.kinds[i] === "sweep" ? SWEEP
      : "rgba(255,255,255,.9)", 5 * dpr));
  }
  if (st.drawing) line(st.drawing.pts, st.nogo ? NOGO : st.sweep ? SWEEP : "#fdcb6e", 5 * dpr);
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

function showLegend() {
  const seen = new Map();
  for (const seg of st.plan ? st.plan.segments : []) seen.set(seg.macro, seg.color);
  ui.legend.replaceChildren(...[...seen].map(([macro, color]) => {
    const li = document.createElement("li");
    li.textContent = macro; li.style.setProperty("--c", color); li.dataset.macro = macro;
    return li;
  }));
}

ui.ink.addEventListener("pointerdown", (ev) => {
  if (!ev.isPrimary || !st.photo || st.job) return;
  ui.ink.setPointerCapture(ev.pointerId);
  st.plan = null; showLegend();
  st.drawing = { id: ev.pointerId, t0: ev.timeStamp, pts: [toImage(ev)], t: [0] };
  redraw();
});
ui.ink.addEventListener("pointermove", (ev) => {
  const d = st.drawing;
  if (!d || ev.pointerId !== d.id) return;
  for (const e of ev.getCoalescedEvents ? ev.getCoalescedEvents() : [ev]) {  // every raw point
    d.pts.push(toImage(e)); d.t.push(Math.max(d.t[d.t.length - 1], Math.round(e.timeStamp - d.t0)));
  }
  redraw();
});
function endStroke(ev) {
  const d = st.drawing;
  if (!d || ev.pointerId !== d.id) return;
  st.drawing = null;
  if (d.pts.length >= 2) { st.strokes.push(d.pts); st.times.push(d.t); st.kinds.push(st.nogo ? "keepout" : st.sweep ? "sweep" : "path"); }
  redraw(); previewPlan();
}
ui.ink.addEventListener("pointerup", endStroke);
ui.ink.addEventListener("pointercancel", endStroke);

function sketch() {
  return { schema: "anyuser.sketch/1", width: ui.photo.naturalWidth, height: ui.photo.naturalHeight,
           strokes: st.strokes, t_ms: st.times,
           ...(st.kinds.some((k) => k !== "path") ? { kinds: st.kinds } : {}) };
}

async function previewPlan() {
  st.pendingId = null;  // the sketch changed: a new job
  if (!st.strokes.length) { st.plan = null; showLegend(); redraw(); return; }
  try {
    const grounding = st.own ? { registration: st.registration } : { camera: st.photo.camera };
    st.plan = await api("POST", "/api/plan", { sketch: sketch(), robot: st.robot, policy: ui.policy.value,
                                               text: ui.cue.value.trim() || null, ...grounding });
    const q = st.registration && st.registration.quality;
    const reg = q ? ` on your photo (registered: ${q.inliers} matches, ${q.rms_px} px)` : "";
    setStatus(`${st.plan.segments.length} segments, ${st.plan.corners} corners${reg}: Go to run`, "ready");
  } catch (e) { st.plan = null; setStatus(`plan: ${e.message}`); }
  showLegend(); redraw();
}

function newJobId() {  // 16 hex digits; getRandomValues works on plain http too (randomUUID does not)
  const b = new Uint8Array(8);
  crypto.getRandomValues(b);
  return Array.from(b, (x) => x.toString(16).padStart(2, "0")).join("");
}

function clearAll() { st.strokes = []; st.times = []; st.kinds = []; st.plan = null; st.pendingId = null; showLegend(); fitCanvas(); }
ui.undo.onclick = () => { st.strokes.pop(); st.times.pop(); st.kinds.pop(); previewPlan(); };
ui.clear.onclick = () => clearAll();

// -- jobs ----------------------------------------------------------------------------------
ui.submit.onclick = async () => {
  if (!st.strokes.length) { setStatus("draw a path or an area first"); return; }
  if (st.own && !st.registration) { setStatus("your photo is not registered: take another, or use the robot's"); return; }
  const job = { schema: "anyuser.job/1", sketch: sketch(),
                snapshot: { camera: st.photo.camera_name, id: st.photo.id } };
  if (st.own) job.image = { data_b64: st.own.b64, media_type: st.own.media };  // registered to the snapshot
  if (ui.cue.value.trim()) job.text = ui.cue.value.trim();
  if (ui.policy.value && ui.policy.value !== "rules") job.policy = ui.policy.value;
  // The page makes the job id and keeps it until the sketch changes or a job is accepted: a
  // press again after a lost reply resubmits the same job, which the robot accepts only once.
  st.pendingId = st.pendingId || newJobId();
  job.job_id = st.pendingId;
  let ack;
  try { ack = await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/jobs`, job); }
  catch (e) { setStatus(`refused: ${e.message}${e.field ? ` (${e.field})` : ""}`, "refused"); return; }
  st.pendingId = null;
  watch(ack.job_id, ack.queue_position);
};

function watch(jobId, position) {
  st.job = jobId;
  ui.submit.disabled = true; ui.cancel.hidden = false; ui.progress.value = 0;
  setStatus(`job ${jobId} accepted${position ? ` (${position} ahead)` : ""}`, "accepted");
  const es = new EventSource(`/api/robots/${encodeURIComponent(st.robot)}/jobs/${encodeURIComponent(jobId)}/events`);
  st.events = es;
  es.onmessage = (m) => {
    const ev = JSON.parse(m.data), d = ev.data || {};
    if (ev.type === "progress") ui.progress.value = d.percent;
    else if (ev.type === "started") setStatus(`job ${jobId}: running`, "running");
    else if (ev.type === "work_plane") setStatus(`moving to the ${d.plane}${d.detail ? ` (${d.detail})` : ""}…`, "running");
    else if (ev.type === "segment_started") setStatus(`segment ${d.index}: ${d.macro} (${(d.confidence || 0).toFixed(2)})`, "running");
    else if (ev.type === "check_under") setStatus(`check under: ${d.clearance_m == null ? "?" : d.clearance_m.toFixed(2)} m free`, "running");
    else if (["finished", "failed", "cancelled", "interrupted"].includes(ev.type)) finish(jobId, ev);
  };
  es.onerror = () => { if (st.job === jobId) setStatus(`job ${jobId}: connection lost, reconnecting…`); };
}

async function finish(jobId, ev) {
  st.events && st.events.close();
  st.job = null; st.events = null;
  ui.submit.disabled = false; ui.cancel.hidden = true;
  const state = ev.type === "finished" ? ev.data.state : ev.type;
  if (state === "completed") ui.progress.value = 100;
  const why = ev.data && ev.data.reason ? `: ${ev.data.reason}` : "";
  setStatus(`job ${jobId}: ${state}${why} — New photo to draw the next job on the robot's view now`, state);
  loadRobots();  // the cameras it serves may have changed (a table in front of it now)
}

// The next job of a chain ("go there, then wipe this") is drawn on a photo taken after the last one
// ended: the robot has moved, and so has what its camera sees.
ui.fresh.onclick = () => st.robot && selectRobot(st.robot);
ui.camera.onchange = () => st.robot && selectRobot(st.robot);

ui.cancel.onclick = () => st.job && api("POST", `/api/robots/${encodeURIComponent(st.robot)}/control`,
                                         { command: "cancel", job_id: st.job }).catch((e) => setStatus(e.message));
ui.estop.onclick = async () => {
  try {
    await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/control`, { command: "estop" });
    document.body.dataset.estopped = "true"; ui.resume.hidden = false;
    setStatus(`${st.robot}: E-STOPPED — motion refused until Resume`);
  } catch (e) { setStatus(`e-stop failed: ${e.message}`); }
};
ui.resume.onclick = async () => {
  await api("POST", `/api/robots/${encodeURIComponent(st.robot)}/control`, { command: "resume" });
  document.body.dataset.estopped = "false"; ui.resume.hidden = true; setStatus(`${st.robot}: ready`);
};
ui.robot.onchange = () => selectRobot(ui.robot.value);
ui.policy.onchange = () => previewPlan();
window.addEventListener("resize", fitCanvas);
ui.photo.addEventListener("load", fitCanvas);
loadRobots();
