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
    r = segment_sketch(Sketch(640, 480, (px,)), grounding=top_camera)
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


# Two 32.5° bends 55 px apart (800 × 600 image). Measured as the segmenter does (legs of
# 20 px beyond a 15 px gap on either side of the smoothed stroke), the turning angle
# rises above theta_turn at each bend and dips below it, but not below theta_turn − 5°,
# in between. Found by a search over bend angle and spacing.
DOUBLE_BEND = [(100.0, 300.0), (300.0, 300.0), (346.39, 270.45), (430.91, 89.19)]


def test_hysteresis_merges_two_crossings_of_theta_turn_into_one_corner():
    pts = densify(DOUBLE_BEND, 4.0)
    r = seg([pts])  # the defaults: theta_turn 30°, hysteresis 5°
    assert SegmentationConfig().hysteresis_deg == 5.0
    assert r.corners == 1
    assert [s.cut for s in r.segments].count("corner") == 1
    # without (enough) hysteresis the dip between the bends closes the first corner: two
    for h in (0.0, 2.0):
        assert seg([pts], hysteresis_deg=h).corners == 2
    assert seg([pts], hysteresis_deg=4.0).corners == 1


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
    # every input point in exactly one segment, in order (a loop drawn in several strokes
    # owns them all, along the loop)
    # (or to the arrowhead that ends a path: the rest of a hooked stroke, or whole strokes)
    groups: dict[tuple[int, ...], list] = {}
    for s in r1.segments:
        groups.setdefault(s.strokes, []).append(s)
    barb_strokes = {i for h in r1.arrowheads if h.style != "hook" for i in h.strokes}
    assert sorted([*(i for g in groups for i in g), *barb_strokes]) == list(range(len(strokes)))
    hooked = {h.strokes[0]: h.start for h in r1.arrowheads if h.style == "hook"}
    for members, mine in groups.items():
        assert mine[0].start == 0 and mine[0].stroke == members[0]
        for a, b in itertools.pairwise(mine):
            assert a.stop == b.start
        owned = np.vstack([s.points for s in mine if len(s.points)])
        if len(members) == 1:
            end = hooked.get(members[0], len(strokes[members[0]]))
            assert mine[-1].stop == end
            assert np.array_equal(owned, np.asarray(strokes[members[0]], float)[:end])
        else:
            assert len(mine) == 1 and mine[0].is_closed
            pieces = [np.asarray(strokes[i], float) for i in members]
            assert len(owned) == sum(map(len, pieces))
            for p in pieces:  # each piece forwards or backwards
                assert any(np.array_equal(owned[k:k + len(p)], q) for q in (p, p[::-1])
                           for k in range(len(owned) - len(p) + 1))
    for s in r1.segments:
        assert np.all(np.abs(s.normalized) <= 1.0 + 1e-12)
        for k in s.keypoints:
            assert abs(k.xy_norm[0]) <= 1 and abs(k.xy_norm[1]) <= 1
    assert [s.index for s in r1.segments] == list(range(len(r1.segments)))
    assert r1.corners == sum(s.corners for s in r1.segments)


def test_timestamps_follow_the_points():
    pts = densify([(100, 300), (150, 300), (150, 250)])
    t = np.arange(len(pts)) * 8.0
    r = segment_sketch(Sketch.from_points(800, 600, [pts], [t]))
    assert np.array_equal(np.concatenate([s.t_ms for s in r.segments]), t)
    for s in r.segments:
        assert len(s.t_ms) == len(s.points)


def test_a_triangle_drawn_as_three_sides_is_one_closed_area():
    a, b, c = (100.0, 400.0), (300.0, 400.0), (200.0, 230.0)
    sides = [densify([a, b]), densify([a, c]), densify([b, c])]  # sides in any direction
    r = seg(sides)
    assert len(r.segments) == 1
    s = r.segments[0]
    assert s.is_closed and s.is_area and s.strokes[0] == 0 and sorted(s.strokes) == [0, 1, 2]
    assert s.corners == 3 and r.corners == 3
    # the same sides, far apart, are three paths
    r = seg([densify([a, b]), densify([(500, 100), (600, 100)]), densify([(100, 100), (150, 50)])])
    assert not any(s.is_closed for s in r.segments) and {s.strokes for s in r.segments} == {(0,), (1,), (2,)}


def test_a_path_drawn_in_two_strokes_stays_two_paths_in_order():
    first, second = densify([(100, 300), (300, 300)]), densify([(302, 300), (500, 300)])
    r = seg([first, second])
    assert [s.strokes for s in r.segments] == [(0,)] * sum(s.stroke == 0 for s in r.segments) + \
        [(1,)] * sum(s.stroke == 1 for s in r.segments)
    assert not any(s.is_closed for s in r.segments)


def test_two_corners_of_a_short_side_stay_two():
    # a 95 × 60 px rectangle on a 640 × 480 photo: the turning between the two corners of a
    # short side never falls below theta_turn − 5°, but it drops far below both peaks
    rect = densify([(260, 157), (355, 157), (355, 217), (260, 217), (260, 158)], 3.0)
    r = segment_sketch(Sketch.from_points(640, 480, [rect]))
    assert r.corners == 4 and r.segments[0].is_area
    assert segment_sketch(Sketch.from_points(640, 480, [rect]),
                          SegmentationConfig(prominence_deg=None)).corners < 4  # type: ignore[arg-type]


def test_corner_indices_split_prominent_peaks_only():
    theta = np.array([0.0, 40.0, 90.0, 40.0, 28.0, 45.0, 85.0, 40.0, 0.0])
    assert corner_indices(theta, 30.0, 25.0, closed=False) == [2]  # one hysteresis run
    assert corner_indices(theta, 30.0, 25.0, closed=False, prominence_deg=15.0) == [2, 6]
    hover = np.array([0.0, 31.0, 28.0, 32.0, 27.0, 31.5, 0.0])  # hovering about theta_turn
    assert corner_indices(hover, 30.0, 25.0, closed=False, prominence_deg=15.0) == [3]


def test_a_closed_stroke_may_run_on_past_its_start():
    tri = [(200.0, 400.0), (400.0, 400.0), (300.0, 230.0), (200.0, 400.0)]
    retrace = densify([*tri, (230.0, 400.0)])  # on along the first side (15 % of it)
    across = densify([*tri, (185.0, 425.0)])  # on past the corner, in the last side's direction
    for P in (retrace, across):
        r = seg([P])
        assert len(r.segments) == 1 and r.segments[0].is_area
        assert r.corners == 3  # no spur at the seam (it read as a fourth corner)
        assert len(r.segments[0].points) == len(P)  # the overlap still belongs to the area


def test_a_loop_may_begin_with_a_lead_in_but_a_p_is_open():
    sq = [(300.0, 200.0), (400.0, 200.0), (400.0, 300.0), (300.0, 300.0), (300.0, 200.0)]
    r = seg([densify([(330.0, 215.0), *sq])])
    assert r.segments[0].is_area and r.corners == 4
    # a stem, then a bowl that comes back to its middle: a path, not a loop with a tail
    p = densify([(300.0, 400.0), (300.0, 200.0), (380.0, 200.0), (380.0, 300.0), (300.0, 300.0)])
    assert not any(s.is_closed for s in seg([p]).segments)


def test_a_loop_in_pieces_takes_the_piece_nearest_its_tail_before_closing():
    # a square whose left side is drawn in two pieces, the last one short: after four
    # pieces the tail is already within reach of the head, but the fifth piece is nearer
    pieces = [densify([(300.0, 200.0), (400.0, 200.0)]), densify([(400.0, 200.0), (400.0, 300.0)]),
              densify([(400.0, 300.0), (300.0, 300.0)]), densify([(300.0, 300.0), (300.0, 218.0)]),
              densify([(300.0, 218.0), (300.0, 201.0)])]
    r = seg(pieces)
    assert len(r.segments) == 1 and sorted(r.segments[0].strokes) == [0, 1, 2, 3, 4]
    assert r.corners == 4


def test_sides_drawn_on_past_the_corners_meet_at_the_crossing():
    a, b, c = np.array([200.0, 400.0]), np.array([400.0, 400.0]), np.array([300.0, 230.0])

    def side(p, q, over=0.08):
        return densify([p - over * (q - p), q + over * (q - p)])

    r = seg([side(a, b), side(b, c), side(c, a)])
    assert len(r.segments) == 1 and r.segments[0].is_area
    assert r.corners == 3  # the run-on past each corner is no corner of its own


def test_open_strokes_segment_the_same_alone_and_together():
    # the open strokes of a sketch are measured in one pass: each must come out exactly as
    # it does alone (nothing of one stroke may leak into another's numbers)
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 120)[:, None]
    strokes = [densify([(40, 60), (160, 200), (280, 60), (400, 200)], 3.0),  # a zigzag
               np.hstack([500 + 250 * t, 80 + 40 * np.sin(9 * t)]),  # a wave
               np.hstack([60 + 300 * t, 420 + 0.5 * rng.normal(size=(120, 1))]),  # a jittery line
               densify([(480, 300), (700, 300), (700, 520)], 2.0)]  # a right angle
    together = seg(strokes)
    for i, P in enumerate(strokes):
        alone = seg([P])
        mine = [s for s in together.segments if s.stroke == i]
        assert len(mine) == len(alone.segments)
        for a, b in zip(mine, alone.segments, strict=True):
            assert (a.cut, a.corners, a.start, a.stop) == (b.cut, b.corners, b.start, b.stop)
            assert (a.length_px, a.heading_deg, a.dpsi_deg, a.mean_curvature) == \
                (b.length_px, b.heading_deg, b.dpsi_deg, b.mean_curvature)
            assert np.array_equal(a.polyline, b.polyline)
            assert [(k.xy, k.xy_norm) for k in a.keypoints] == [(k.xy, k.xy_norm) for k in b.keypoints]
