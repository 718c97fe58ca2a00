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


def test_human_stroke_rates():
    by = defaultdict(list)
    for cat, sk in _drawings():
        by[cat].append(segment_sketch(sk))
    lines = by["line"]
    no_corner = np.mean([r.corners == 0 for r in lines])
    squares = by["square"]
    closed_sq = np.mean([any(s.is_closed for s in r.segments) and 3 <= r.corners <= 6 for r in squares])
    zig = np.mean([r.corners >= 3 for r in by["zigzag"]])
    print(f"\nhuman strokes: lines without a corner {no_corner:.0%} ({len(lines)}), "
          f"squares closed with 3-6 corners {closed_sq:.0%} ({len(squares)}), "
          f"zigzags with >= 3 corners {zig:.0%} ({len(by['zigzag'])})")
    assert no_corner > 0.5
    assert closed_sq > 0.5
    assert zig > 0.5
