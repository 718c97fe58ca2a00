"""Arrowheads as people draw them (issue 25): every form of anyuser.dataset.arrows drawn fast
on a 640 × 480 sketch (shafts 40–400 px, any heading, left- and right-handed, head before or
after the shaft), how many the segmenter reads (one arrowhead, its tip where drawn, its
heading within 15°); and the false rate on shapes that are not arrows, drawn with the same
pen: lines, zigzags, carets, checks, v's, squares and stars. With ``--logs DIR`` (the $1
unistroke gesture logs, XML, Wobbrock et al. 2007: not shipped) also real people's
gestures: arrows read, every other gesture's false rate. Prints figures; asserts nothing.

    .venv/bin/python bench/arrow_forms.py [--n 100] [--seed 2512] [--logs DIR]
"""

from __future__ import annotations

import argparse
import math
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from anyuser.dataset.arrows import ARROW_FORMS, _dense, _rot, person_arrow, plan_head
from anyuser.polyline import wrap_deg
from anyuser.sketch import Sketch, segment_sketch

W, H = 640, 480


def _fit(strokes: list[np.ndarray]) -> list[np.ndarray]:
    """Shift (and, if it does not fit, shrink) a drawing into the image."""
    P = np.vstack(strokes)
    lo, ext = P.min(axis=0), np.ptp(P, axis=0)
    k = min(1.0, 0.95 * min(W / max(ext[0], 1e-9), H / max(ext[1], 1e-9)))
    off = (np.array([W, H]) - k * ext) / 2
    return [(s - lo) * k + off for s in strokes]


def read_ok(strokes: list[np.ndarray], tip: np.ndarray, d: np.ndarray, shaft_px: float) -> bool:
    r = segment_sketch(Sketch.from_points(W, H, strokes))
    if len(r.arrowheads) != 1:
        return False
    h = r.arrowheads[0]
    want = math.degrees(math.atan2(-d[1], d[0]))
    return (math.dist(h.tip, tip) <= max(6.0, 0.1 * shaft_px)
            and abs(wrap_deg(h.heading_deg - want)) <= 15.0)


def not_arrows(rng: np.random.Generator) -> dict[str, list[np.ndarray]]:
    """One of each shape that is not an arrow (intended polylines, unit size about 0)."""
    zig_n = int(rng.integers(3, 7))
    star = [np.array([math.sin(math.radians(144 * k)), -math.cos(math.radians(144 * k))]) for k in range(6)]
    return {
        "line": np.array([[-1, 0], [0, rng.uniform(-0.08, 0.08)], [1, 0]]),
        "zigzag": np.array([[k / zig_n * 2 - 1, 0.35 * (-1) ** k] for k in range(zig_n + 1)]),
        "caret": np.array([[-0.6, 0.5], [0, -0.5], [0.6, 0.5]]),
        "check": np.array([[-0.5, 0.0], [-0.2, 0.4], [0.6, -0.6]]),
        "v": np.array([[-0.5, -0.6], [0, 0.6], [0.5, -0.6]]),
        "square": np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * 0.5,
        "open square": np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -0.6]]) * 0.5,
        "star": np.array(star) * 0.6,
    }


def draw_shape(P: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    size, rot = float(rng.uniform(40, 220)), float(rng.uniform(0, 360))
    Q = np.array([_rot(p, rot) for p in P]) * size + np.array([W / 2, H / 2])
    Q = _dense(Q, float(rng.uniform(2.0, 12.0)))
    return Q + rng.normal(0.0, 0.8, Q.shape)


def dollar_logs(root: Path) -> dict[str, list[np.ndarray]]:
    out: dict[str, list[np.ndarray]] = defaultdict(list)
    for f in sorted(root.rglob("*.xml")):
        txt = f.read_text(encoding="utf-8-sig")
        m = re.search(r'<Gesture Name="([a-z_]+?)\d+"', txt)
        P = np.array([(float(x), float(y)) for x, y in re.findall(r'X="(-?[\d.]+)" Y="(-?[\d.]+)"', txt)])
        if m and len(P) > 1:
            out[m.group(1)].append(P)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100, help="arrows per form and shapes per category")
    ap.add_argument("--seed", type=int, default=2512)
    ap.add_argument("--logs", type=Path, help="a folder of $1 gesture logs (XML)")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    print(f"synthetic arrows, {a.n} per form, read (one head, tip and heading right):")
    total = [0, 0]
    for form in ARROW_FORMS:
        ok = big = n_big = 0
        for _ in range(a.n):
            plan = plan_head(rng, form)
            shaft = float(rng.uniform(40, 400))
            strokes, tip, d = person_arrow(rng, plan, shaft_px=shaft, heading_deg=float(rng.uniform(0, 360)),
                                           center=(W / 2, H / 2))
            good = read_ok(strokes, tip, d, shaft)
            ok += good
            if shaft >= 250:
                big, n_big = big + good, n_big + 1
        total[0] += ok
        total[1] += a.n
        print(f"  {form:<10} {ok:>4}/{a.n}  ({ok / a.n:.0%}; shafts >= 250 px: {big}/{n_big})")
    print(f"  all forms  {total[0]:>4}/{total[1]}  ({total[0] / total[1]:.0%})")
    print("false arrowheads on shapes that are not arrows (the same pen):")
    counts: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for _ in range(a.n):
        for name, P in not_arrows(rng).items():
            r = segment_sketch(Sketch.from_points(W, H, [np.clip(draw_shape(P, rng), 0, [W - 1, H - 1])]))
            counts[name][0] += bool(r.arrowheads)
            counts[name][1] += 1
    print("  " + ", ".join(f"{k} {v[0]}/{v[1]}" for k, v in counts.items()))
    if a.logs:
        logs = dollar_logs(a.logs)
        print(f"real people's gestures ({a.logs}), as drawn and scaled to fill the image:")
        for name, drawings in sorted(logs.items()):
            row = []
            for fill in (None, 0.9):
                hit = 0
                for P in drawings:
                    Q = P - P.min(axis=0)
                    if fill:
                        Q = Q * (fill * H / max(float(np.ptp(Q, axis=0).max()), 1.0))
                    (Q,) = _fit([Q])
                    hit += len(segment_sketch(Sketch.from_points(W, H, [Q])).arrowheads) == 1
                row.append(f"{hit}/{len(drawings)}")
            kind = "read" if name == "arrow" else "false"
            print(f"  {name:<20} {kind}: {row[0]:>8} as drawn, {row[1]:>8} filling the image")


if __name__ == "__main__":
    main()
