"""``anyuser benchmark report``: runs side by side, as the paper's tables, with the paper's own
figures beside ours where it reports them (``paper_figures.json``, labelled as the paper's,
on its data), Markdown + JSON + PNG."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from anyuser.benchmark import metrics as M

PAPER = Path(__file__).resolve().parent / "paper_figures.json"


def _load(run: str) -> dict[str, Any]:
    root = Path(run)
    conf = json.loads((root / "config.json").read_text())
    rows = [json.loads(x) for x in (root / "tasks.jsonl").read_text().splitlines() if x.strip()]
    scores = [M.TaskScore.from_dict(r) for r in rows]
    summ = json.loads((root / "summary.json").read_text()) if (root / "summary.json").is_file() else {}
    from anyuser.benchmark.runner import uoms_summary

    res = {
        "policy": conf["policy"],
        "mode": conf["mode"],
        "robot": conf["robot"],
        **M.summary(scores),
        "tasks_per_min": summ.get("tasks_per_min"),
        "uoms": uoms_summary(rows),
    }
    return {"name": root.name, "root": str(root), "config": conf, "summary": res, "rows": rows,
            "scores": scores}


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def _table_i(run: dict[str, Any], paper: dict[str, Any] | None) -> list[str]:
    s = run["summary"]
    out = ["| scene | length | SSSR | SSSPAR | FTCR | FTSPAR |", "|---|---|---|---|---|---|"]
    for cat, rates in s["per_scene"].items():
        for length in (*M.LENGTHS, "all"):
            out.append(f"| {cat} | {length} | " + " | ".join(_pct(rates[r][length]) for r in M.RATES) + " |")
    for length in (*M.LENGTHS, "all"):
        out.append(f"| **all** | {length} | " + " | ".join(_pct(s[r][length]) for r in M.RATES) + " |")
    if paper:
        label = paper.get("label", "paper, on its own data")
        for cat, rates in (paper.get("table_by_category_length") or {}).items():
            name = "all" if cat == "all" else cat
            for length in (*M.LENGTHS, "all"):
                vals = [(rates.get(r) or {}).get(length) for r in M.RATES]
                if any(v is not None for v in vals):
                    row = " | ".join(_pct(v) for v in vals)
                    out.append(f"| *{label}: {name}* | {length} | {row} |")
    return out


def _compare(runs: list[dict[str, Any]], paper: dict[str, Any] | None = None) -> list[str]:
    out = [
        "| run | policy | robot | mode | actions | ablated | prompt | tasks | macro acc. | SSSR | SSSPAR "
        "| FTCR | FTSPAR | FTCR as drawn | UOMS | tasks/min |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        s, c = r["summary"], r["config"]
        u = s.get("uoms") or {}
        prompt = (c.get("policy_options") or {}).get("prompt", "zero")
        out.append(
            f"| {r['name']} | {s['policy']} | {s['robot']} | {s['mode']} | {c.get('actions', 'base')} | "
            f"{c.get('ablate') or '–'} | "
            f"{prompt} | {s['n_tasks']} | {_pct(s['macro_accuracy'])} | "
            + " | ".join(_pct(s[k]["all"]) for k in M.RATES)
            + f" | {_pct((s.get('ftcr_as_drawn') or {}).get('all'))}"
            + f" | {_pct(u.get('uoms'))} | {s['tasks_per_min'] or '–'} |"
        )
    if paper:
        pb = paper.get("overall_by_length") or {}
        out.append(f"| *{paper.get('label', 'paper, on its own data')}* | | | | | | | – | "
                   f"{_pct(paper.get('macro_accuracy'))} | "
                   + " | ".join(_pct((pb.get(k) or {}).get("all")) for k in M.RATES) + " | – | – | – |")
    return out


def _paper_failure(paper: dict[str, Any] | None, mode: str) -> str:
    fs = (paper or {}).get("failure_sources_long") or {}
    name = (fs.get("ours") or {}).get(mode)
    return f"{_pct(fs.get(name))} ({name})" if name else "–"


def _bars(runs: list[dict[str, Any]], png: Path) -> None:
    """SSSR / SSSPAR / FTCR / FTSPAR by length, one group of bars per run (the paper's
    overall-performance figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 4, figsize=(13, 3.2), sharey=True)
    x = np.arange(len(M.LENGTHS) + 1)
    w = 0.8 / max(1, len(runs))
    for ax, rate in zip(axes, M.RATES, strict=True):
        for k, r in enumerate(runs):
            vals = [r["summary"][rate][g] or 0.0 for g in (*M.LENGTHS, "all")]
            ax.bar(x + k * w - 0.4 + w / 2, vals, w, label=r["name"])
        ax.set_xticks(x, [*M.LENGTHS, "all"])
        ax.set_title(rate.upper())
        ax.set_ylim(0, 1)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def _worst(run: dict[str, Any], data: str | None, out: Path, k: int = 5, *, recordings: bool = True
           ) -> list[str]:
    """Top-down pictures of the ``k`` worst tasks: intended (green), drawn (grey, dashed),
    executed (red); with ``recordings``, a rerun recording of each (the task run again)."""
    if not data:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from anyuser.benchmark.tasks import from_sample, scenery
    from anyuser.dataset.storage import load
    from anyuser.grounding.camera import CameraModel

    ds = load(data, run["config"].get("split", "test"))
    by_id = {s.id: s for s in ds.samples}
    rows = [r for r in run["rows"] if r["id"] in by_id and r.get("executed_xy")]
    rows.sort(key=lambda r: (sum(s["success"] for s in r["segments"]) / max(1, r["n_segments"]), r["id"]))
    files = []
    for r in rows[:k]:
        s = by_id[r["id"]]
        t = from_sample(s)
        cam = CameraModel.from_dict({**s.camera, "schema": "anyuser.camera/1"})
        fig, ax = plt.subplots(figsize=(5, 5))
        for fp in scenery(t):
            for poly in getattr(fp, "geoms", [fp]):
                ax.fill(*poly.exterior.xy, color="0.75", alpha=0.6, label="furniture")
        for st in s.sketch["strokes"]:
            try:
                g = cam.pixel_to_plane(np.asarray(st, float).reshape(-1, 2))
                ax.plot(g[:, 0], g[:, 1], "--", color="0.5", lw=1, label="drawn")
            except Exception:  # a stroke above the horizon: not on the plane
                continue
        if t.path is not None:
            ax.plot(t.path[:, 0], t.path[:, 1], color="tab:green", lw=2, label="intended")
        if t.region is not None:
            for poly in getattr(t.region, "geoms", [t.region]):
                ax.fill(*poly.exterior.xy, color="tab:green", alpha=0.2, label="intended")
        for ko in t.keepouts:
            for poly in getattr(ko, "geoms", [ko]):
                ax.fill(*poly.exterior.xy, color="tab:orange", alpha=0.4, label="keep-out")
        ex = np.asarray(r["executed_xy"], float)
        ax.plot(ex[:, 0], ex[:, 1], color="tab:red", lw=1.2, label="executed")
        h, lab = ax.get_legend_handles_labels()
        uniq = dict(zip(lab, h, strict=True))
        ax.legend(uniq.values(), uniq.keys(), fontsize=7)
        ax.set_aspect("equal")
        reasons = ", ".join(sorted({x["reason"] for x in r["segments"] if x["reason"]})) or r.get("status")
        ax.set_title(f"{r['id']} ({r['category']}, {r['length']})\n{reasons}", fontsize=8)
        png = out / f"worst-{run['name']}-{r['id']}.png"
        fig.tight_layout()
        fig.savefig(png, dpi=90)
        plt.close(fig)
        files.append(str(png))
    if recordings and rows:
        from anyuser.benchmark.replay import record_tasks

        files += record_tasks(run["root"], [r["id"] for r in rows[:k]], str(out), data=data)
    return files


def write_report(runs: list[str], out: str, *, data: str | None = None, recordings: bool = True
                 ) -> dict[str, Any]:
    """Write ``report.md``, ``report.json`` and the figures for ``runs`` into ``out``.

    With the dataset at hand (``data``, or the one a run names), the five worst tasks of each
    run get a top-down picture and, with ``recordings``, a rerun recording (run again).

    ``report.json``: the first run's figures at the top level (``n_tasks``, ``policy``,
    ``mode``, the four rates by length, ``macro_accuracy``, ``per_scene``, ``failure_modes``,
    ``uoms``, ``tasks_per_min``), every run's under ``runs``, the paper's under ``paper``.
    """
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    loaded = [_load(r) for r in runs]
    paper = json.loads(PAPER.read_text()) if PAPER.is_file() else None
    figures = [str(outp / "overall.png")]
    _bars(loaded, outp / "overall.png")
    md = [
        "# AnyUser benchmark report",
        "",
        "Rates in %. Definitions: docs/metrics.md. Rows marked *paper* are the paper's own figures "
        "on its data (arXiv:2604.04811), not a run of ours.",
        "",
        "## Runs",
        "",
        *_compare(loaded, paper),
        "",
        "![overall by length](overall.png)",
        "",
    ]
    thirds = (paper or {}).get("failure_thirds") or []
    for r in loaded:
        s = r["summary"]
        md += [
            f"## {r['name']}: {s['policy']}, {s['robot']}, {s['mode']} ({s['n_tasks']} tasks)",
            "",
            "### SSSR / SSSPAR / FTCR / FTSPAR by scene and length (the paper's Table I)",
            "",
            *_table_i(r, paper),
            "",
            "### Failure modes",
            "",
            "| mode | count | share | *paper, on its own data (long tasks)* |",
            "|---|---|---|---|",
            *[f"| {m} | {v['count']} | {_pct(v['share'])} | {_paper_failure(paper, m)} |"
              for m, v in s["failure_modes"].items()],
            "",
            f"Failures by third of the trajectory: {', '.join(_pct(v) for v in s['failure_thirds'])} % "
            f"(paper, on its own data: {', '.join(_pct(v) for v in thirds)} %).",
            "",
        ]
        worst = _worst(r, data or r["config"].get("data"), outp, recordings=recordings)
        figures += worst
        md += [f"![{Path(w).stem}]({Path(w).name})" for w in worst if w.endswith(".png")]
        rrd = [Path(w).name for w in worst if w.endswith(".rrd")]
        md += ["", f"rerun recordings of these tasks: {', '.join(f'`{x}`' for x in rrd)} "
               "(`rerun FILE`)." if rrd else "", ""]
    (outp / "report.md").write_text("\n".join(md))
    first = loaded[0]["summary"]
    res = {
        **first,
        "runs": [{"name": r["name"], **r["summary"]} for r in loaded],
        "paper": paper,
        "figures": figures,
    }
    (outp / "report.json").write_text(json.dumps(res, indent=1))
    return res
