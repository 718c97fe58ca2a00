"""Segmentation against real human drawings (Quick, Draw!, CC BY 4.0) shipped in anyuser/data/."""

from __future__ import annotations

import json
from collections import defaultdict

import numpy as np

from anyuser.dataset.strokes import HUMAN_STROKES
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
# The rates measured with this segmenter (a regression guard; the stars' outlines with ten
# points and the triangles with a wobbly side are what is left).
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
