"""A drawn route moved within its band to where a base trailing its tool fits."""

from __future__ import annotations

import itertools
import math

import numpy as np
import shapely

from anyuser.execution.fitting import BAND_SHARE, fit_route, fit_strokes, misfits
from anyuser.pipeline import plan, run_job
from anyuser.testing.kinematic import Box
from anyuser.wire import Job
from tests.unit.test_executor import sketch_of
from tests.unit.test_tool_ahead import AHEAD_M, MopAhead

WALL = Box("wall", (2.5, 0.9), (6.0, 0.2), clearance_m=0.0, height_m=2.0)  # its face at y = 1 (in view)


class AlongWall(MopAhead):
    """The base (a 0.25 m disc) fits where it is clear of the wall."""

    def fits_at(self, pose):
        body = shapely.Point(pose.x_m, pose.y_m)
        return super().fits_at(pose) and all(
            fp.distance(body) >= self.radius_m for b, fp in self._prints if self._blocks(b))


def beside(y):
    return lambda pose: pose.y_m >= y


def test_a_route_too_near_a_wall_is_moved_off_it_by_the_least_that_fits():
    route = np.array([[0.0, 0.2], [3.0, 0.2]])
    moved = fit_route(route, beside(0.25), ahead_m=AHEAD_M, band_m=0.25)
    assert moved is not None and misfits(moved, beside(0.25), AHEAD_M) == 0
    assert np.all(moved[:, 1] >= 0.25 - 1e-9) and np.all(moved[:, 1] <= 0.25 + 0.025 + 1e-9)
    assert moved[0, 0] == 0.0 and moved[-1, 0] == 3.0  # along the same stretch


def test_a_route_that_fits_or_that_no_move_within_the_band_fits_is_left_as_drawn():
    route = np.array([[0.0, 0.5], [3.0, 0.5]])
    assert fit_route(route, beside(0.25), ahead_m=AHEAD_M, band_m=0.25) is None
    far = np.array([[0.0, -0.5], [3.0, -0.5]])  # 0.75 m off: beyond 0.6 of the band
    assert fit_route(far, beside(0.25), ahead_m=AHEAD_M, band_m=0.25) is None


def test_a_move_is_tapered_in_and_out_and_stays_within_its_share_of_the_band():
    # only the middle metre is too near (a cabinet there): the route bends out and back
    def fits(pose):
        return not (1.4 <= pose.x_m <= 2.0) or pose.y_m >= 0.3

    route = np.array([[0.0, 0.2], [4.0, 0.2]])
    moved = fit_route(route, fits, ahead_m=AHEAD_M, band_m=0.25)
    assert moved is not None and misfits(moved, fits, AHEAD_M) == 0
    off = moved[:, 1] - 0.2
    assert off.max() <= BAND_SHARE * 0.25 + 1e-9 and abs(off[0]) < 1e-9 and abs(off[-1]) < 1e-9
    slope = np.abs(np.diff(off)) / np.hypot(*np.diff(moved, axis=0).T)
    assert slope.max() <= 0.5 + 1e-6


def test_each_segment_keeps_its_share_of_the_moved_stroke(top_camera):
    p = plan(sketch_of(top_camera, [(1.0, 1.2), (2.0, 1.2), (2.0, 2.2)]), camera=top_camera, policy="rules")
    segs = list(p.segmentation.segments)
    out = fit_strokes(segs, beside(1.25), ahead_m=AHEAD_M, band_m=0.25)
    moved = [b for a, b in zip(segs, out, strict=True) if b is not a]
    assert moved  # the first leg ran along y = 1.2
    for a, b in itertools.pairwise(out):  # one continuous route
        if a.stroke == b.stroke:
            assert np.allclose(a.ground[-1], b.ground[0])


def test_a_route_drawn_too_near_a_wall_is_driven_within_its_band(top_camera):
    # the base (a 0.25 m disc) trails its tool by 0.6 m: along a route drawn 0.18 m from the wall
    # it would scrape it. Before, every step was refused; now the tool keeps 7 cm further out
    route = [(1.0, 1.18), (3.0, 1.18)]
    robot = AlongWall((0.4, 1.8, 0.0), [WALL], bounds_m=(0.0, 0.0, 5.0, 3.0))
    run = run_job(Job(sketch_of(top_camera, route), camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.status == "completed", [(o.macro, o.status, o.detail) for o in run.result.segments]
    tool = run.result.trajectory[:, :2]
    assert np.hypot(*(tool[-1] - route[-1])) <= 0.25  # the route's end, within the band
    drawn = shapely.LineString(route)
    assert max(drawn.distance(shapely.Point(q)) for q in tool[-40:]) <= BAND_SHARE * 0.25 + 0.03
    assert any(e["type"] == "fitted" for e in run.result.events)
    # the paper's robot drives what was drawn
    paper = run_job(Job(sketch_of(top_camera, route), camera=top_camera, params={"mode": "paper"}),
                    AlongWall((1.0 - AHEAD_M, 1.5, -math.pi / 2), [WALL], bounds_m=(0.0, 0.0, 5.0, 3.0)))
    assert not any(e["type"] == "fitted" for e in paper.result.events)
