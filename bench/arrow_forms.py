"""Arrowheads as people draw them in one stroke (issue 25): the shaft to the tip, the first barb,
back toward the tip (short of it or past it by a few pixels), then the second barb; barbs 30–90 %
of the shaft, 20–70° off it, of unequal length, drawn with 0.8 px of hand jitter. Prints how many
the segmenter reads, by barb length. Asserts nothing.

    .venv/bin/python bench/arrow_forms.py [--n 200] [--seed 2412]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from anyuser.sketch import Sketch, segment_sketch


def _rot(v: np.ndarray, deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([v[0] * math.cos(a) - v[1] * math.sin(a), v[0] * math.sin(a) + v[1] * math.cos(a)])


def _dense(pts: list[np.ndarray], spacing_px: float) -> np.ndarray:
    P = np.asarray(pts, float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
    t = np.arange(0.0, s[-1], spacing_px)
    return np.column_stack([np.interp(t, s, P[:, 0]), np.interp(t, s, P[:, 1])])


def person_arrow(rng: np.random.Generator, w: int = 640, h: int = 480) -> tuple[np.ndarray, float]:
    """One single-stroke arrow of the form above (image px, y down), and its longer barb's share."""
    shaft, heading = rng.uniform(120, 380), rng.uniform(0, 360)
    f1, f2 = rng.uniform(0.3, 0.9, 2)
    a1, a2 = rng.uniform(20, 70, 2)
    d = _rot(np.array([1.0, 0.0]), -heading)
    o = np.array([w / 2, h / 2]) - d * shaft / 2
    tip = o + shaft * d
    sign = 1 if rng.random() < 0.5 else -1  # left- or right-handed: which barb comes first
    b1, b2 = tip + f1 * shaft * _rot(-d, -sign * a1), tip + f2 * shaft * _rot(-d, sign * a2)
    back = tip + rng.uniform(-4, 8) * _rot(-d, -sign * a1)
    P = _dense([o, tip, b1, back, b2], 3.0)
    P = P + rng.normal(0, 0.8, P.shape)
    return np.clip(P, 0, [w - 1, h - 1]), float(max(f1, f2))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2412)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    by: dict[str, list[int]] = {}
    for _ in range(a.n):
        P, barb = person_arrow(rng)
        read = len(segment_sketch(Sketch.from_points(640, 480, [P])).arrowheads) == 1
        key = "≤ 0.4" if barb <= 0.4 else "≤ 0.6" if barb <= 0.6 else "> 0.6"
        by.setdefault(key, [0, 0])
        by[key][0] += read
        by[key][1] += 1
    total = sum(v[0] for v in by.values())
    rows = ", ".join(f"longer barb {k} of the shaft {v[0]}/{v[1]}" for k, v in sorted(by.items()))
    print(f"single-stroke arrows as people draw them, read: {total}/{a.n} ({rows})")


if __name__ == "__main__":
    main()
