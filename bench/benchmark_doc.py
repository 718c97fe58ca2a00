"""Write docs/benchmark.md from the runs of scripts/benchmark.sh (their summary.json files).

    .venv/bin/python bench/benchmark_doc.py [runs/bench]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

RATES = ("sssr", "ssspar", "ftcr", "ftspar")
LENGTHS = ("short", "medium", "long", "all")


def pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def load(root: Path, name: str) -> dict | None:
    f = root / name / "summary.json"
    return json.loads(f.read_text()) if f.is_file() else None


def by_length(rows: list[tuple[str, dict]]) -> list[str]:
    out = ["| run | length | SSSR | SSSPAR | FTCR | FTSPAR |", "|---|---|---|---|---|---|"]
    for name, s in rows:
        for g in LENGTHS:
            out.append(f"| {name} | {g} | " + " | ".join(pct(s[r][g]) for r in RATES) + " |")
    return out


def overall(rows: list[tuple[str, dict]], extra: str = "") -> list[str]:
    out = ["| run | tasks | macro acc. | SSSR | SSSPAR | FTCR | FTSPAR | tasks/min |" + extra,
           "|---|---|---|---|---|---|---|---|" + ("---|" if extra else "")]
    for name, s in rows:
        u = s.get("uoms") or {}
        tail = f" {pct(u.get('uoms'))} |" if extra else ""
        rates = " | ".join(pct(s[r]["all"]) for r in RATES)
        out.append(f"| {name} | {s['n_tasks']} | {pct(s['macro_accuracy'])} | {rates} | "
                   f"{s.get('tasks_per_min') or '–'} |" + tail)
    return out


def n_long(root: Path, name: str) -> int:
    rows = (root / name / "tasks.jsonl").read_text().splitlines()
    return sum(json.loads(x).get("length") == "long" for x in rows if x.strip())


def action_table(rows: list[tuple[str, dict]], root: Path) -> list[str]:
    out = ["| run | long tasks | SSSR | SSSPAR | FTCR | FTSPAR | all: SSSR | all: FTCR | macro acc. |",
           "|---|---|---|---|---|---|---|---|---|"]
    for name, s in rows:
        out.append(f"| {name} | {n_long(root, name)} | " + " | ".join(pct(s[r]["long"]) for r in RATES)
                   + f" | {pct(s['sssr']['all'])} | {pct(s['ftcr']['all'])} | {pct(s['macro_accuracy'])} |")
    return out


def main(root: Path) -> str:
    runs = {p.name: load(root, p.name) for p in sorted(root.iterdir()) if (p / "summary.json").is_file()}
    pick = lambda *names: [(n, runs[n]) for n in names if runs.get(n)]  # noqa: E731
    md = ["# Benchmark", "",
          "HouseholdSketch-Sim test tasks (500, seed 303: no scene or phrasing of it was used for training;",
          "the sweeps on tables in household rooms are left out, as no lane parks a robot at that table)",
          "run end to end and scored against the intended path or region; definitions in",
          "[metrics.md](metrics.md). Regenerate everything with `scripts/benchmark.sh` (then",
          "`.venv/bin/python bench/benchmark_doc.py`); `runs/bench/report/report.md` has the per-scene",
          "tables (the paper's Table I layout) and top-down pictures of the worst tasks.", "",
          "Lanes: **kinematic** (`--robot kinematic`: the scene's furniture as boxes, the SAPIEN robot's",
          "execution defaults) and **SAPIEN** (the AIDAL on floors, the iiwa on tables, physics and placo).",
          "", "![overall by length](img/benchmark_overall.png)", "", "## Overall", "",
          *overall(pick("rules-k-paper", "rules-k-closed", "learned-k-paper", "learned-k-closed",
                        "rules-sapien-closed", "learned-sapien-closed")), "",
          "## By length (the paper's overall-performance figure)", "",
          *by_length(pick("rules-k-paper", "rules-k-closed", "learned-k-paper", "learned-k-closed")), "",
          "## Ablation (learned, kinematic, closed loop)", "",
          *overall(pick("learned-k-closed", "learned-k-closed-no-perception", "learned-k-closed-no-language",
                        "learned-k-closed-no-image", "learned-k-closed-no-sketch")), "",
          "## Prompt: zero-shot vs one-shot L_0 (learned, kinematic, closed loop)", "",
          *by_length(pick("learned-k-closed", "learned-k-closed-one-shot")), "",
          "## paper vs closed_loop execution", "",
          *overall(pick("rules-k-paper", "rules-k-closed", "learned-k-paper", "learned-k-closed")), "",
          "## Action resolution on long tasks (`--actions`; kinematic, paper mode)", "",
          "base: ±45°/±90°, the robot's step (5 cm on the floor); coarse: ±90° only, 2× step; fine:",
          "±22.5°/±45°/±90°, ½× step; continuous: a regressed yaw (the rules: the drawn segment's own",
          "heading change; the network, trained on base only: the heading change it expects, its path",
          "tokens' angles weighted by their probabilities). Macro accuracy is against each set's own",
          "labels (the intended heading change answered in that set).", "",
          *action_table(pick("rules-k-paper", "rules-k-paper-coarse", "rules-k-paper-fine",
                             "rules-k-paper-continuous", "learned-k-paper", "learned-k-paper-coarse",
                             "learned-k-paper-fine", "learned-k-paper-continuous"), root), "",
          "## Unseen obstacles (UOMS; `--perturb obstacles`, path tasks)", "",
          *overall(pick("rules-k-closed-uoms", "learned-k-closed-uoms"), extra=" UOMS |"), "",
          "## Failure modes", "", "| run | " + " | ".join(
              ("macro_misclassification", "execution_drift", "perception", "grounding", "safety_halt"))
          + " | thirds (first/middle/last) |", "|---|---|---|---|---|---|---|"]
    for n, s in pick("rules-k-paper", "rules-k-closed", "learned-k-paper", "learned-k-closed",
                     "rules-sapien-closed", "learned-sapien-closed"):
        fm = s["failure_modes"]
        md.append(f"| {n} | " + " | ".join(f"{v['count']} ({pct(v['share'])})" for v in fm.values())
                  + " | " + " / ".join(pct(v) for v in s["failure_thirds"]) + " |")
    md += ["", "## Not yet here", "",
           "- The paper's own figures beside ours: its tables could not be retrieved offline",
           "  (`anyuser/benchmark/paper_figures.json`, all null; the report prints them once filled in).",
           "- A network trained on the other action sets' tokens (the network answers in them through",
           "  its expected heading change).", ""]
    return "\n".join(md)


if __name__ == "__main__":
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/bench")
    text = main(root)
    doc = Path("docs/benchmark.md")
    marker = "<!-- findings: kept when the tables are regenerated -->"
    old = doc.read_text() if doc.is_file() else ""
    text += "\n" + marker + (old.split(marker, 1)[1] if marker in old else "\n")
    doc.write_text(text)
    print(text)
