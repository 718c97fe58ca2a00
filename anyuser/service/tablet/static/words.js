// What the robot will do, and what it did, in plain words (the catalogue's), from the plan's
// segments (macro, category, length on the floor) and the job's result.
import { t, has } from "./i18n.js";

const num = (x, digits = 1) => Number(x).toFixed(digits).replace(/\.0+$/, "");

/** A segment's step in words: "turn left 45°, then go forward 0.8 m". */
export function stepWords(seg, macroName, macros) {
  const spec = macros.find((m) => m.name === macroName) || { name: macroName, category: "path", turn_deg: 0 };
  const len = seg.length_m != null ? t("macro.len", { m: num(seg.length_m) }) : "";
  if (spec.category === "area") return t("macro.cover_area", { area: seg.area_m2 != null ? t("macro.area", { a: num(seg.area_m2) }) : "" });
  if (spec.name === "check_under") return t("macro.check_under");
  if (spec.category === "turn" && spec.turn_deg) {
    return t("macro.turn", { side: t(spec.turn_deg > 0 ? "side.left" : "side.right"), deg: num(Math.abs(spec.turn_deg), 0), len });
  }
  if (spec.category === "turn") return t("macro.turn_yaw", { len });
  if (spec.name === "forward" || spec.category === "path") return t("macro.forward", { len });
  return t("macro.other", { description: spec.description || spec.name });
}

/** The whole plan as one sentence: "go forward 1.2 m, then turn left 45°, …". */
export function summary(steps, hasKeepouts) {
  const parts = [...steps];
  if (hasKeepouts) parts.push(t("readback.keepouts"));
  return parts.length ? `${t("readback.intro")} ${parts.join(t("readback.then"))}.` : t("readback.empty");
}

/** A segment's outcome in words: done, or not done and why. */
export function outcomeWords(rec) {
  if (!rec) return { done: false, text: t("result.not_done") };
  const done = rec.status === "completed" && rec.success !== false;
  if (done) return { done, text: t("result.done") };
  if (rec.status === "completed") {  // the macro ran to its end, short of the line's (or off it)
    const m = rec.end_error_m != null ? Number(rec.end_error_m).toFixed(2) : "?";
    return { done, text: t("result.why", { state: t("result.not_done"), why: t("status.missed_end", { m }) }) };
  }
  const key = `status.${rec.status}`;
  // a macro that failed with nothing in its way says why in its own words: those, not "it failed"
  const why = rec.status === "failed" && rec.detail ? t("status.failed_why", { detail: rec.detail })
    : has(key) ? t(key) : t("status.other", { status: rec.detail || rec.status });
  return { done, text: t("result.why", { state: t("result.not_done"), why }) };
}

/** A refusal or failure in words a person understands, with what to do next; the code and the
 * server's message go in the details. */
export function errorWords(err) {
  const key = `error.${err.code}`;
  return has(key) ? t(key, { message: err.message }) : t("error.generic", { message: err.message });
}
