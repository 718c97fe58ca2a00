"""A tool that works ahead of a differential drive's axle (the AIDAL's mop, 0.6 m ahead) is taken
along the drawing, not the base (anyuser.tracking, HasToolAhead)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from anyuser.params import ExecutionParams
from anyuser.pipeline import run_job
from anyuser.robot import HasToolAhead
from anyuser.testing.kinematic import Box, KinematicRobot
from anyuser.tracking import aim, base_path, tool_xy
from anyuser.wire import Job
from tests.unit.test_executor import PATH, sketch_of

AHEAD_M = 0.6


class MopAhead(KinematicRobot):
    """The kinematic base with its tool ``AHEAD_M`` in front of the axle (the AIDAL's geometry)."""

    tool_ahead_m = AHEAD_M

    def fits_at(self, pose):
        x0, y0, x1, y1 = self.bounds_m
        r = self.radius_m
        return x0 + r <= pose.x_m <= x1 - r and y0 + r <= pose.y_m <= y1 - r


coord = st.floats(-3, 3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(x=coord, y=coord, yaw=st.floats(-math.pi, math.pi), tx=coord, ty=coord)
def test_aim_puts_the_tool_exactly_on_the_target(x, y, yaw, tx, ty):
    if math.hypot(tx - x, ty - y) < 1e-3:
        return
    turn, step = aim((x, y), yaw, (tx, ty), AHEAD_M)
    yaw2 = yaw + turn
    base = np.array([x, y]) + step * np.array([math.cos(yaw2), math.sin(yaw2)])
    assert np.allclose(tool_xy(base, yaw2, AHEAD_M), (tx, ty), atol=1e-9)
    assert -math.pi <= turn <= math.pi


def test_base_path_is_the_tool_path_set_back_on_a_straight_line_and_cuts_a_corner():
    tool = np.array([[1.0, 0.0], [3.0, 0.0]])
    bp = base_path((0.4, 0.0), tool, AHEAD_M, 0.05)
    assert np.allclose(bp[:, 1], 0.0) and math.isclose(bp[-1, 0], 3.0 - AHEAD_M)
    corner = np.array([[1.0, 0.0], [2.0, 0.0], [2.0, 1.5]])
    bp = base_path((0.4, 0.0), corner, AHEAD_M, 0.05)
    # the base swings in behind the tool: never further than the tool's distance from its path,
    # inside the corner (x < 2), its heading along the new leg by the end
    assert (bp[:, 0] <= 2.0 + 1e-9).all()
    assert shapely.LineString(corner).distance(shapely.Point(bp[-1])) < AHEAD_M
    d = bp[-1] - bp[-2]
    assert abs(math.degrees(math.atan2(d[1], d[0])) - 90.0) < 25.0


def test_mop_ahead_follows_a_route_with_turns_with_its_tool(top_camera):
    # the kinematic lane's route with three right-angle corners: the *tool* keeps to it within a
    # few centimetres (a base that turned in place at each corner would swing it 0.6 m off)
    sk = sketch_of(top_camera, PATH, jitter=0.5)
    robot = MopAhead((PATH[0][0] - AHEAD_M, PATH[0][1], 0.0))
    assert isinstance(robot, HasToolAhead)
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.status == "completed", [(o.macro, o.status, o.detail) for o in run.result.segments]
    tool = run.result.trajectory[:, :2]
    assert np.hypot(*(tool[-1] - PATH[-1])) <= 0.05
    line = shapely.LineString(PATH)
    assert max(line.distance(shapely.Point(p)) for p in tool) < 0.06
    # what is reported is the tool's path: the base stood 0.6 m behind its last point
    base = robot.pose()
    assert np.allclose(tool_xy(base.xy, base.yaw_rad, AHEAD_M), tool[-1], atol=1e-4)
    assert max(o.max_deviation_m for o in run.result.segments) < 0.06


def test_a_hairpin_is_taken_by_backing_the_base_up_the_way_it_came(top_camera):
    # the route doubles back at 150°: the tool's next points lie nearer the base than the tool
    # does. Before, the base only turned to face them (the tool swung round without getting on):
    # the tool stopped 0.3 m from the route's end
    route = [(1.0, 1.0), (2.4, 1.0), (1.95, 1.26)]
    sk = sketch_of(top_camera, route)
    robot = MopAhead((1.0 - AHEAD_M, 1.0, 0.0))
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.status == "completed", [(o.macro, o.status, o.detail) for o in run.result.segments]
    tool = run.result.trajectory[:, :2]
    assert np.hypot(*(tool[-1] - route[-1])) <= 0.05
    assert max(shapely.LineString(route).distance(shapely.Point(p)) for p in tool) < 0.08


def test_a_stroke_that_leaves_a_wall_starts_with_the_tool_as_near_it_as_the_base_fits(top_camera):
    # the route starts 0.3 m from the room's west wall heading east: the base cannot stand 0.6 m
    # behind the start (in the wall), so it starts with the tool further on along the stroke
    route = [(0.3, 1.0), (2.5, 1.0)]
    sk = sketch_of(top_camera, route)
    robot = MopAhead((1.6, 2.0, 0.0), bounds_m=(0.0, 0.0, 5.0, 5.0))
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.status == "completed", [(o.macro, o.status, o.detail) for o in run.result.segments]
    first = run.result.segments[0].start_pose
    assert abs(first[1] - 1.0) < 0.03 and 0.3 < first[0] <= 0.3 + 1.5 * AHEAD_M
    assert np.hypot(*(run.result.trajectory[-1, :2] - route[-1])) <= 0.05


def test_paper_mode_and_a_tool_at_the_pose_point_are_unchanged(top_camera):
    # Algorithm 1's open-loop turn stays a turn in place; a robot without HasToolAhead reports its
    # own poses
    sk = sketch_of(top_camera, PATH)
    plain = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}),
                    KinematicRobot((0.8, 1.0, 0.0)))
    assert plain.result.status == "completed"
    assert np.hypot(*(plain.result.trajectory[-1, :2] - PATH[-1])) <= 0.05
    robot = MopAhead((PATH[0][0], PATH[0][1], 0.0))
    paper = run_job(Job(sk, camera=top_camera, params={"mode": "paper"}), robot)
    # Algorithm 1 moves the base, as the paper's robot (its tool at its centre): the base's poses
    assert np.allclose(paper.result.trajectory[0, :2], PATH[0])
    assert np.hypot(*(paper.result.trajectory[-1, :2] - PATH[-1])) <= 0.05
    assert np.allclose(paper.result.trajectory[-1, :2], robot.pose().xy, atol=1e-4)
    turns = [e for e in paper.result.events if e["type"] == "safety"]
    assert not turns
    yaws = np.unique(np.round(paper.result.trajectory[:, 2], 3))
    assert len(yaws) <= 5  # headings change only by the discrete turns


class TurnsOnlyClearOfWalls(MopAhead):
    """The AIDAL beside a wall: its pose point may go to 0.2 m of the room's walls, but it turns
    only where a 0.5 m disc fits (its stowed sweep), and it says so (free space, body radius)."""

    TURN_M = 0.5

    @property
    def body_radius_m(self):
        return self.TURN_M

    def free_space(self):
        return shapely.box(*self.bounds_m).buffer(-self.TURN_M, join_style="mitre")

    def fits_at(self, pose):
        x0, y0, x1, y1 = self.bounds_m
        return x0 + 0.2 <= pose.x_m <= x1 - 0.2 and y0 + 0.2 <= pose.y_m <= y1 - 0.2

    def rotate(self, dtheta_rad):
        from anyuser.robot import MotionResult

        if not shapely.contains_xy(self.free_space(), self._x, self._y):
            return MotionResult(0.0, dtheta_rad, False, True, "workspace: the turn sweeps a wall")
        return super().rotate(dtheta_rad)


@pytest.mark.parametrize("start_x", [0.7, 0.35], ids=["where-it-can-turn", "where-it-cannot-turn"])
def test_a_start_beside_a_wall_facing_it_is_backed_onto_after_turning_where_it_can(top_camera, start_x):
    # the route leaves the west wall heading east, its base point 0.3 m from the wall where the
    # robot cannot turn; the robot stands between, facing the wall. Before, it drove onto the
    # start facing the wall and every segment was refused; now it turns where it can (0.55 m on)
    # and backs onto the start. Standing where it cannot turn either (0.35 m from the wall), it
    # first backs straight out along its own line to where it can
    route = [(0.9, 1.0), (2.5, 1.0)]
    sk = sketch_of(top_camera, route)
    robot = TurnsOnlyClearOfWalls((start_x, 1.0, math.pi), bounds_m=(0.0, 0.0, 5.0, 5.0))
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.status == "completed", [(o.macro, o.status, o.detail) for o in run.result.segments]
    first = run.result.segments[0].start_pose
    assert abs(first[0] - 0.9) < 0.03 and abs(first[1] - 1.0) < 0.03
    assert np.hypot(*(run.result.trajectory[-1, :2] - route[-1])) <= 0.05
    (det,) = [d for d in run.result.detours if d.status == "approach"]
    assert "backed in" in det.why and det.driven_m > 0.3
    # with detours off (the paper's behaviour) nothing of this is tried
    off = run_job(Job(sketch_of(top_camera, route), camera=top_camera,
                      params={"mode": "closed_loop", "detours": False}),
                  TurnsOnlyClearOfWalls((0.7, 1.0, math.pi), bounds_m=(0.0, 0.0, 5.0, 5.0)))
    assert not any("backed in" in d.why for d in off.result.detours)


class RubsOnAPlant(MopAhead):
    """A plant at ``PLANT`` whose leaves the pad cannot enter (``PLANT_R_M``); a pad within
    ``RUB_R_M`` of it rubs on them, and every turn there is refused (as the AIDAL's translator
    refuses a footprint that would hit a plant's collision shape)."""

    def _near(self, r):
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        return math.dist((self._x + AHEAD_M * c, self._y + AHEAD_M * s), PLANT) < r

    def move_step(self, d_m):
        x, y = self._x, self._y
        res = super().move_step(d_m)
        if not res.refused and self._near(PLANT_R_M):
            self._x, self._y = x, y
            return type(res)(0.0, d_m, False, True, "collision: would hit plant")
        return res

    def rotate(self, dtheta_rad):
        if self._near(RUB_R_M):
            return type(super().rotate(0.0))(0.0, dtheta_rad, False, True, "collision: would hit plant")
        return super().rotate(dtheta_rad)


PLANT, PLANT_R_M, RUB_R_M = (3.05, 2.0), 0.3, 0.4


@pytest.mark.parametrize("back_off_m", [0.15, 0.0])
def test_a_pad_refused_against_a_plant_backs_off_and_mops_the_rest(top_camera, monkeypatch, back_off_m):
    # an area drawn up to a plant: the lane that runs into its leaves is refused there, the pad
    # against them; every turn from there rubs on them. Backing up first, the other lanes are mopped
    monkeypatch.setattr("anyuser_macros_standard.macros.BACK_OFF_M", back_off_m)
    square = np.array([[1.0, 1.2], [3.0, 1.2], [3.0, 2.8], [1.0, 2.8], [1.0, 1.2]])
    robot = RubsOnAPlant((1.0 - AHEAD_M - 0.3, 1.3, 0.0))
    run = run_job(Job(sketch_of(top_camera, square), camera=top_camera, params={"mode": "closed_loop"}),
                  robot)
    (o,) = run.result.segments
    assert o.macro == "cover_area" and "refused" in o.detail
    if back_off_m:
        assert o.covered_fraction >= 0.85, o.detail
    else:  # as before: stuck against the plant, the area's remaining lanes refused
        assert o.covered_fraction < 0.7, o.detail


@pytest.mark.parametrize("robot_cls", [MopAhead, KinematicRobot])
def test_a_pad_carried_ahead_keeps_half_its_width_inside_the_outline(top_camera, robot_cls):
    # a base trailing its pad goes where the drawing does not show: its lanes keep half a pad
    # inside the outline (drawn along furniture, a quarter put the base against it); a tool at
    # the pose point mops to a quarter of its width from the outline
    square = np.array([[1.0, 1.2], [3.0, 1.2], [3.0, 2.8], [1.0, 2.8], [1.0, 1.2]])
    robot = robot_cls((0.2, 1.3, 0.0))
    run = run_job(Job(sketch_of(top_camera, square), camera=top_camera, params={"mode": "closed_loop"}),
                  robot)
    (o,) = run.result.segments
    assert o.status == "completed", o.detail
    w = run.params.tool_width_m
    lanes = run.result.trajectory[o.trajectory_range[0]:o.trajectory_range[1], :2]
    # the far sides (the approach comes in across the near ones): how close the tool came to them
    gaps = (3.0 - lanes[:, 0].max(), 2.8 - lanes[:, 1].max())
    want = 0.5 * w if robot_cls is MopAhead else 0.25 * w
    assert all(want - 0.02 <= g <= want + 0.02 for g in gaps), (gaps, w)


def test_a_robot_put_down_ahead_of_its_start_in_a_corridor_backs_straight_onto_it(top_camera):
    # a corridor too narrow to turn in anywhere; the route leaves the west wall heading east and
    # the robot stands on it facing east, its base 0.5 m past where its tool's start fits (its
    # base 0.2 m from the wall). Before, the start behind it was driven to by a half turn,
    # refused in the corridor, and the stroke's first part was lost
    route = [(0.3, 0.5), (3.0, 0.5)]
    robot = TurnsOnlyClearOfWalls((0.8, 0.5, 0.0), bounds_m=(0.0, 0.0, 5.0, 1.0))
    assert robot.free_space().is_empty
    run = run_job(Job(sketch_of(top_camera, route), camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.status == "completed", [(o.macro, o.status, o.detail) for o in run.result.segments]
    first = run.result.segments[0].start_pose  # the tool where its base first fits: 0.2 m from the wall
    assert abs(first[0] - (0.2 + AHEAD_M)) < 0.1 and abs(first[1] - 0.5) < 0.03
    assert np.hypot(*(run.result.trajectory[-1, :2] - route[-1])) <= 0.05


class SmallTurnsOnlyInACorridor(TurnsOnlyClearOfWalls):
    """In a corridor the pads' sweep of a small turn fits; of a large one it does not; where the
    corridor opens, 1.5 m on, any turn fits."""

    def free_space(self):
        return shapely.box(1.5, -1.0, 6.0, 2.0)

    def rotate(self, dtheta_rad):
        from anyuser.robot import MotionResult

        if abs(dtheta_rad) > 0.3 and not shapely.contains_xy(self.free_space(), self._x, self._y):
            return MotionResult(0.0, dtheta_rad, False, True, "workspace: the turn sweeps a wall")
        return KinematicRobot.rotate(self, dtheta_rad)


@pytest.mark.parametrize("beside_m", [0.01, 0.025])
def test_a_robot_put_down_a_centimetre_beside_its_start_does_not_turn_to_face_it(top_camera, beside_m):
    # seed 73907's corridor tasks: the AIDAL put down on its start but 1 cm to the side; the
    # approach turned to face a point 1 cm away (a quarter turn, refused in the corridor), then
    # started from the next place, further on, the stroke's first part lost (or, where the
    # corridor opens further on, drove there to turn and back in)
    route = [(0.8, 0.5), (3.0, 0.5)]
    robot = SmallTurnsOnlyInACorridor((0.8 - AHEAD_M, 0.5 + beside_m, 0.0), bounds_m=(0.0, 0.0, 5.0, 1.0))
    run = run_job(Job(sketch_of(top_camera, route), camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert run.result.status == "completed", [(o.macro, o.status, o.detail) for o in run.result.segments]
    assert not [e for e in run.result.events if e["type"] == "safety" and e["refused"]]
    assert not run.result.detours, [d.why for d in run.result.detours]
    first = run.result.segments[0].start_pose  # the tool where the stroke starts
    assert abs(first[0] - 0.8) < 0.03 and abs(first[1] - 0.5) < 0.03


class CabinetBehind(MopAhead):
    """Put down with a cabinet right behind it: it cannot back up (the cabinet), nor turn until
    it is 0.25 m further from it (its sweep would rub on it)."""

    def rotate(self, dtheta_rad):
        if self.pose().x_m < 1.25:
            return type(super().rotate(0.0))(0.0, dtheta_rad, False, True, "collision: would hit cabinet")
        return super().rotate(dtheta_rad)


def test_an_area_started_against_a_cabinet_goes_on_where_it_cannot_back_off(top_camera):
    # every leg from where it was put down is refused (each needs a turn); backing off, the
    # cabinet refuses it. Before, every leg of the area was refused and it was barely mopped;
    # now it goes on along its heading (the way ahead clear) to where it turns
    square = np.array([[1.6, 1.2], [3.0, 1.2], [3.0, 2.8], [1.6, 2.8], [1.6, 1.2]])
    cabinet = Box("cabinet", (0.7, 2.0), (0.3, 1.0), clearance_m=0.0, height_m=1.0)
    robot = CabinetBehind((1.12, 2.0, 0.0), [cabinet])
    assert robot.move_step(-0.05).refused
    run = run_job(Job(sketch_of(top_camera, square), camera=top_camera, params={"mode": "closed_loop"}),
                  robot)
    (o,) = run.result.segments
    assert o.covered_fraction >= 0.8, o.detail


class WallBehind(MopAhead):
    """The base may not stand west of x = 0.95 m (a wall behind it)."""

    def fits_at(self, pose):
        return super().fits_at(pose) and pose.x_m >= 0.95


def test_a_path_back_under_a_base_that_cannot_back_onto_it_fails_not_reported_done():
    # put down facing east with its pad past the start of a path that runs west under the base, a
    # wall behind: the point to take is straight ahead and nearer than the pad, and backing up is
    # not allowed. Nothing can move; that was a loop of no-ops the tracker ended as "completed"
    from anyuser.macro import MacroContext, RecordingRobot, track_path
    from anyuser.policy.base import Decision

    robot = RecordingRobot(WallBehind((1.0, 1.0, 0.0)))
    path = np.array([[1.2, 1.0], [0.4, 1.0]])
    ctx = MacroContext(robot, ExecutionParams(mode="closed_loop"), Decision("forward", 1.0))
    out = track_path(ctx, path)
    assert out.status == "failed" and "back up" in out.detail, out
    assert robot.inner.pose().xy == pytest.approx((1.0, 1.0))
    # a path that ends within the band of where the pad already is: done as it stands
    near = track_path(ctx, np.array([[1.5, 1.0], [1.4, 1.0]]))
    assert near.status == "completed" and robot.inner.pose().xy == pytest.approx((1.0, 1.0))
