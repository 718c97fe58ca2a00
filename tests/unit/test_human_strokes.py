"""Segmentation against real human drawings (Quick, Draw!, CC BY 4.0) shipped in anyuser/data/."""

from __future__ import annotations

import json
from collections import defaultdict

import numpy as np

from anyuser.dataset.strokes import HUMAN_STROKES
from anyuser.polyline import arclength, interp
from anyuser.sketch import Sketch, segment_sketch

DATA = HUMAN_STROKES


def _drawings():
    for line in DATA.read_text().splitlines():
        d = json.loads(line)
        strokes = [np.column_stack(s[:2]).astype(float) for s in d["strokes"]]
        pts = np.vstack(strokes)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        margin = 0.1 * float((hi - lo).max())  # the drawing spans most of its canvas
        strokes = [s - lo + margin for s in strokes]
        w, h = (hi - lo + 2 * margin).astype(int) + 1
        yield d["category"], Sketch(int(w), int(h), tuple(strokes))


def closed(r) -> bool:
    return any(s.is_closed for s in r.segments)


# What a person meant by each category, as the segmenter should see it.
EXPECTED = {
    "line": lambda r: r.corners <= 1 and not closed(r),
    "square": lambda r: closed(r) and 3 <= r.corners <= 6,
    "triangle": lambda r: closed(r) and 2 <= r.corners <= 4,
    "zigzag": lambda r: r.corners >= 3 and not closed(r),
    "star": lambda r: closed(r) and 4 <= r.corners <= 8,
    "circle": lambda r: closed(r),
}
# The rates measured with this segmenter (a regression guard). What is left, looked at one by
# one: three of the five stars are outlines with ten points, which have ten corners (4–8 is
# a pentagram's count); one "line" is a line and a second squiggle; one "triangle" is a
# caret with a shape inside it, one is three sides that run on past each other by twice
# the join tolerance.
FLOOR = {"line": 0.9, "square": 0.9, "triangle": 0.8, "zigzag": 0.9, "star": 0.4, "circle": 0.9}


def test_human_stroke_rates():
    by = defaultdict(list)
    for cat, sk in _drawings():
        if cat in EXPECTED:
            by[cat].append(EXPECTED[cat](segment_sketch(sk)))
    rates = {c: float(np.mean(v)) for c, v in by.items()}
    print("\nhuman strokes as expected: " + ", ".join(f"{c} {r:.0%} (of {len(by[c])})"
                                                    for c, r in sorted(rates.items())))
    for cat, floor in FLOOR.items():
        assert rates[cat] >= floor, (cat, rates[cat])


def _run_on(P: np.ndarray, frac: float, along_first_side: bool) -> np.ndarray:
    """A closed stroke drawn on past its start by ``frac`` of its length: retracing its first
    side, or straight on in the direction it arrived."""
    s = arclength(P)
    L = float(s[-1])
    if along_first_side:
        return np.vstack([P, interp(np.linspace(0.0, frac * L, 20)[1:], s, P, None)])
    d = P[-1] - interp(np.array([0.97 * L]), s, P, None)[0]
    return np.vstack([P, P[-1] + d / max(float(np.hypot(*d)), 1e-9) * frac * L])


def test_drawings_that_run_on_past_their_start_segment_as_drawn():
    # people overshoot the start of a closed shape as often as they fall short of it: the
    # closed drawings, drawn on past their start, keep what they were (and ±1 corner)
    kept = n = 0
    for cat, sk in _drawings():
        if cat not in EXPECTED:
            continue
        r0 = segment_sketch(sk)
        closed_strokes = [i for i, P in enumerate(sk.strokes)
                          if len(P) > 4 and np.hypot(*(P[-1] - P[0])) <= 0.05 * arclength(P)[-1]]
        for frac, along in ((0.05, True), (0.12, True), (0.04, False), (0.08, False)):
            if not closed_strokes:
                break
            strokes = tuple(_run_on(P, frac, along) if i in closed_strokes else P
                            for i, P in enumerate(sk.strokes))
            r = segment_sketch(Sketch(sk.width, sk.height, strokes))
            kept += EXPECTED[cat](r) == EXPECTED[cat](r0) and abs(r.corners - r0.corners) <= 1
            n += 1
    print(f"\ndrawn on past the start: {kept}/{n} as drawn")
    assert n > 100 and kept / n >= 0.9  # 135/140 measured (before the overlap counted: 71/140)
