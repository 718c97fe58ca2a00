"""Write docs/benchmark.md from the runs of scripts/benchmark.sh (their summary.json files).

    .venv/bin/python bench/benchmark_doc.py [runs/bench]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

RATES = ("sssr", "ssspar", "ftcr", "ftspar")
STRICT = ("ftcr_every_segment", "ftspar_every_segment")
LENGTHS = ("short", "medium", "long", "all")
PAPER = json.loads((Path(__file__).resolve().parents[1] / "anyuser/benchmark/paper_figures.json").read_text())
LABEL = "*paper, on its own data*"


def pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def load(root: Path, name: str) -> dict | None:
    """A run's summary, its rates scored again from its rows with this checkout's metrics (a run
    made before a metric changed reads as the metric is now); its speed as it was run."""
    from anyuser.benchmark import metrics as M
    from anyuser.benchmark.runner import detour_summary, refusal_summary, uoms_summary

    f = root / name / "summary.json"
    if not f.is_file():
        return None
    s = json.loads(f.read_text())
    rows = [json.loads(x) for x in (root / name / "tasks.jsonl").read_text().splitlines() if x.strip()]
    s.update(M.summary([M.TaskScore.from_dict(r) for r in rows]))
    s.update(uoms=uoms_summary(rows), detours=s.get("detours") and detour_summary(rows),
             refused=refusal_summary(rows))
    return s


def by_length(rows: list[tuple[str, dict]], paper: list[tuple[str, dict]] | None = None) -> list[str]:
    """SSSR … FTSPAR by length; ``paper``: (label, {rate: {length: v}}) rows beside them."""
    out = ["| run | length | SSSR | SSSPAR | FTCR | FTSPAR | FTCR every seg. | FTSPAR every seg. |",
           "|---|---|---|---|---|---|---|---|"]
    for name, s in rows:
        for g in LENGTHS:
            out.append(f"| {name} | {g} | " + " | ".join(pct((s.get(r) or {}).get(g)) for r in RATES + STRICT)
                       + " |")
    for label, ps in paper if paper is not None else [(LABEL, PAPER["overall_by_length"])]:
        for g in LENGTHS:
            out.append(f"| {label} | {g} | " + " | ".join(pct((ps.get(r) or {}).get(g)) for r in RATES)
                       + " | – | – |")
    return out


def overall(rows: list[tuple[str, dict]], paper: list[tuple[str, dict]] | None = None,
            uoms: bool = False) -> list[str]:
    """One line per run over all tasks; ``paper``: (label, {rate: v}) rows beside them."""
    extra = " UOMS |" if uoms else ""
    out = ["| run | tasks | macro acc. | SSSR | SSSPAR | FTCR | FTSPAR | FTCR every seg. | refused | "
           "detours (no way) | tasks/min |" + extra,
           "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if uoms else "")]
    for name, s in rows:
        u = s.get("uoms") or {}
        d = s.get("detours") or {}
        ref = s.get("refused") or {}
        tail = f" {pct(u.get('uoms'))} |" if uoms else ""
        rates = " | ".join(pct(s[r]["all"]) for r in RATES)
        det = f"{d.get('n', '–')} ({pct(d.get('no_way_share'))} %)" if d else "–"
        out.append(f"| {name} | {s['n_tasks']} | {pct(s['macro_accuracy'])} | {rates} | "
                   f"{pct((s.get('ftcr_every_segment') or {}).get('all'))} | {pct(ref.get('share'))} | "
                   f"{det} | "
                   f"{s.get('tasks_per_min') or '–'} |" + tail)
    for label, ps in paper or [(LABEL, {r: PAPER["overall_by_length"][r]["all"] for r in RATES}
                                | {"macro_accuracy": PAPER["macro_accuracy"]})]:
        tail = f" {pct(ps.get('uoms'))} |" if uoms else ""
        out.append(f"| {label} | – | {pct(ps.get('macro_accuracy'))} | "
                   + " | ".join(pct(ps.get(r)) for r in RATES) + " | – | – | – | – |" + tail)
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
    for k, v in PAPER["action_resolution_long"].items():
        if k != "sets":
            out.append(f"| {LABEL}: {k} ({PAPER['action_resolution_long']['sets'][k]}) | – | "
                       + " | ".join(pct(v[r]) for r in RATES) + " | – | – | – |")
    return out


def failures(rows: list[tuple[str, dict]]) -> list[str]:
    modes = ("macro_misclassification", "execution_drift", "perception", "grounding", "safety_halt")
    out = ["| run | " + " | ".join(modes) + " | thirds (first/middle/last) |",
           "|---|---|---|---|---|---|---|"]
    for n, s in rows:
        fm = s["failure_modes"]
        out.append(f"| {n} | " + " | ".join(f"{fm[m]['count']} ({pct(fm[m]['share'])})" for m in modes)
                   + " | " + " / ".join(pct(v) for v in s["failure_thirds"]) + " |")
    fs = PAPER["failure_sources_long"]
    ours = fs["ours"]
    out.append(f"| {LABEL} (long tasks, audited sample) | " + " | ".join(f"{pct(fs[ours[m]])} ({ours[m]})"
                                                                         for m in modes)
               + " | " + " / ".join(pct(v) for v in PAPER["failure_thirds"]) + " |")
    return out


def refusals(rows: list[tuple[str, dict]], root: Path) -> list[str]:
    from anyuser.benchmark.runner import refusal_summary

    out = ["| run | refused whole | share | by reason |", "|---|---|---|---|"]
    for n, s in rows:
        ref = s.get("refused") or refusal_summary(
            [json.loads(x) for x in (root / n / "tasks.jsonl").read_text().splitlines() if x.strip()])
        why = "; ".join(f"{k}: {v}" for k, v in (ref.get("by_reason") or {}).items()) or "–"
        out.append(f"| {n} | {ref.get('n', '–')} | {pct(ref.get('share'))} | {why} |")
    return out


def detours(rows: list[tuple[str, dict]]) -> list[str]:
    out = ["| run | detours | tasks with one | driven to the stroke | no way (share) | mean length (m) | "
           "approach detours |", "|---|---|---|---|---|---|---|"]
    for n, s in rows:
        d = s.get("detours") or {}
        out.append(f"| {n} | {d.get('n', '–')} | {d.get('tasks_with_detour', '–')} | "
                   f"{d.get('driven', '–')} | {pct(d.get('no_way_share'))} | "
                   f"{d.get('mean_length_m') or '–'} | {d.get('n_approach', '–')} |")
    return out


def main(root: Path) -> str:
    runs = {p.name: load(root, p.name) for p in sorted(root.iterdir()) if (p / "summary.json").is_file()}
    pick = lambda *names: [(n, runs[n]) for n in names if runs.get(n)]  # noqa: E731
    meta = _meta(root)
    ab = PAPER["ablation"]
    abl = [(f"{LABEL}: {k.replace('_', ' ')}", ab[k]) for k in ("full", "no_perception", "no_language",
                                                                  "no_image", "no_sketch")]
    pr = PAPER["prompt"]
    prompt_rows = [(f"{LABEL}: {k.replace('_', '-')}", {r: pr[k]["by_length"].get(r, {}) for r in RATES})
                   for k in ("zero_shot", "one_shot")]
    lp = PAPER["live_perception_obstacle_subset"]
    lp_rows = [(f"{LABEL}: obstacle subset, {k[0]} ({k[2:].replace('_', ' ')})", v)
               for k, v in lp.items() if isinstance(v, dict)]
    main_runs = ("rules-k-paper", "rules-k-closed", "learned-k-paper", "learned-k-closed",
                 "rules-sapien-closed", "learned-sapien-closed")
    md = ["# Benchmark", "",
          f"HouseholdSketch-Sim test tasks ({meta.get('n', '?')}, seed {meta.get('seed', '?')}: no scene or "
          "phrasing of it was used for training",
          "or in an earlier round; the sweeps on tables in household rooms are left out, as no lane parks a",
          "robot at that table) run end to end and scored against the intended path or region as the paper",
          "defines its rates ([metrics.md](metrics.md)). Regenerate everything with `scripts/benchmark.sh`",
          "(then `.venv/bin/python bench/benchmark_doc.py`); `runs/bench/report/report.md` has the per-scene",
          "tables (the paper's Table I layout) and top-down pictures of the worst tasks.", "",
          "Lanes: **kinematic** (`--robot kinematic`: the scene's furniture as boxes, the SAPIEN robot's",
          "execution defaults) and **SAPIEN** (the AIDAL on floors, the iiwa on tables, physics and placo).",
          "Modes: **paper** is the paper's Algorithm 1 (heading from the discrete macros; a blocked segment",
          "ends and the next one runs; no detours); **closed** corrects toward the drawn path and detours",
          "around what blocks a stroke. Rows in *italics* are the paper's own figures on its own data",
          "(HouseholdSketch, iGibson, a Fetch base; Yang et al., IEEE T-RO 2026, arXiv:2604.04811): compare",
          "shapes, not numbers.", "",
          "![overall by length](img/benchmark_overall.png)", "", "## Overall", "",
          *overall(pick(*main_runs)), "",
          "## By length (the paper's overall-performance figure)", "",
          *by_length(pick("rules-k-paper", "rules-k-closed", "learned-k-paper", "learned-k-closed",
                          "rules-sapien-closed", "learned-sapien-closed")), "",
          "## Refusals (tasks refused whole, by reason)", "", *refusals(pick(*main_runs), root), "",
          "## Detours", "", *detours(pick(*main_runs, "rules-k-closed-uoms", "learned-k-closed-uoms")), "",
          "## Ablation (learned, kinematic, closed loop)", "",
          *overall(pick("learned-k-closed", "learned-k-closed-no-perception", "learned-k-closed-no-language",
                        "learned-k-closed-no-image", "learned-k-closed-no-sketch"), paper=abl), "",
          "## Prompt: zero-shot vs one-shot L_0 (learned, kinematic, closed loop)", "",
          *by_length(pick("learned-k-closed", "learned-k-closed-one-shot"), paper=prompt_rows), "",
          "## paper vs closed_loop execution", "",
          *overall(pick("rules-k-paper", "rules-k-closed", "learned-k-paper", "learned-k-closed")), "",
          "## Action resolution on long tasks (`--actions`; kinematic, paper mode)", "",
          "base: ±45°/±90°, the robot's step (5 cm on the floor); coarse: ±90° only, 2× step; fine:",
          "±22.5°/±45°/±90°, ½× step (the paper's sets); continuous: a regressed yaw (the rules: the drawn",
          "segment's own heading change; the network, trained on base only: the heading change it expects,",
          "its path tokens' angles weighted by their probabilities). Macro accuracy is against each set's",
          "own labels (the intended heading change answered in that set).", "",
          *action_table(pick("rules-k-paper", "rules-k-paper-coarse", "rules-k-paper-fine",
                             "rules-k-paper-continuous", "learned-k-paper", "learned-k-paper-coarse",
                             "learned-k-paper-fine", "learned-k-paper-continuous"), root), "",
          "## Unseen obstacles (UOMS; `--perturb obstacles`, path tasks; the paper's live-perception",
          "trial)", "",
          *overall(pick("rules-k-closed-uoms", "learned-k-closed-uoms"), paper=lp_rows, uoms=True), "",
          "## Failure modes", "", *failures(pick(*main_runs)), ""]
    return "\n".join(md)


def _meta(root: Path) -> dict:
    """The test set's meta (its seed and size), when the runs' folder has it."""
    f = root / "hs-test" / "meta.json"
    if not f.is_file():
        return {}
    m = json.loads(f.read_text())
    return {"seed": m.get("seed"), "n": m.get("n")}


if __name__ == "__main__":
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/bench")
    text = main(root)
    doc = Path("docs/benchmark.md")
    marker = "<!-- findings: kept when the tables are regenerated -->"
    old = doc.read_text() if doc.is_file() else ""
    text += "\n" + marker + (old.split(marker, 1)[1] if marker in old else "\n")
    doc.write_text(text)
    print(text)
