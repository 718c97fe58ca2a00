"""Sweeping arrows: which strokes are sweeps, the band each covers, and a sweep driven along
the arrow (coverage of the band, lanes along its direction)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from anyuser.params import ExecutionParams
from anyuser.pipeline import plan, run_job
from anyuser.sketch import Sketch
from anyuser.sketch.sweep import SWEEP_WIDTH_FRAC, sweep_region
from anyuser.testing.kinematic import KinematicRobot
from anyuser.wire import Job
from tests.conftest import densify
from tests.unit.test_arrowhead import arrow


def test_the_band_is_as_long_as_the_arrow_and_half_as_wide_or_the_tool():
    r = sweep_region(np.array([[0.0, 0.0], [0.2, 0.0], [0.4, 0.0]]), tool_width_m=0.15)
    assert r.length_m == pytest.approx(0.4) and r.width_m == pytest.approx(SWEEP_WIDTH_FRAC * 0.4)
    assert r.direction_deg == pytest.approx(0.0) and r.tail == (0.0, 0.0)
    np.testing.assert_allclose(r.outline, [[0, -0.1], [0.4, -0.1], [0.4, 0.1], [0, 0.1]], atol=1e-12)
    assert sweep_region(np.array([[0.0, 0.0], [0.0, 0.2]]), tool_width_m=0.3).width_m == 0.3  # the tool's
    assert sweep_region(np.array([[1.0, 1.0], [0.0, 0.0]]), 0.1).direction_deg == pytest.approx(-135.0)


def sketch_on(camera, strokes_world_px):
    return Sketch(camera.width, camera.height, tuple(strokes_world_px))


@pytest.mark.parametrize("heading", [0.0, 37.0, 150.0, -100.0])
def test_a_straight_arrow_is_a_sweep_where_the_job_says_so(top_camera, heading):
    back = 130 * np.array([math.cos(math.radians(heading)), -math.sin(math.radians(heading))])
    strokes, _, _ = arrow("caret", length=260.0, heading_deg=heading, barb=45.0, origin=(320, 240) - back)
    sk = Sketch(640, 480, tuple(strokes))
    swept = plan(sk, grounding=top_camera, params=ExecutionParams(arrow_sweeps=True, tool_width_m=0.3))
    (seg,) = swept.segmentation.segments
    assert seg.is_area and not seg.is_closed and swept.decisions[0].macro == "cover_area"
    # the camera looks straight down, image y down = world y down: the image heading is the world's
    want = heading
    assert abs((seg.sweep_deg - want + 180) % 360 - 180) < 3.0
    plain = plan(sk, grounding=top_camera)  # the default: an arrow is a route
    assert all(s.is_path for s in plain.segmentation.segments) and plain.segmentation.arrowheads


def test_a_bent_arrow_stays_a_route_and_a_marked_stroke_sweeps_without_a_head(top_camera):
    bent = [densify([(100, 300), (300, 300), (300, 120)]), densify([(270, 160), (300, 120), (330, 160)])]
    p = plan(Sketch(640, 480, tuple(bent)), grounding=top_camera, params=ExecutionParams(arrow_sweeps=True))
    assert all(s.is_path for s in p.segmentation.segments)
    marked = Sketch(640, 480, (densify([(100, 300), (400, 300)]),), kinds=("sweep",))
    (seg,) = plan(marked, grounding=top_camera).segmentation.segments
    assert seg.is_area and seg.sweep_deg is not None and abs(seg.sweep_deg) < 1.0


def test_a_sweep_covers_its_band_with_lanes_along_the_arrow(top_camera):
    import shapely

    # a 1.2 m arrow heading 30° on the floor, driven by the kinematic robot
    a, d = np.array([1.2, 1.2]), np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    shaft = [a, a + 1.2 * d]
    tip = shaft[1]
    n = np.array([-d[1], d[0]])
    barbs = [tip - 0.2 * d + 0.12 * n, tip, tip - 0.2 * d - 0.12 * n]
    strokes = tuple(top_camera.plane_to_pixel(densify(w, 0.01)) for w in (shaft, barbs))
    sk = Sketch(640, 480, strokes)
    run = run_job(Job(sk, camera=top_camera, params={"arrow_sweeps": True, "tool_width_m": 0.2}),
                  KinematicRobot((1.0, 1.0, 0.0)))
    (out,) = run.result.segments
    assert out.macro == "cover_area" and out.status == "completed", out.detail
    assert out.covered_fraction >= 0.95
    band = shapely.Polygon(run.plan.segmentation.segments[0].ground)
    assert band.area == pytest.approx(1.2 * 0.6, rel=1e-6)  # 1.2 m long, 0.6 m wide (half its length)
    a0, b0 = out.trajectory_range
    xy = run.result.trajectory[a0:b0, :2]
    legs = np.diff(xy, axis=0)
    long = legs[np.hypot(*legs.T) > 0.05]
    heads = np.degrees(np.arctan2(long[:, 1], long[:, 0]))
    # the lanes (most of the travel) run along the arrow, both ways
    along = np.abs((heads - 30 + 90) % 180 - 90) <= 5.0
    assert np.hypot(*long[along].T).sum() > 0.7 * np.hypot(*long.T).sum()


def test_a_marked_stroke_that_is_not_straight_sweeps_its_own_extent_and_a_dot_does_not_sweep():
    v = sweep_region(np.array([[0.0, 0.0], [0.5, -1.0], [1.0, 0.0]]), tool_width_m=0.1)
    assert v.length_m == pytest.approx(1.0) and v.width_m == pytest.approx(1.0)  # the V's own width
    lo, hi = v.outline.min(axis=0), v.outline.max(axis=0)
    np.testing.assert_allclose([lo, hi], [[0.0, -1.0], [1.0, 0.0]], atol=1e-12)  # it covers the V
    dot = Sketch(640, 480, (np.array([[200.0, 200.0], [200.0, 200.0], [200.0, 200.0]]),), kinds=("sweep",))
    assert all(not s.is_area for s in plan(dot).segmentation.segments)


@pytest.fixture
def table_camera():
    """Looking straight down at a table top 0.72 m high (a raised plane: rule R7 holds)."""
    from anyuser.grounding.camera import CameraModel

    return CameraModel.look_at((0.0, 0.0, 1.72), (0.0, 0.0, 0.72), width=640, height=480, hfov_deg=60.0,
                               plane_z_m=0.72, name="head")


def table_arrow() -> Sketch:
    strokes, _, _ = arrow("caret", length=240.0, heading_deg=20.0, barb=40.0, origin=(200, 280))
    route = densify([(80, 120), (250, 120), (250, 40)])  # a bent route beside it stays a route
    return Sketch(640, 480, (route, *strokes))


def test_the_rules_sweep_a_straight_arrow_on_a_table_by_r7_and_never_on_the_floor(table_camera, top_camera):
    p = plan(table_arrow(), grounding=table_camera)
    band = [s for s in p.segmentation.segments if s.is_area]
    assert len(band) == 1 and band[0].sweep_deg is not None and abs(band[0].sweep_deg - 20.0) < 3.0
    rules = {d.rule for s, d in zip(p.segmentation.segments, p.decisions, strict=True) if s.is_area}
    assert rules == {"R7"} and p.macros.count("cover_area") == 1
    assert [s.index for s in p.segmentation.segments] == list(range(len(p.segmentation.segments)))
    assert [s.is_path for s in p.segmentation.segments if s.stroke == 0] == [True, True]  # the route
    # the job decides instead: no sweep at all, or every straight arrow (the floor's too)
    off = plan(table_arrow(), grounding=table_camera, params=ExecutionParams(arrow_sweeps=False))
    assert not any(s.is_area for s in off.segmentation.segments) and "cover_area" not in off.macros
    floor = plan(table_arrow(), grounding=top_camera)
    assert not any(s.is_area for s in floor.segmentation.segments)
    forced = plan(table_arrow(), grounding=top_camera, params=ExecutionParams(arrow_sweeps=True))
    assert [s.is_area for s in forced.segmentation.segments].count(True) == 1


def test_a_stroke_the_policy_sweeps_becomes_its_band_and_the_segments_after_it_keep_their_own():
    """Whatever policy answers cover_area for most of an open stroke: its band, and every later
    decision at execution is asked about the segment it was (renumbered back)."""
    from anyuser.pipeline import _bands
    from anyuser.policy.base import Decision, DecisionContext
    from anyuser.sketch import segment_sketch

    sk = Sketch(640, 480, (densify([(100, 100), (300, 100)]), densify([(100, 300), (300, 300), (300, 450)]),
                           densify([(400, 100), (600, 100)])))
    seg = segment_sketch(sk)
    asked: list[int] = []

    class Inner:
        def decide(self, s, ctx):
            asked.append(s.index)
            return Decision("forward", 0.5, "x")

    from anyuser.sketch.sweep import decided_sweeps

    macros = ["cover_area" if s.stroke == 1 else "forward" for s in seg.segments]
    assert decided_sweeps(seg, macros) == {1}
    decisions = [Decision(m, 0.7, "net", "the network") for m in macros]
    banded, out, decider = _bands(seg, decisions, Inner(), {1}, 0.1, None)
    n1 = sum(s.stroke == 1 for s in seg.segments)
    assert n1 >= 2 and len(banded.segments) == len(seg.segments) - n1 + 1
    band = next(s for s in banded.segments if s.stroke == 1)
    said = out[band.index]
    assert band.is_area and said.macro == "cover_area" and said.reason.startswith("a sweep")
    last = banded.segments[-1]
    assert decider.decide(band, DecisionContext()).macro == "cover_area" and asked == []
    decider.decide(last, DecisionContext())
    assert asked == [seg.segments[-1].index]  # the segment it was, not its new number
    assert not hasattr(decider, "constraint")  # the rules-like inner grounds no constraint
