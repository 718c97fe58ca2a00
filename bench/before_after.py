"""Two benchmark rounds side by side (each run's rows scored again with this checkout's metrics):

    .venv/bin/python bench/before_after.py BEFORE_DIR AFTER_DIR [RUN ...]

Prints a Markdown table per run name found in both: SSSR / SSSPAR / FTCR / FTSPAR by length, before
and after, with the paper's row (on its own data) beneath; then the failure reasons of each.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

from anyuser.benchmark import metrics as M

PAPER = json.loads((Path(__file__).resolve().parents[1] / "anyuser/benchmark/paper_figures.json").read_text())


def rows_of(d: Path, name: str, n: int | None = None) -> list[dict]:
    rows = [json.loads(x) for x in (d / name / "tasks.jsonl").read_text().splitlines() if x.strip()]
    return rows


def pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def main(before: Path, after: Path, names: list[str]) -> str:
    out = []
    for name in names:
        if not (before / name / "tasks.jsonl").is_file() or not (after / name / "tasks.jsonl").is_file():
            continue
        b, a = rows_of(before, name), rows_of(after, name)
        ids = {r["id"] for r in b} & {r["id"] for r in a}  # the same tasks
        sb = M.summary([M.TaskScore.from_dict(r) for r in b if r["id"] in ids])
        sa = M.summary([M.TaskScore.from_dict(r) for r in a if r["id"] in ids])
        out += [f"### {name} ({len(ids)} tasks)", "",
                "| round | length | SSSR | SSSPAR | FTCR | FTSPAR | FTCR as drawn | FTCR every seg. "
                "| macro acc. |",
                "|---|---|---|---|---|---|---|---|---|"]
        for label, s in (("before", sb), ("after", sa)):
            for g in ("short", "medium", "long", "all"):
                out.append(f"| {label} | {g} | " + " | ".join(pct(s[r][g]) for r in M.ALL_RATES[:6])
                           + f" | {pct(s['macro_accuracy']) if g == 'all' else ''} |")
        pb = PAPER["overall_by_length"]
        for g in ("short", "medium", "long", "all"):
            out.append(f"| *paper, on its own data* | {g} | " + " | ".join(pct(pb[r][g]) for r in M.RATES)
                       + " | – | – | – |")
        for label, rows in (("before", b), ("after", a)):
            c: Counter = Counter()
            for r in rows:
                if r["id"] in ids:
                    for s in r["segments"]:
                        if not s["success"]:
                            c[s["reason"]] += 1
            out.append("")
            out.append(f"failed segments {label}: " + ", ".join(f"{k} {v}" for k, v in c.most_common()))
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    names = sys.argv[3:] or ["rules-k-paper", "rules-k-closed", "learned-k-paper", "learned-k-closed",
                             "rules-sapien-closed", "learned-sapien-closed"]
    print(main(Path(sys.argv[1]), Path(sys.argv[2]), names))
