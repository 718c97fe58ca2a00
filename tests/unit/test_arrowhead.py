"""Arrowheads at a path's end, in the three ways people draw them, at several sizes,
angles and sampling rates: recognised, excluded from the segments, reported on the path.
A hook at the end that is not an arrowhead stays a path."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from anyuser.sketch import Sketch, segment_sketch
from tests.conftest import densify


def rot(v, deg):
    a = math.radians(deg)
    return np.array([v[0] * math.cos(a) - v[1] * math.sin(a), v[0] * math.sin(a) + v[1] * math.cos(a)])


def arrow(style: str, *, length=300.0, heading_deg=0.0, barb=40.0, spread_deg=30.0, spacing=4.0,
          origin=(150.0, 300.0)):
    """An arrow (image coordinates, y down): its strokes, tip and unit direction."""
    o = np.asarray(origin)
    d = rot(np.array([1.0, 0.0]), -heading_deg)  # heading counter-clockwise on screen
    tip = o + length * d
    left = tip + barb * rot(-d, -spread_deg)
    right = tip + barb * rot(-d, spread_deg)
    shaft = [tuple(o), tuple(tip)]
    if style == "hook":  # tip, out to one barb, back to the tip, out to the other
        strokes = [densify([*shaft, tuple(left), tuple(tip), tuple(right)], spacing)]
    elif style == "hook_across":  # tip, one barb end, straight across to the other
        strokes = [densify([*shaft, tuple(left), tuple(right)], spacing)]
    elif style == "caret":
        strokes = [densify(shaft, spacing), densify([tuple(left), tuple(tip), tuple(right)], spacing)]
    elif style == "two":
        strokes = [densify(shaft, spacing), densify([tuple(tip), tuple(left)], spacing),
                   densify([tuple(right), tuple(tip)], spacing)]
    else:
        raise ValueError(style)
    return strokes, tip, d


@pytest.mark.parametrize("style, heading, barb, spacing", list(itertools.product(
    ["hook", "hook_across", "caret", "two"], [0.0, 37.0, 90.0, 200.0], [25.0, 45.0], [1.0, 4.0, 12.0])))
def test_arrowheads_are_recognised_and_not_driven(style, heading, barb, spacing):
    strokes, tip, d = arrow(style, heading_deg=heading, barb=barb, spacing=spacing, origin=(400, 400))
    r = segment_sketch(Sketch.from_points(1000, 800, strokes))
    assert len(r.arrowheads) == 1, [s.cut for s in r.segments]
    head = r.arrowheads[0]
    assert head.style == {"hook": "hook", "hook_across": "hook", "caret": "stroke", "two": "strokes"}[style]
    assert np.hypot(*(np.asarray(head.tip) - tip)) <= max(6.0, 0.15 * barb)
    assert abs(math.remainder(head.heading_deg - heading, 360)) <= 5.0
    # the path is the shaft: one straight run (L_max cuts only), no barb among the segments
    assert r.corners == 0 and all(s.is_path for s in r.segments)
    assert r.segments[-1].arrowhead is head
    for s in r.segments:
        assert np.all(np.hypot(*(s.polyline - tip).T) >= -1e-9)
        along = (s.polyline - strokes[0][0]) @ d
        assert along.max() <= np.hypot(*(tip - strokes[0][0])) + 6.0  # nothing past the tip
    # its points belong to the arrowhead, not to a segment
    owned = sum(len(s.points) for s in r.segments)
    assert owned < sum(len(s) for s in strokes)
    assert "arrowhead" in r.segments[-1].to_dict()


@pytest.mark.parametrize("heading", [0.0, 120.0])
def test_a_hook_at_the_end_is_not_an_arrowhead(heading):
    # one barb only: a curl back to one side, as a finger flicks at the end of a stroke
    strokes, tip, d = arrow("hook", heading_deg=heading, barb=30.0)
    one_side = densify([tuple(strokes[0][0]), tuple(tip), tuple(tip + 30 * rot(-d, -30))], 4.0)
    r = segment_sketch(Sketch.from_points(1000, 800, [one_side]))
    assert r.arrowheads == ()
    assert sum(len(s.points) for s in r.segments) == len(one_side)


def test_a_zigzag_continuing_is_not_an_arrowhead():
    zig = densify([(100, 400), (400, 400), (450, 350), (500, 400), (550, 350), (600, 400)], 4.0)
    r = segment_sketch(Sketch.from_points(1000, 800, [zig]))
    assert r.arrowheads == () and r.corners >= 3


def test_strokes_far_from_the_end_are_not_barbs():
    strokes, _, _ = arrow("caret", barb=40.0)
    strokes[1] = strokes[1] + np.array([0.0, 200.0])  # the caret drawn elsewhere
    r = segment_sketch(Sketch.from_points(1000, 800, strokes))
    assert r.arrowheads == () and {s.stroke for s in r.segments} == {0, 1}
