"""HouseholdSketch-Sim: the procedural training and benchmark dataset.

    from anyuser.dataset import generate, load
    generate("hs-500", n=500, seed=1)              # parallel shards, progress, DATASET.md
    ds = load("hs-500", split="train")
    ds.patch_targets(ds[0])                        # 14×14 class / free height / depth
    for batch in ds.batches(32): ...               # torch tensors

Heavy imports (SAPIEN, torch) happen inside the functions that need them.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.dataset.storage import (
    FORMAT,
    FREE_CAP_M,
    PATCH_GRID,
    PATCH_TARGETS,
    SEMANTIC_CLASSES,
    HouseholdSketch,
    Sample,
    load,
)

DEFAULT_SHARDS = 8

__all__ = ["FORMAT", "SEMANTIC_CLASSES", "HouseholdSketch", "Sample", "generate", "generate_one_shard",
           "load", "shard_quota"]


def shard_quota(n: int, shard: int, n_shards: int) -> int:
    """Tasks of shard ``shard`` when ``n`` tasks are split over ``n_shards``."""
    return n // n_shards + (1 if shard < n % n_shards else 0)


def generate_one_shard(
    out: str | Path,
    n: int,
    seed: int,
    shard: int,
    n_shards: int,
    *,
    image_size: int = 224,
    split: str | None = None,
    progress: Callable[[int], None] | None = None,
    finish: bool = True,
) -> int:
    """Generate one shard of an ``n``-task dataset into ``out`` (the other shards may run
    elsewhere); when every shard is present, the meta file and the card are written."""
    from anyuser.dataset.generator import GenConfig, generate_shard
    from anyuser.dataset.storage import ShardWriter

    root = Path(out)
    quota = shard_quota(n, shard, n_shards)
    writer = ShardWriter(root, shard, n_shards, quota, image_size)
    done_file = writer.dir / "done.json"
    done_file.unlink(missing_ok=True)  # a rerun into the folder: this shard is not done until it is
    try:
        done = generate_shard(
            GenConfig(seed, image_size, split=split), quota, shard, n_shards, writer.add, progress
        )
    finally:
        writer.close()
    done_file.write_text(json.dumps({"n": done, "quota": quota, "seed": seed, "of": n}))
    if finish:
        _finish(root, n, seed, n_shards, image_size, split)
    return done


def _finish(root: Path, n: int, seed: int, n_shards: int, image_size: int, split: str | None) -> None:
    shards = [f"shard-{i:03d}-of-{n_shards:03d}" for i in range(n_shards)]

    def finished(s: str) -> bool:
        f = root / s / "done.json"
        if not f.is_file():
            return False
        d = json.loads(f.read_text())
        return d.get("seed") == seed and d.get("of") == n

    if not all(finished(s) for s in shards):
        return
    meta = {
        "format": FORMAT,
        "n": n,
        "seed": seed,
        "split": split,
        "image_size": image_size,
        "photo_size": [640, 480],
        "shards": shards,
        # the per-patch targets: files per shard, grid, class names, free-height cap
        "patch_targets": {k: np.dtype(t).name for k, t in PATCH_TARGETS.items()},
        "patch_grid": PATCH_GRID,
        "semantic_classes": list(SEMANTIC_CLASSES),
        "free_cap_m": FREE_CAP_M,
    }
    tmp = root / "meta.json.tmp"
    tmp.write_text(json.dumps(meta, indent=1))
    os.replace(tmp, root / "meta.json")  # atomic: a reader never sees half a file
    from anyuser.dataset.card import write_card

    write_card(root, meta)


def _worker(args: tuple[Any, ...]) -> int:
    out, n, seed, shard, n_shards, image_size, split, q = args
    return generate_one_shard(
        out,
        n,
        seed,
        shard,
        n_shards,
        image_size=image_size,
        split=split,
        progress=lambda k: q.put(k),
        finish=False,
    )


def default_shards(n: int) -> int:
    """The shard count of an ``n``-task dataset: fixed (not the machine's core count), so the
    same ``n`` and seed give the same dataset on any machine, whatever ``workers`` is."""
    return max(1, min(DEFAULT_SHARDS, n))


def generate(
    out: str | Path,
    n: int,
    seed: int = 0,
    *,
    workers: int | None = None,
    image_size: int = 224,
    split: str | None = None,
    shard: tuple[int, int] | None = None,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Generate ``n`` tasks into ``out`` in :func:`default_shards` shards: all of them here on
    ``workers`` processes (default: one per core), or ``shard=(i, k)``: shard i of k only (run
    the others elsewhere; the dataset is then the k-shard one)."""
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    if shard is not None:
        generate_one_shard(
            root, n, seed, shard[0], shard[1], image_size=image_size, split=split, progress=progress
        )
        return root
    k = default_shards(n)
    w = max(1, min(workers or os.cpu_count() or 1, k))
    if w == 1:
        for i in range(k):
            generate_one_shard(
                root, n, seed, i, k, image_size=image_size, split=split, progress=progress, finish=False
            )
    else:
        ctx = mp.get_context("spawn")  # SAPIEN and threads: never fork
        with ctx.Manager() as manager:
            q = manager.Queue()
            with ctx.Pool(w) as pool:
                res = pool.map_async(
                    _worker, [(str(root), n, seed, i, k, image_size, split, q) for i in range(k)]
                )
                while not res.ready() or not q.empty():
                    try:
                        got = q.get(timeout=0.2)
                    except Exception:
                        continue
                    if progress is not None:
                        progress(got)
                res.get()
    _finish(root, n, seed, k, image_size, split)  # once, after every shard
    return root
