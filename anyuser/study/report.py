"""``anyuser study report``: the paper's user-study table for our sessions (mean ± standard
deviation per group, the paper's row beside each group it has), and the expert's rating sheet
(the sketch, the plan and the executed path side by side per task) for the fidelity rating."""

from __future__ import annotations

import csv
import html
import json
import logging
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from anyuser.errors import ValidationError
from anyuser.wire.study import QUESTIONS

log = logging.getLogger(__name__)
PAPER = Path(__file__).resolve().parents[1] / "benchmark" / "paper_figures.json"
COLUMNS = ("spec_time_s", "attempts", "ftcr", "efr", *QUESTIONS)
HEAD = {"spec_time_s": "spec. time (s)", "attempts": "attempts", "ftcr": "FTCR %", "efr": "EFR (1–5)",
        "ease": "ease", "confidence": "confidence", "understood": "understood",
        "satisfaction": "satisfaction"}


@dataclass
class Session:
    """One record of ``sessions.jsonl`` with the directory its photo is under."""

    rec: dict[str, Any]
    root: Path

    @property
    def key(self) -> str:
        return f"{self.rec['participant']}/{self.rec['task']}/{self.rec.get('job_id') or '-'}"


@dataclass
class StudyReport:
    """The table (per group: our figures, the paper's) and where the files went."""

    groups: dict[str, dict[str, Any]]
    n_sessions: int
    files: list[Path] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"n_sessions": self.n_sessions, "groups": self.groups, "files": [str(f) for f in self.files]}


def load_sessions(paths: Sequence[str | Path]) -> list[Session]:
    """Every record of the given ``sessions.jsonl`` files (or study directories holding one).

    Raises:
        ValidationError: A file is missing or a line is not a record (its file and line named).
    """
    out = []
    for p in map(Path, paths):
        f = p / "sessions.jsonl" if p.is_dir() else p
        if not f.is_file():
            raise ValidationError(f"no study sessions at {f}", code="file_not_found", field="sessions")
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                if rec.get("schema") != "anyuser.study/1":
                    raise ValueError("not an anyuser.study/1 record")
            except ValueError as exc:
                raise ValidationError(f"{f}:{i}: {exc}", code="invalid_value", field="sessions") from None
            out.append(Session(rec, f.parent))
    return out


def load_ratings(path: str | Path | None) -> dict[str, float]:
    """The expert's ratings: the sheet's ``ratings.csv`` with its ``rating`` column filled (1–5;
    empty: not rated)."""
    if path is None:
        return {}
    out = {}
    with Path(path).open(newline="") as f:
        for row in csv.DictReader(f):
            r = (row.get("rating") or "").strip()
            if r:
                v = float(r)
                if not 1 <= v <= 5:
                    raise ValidationError(f"{path}: rating {r!r} of {row['session']} is not 1–5",
                                          code="out_of_range", field="rating")
                out[row["session"]] = v
    return out


def _norm(group: str) -> str:
    return group.strip().lower().replace("-", "_").replace(" ", "_")


def _mean_sd(xs: Iterable[float | None]) -> dict[str, float] | None:
    v = [float(x) for x in xs if x is not None]
    if not v:
        return None
    return {"mean": round(statistics.fmean(v), 2), "sd": round(statistics.stdev(v), 2) if len(v) > 1 else 0.0,
            "n": len(v)}


def study_table(sessions: Sequence[Session], ratings: dict[str, float] | None = None
                ) -> dict[str, dict[str, Any]]:
    """Per group: participants, tasks, and each column's mean ± SD (FTCR: the share of tasks whose
    job completed), with the paper's row where the paper has that group."""
    paper = json.loads(PAPER.read_text())["user_study"]["groups"]
    ratings = ratings or {}
    groups: dict[str, list[Session]] = {}
    for s in sessions:
        groups.setdefault(s.rec["group"], []).append(s)
    out = {}
    for g, ss in sorted(groups.items()):
        recs = [s.rec for s in ss]
        a = [1 + r["attempts"]["undo"] + r["attempts"]["clear"] + r["attempts"]["restart"] for r in recs]
        row: dict[str, Any] = {
            "participants": len({r["participant"] for r in recs}), "tasks": len(recs),
            "spec_time_s": _mean_sd(r["spec_time_s"] for r in recs), "attempts": _mean_sd(a),
            "ftcr": round(100 * sum(r.get("job_state") == "completed" for r in recs) / len(recs), 1),
            "efr": _mean_sd(ratings.get(s.key) for s in ss),
            **{q: _mean_sd(r["answers"].get(q) for r in recs) for q in QUESTIONS},
        }
        out[g] = {"ours": row, "paper": paper.get(_norm(g))}
    return out


def _cell(v: Any, col: str) -> str:
    if v is None:
        return "–"
    if col == "ftcr":
        return f"{v:.1f}" if isinstance(v, float) and v > 1 else f"{100 * v:.1f}"
    return f"{v['mean']:.1f} ± {v['sd']:.1f}" if isinstance(v, dict) else str(v)


def table_markdown(groups: dict[str, dict[str, Any]]) -> str:
    """The table as Markdown: one row per group, the paper's right under it."""
    lines = ["| group | tasks | " + " | ".join(HEAD[c] for c in COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    for g, row in groups.items():
        o = row["ours"]
        lines.append(f"| {g} ({o['participants']}) | {o['tasks']} | "
                     + " | ".join(_cell(o[c], c) for c in COLUMNS) + " |")
        if (p := row["paper"]) is not None:
            lines.append(f"| *paper, on its own data: {g} ({p['n']})* | | "
                         + " | ".join(_cell(p.get(c), c) for c in COLUMNS) + " |")
    return "\n".join(lines)


def write_report(sessions: Sequence[Session], out: str | Path, ratings_csv: str | Path | None = None,
                 ) -> StudyReport:
    """``report.md`` / ``report.json`` (the table) and the rating sheet (``rating_sheet.html``,
    one picture per task under ``sheet/``, ``ratings.csv`` to fill) in ``out``."""
    from anyuser.study.sheet import sheet_picture

    out = Path(out)
    (out / "sheet").mkdir(parents=True, exist_ok=True)
    if not sessions:
        raise ValidationError("no study sessions to report", code="empty_split", field="sessions")
    groups = study_table(sessions, load_ratings(ratings_csv))
    rep = StudyReport(groups, len(sessions))
    rows = []
    for i, s in enumerate(sessions):
        pic = out / "sheet" / f"{i:04d}.png"
        sheet_picture(s.rec, s.root, pic)
        rows.append((s, pic.relative_to(out)))
    with (out / "ratings.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["session", "participant", "group", "task", "rating"])
        for s, _ in rows:
            w.writerow([s.key, s.rec["participant"], s.rec["group"], s.rec["task"], ""])
    (out / "rating_sheet.html").write_text(_sheet_html(rows))
    md = ["# User study", "", f"{len(sessions)} tasks. Spec. time: from the task shown to Go accepted. "
          "Attempts: 1 + every undo, clear and restart before it. FTCR: tasks whose job completed. "
          "EFR: the expert's 1–5 fidelity rating (rating_sheet.html, ratings.csv; `--ratings`). The "
          "questions are five-point, after each task; the paper asks no 'understood'.", "",
          table_markdown(groups), ""]
    (out / "report.md").write_text("\n".join(md))
    rep.files = [out / "report.md", out / "report.json", out / "rating_sheet.html", out / "ratings.csv"]
    (out / "report.json").write_text(json.dumps(rep.to_dict(), indent=1))
    return rep


def _sheet_html(rows: Sequence[tuple[Session, Path]]) -> str:
    body = []
    for s, pic in rows:
        r = s.rec
        words = html.escape(r.get("words") or "(no words)")
        state = html.escape(str(r.get("job_state")))
        body.append(f"<section><h2>{html.escape(s.key)}</h2><p>group {html.escape(r['group'])}, task "
                    f"{html.escape(r['task'])}, job {state}; words: {words}</p>"
                    f"<img src='{pic}' alt='sketch, plan and executed path of {html.escape(s.key)}'>"
                    "<p>Fidelity (1: the executed path does not follow the sketch's geometry … 5: it "
                    "follows it exactly): write it in ratings.csv.</p></section>")
    return ("<!doctype html><meta charset='utf-8'><title>AnyUser study: expert rating sheet</title>"
            "<style>body{font:15px system-ui;margin:2rem}img{max-width:100%}"
            "section{margin-bottom:2rem}</style>"
            "<h1>Rate each task's fidelity</h1><p>Left: what was drawn. Middle: the plan (segments in "
            "their macro's colour, keep-outs red). Right: where the robot went (white).</p>" + "".join(body))
