"""``anyuser benchmark``: run dataset tasks end to end, merge shards, report."""

from __future__ import annotations

import argparse
from typing import Any

from anyuser.cli._common import parse_kv, print_json


def _shard(text: str) -> tuple[int, int]:
    from anyuser.errors import ValidationError

    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ValidationError(
            f"--shard must be i/n (e.g. 0/4), not {text!r}", code="invalid_value", field="shard"
        ) from None
    return i, n


def cmd_run(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from anyuser.benchmark import BenchConfig, run_benchmark

    options = parse_kv(args.policy_option, "policy-option")
    if args.prompt == "one":
        options["prompt"] = "one"
    cfg = BenchConfig(
        args.data,
        args.out,
        args.split,
        args.n,
        args.policy,
        options,
        args.robot,
        args.mode,
        parse_kv(args.param, "param"),
        _shard(args.shard),
        args.ablate,
        args.workers,
        "obstacles" if args.perturb else None,
        args.actions,
    )
    cols = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[rate]}"),
    )
    with Progress(*cols, transient=True, disable=args.json) as bar:
        tid = bar.add_task(f"benchmark {args.policy} ({args.robot}, {args.mode})", total=None, rate="")
        import time

        t0 = time.perf_counter()
        first: dict[str, int] = {}

        def progress(done: int, total: int, sssr: float | None) -> None:
            # tasks/min of this session's tasks (a resumed run's earlier ones do not count)
            base = first.setdefault("done", done - 1)
            per_min = 60.0 * (done - base) / max(time.perf_counter() - t0, 1e-6)
            bar.update(
                tid,
                completed=done,
                total=total,
                rate=f"{per_min:.1f} tasks/min, SSSR {sssr if sssr is not None else '-'}",
            )

        res = run_benchmark(cfg, progress)
    if args.json:
        print_json(res)
        return 0
    print(
        f"{res['n_tasks']} tasks, {res['n_segments']} segments "
        f"({res['policy']}, {res['robot']}, {res['mode']}); "
        f"{res['tasks_per_min']} tasks/min"
    )
    for r in ("sssr", "ssspar", "ftcr", "ftspar"):
        print(f"  {r.upper():7s} " + "  ".join(f"{k} {v}" for k, v in res[r].items()))
    print("  FTCR as drawn (also where the robot cannot be) "
          + "  ".join(f"{k} {v}" for k, v in res["ftcr_as_drawn"].items()))
    print(f"  macro accuracy {res['macro_accuracy']}; failures {res['failure_reasons']}")
    if res.get("uoms"):
        print(f"  UOMS {res['uoms']}")
    if res.get("refused", {}).get("n"):
        print(f"  refused whole: {res['refused']}")
    if res.get("left_out"):
        print(f"  left out of the split: {res['left_out']['n']} tasks ({res['left_out']['why']})")
    print(f"  per task: {args.out}/tasks.jsonl; summary: {args.out}/summary.json")
    return 0


def cmd_merge(args: argparse.Namespace) -> int:
    from anyuser.benchmark import merge_runs

    res = merge_runs(args.runs, args.out)
    if args.json:
        print_json(res)
    else:
        print(
            f"merged {len(args.runs)} shards into {args.out}: {res['n_tasks']} tasks, "
            f"SSSR {res['sssr']['all']}"
        )
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from anyuser.benchmark.report import write_report

    res = write_report(args.runs, args.out, data=args.data, recordings=not args.no_recordings)
    if args.json:
        print_json(res)
    else:
        print(f"wrote {args.out}/report.md, report.json and {len(res['figures'])} figures")
    return 0


def add_benchmark_commands(sub: Any) -> None:
    """Add ``benchmark`` and its subcommands."""
    b = sub.add_parser("benchmark", help="the paper's experiments: dataset tasks run on the robots, scored")
    bsub = b.add_subparsers(dest="benchmark_command", required=True)
    r = bsub.add_parser("run", help="run (or resume) dataset tasks end to end and score them")
    r.add_argument("--data", required=True, help="a HouseholdSketch-Sim folder (dataset generate)")
    r.add_argument("--split", default="test")
    r.add_argument("--n", type=int, help="at most this many tasks (the split's first)")
    r.add_argument("--policy", default="rules")
    r.add_argument("--policy-option", action="append", metavar="KEY=VALUE")
    r.add_argument(
        "--robot",
        choices=["auto", "kinematic"],
        default="auto",
        help="auto: SAPIEN (AIDAL on floors, iiwa on tables); kinematic: the fast lane",
    )
    r.add_argument("--mode", choices=["paper", "closed_loop"], default="paper")
    r.add_argument("--prompt", choices=["zero", "one"], default="zero", help="L_0 of the learned policy")
    r.add_argument(
        "--ablate",
        choices=["image", "sketch", "language", "perception"],
        help="the paper's ablations (perception: η = 0 while executing)",
    )
    r.add_argument(
        "--actions",
        default="base",
        help="action resolution: base (±45°/±90°, the robot's step), coarse (±90°, 2× step), "
        "fine (±22.5°/±45°/±90°, ½× step), continuous (a regressed yaw), or one a macro plugin adds",
    )
    r.add_argument("--param", action="append", metavar="KEY=VALUE", help="execution parameter override")
    r.add_argument(
        "--perturb", choices=["obstacles"], help="put an object on the intended path after the photo (UOMS)"
    )
    r.add_argument("--workers", type=int, default=1, help="processes, each with its own robots")
    r.add_argument("--shard", default="0/1", help="i/n: every n-th task from the i-th (several machines)")
    r.add_argument("--out", required=True, help="run folder (resumes what it holds)")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_run)
    m = bsub.add_parser("merge", help="shards of one run into one run folder")
    m.add_argument("runs", nargs="+")
    m.add_argument("--out", required=True)
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=cmd_merge)
    p = bsub.add_parser("report", help="tables and figures for one or more runs, side by side")
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", required=True)
    p.add_argument("--data", help="the dataset (for top-down pictures of the worst tasks)")
    p.add_argument(
        "--no-recordings", action="store_true", help="no rerun recordings of the worst tasks (they run again)"
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_report)
