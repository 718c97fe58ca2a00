from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anyuser.polyline import corner_indices
from anyuser.sketch import SegmentationConfig, Sketch, length_category, segment_sketch, wrap_deg
from tests.conftest import densify


def seg(strokes, w=800, h=600, **cfg):
    return segment_sketch(Sketch.from_points(w, h, strokes), SegmentationConfig(**cfg))


def test_straight_line_has_no_corner():
    r = seg([densify([(100, 300), (160, 300)])])
    assert r.corners == 0
    assert len(r.segments) == 1
    s = r.segments[0]
    assert s.is_path and not s.is_closed and s.cut == "stroke_end"
    assert s.dpsi_deg == pytest.approx(0.0, abs=1e-6)
    assert [k.type for k in s.keypoints] == ["start", "end"]


def test_right_angle_polyline_has_one_corner_and_a_90_turn():
    # Left turn on screen (y down): east, then north (up the image).
    r = seg([densify([(100, 300), (150, 300), (150, 250)])])
    assert r.corners == 1
    assert [s.cut for s in r.segments] == ["corner", "stroke_end"]
    assert r.segments[1].dpsi_deg == pytest.approx(90.0, abs=2.0)
    assert r.segments[0].dpsi_deg == pytest.approx(0.0, abs=1.0)
    # A right turn has the other sign.
    r = seg([densify([(100, 300), (150, 300), (150, 350)])])
    assert r.segments[1].dpsi_deg == pytest.approx(-90.0, abs=2.0)


def test_closed_square_is_one_area_with_four_corners():
    sq = densify([(300, 200), (400, 200), (400, 300), (300, 300), (300, 201)])
    r = seg([sq])
    assert len(r.segments) == 1
    s = r.segments[0]
    assert s.is_closed and s.is_area and not s.is_path
    assert s.corners == 4 and r.corners == 4
    assert [k.type for k in s.keypoints].count("corner") == 4
    assert r.length_category == "medium"


def test_there_and_back_line_is_not_closed():
    r = seg([densify([(100, 300), (200, 300), (100, 302)])])
    assert not any(s.is_closed for s in r.segments)


def test_l_max_splits_long_lines_in_pixel_mode():
    r = seg([densify([(10, 300), (790, 300)])])
    l_max_px = 0.08 * np.hypot(800, 600)
    assert r.l_max_px == pytest.approx(l_max_px)
    assert len(r.segments) == int(np.ceil(780 / l_max_px))
    assert all(s.length_px <= l_max_px + 1e-6 for s in r.segments)
    assert r.corners == 0  # L_max cuts are never corners
    assert {s.cut for s in r.segments[:-1]} == {"l_max"}


def test_l_max_is_metric_with_a_camera(top_camera):
    world = np.column_stack([np.linspace(0.6, 3.4, 200), np.full(200, 2.0)])
    px = top_camera.plane_to_pixel(world)
    r = segment_sketch(Sketch(640, 480, (px,)), camera=top_camera)
    assert r.metric and r.l_max_px is None
    assert len(r.segments) == 6  # 2.8 m / 0.5 m
    assert sum(s.length_m for s in r.segments) == pytest.approx(2.8, abs=1e-3)
    assert all(s.length_m <= 0.5 + 1e-6 for s in r.segments)
    for s in r.segments:
        assert s.ground is not None and np.allclose(s.ground[:, 1], 2.0, atol=1e-6)


def test_hysteresis_stops_chatter_on_a_noisy_30_degree_bend():
    rng = np.random.default_rng(3)
    a = np.radians(31.0)
    pts = densify([(100, 300), (300, 300), (300 + 200 * np.cos(a), 300 - 200 * np.sin(a))], 2.0)
    noisy = pts + rng.normal(0, 0.4, pts.shape)
    with_h = seg([noisy])
    assert with_h.corners == 1


# Two 32.5° bends 23 px apart (800 × 600 image: a 20 px turning window). Measured over
# the window, the turning angle rises to 32.5° at each bend and dips to 27.5° between
# them: above theta_turn twice, never below theta_turn − 5° in between.
DOUBLE_BEND = [(100.0, 300.0), (300.0, 300.0), (319.4, 287.64), (403.92, 106.38)]


def test_hysteresis_merges_two_crossings_of_theta_turn_into_one_corner():
    pts = densify(DOUBLE_BEND, 4.0)
    r = seg([pts])  # the defaults: theta_turn 30°, hysteresis 5°
    assert SegmentationConfig().hysteresis_deg == 5.0
    assert r.corners == 1
    assert [s.cut for s in r.segments].count("corner") == 1
    # without hysteresis the dip between the bends closes the first corner: two
    for h in (0.0, 2.0):
        assert seg([pts], hysteresis_deg=h).corners == 2
    assert seg([pts], hysteresis_deg=3.0).corners == 1  # the dip stays above 27°


def test_corner_indices_hysteresis():
    theta = np.array([0.0, 10.0, 31.0, 28.0, 33.0, 12.0, 0.0, 26.0, 29.0, 24.0, 40.0, 5.0])
    # on 30 / off 25: [31, 28, 33] is one run (largest at index 4); [26, 29] never
    # reaches 30; [40] is a run of its own
    assert corner_indices(theta, 30.0, 25.0, closed=False) == [4, 10]
    # no hysteresis: the dip to 28 splits the first run
    assert corner_indices(theta, 30.0, 30.0, closed=False) == [2, 4, 10]
    # a wider band joins [26, 29] with nothing: still not a corner
    assert corner_indices(theta, 30.0, 20.0, closed=False) == [4, 10]
    assert corner_indices(np.zeros(5), 30.0, 25.0, closed=False) == []
    # closed: a run across the seam is one corner
    seam = np.array([32.0, 27.0, 0.0, 0.0, 0.0, 26.0, 35.0])
    assert corner_indices(seam, 30.0, 25.0, closed=True) == [6]
    assert corner_indices(seam, 30.0, 25.0, closed=False) == [0, 6]


def test_sparse_polyline_is_cut_between_points():
    # Three clicks 200 px apart still give L_max pieces (cuts are interpolated).
    r = seg([[(100, 100), (300, 100), (300, 300)]])
    assert r.corners == 1
    assert all(s.length_px <= r.l_max_px + 1e-6 for s in r.segments)
    assert sum(s.stop - s.start for s in r.segments) == 3


def test_merge_short_segments():
    # A hook at the end: a tiny final segment after a corner gets merged.
    pts = densify([(100, 300), (400, 300), (400, 280)])
    plain = seg([pts], kappa=1.0)
    merged = seg([pts], kappa=1.0, merge_short_m=0.2)
    assert len(merged.segments) < len(plain.segments)
    assert sum(s.stop - s.start for s in merged.segments) == len(pts)


def test_length_category():
    assert [length_category(n) for n in (0, 2, 3, 5, 6, 12)] == \
        ["short", "short", "medium", "medium", "long", "long"]


def test_wrap_deg():
    assert wrap_deg(190) == pytest.approx(-170)
    assert wrap_deg(-180) == pytest.approx(180)
    assert wrap_deg(45) == pytest.approx(45)


def test_segment_json_has_the_documented_fields():
    d = seg([densify([(100, 300), (150, 300), (150, 250)])]).to_dict()
    assert {"corners", "length_category", "segments"} <= set(d)
    need = {"index", "stroke", "points", "length_px", "length_m", "dpsi_deg", "mean_curvature",
            "corners", "is_closed", "is_area", "is_path", "keypoints"}
    for s in d["segments"]:
        assert need <= set(s)
        assert {k["type"] for k in s["keypoints"]} <= {"start", "end", "corner"}


strokes_st = st.lists(
    st.lists(st.tuples(st.floats(0, 640), st.floats(0, 480)), min_size=2, max_size=60),
    min_size=1, max_size=4)


@settings(max_examples=150, deadline=None)
@given(strokes_st)
def test_properties_partition_order_normalisation_determinism(strokes):
    sk = Sketch.from_points(640, 480, strokes)
    r1, r2 = segment_sketch(sk), segment_sketch(sk)
    assert r1.to_dict() == r2.to_dict()  # deterministic
    for si, stroke in enumerate(strokes):
        mine = [s for s in r1.segments if s.stroke == si]
        # every input point in exactly one segment, in order
        assert mine[0].start == 0 and mine[-1].stop == len(stroke)
        for a, b in itertools.pairwise(mine):
            assert a.stop == b.start
        owned = np.vstack([s.points for s in mine if len(s.points)])
        assert np.array_equal(owned, np.asarray(stroke, float))
    for s in r1.segments:
        assert np.all(np.abs(s.normalized) <= 1.0 + 1e-12)
        for k in s.keypoints:
            assert abs(k.xy_norm[0]) <= 1 and abs(k.xy_norm[1]) <= 1
    assert [s.index for s in r1.segments] == list(range(len(r1.segments)))
    assert r1.corners == sum(s.corners for s in r1.segments)
