"""Segmentation throughput, today's segmenter beside the one before the resolution-relative
form (commit 54e601b, run from the git history by bench/segment_before.py), in the same run. Prints
figures; asserts nothing.

    .venv/bin/python bench/segment.py

Targets (issue 10): the 64 × 10 000-point job maximum and the 100 000-point stroke at
≥ 2 × 10⁶ points/s, a typical sketch (8 strokes × 300 points) in ≤ 3 ms.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import segment_before

from anyuser.grounding.camera import CameraModel
from anyuser.sketch import Sketch, segment_sketch


def random_walk(n: int, w: int, h: int, seed: int = 0) -> np.ndarray:
    """A long hand-like stroke: a smooth random walk with jitter, kept inside the image."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0, 0.08, n)) + np.where(rng.random(n) < 0.002, 1.5, 0).cumsum()
    step = 2.0
    xy = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * step, axis=0)
    xy = (xy - xy.min(axis=0)) / np.ptp(xy, axis=0).max() * (min(w, h) - 20) + 10
    return xy + rng.normal(0, 0.3, xy.shape)


def timeit(fn, repeat: int = 5) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def main() -> None:
    w, h = 1920, 1080
    cam = CameraModel.look_at((2.0, 2.0, 3.0), (2.0, 2.0, 0.0), width=w, height=h, hfov_deg=70)
    print(f"{'case':<42} {'points':>8} {'segments':>9} {'median':>9} {'best':>9} {'Mpts/s':>8}"
          f"   {'before: segs':>12} {'median':>9} {'Mpts/s':>7}")
    cases = [
        ("100 000-point stroke, pixel proxy", Sketch(w, h, (random_walk(100_000, w, h),)), None),
        ("100 000-point stroke, metric (camera)", Sketch(w, h, (random_walk(100_000, w, h),)), cam),
        ("typical sketch: 8 strokes x 300 points", Sketch(w, h, tuple(
            random_walk(300, w, h, seed=s) for s in range(8))), None),
        ("64 strokes x 10 000 points (job maximum)", Sketch(w, h, tuple(
            random_walk(10_000, w, h, seed=s) for s in range(64))), None),
    ]
    repeats = [3 if sk.n_points > 200_000 else 11 for _, sk, _ in cases]
    before = segment_before.timings([(sk.width, sk.height, list(sk.strokes),
                                      None if camera is None else camera.to_dict(), repeat)
                                     for (_, sk, camera), repeat in zip(cases, repeats, strict=True)])
    for k, ((name, sk, camera), repeat) in enumerate(zip(cases, repeats, strict=True)):
        res = segment_sketch(sk, grounding=camera)
        med, best = timeit(lambda sk=sk, camera=camera: segment_sketch(sk, grounding=camera), repeat=repeat)
        old = (f"{before[k][0]:>12} {before[k][1] * 1e3:>7.1f}ms {sk.n_points / before[k][1] / 1e6:>7.2f}"
               if before is not None else f"{'(no history)':>12} {'–':>9} {'–':>7}")
        print(f"{name:<42} {sk.n_points:>8} {len(res.segments):>9} {med * 1e3:>7.1f}ms "
              f"{best * 1e3:>7.1f}ms {sk.n_points / med / 1e6:>8.2f}   {old}")

if __name__ == "__main__":
    main()
