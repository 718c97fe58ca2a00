"""Dataset generation speed: tasks per second on this machine. Prints figures; asserts nothing.

    .venv/bin/python bench/dataset.py [--n 400] [--workers 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import Counter
from pathlib import Path

from anyuser.dataset import generate, load

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--image-size", type=int, default=224)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        generate(Path(d) / "hs", a.n, seed=11, workers=a.workers, image_size=a.image_size)
        dt = time.perf_counter() - t0
        ds = load(Path(d) / "hs")
        size = sum(f.stat().st_size for f in (Path(d) / "hs").rglob("*") if f.is_file())
    rate = a.n / dt
    print(f"{a.n} tasks with {a.workers} workers in {dt:.1f} s: {rate:.1f} tasks/s "
          f"(35 000 tasks: {35000 / rate / 60:.0f} min); {size / a.n / 1024:.0f} KiB per task on disk")
    print("macros:", dict(Counter(seg.macro for s in ds for seg in s.segments).most_common()))
