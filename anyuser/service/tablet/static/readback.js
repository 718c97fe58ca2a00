// The read-back: the plan in words before Go, each step a button that offers the other macros;
// after the job, each step done or not and why, and the detours.
import { redraw } from "./draw.js";
import { t } from "./i18n.js";
import { colorOf, macroOf, PICK_PX, st, tell, ui } from "./state.js";
import { outcomeWords, stepWords, summary } from "./words.js";

export function showPlan() {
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
export function choose(index) {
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

export function nearestSegment(pt) {  // the plan's segment nearest a tap, within PICK_PX on screen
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

