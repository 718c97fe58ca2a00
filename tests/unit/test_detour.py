"""Detours and the corridor check on the kinematic robot: a stroke blocked by a box is driven on
beyond it, a corner in front of furniture is driven to, paper mode keeps Algorithm 1."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely

from anyuser.execution.detour import FreeSpace, rejoin_candidates, shortest_way
from anyuser.pipeline import run_job
from anyuser.testing.kinematic import Box, KinematicRobot
from anyuser.wire import Job
from tests.unit.test_executor import sketch_of


def test_the_shortest_way_goes_around_a_hole_and_none_leads_into_it():
    free = shapely.box(0, 0, 4, 2).difference(shapely.box(1.5, 0.5, 2.5, 2.0))
    way = shortest_way(free, (0.5, 1.0), (3.5, 1.0))
    assert way is not None and free.buffer(1e-6).covers(shapely.LineString(way))
    assert np.allclose(way[0], (0.5, 1.0)) and np.allclose(way[-1], (3.5, 1.0))
    # around the hole's lower corners: longer than the straight line, shorter than any wide berth
    length = float(np.sum(np.hypot(*np.diff(way, axis=0).T)))
    assert 3.0 < length < 3.5
    assert shortest_way(free, (0.5, 1.0), (2.0, 1.0)) is None  # the goal is in the hole
    graphs: dict = {}
    again = shortest_way(free, (0.5, 1.0), (3.5, 1.0), graphs=graphs)
    assert graphs and np.allclose(again, way)  # the prepared graph gives the same way


def test_rejoin_candidates_lie_past_what_is_not_free():
    free = FreeSpace(shapely.box(0, 0, 4, 2), [], body_radius_m=0.2, margin_m=0.0)
    free.add_obstacle((2.0, 1.0), 0.3)
    stroke = np.array([[0.5, 1.0], [3.5, 1.0]])
    cands = rejoin_candidates([(0, stroke)], free)
    # what was sensed is given in pose points (the footprint already in its radius)
    assert cands and all(xy[0] > 2.0 + 0.3 for _, xy, _ in cands)
    assert cands[0][1][0] == pytest.approx(2.35, abs=0.051)  # the first free point past it
    assert all(b[1][0] - a[1][0] >= 0.25 - 1e-9 for a, b in itertools.pairwise(cands))
    assert cands[0][2] == pytest.approx(0.0, abs=1e-6)  # the stroke's heading there


def test_a_box_on_the_way_is_driven_around_and_the_far_side_of_the_stroke_driven(top_camera):
    box = Box("box", (2.0, 2.0), (0.4, 0.4))
    sk = sketch_of(top_camera, [(0.6, 2.0), (3.4, 2.0)])
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}),
                  KinematicRobot((0.6, 2.0, 0.0), [box]))
    (d,) = run.result.detours
    assert d.status == "driven" and d.length_m > 0.6 and d.after_segment >= 0
    assert "not_traversable" in d.why or "blocked" in d.why
    xy = run.result.trajectory[:, :2]
    assert np.hypot(*(xy[-1] - (3.4, 2.0))) < 0.05  # the stroke's far side: driven to its end
    assert not shapely.LineString(xy).intersects(box.footprint().buffer(0.25 - 1e-3))
    by = {o.index: o for o in run.result.segments}
    assert any(o.status == "detoured" or o.detour == d.index for o in by.values())
    # the detour left the band: the segment it went on from is not adherent
    assert not all(o.adherent for o in by.values())


def test_paper_mode_ends_the_blocked_segment_and_runs_the_next(top_camera):
    box = Box("box", (2.0, 2.0), (0.4, 0.4))
    sk = sketch_of(top_camera, [(0.6, 2.0), (3.4, 2.0)])
    robot = KinematicRobot((0.6, 2.0, 0.0), [box])
    run = run_job(Job(sk, camera=top_camera, params={"detours": False}), robot)
    statuses = [o.status for o in run.result.segments]
    assert not run.result.detours and "skipped" not in statuses and "detoured" not in statuses
    stopped = next(i for i, s in enumerate(statuses) if s in ("not_traversable", "blocked", "refused"))
    # every segment after it was run (as the paper does: the next one goes on from where the base is)
    assert all(o.macro != "none" for o in run.result.segments[stopped + 1:])
    xy = run.result.trajectory[:, :2]
    assert not shapely.LineString(xy).intersects(box.footprint().buffer(0.25 - 1e-3))


def test_a_route_turning_in_front_of_furniture_is_driven_to_its_corner(top_camera):
    # toward a cabinet, turning left 0.30 m (centre line) before it: the corridor of the segment
    # into the corner is clear, so it is driven there and turned, with no check under anything
    cabinet = Box("cabinet", (3.2, 2.0), (0.4, 1.6))
    corner = (3.0 - 0.30, 1.2)
    sk = sketch_of(top_camera, [(1.2, 1.2), corner, (corner[0], 2.8)])
    robot = KinematicRobot((1.2, 1.2, 0.0), [cabinet])
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.status == "completed", [(o.macro, o.status) for o in run.result.segments]
    assert "check_under" not in [o.macro for o in run.result.segments] and not run.result.detours
    xy = run.result.trajectory[:, :2]
    assert np.min(np.hypot(*(xy - corner).T)) < 0.05  # it got to the corner
    assert np.hypot(*(xy[-1] - (corner[0], 2.8))) < 0.05


def test_with_no_way_around_the_next_segment_still_runs_from_where_the_robot_stands(top_camera):
    # the robot knows too little free space for any way round (as the AIDAL, whose stowed disc is
    # wider than its mop down): segment 0 stops short of a box beyond its end. Before, every
    # segment after it was `no_way` and the robot stood there; Algorithm 1 goes on with s_k+1,
    # and so does the closed loop when no detour exists: segment 1 turns away and is driven
    class KnowsNoWay(KinematicRobot):
        def free_space(self):
            return shapely.box(9.0, 9.0, 9.5, 9.5)

    box = Box("box", (2.32, 0.6), (0.3, 0.3))
    route = [(0.4, 0.6), (2.0, 0.6), (2.0, 1.9)]
    sk = sketch_of(top_camera, route)
    robot = KnowsNoWay((0.4, 0.6, 0.0), [box], bounds_m=(0.0, 0.0, 4.0, 3.0))
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.detours and all(d.status == "no_way" and d.driven_m == 0 for d in run.result.detours)
    xy = run.result.trajectory[:, :2]
    assert np.hypot(*(xy[-1] - route[-1])) < 0.1
    assert not shapely.LineString(xy).intersects(box.footprint())
    last = run.result.segments[-1]
    assert last.macro != "none" and last.success


def test_a_robot_stopped_where_it_cannot_travel_backs_out_the_way_it_came_then_detours(top_camera):
    # what it travels in (stowed: wider) does not fit where it stopped, beside the box: the way is
    # planned from the nearest point of the way it came that is free, after backing out to it
    box = Box("box", (2.0, 1.5), (0.4, 0.4))

    class Wide(KinematicRobot):
        def free_space(self):
            x0, y0, x1, y1 = self.bounds_m
            return shapely.box(x0, y0, x1, y1).buffer(-0.3).difference(box.footprint().buffer(0.7))

    route = [(0.4, 1.5), (3.6, 1.5)]
    sk = sketch_of(top_camera, route)
    robot = Wide((0.4, 1.5, 0.0), [box], bounds_m=(0.0, 0.0, 4.0, 3.0))
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}), robot)
    (d,) = run.result.detours
    assert d.status == "driven" and d.driven_m > d.length_m - 1e-6  # backed out, then the way
    xy = run.result.trajectory[:, :2]
    assert np.hypot(*(xy[-1] - route[-1])) < 0.05
    assert not shapely.LineString(xy).intersects(box.footprint())


class TouchesWhatItsMapLacks(KinematicRobot):
    """Leaves over the route that neither its map nor its sensors show: driving into them stops
    it touching them, and it cannot turn while it touches them (the AIDAL against a plant)."""

    LEAVES = shapely.box(1.9, 0.8, 2.1, 1.2)

    def _touching(self, x, y):
        return self.LEAVES.distance(shapely.Point(x, y)) < self.radius_m - 1e-9

    def move_step(self, d_m):
        from anyuser.robot import MotionResult

        x, y = self._x + d_m * math.cos(self._yaw), self._y + d_m * math.sin(self._yaw)
        gap = self.LEAVES.distance
        nearer = gap(shapely.Point(x, y)) <= gap(shapely.Point(self._x, self._y))
        if self._touching(x, y) and nearer:
            return MotionResult(0.0, d_m, False, True, "collision: contact with leaves")
        return super().move_step(d_m)

    def rotate(self, dtheta_rad):
        from anyuser.robot import MotionResult

        if self.LEAVES.distance(shapely.Point(self._x, self._y)) < self.radius_m + 0.02:
            return MotionResult(0.0, dtheta_rad, False, True, "collision: contact with leaves")
        return super().rotate(dtheta_rad)


def test_a_robot_stopped_touching_what_its_map_lacks_backs_off_and_goes_round(top_camera):
    # before, it planned from where it touched them: every way round began with a turn, refused
    # while it touched them, and the rest of the stroke was never driven
    route = [(0.6, 1.0), (3.4, 1.0)]
    robot = TouchesWhatItsMapLacks((0.6, 1.0, 0.0), bounds_m=(0.0, 0.0, 5.0, 5.0))
    run = run_job(Job(sketch_of(top_camera, route), camera=top_camera,
                      params={"mode": "closed_loop", "perception": False}), robot)
    assert any(d.status == "driven" and "contact with" in d.why for d in run.result.detours), \
        [(d.status, d.why) for d in run.result.detours]
    assert np.hypot(*(run.result.trajectory[-1, :2] - route[-1])) <= 0.1
    assert not any(robot.LEAVES.contains(shapely.Point(p)) for p in run.result.trajectory[:, :2])
