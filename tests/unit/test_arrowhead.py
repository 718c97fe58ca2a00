"""Arrowheads at a path's end, in the three ways people draw them, at several sizes,
angles and sampling rates: recognised, excluded from the segments, reported on the path.
A hook at the end that is not an arrowhead stays a path."""

from __future__ import annotations

import itertools
import math
import zlib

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


# -- as people draw them (issue 25): every form, long and unequal barbs, either hand, the head
# before or after the shaft, small or filling the image -------------------------------------
from anyuser.dataset.arrows import ARROW_FORMS, IN_STROKE, HeadPlan, person_arrow  # noqa: E402


def _plan(form: str, first_right: bool, shaft_last: bool) -> HeadPlan:
    small = form in ("triangle", "filled")  # people draw triangles smaller and narrower
    return HeadPlan(form, (0.3, 0.3) if small else (0.35, 0.85), (35.0, 35.0) if small else (25.0, 60.0),
                    first_right, -3.0 if form == "person" else 0.0, shaft_last)


@pytest.mark.parametrize("form, first_right, shaft_last, heading, shaft", [
    (f, hand, last, heading, shaft)
    for f in ARROW_FORMS for hand in (True, False) for last in ((False,) if f in IN_STROKE else (False, True))
    for heading, shaft in ((20.0, 80.0), (235.0, 420.0))])
def test_arrows_as_people_draw_them_are_read(form, first_right, shaft_last, heading, shaft):
    rng = np.random.default_rng(zlib.crc32(repr((form, first_right, shaft_last, heading)).encode()))
    strokes, tip, _ = person_arrow(rng, _plan(form, first_right, shaft_last), shaft_px=shaft,
                                   heading_deg=heading, center=(320.0, 240.0), jitter_px=0.6)
    r = segment_sketch(Sketch.from_points(640, 480, strokes))
    assert len(r.arrowheads) == 1
    head = r.arrowheads[0]
    assert math.dist(head.tip, tip) <= max(6.0, 0.08 * shaft)
    assert abs(math.remainder(head.heading_deg - heading, 360)) <= 10.0
    assert all(s.is_path and not s.is_closed for s in r.segments)  # a triangle head is no area
    if shaft_last:
        assert head.strokes == tuple(range(len(strokes) - 1))  # the strokes drawn first


def test_a_head_reads_the_same_small_and_filling_the_image():
    plan = HeadPlan("person", (0.4, 0.8), (30.0, 55.0), True, 4.0)
    strokes, tip, _ = person_arrow(np.random.default_rng(3), plan, shaft_px=300.0, heading_deg=100.0,
                                   center=(0.0, 0.0))
    reads = []
    for k in (0.15, 2.8):  # the same drawing on a 1600 x 1200 photo: a thumbnail, most of the picture
        at = np.array([800.0, 600.0])
        r = segment_sketch(Sketch.from_points(1600, 1200, [P * k + at for P in strokes]))
        assert len(r.arrowheads) == 1
        assert abs(r.arrowheads[0].heading_deg - 100.0) <= 10.0
        reads.append((np.asarray(r.arrowheads[0].barbs) - at) / k - tip)
    assert np.allclose(reads[0], reads[1], atol=3.0)


def _drawn(P, rng, size=150.0, rot_deg=0.0):
    Q = np.array([rot(p, rot_deg) for p in np.asarray(P, float)]) * size + np.array([320.0, 240.0])
    D = densify([tuple(q) for q in Q], 3.0)
    return D + rng.normal(0.0, 0.7, D.shape)


STAR = [(math.sin(math.radians(144 * k)) * 0.6, -math.cos(math.radians(144 * k)) * 0.6) for k in range(6)]
NOT_ARROWS = {
    "x in one stroke": [(-0.5, -0.5), (0.5, 0.5), (0.5, -0.5), (-0.5, 0.5)],
    "star": STAR,
    "zigzag": [(-1, 0.3), (-0.5, -0.3), (0, 0.3), (0.5, -0.3), (1, 0.3)],
    "check": [(-0.5, 0.0), (-0.2, 0.4), (0.6, -0.6)],
    "v": [(-0.5, -0.6), (0, 0.6), (0.5, -0.6)],
    "caret": [(-0.6, 0.5), (0, -0.5), (0.6, 0.5)],
    "open square": [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (-0.5, -0.3)],
    "there and partly back": [(-1, 0), (1, 0), (0.3, 0.06)],
}


@pytest.mark.parametrize("name", NOT_ARROWS)
@pytest.mark.parametrize("rot_deg", [0.0, 75.0, 200.0])
def test_shapes_that_are_not_arrows_have_no_head(name, rot_deg):
    rng = np.random.default_rng(int(rot_deg))
    r = segment_sketch(Sketch.from_points(640, 480, [_drawn(NOT_ARROWS[name], rng, rot_deg=rot_deg)]))
    assert r.arrowheads == ()


def test_two_strokes_that_meet_end_to_end_are_a_shape_not_an_arrow():
    # a hexagon drawn as two halves with a gap at the top: the first half is no caret
    left = densify([(300, 100), (250, 200), (300, 300)], 3.0)
    right = densify([(420, 100), (470, 200), (300, 301)], 3.0)
    assert segment_sketch(Sketch.from_points(640, 480, [left, right])).arrowheads == ()


def test_a_stroke_across_the_end_short_of_it_is_no_caret():
    # a T with a gap: a bar behind the path's end that never reaches it
    shaft = densify([(320, 400), (320, 200)], 3.0)
    bar = densify([(270, 225), (370, 228)], 3.0)
    assert segment_sketch(Sketch.from_points(640, 480, [shaft, bar])).arrowheads == ()
