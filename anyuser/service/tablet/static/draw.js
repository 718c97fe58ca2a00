// The photo's canvas: the drawing, the plan (coloured, numbered), keep-outs, and the robot's
// executed path and position, projected through the photo's grounding.
import { planeToPhoto } from "./project.js";
import { colorOf, macroOf, NOGO, st, SWEEP, ui } from "./state.js";

export function fitCanvas() {  // the canvas covers the photo as laid out (object-fit: contain), unzoomed
  const W = ui.photo.offsetWidth, H = ui.photo.offsetHeight;
  const ar = (ui.photo.naturalWidth || 4) / (ui.photo.naturalHeight || 3);
  let w = W, h = W / ar;
  if (h > H) { h = H; w = h * ar; }
  Object.assign(ui.ink.style, { left: `${(W - w) / 2}px`, top: `${(H - h) / 2}px`, width: `${w}px`, height: `${h}px` });
  const dpr = window.devicePixelRatio || 1;
  ui.ink.width = Math.round(w * dpr); ui.ink.height = Math.round(h * dpr);
  redraw();
}

export function toImage(ev) {  // a screen point → photo pixels (the job's coordinates), through any zoom
  const r = ui.ink.getBoundingClientRect();
  const w = ui.photo.naturalWidth, h = ui.photo.naturalHeight;
  const x = Math.min(w, Math.max(0, (ev.clientX - r.left) * w / r.width));
  const y = Math.min(h, Math.max(0, (ev.clientY - r.top) * h / r.height));
  return [Math.round(x * 100) / 100, Math.round(y * 100) / 100];
}


export function redraw() {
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

