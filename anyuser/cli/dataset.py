"""``anyuser dataset``: HouseholdSketch-Sim generation."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from anyuser.errors import ValidationError


def cmd_dataset(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from anyuser.dataset import generate

    shard = None
    if args.shard:
        i, _, k = args.shard.partition("/")
        if not (i.isdigit() and k.isdigit() and 0 <= int(i) < int(k)):
            raise ValidationError(f"--shard takes i/n with 0 <= i < n, got {args.shard!r}",
                                  code="bad_option", field="shard")
        shard = (int(i), int(k))
    t0 = time.perf_counter()
    with Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                  TimeRemainingColumn(), transient=False) as progress:
        n_here = args.n if shard is None else args.n // shard[1] + (shard[0] < args.n % shard[1])
        task = progress.add_task(f"generating {args.out}", total=n_here)
        generate(args.out, args.n, args.seed, workers=args.workers, image_size=args.image_size,
                 split=args.split, shard=shard, progress=lambda k: progress.advance(task, k))
    dt = time.perf_counter() - t0
    # wall time over the tasks made here (with several workers: the machine's rate, not one core's)
    rate = f"{n_here} tasks in {dt:.1f} s: {1000 * dt / max(n_here, 1):.0f} ms per task, start-up included"
    card = Path(args.out) / "DATASET.md"
    print(f"wrote {card} ({rate})" if card.is_file()
          else f"shard written to {args.out} ({rate}); generate the other shards into the same folder "
               f"with the same --n and --seed: the dataset is complete (meta.json, DATASET.md) when the "
               f"last one finishes")
    return 0


def add_dataset_commands(sub: Any) -> None:
    """Add ``dataset`` and its subcommands to the main parser's subparsers."""
    ds = sub.add_parser("dataset", help="HouseholdSketch-Sim: generate the procedural dataset")
    dsub = ds.add_subparsers(dest="dataset_command", required=True)
    g = dsub.add_parser("generate", help="generate N tasks into a folder (shards in parallel)")
    g.add_argument("--out", required=True)
    g.add_argument("--n", type=int, required=True)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--shard", help="i/n: only shard i of n (run the others elsewhere)")
    g.add_argument("--split", choices=["train", "val", "test"], help="only scenes of this split")
    g.add_argument("--workers", type=int, help="parallel shards on this machine (default: one per core)")
    g.add_argument("--image-size", type=int, default=224)
    g.set_defaults(func=cmd_dataset)
