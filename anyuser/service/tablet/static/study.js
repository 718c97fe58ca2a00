// The user study, when the tablet runs one (anyuser tablet --study DIR): a task is shown, the page
// counts what the participant changes before Go is accepted, and after the job asks the paper's
// five-point questions. Only with the consent box ticked (off by default) is anything recorded,
// and then only: a participant code, a group label, times, counts, the words, the drawing, the plan,
// the executed path, the photo drawn on, and the answers. The page tells the study of its steps
// with "anyuser:*" events on the document (app.js dispatches them).
import { t } from "./i18n.js";

const $ = (id) => document.getElementById(id);

export async function startStudy(api, selectRobotFor, query) {
  let info;
  try { info = await api("GET", "/api/study"); } catch (e) { return; }
  if (!info.enabled) return;
  const ui = { box: $("study"), consent: $("consent"), participant: $("participant"), group: $("group"),
               task: $("task"), start: $("task-start"), shown: $("task-shown"), questions: $("questions"),
               qlist: $("question-list"), send: $("questions-send"), note: $("study-note") };
  ui.box.hidden = false;
  // the experimenter may prefill the participant code and group in the page's address
  ui.participant.value = query.get("participant") || "";
  ui.group.value = query.get("group") || "";
  ui.task.replaceChildren(...info.tasks.map((k) => new Option(k.instruction, k.id)));
  ui.qlist.replaceChildren(...info.questions.map(question));
  let run = null;  // the task being done: {task, t0, counts, accepted, finished}

  const recording = () => ui.consent.checked && run;
  const note = () => { ui.note.textContent = t(ui.consent.checked ? "study.recorded" : "study.not_recorded"); };
  ui.consent.onchange = note; note();

  ui.start.onclick = async () => {
    const task = info.tasks.find((k) => k.id === ui.task.value);
    if (ui.consent.checked && !/^[A-Za-z0-9_-]{1,32}$/.test(ui.participant.value)) {
      ui.note.textContent = t("study.need_code"); ui.participant.focus(); return;
    }
    await selectRobotFor(task.robot);  // (its photo is the task's first: not a restart)
    run = { task, t0: performance.now(), counts: { undo: 0, clear: 0, restart: 0, step_changes: 0, refused: 0 },
            accepted: null, finished: null };
    ui.shown.textContent = t("study.task", { instruction: task.instruction });
    ui.shown.hidden = false; ui.questions.hidden = true;
  };

  const count = (name) => document.addEventListener(`anyuser:${name}`, () => {
    if (run && !run.accepted) run.counts[name] += 1;
  });
  ["undo", "clear", "restart", "step_changes", "refused"].forEach(count);
  document.addEventListener("anyuser:accepted", (ev) => {
    if (!run || run.accepted) return;
    run.accepted = { ...ev.detail, spec_time_s: (performance.now() - run.t0) / 1000 };
  });
  document.addEventListener("anyuser:finished", (ev) => {
    if (!run || !run.accepted || ev.detail.job_id !== run.accepted.job_id) return;
    run.finished = ev.detail;
    if (!recording()) { ui.shown.hidden = true; run = null; return; }  // no consent: nothing kept
    for (const r of ui.qlist.querySelectorAll("input")) r.checked = false;
    ui.questions.hidden = false;
    ui.questions.scrollIntoView({ block: "nearest" });
  });

  ui.send.onclick = async () => {
    if (!recording() || !run.finished) return;
    const answers = {};
    for (const name of info.questions) {
      const r = ui.qlist.querySelector(`input[name="q-${name}"]:checked`);
      answers[name] = r ? Number(r.value) : null;
    }
    const a = run.accepted, f = run.finished;
    const record = {
      schema: "anyuser.study/1", consent: true, participant: ui.participant.value, group: ui.group.value || "none",
      task: run.task.id, robot: a.robot, spec_time_s: Math.round(a.spec_time_s * 100) / 100, attempts: run.counts,
      words: a.words, strokes: a.strokes, job_id: a.job_id, job_state: f.state, segments: f.segments,
      plan_px: a.plan_px, keepouts_px: a.keepouts_px, executed_px: f.executed_px, answers,
      photo_b64: a.photo_b64, photo_media: a.photo_media, photo_size: a.photo_size,
    };
    try {
      await api("POST", "/api/study/sessions", record);
      ui.note.textContent = t("study.thanks");
      ui.questions.hidden = true; ui.shown.hidden = true; run = null;
    } catch (e) { ui.note.textContent = t("study.not_sent", { message: e.message }); }
  };
}

function question(name) {  // one five-point question: a labelled group of five radio buttons
  const fs = document.createElement("fieldset"), lg = document.createElement("legend");
  fs.className = "likert"; lg.textContent = t(`study.q.${name}`); fs.append(lg);
  for (let v = 1; v <= 5; v++) {
    const l = document.createElement("label"), r = document.createElement("input");
    r.type = "radio"; r.name = `q-${name}`; r.value = String(v);
    r.setAttribute("aria-label", `${v}: ${t(`study.scale.${v}`)}`);
    l.append(r, document.createTextNode(String(v)));
    fs.append(l);
  }
  const ends = document.createElement("div"); ends.className = "likert-ends";
  ends.textContent = `1 = ${t("study.scale.1")} · 5 = ${t("study.scale.5")}`;
  fs.append(ends);
  return fs;
}
