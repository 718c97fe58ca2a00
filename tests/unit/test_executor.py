from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from anyuser.execution.executor import Executor
from anyuser.params import ExecutionParams
from anyuser.pipeline import plan, run_job
from anyuser.policy import get_policy
from anyuser.robot import MotionResult, Pose2D
from anyuser.sketch import Sketch
from anyuser.testing.kinematic import Box, KinematicRobot
from anyuser.wire import Job
from tests.conftest import densify

PATH = [(0.8, 1.0), (2.6, 1.0), (2.6, 2.4), (1.4, 2.4), (1.4, 3.2)]


def sketch_of(camera, *worlds, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    strokes = []
    for w in worlds:
        px = camera.plane_to_pixel(densify(w, 0.02))
        strokes.append(np.clip(px + rng.normal(0, jitter, px.shape), 0, [camera.width, camera.height]))
    return Sketch(camera.width, camera.height, tuple(strokes))


@pytest.mark.parametrize(("mode", "jitter", "tol_m"), [
    ("paper", 0.0, 0.05), ("closed_loop", 0.5, 0.05), ("paper", 0.5, 0.25)])
def test_path_with_turns_ends_within_tolerance(top_camera, mode, jitter, tol_m):
    # Paper mode holds the heading of the discrete macros, so drawing noise moves its
    # end within the paper's ±25 cm floor band; closed loop corrects to within 5 cm.
    sk = sketch_of(top_camera, PATH, jitter=jitter)
    robot = KinematicRobot((0.8, 1.0, 0.0))
    run = run_job(Job(sk, camera=top_camera, params={"mode": mode}), robot)
    macros = run.plan.macros
    assert macros.count("turn_p90") == 2 and macros.count("turn_n90") == 1
    assert run.result.status == "completed"
    end = run.result.trajectory[-1, :2]
    assert np.hypot(*(end - PATH[-1])) <= tol_m
    assert run.result.adherence_rate == 1.0


def test_closed_loop_corrects_heading_error(top_camera):
    # A path drawn slightly curved: paper mode drives the chords, closed loop the curve.
    xs = np.linspace(0.5, 3.5, 60)
    world = np.column_stack([xs, 2.0 + 0.25 * np.sin((xs - 0.5) / 3.0 * np.pi)])
    sk = sketch_of(top_camera, world)
    dev = {}
    for mode in ("paper", "closed_loop"):
        run = run_job(Job(sk, camera=top_camera, params={"mode": mode}),
                      KinematicRobot((0.5, 2.0, 0.0)))
        dev[mode] = max(o.max_deviation_m for o in run.result.segments)
    assert dev["closed_loop"] <= dev["paper"]
    assert dev["closed_loop"] < 0.05


def test_obstacle_halts_before_d_safety(top_camera):
    wall = Box("cabinet", (2.6, 1.0), (0.4, 1.0), clearance_m=0.0)
    sk = sketch_of(top_camera, [(0.8, 1.0), (3.2, 1.0)])
    robot = KinematicRobot((0.8, 1.0, 0.0), [wall])
    run = run_job(Job(sk, camera=top_camera), robot)
    outcomes = run.result.segments
    first = next(o for o in outcomes if o.obstacle_events)
    front = first.end_pose[0] + robot.radius_m
    gap = wall.footprint().bounds[0] - front
    assert ExecutionParams().d_safety_m - 1e-9 <= gap <= ExecutionParams().look_ahead_m + 1e-9
    assert any(o.obstacle_events for o in outcomes)
    cu = [o for o in outcomes if o.macro == "check_under"]
    assert cu and cu[0].clearance_m == 0.0 and cu[0].traversable is False
    assert not any(e["refused"] for o in outcomes for e in o.safety_events)  # never touched it


def test_check_under_measures_table_and_tool_works_under(top_camera):
    table = Box("table", (2.4, 1.0), (0.8, 0.6), clearance_m=0.45)
    sk = sketch_of(top_camera, [(1.0, 1.0), (2.3, 1.0)])
    robot = KinematicRobot((1.0, 1.0, 0.0), [table])
    run = run_job(Job(sk, camera=top_camera), robot)
    cu = [o for o in run.result.segments if o.macro == "check_under"]
    assert cu[0].clearance_m == pytest.approx(0.45)
    assert cu[0].traversable is False and cu[0].status == "completed"
    assert robot.under_swept, "the tool reached under the table"


@pytest.mark.parametrize("mode", ["closed_loop", "paper"])
def test_check_under_with_nothing_in_view_yet_goes_along_and_measures_there(top_camera, mode):
    # one segment into a table whose front (x 2.0) is beyond what the robot sees straight
    # ahead from the start (0.6 m past its front at 1.25): closed loop goes along the segment,
    # stops short of the table and measures there; paper mode measures where it stands: nothing
    table = Box("table", (2.4, 1.0), (0.8, 0.6), clearance_m=0.45)
    sk = sketch_of(top_camera, [(1.0, 1.0), (2.3, 1.0)])
    robot = KinematicRobot((1.0, 1.0, 0.0), [table], sensor_range_m=0.6)
    assert robot.clearance_under() is None
    run = run_job(Job(sk, camera=top_camera, params={"mode": mode, "detours": False, "l_max_m": 2.0},
                      overrides={0: "check_under"}), robot)
    (o,) = run.result.segments
    assert o.macro == "check_under"
    if mode == "paper":
        assert o.status == "blocked" and o.clearance_m is None
        assert o.end_pose[0] == pytest.approx(1.0)
        return
    assert o.status == "completed" and o.clearance_m == pytest.approx(0.45) and o.traversable is False
    gap = table.footprint().bounds[0] - (o.end_pose[0] + robot.radius_m)
    assert ExecutionParams().d_safety_m - 1e-9 <= gap <= ExecutionParams().look_ahead_m and robot.under_swept


def test_high_table_is_driven_under(top_camera):
    table = Box("high_table", (2.0, 1.0), (0.6, 0.6), clearance_m=1.3)
    sk = sketch_of(top_camera, [(1.0, 1.0), (3.0, 1.0)])
    robot = KinematicRobot((1.0, 1.0, 0.0), [table])
    run = run_job(Job(sk, camera=top_camera), robot)
    assert run.result.status == "completed"
    assert robot.pose().x_m == pytest.approx(3.0, abs=0.01)


def test_perception_off_drives_into_refusal_not_through(top_camera):
    wall = Box("wall", (2.0, 1.0), (0.2, 2.0))
    sk = sketch_of(top_camera, [(1.0, 1.0), (3.0, 1.0)])
    robot = KinematicRobot((1.0, 1.0, 0.0), [wall])
    run = run_job(Job(sk, camera=top_camera, params={"perception": False, "detours": False}), robot)
    assert any(o.status == "refused" for o in run.result.segments)
    assert robot.pose().x_m < 2.0 - 0.1 - robot.radius_m + 0.11
    # with detours, the refusal is driven around (the wall is in the scene the robot knows)
    robot = KinematicRobot((1.0, 1.0, 0.0), [wall])
    run = run_job(Job(sk, camera=top_camera, params={"perception": False}), robot)
    (d,) = run.result.detours
    assert d.status == "driven" and d.why.startswith("refused")
    assert np.hypot(*(run.result.trajectory[-1, :2] - (3.0, 1.0))) < 0.05
    assert not shapely.LineString(run.result.trajectory[:, :2]).intersects(wall.footprint())


def test_area_is_covered(top_camera):
    sq = [(1.5, 1.5), (2.6, 1.5), (2.6, 2.5), (1.5, 2.5), (1.5, 1.5)]
    sk = sketch_of(top_camera, sq)
    run = run_job(Job(sk, camera=top_camera), KinematicRobot((1.0, 1.0, 0.0)))
    (o,) = run.result.segments
    assert o.macro == "cover_area" and o.covered_fraction >= 0.95 and o.adherent


def test_keepouts_are_never_entered(top_camera):
    sq = [(1.0, 1.0), (3.0, 1.0), (3.0, 3.0), (1.0, 3.0), (1.0, 1.0)]
    rug = shapely.box(1.7, 1.7, 2.3, 2.3)
    sk = sketch_of(top_camera, sq)
    p = plan(sk, grounding=top_camera)
    from anyuser.plugins import get_catalog

    robot = KinematicRobot((0.8, 0.8, 0.0))
    res = Executor(robot, get_policy("rules"), get_catalog(), keepouts=[rug]).run(p.segmentation)
    path = shapely.LineString(res.trajectory[:, :2])
    assert not path.intersects(rug.buffer(-1e-3))


def test_user_override_and_cancel(top_camera):
    sk = sketch_of(top_camera, [(1.0, 1.0), (3.0, 1.0)])
    run = run_job(Job(sk, camera=top_camera, overrides={0: "turn_p90"}), KinematicRobot((1.0, 1.0, 0)))
    assert run.result.segments[0].macro == "turn_p90" and run.result.segments[0].rule == "user"
    calls = {"n": 0}

    def stop_after_5():
        calls["n"] += 1
        return calls["n"] > 5

    robot = KinematicRobot((1.0, 1.0, 0.0))
    run = run_job(Job(sk, camera=top_camera), robot, should_stop=stop_after_5)
    assert run.result.status == "cancelled"
    assert robot.halts >= 1
    assert robot.pose().x_m < 1.5


def test_velocity_caps_and_workspace(top_camera):
    robot = KinematicRobot((1.0, 1.0, 0.0), bounds_m=(0.5, 0.5, 2.0, 3.0), max_step_m=0.04)
    sk = sketch_of(top_camera, [(1.0, 1.0), (3.0, 1.0)])
    run = run_job(Job(sk, camera=top_camera), robot)
    assert robot.pose().x_m <= 2.0
    assert any(o.status == "refused" for o in run.result.segments)
    events = [e for o in run.result.segments for e in o.safety_events]
    assert any(e["clamped"] for e in events)  # d_step 0.05 > max_step 0.04: clamped, reported
    assert any(e["refused"] and "workspace" in e["reason"] for e in events)
    traj = run.result.trajectory
    dist = np.hypot(*np.diff(traj[:, :2], axis=0).T).sum()
    assert robot.elapsed_s >= dist / robot.v_max_mps - 1e-9


def test_unground_segmentation_is_refused():
    sk = Sketch.from_points(640, 480, [densify([(10, 10), (200, 10)])])
    from anyuser.errors import AnyuserError

    robot = KinematicRobot()
    with pytest.raises(AnyuserError) as e:
        run_job(Job(sk), robot)
    assert e.value.code == "not_grounded" and e.value.field == "camera"
    # refused before anything ran: the robot was neither moved nor turned
    assert robot.pose() == Pose2D(0.0, 0.0, 0.0) and robot.elapsed_s == 0.0


class DriftingRobot(KinematicRobot):
    """A kinematic robot whose wheels slip: every metre driven also slides it ``drift``
    metres to its left, whatever the heading (paper mode does not correct it)."""

    def __init__(self, *args, drift: float, **kw):
        super().__init__(*args, **kw)
        self.drift = drift

    def move_step(self, d_m: float) -> MotionResult:
        r = super().move_step(d_m)
        if not r.refused:
            self._x -= self.drift * abs(r.done) * math.sin(self._yaw)
            self._y += self.drift * abs(r.done) * math.cos(self._yaw)
        return r


@pytest.mark.parametrize(("band_m", "adherent"), [(0.25, True), (0.05, False)])
def test_adherence_scores_the_path_actually_driven(top_camera, band_m, adherent):
    # A 0.4 m line driven in paper mode by a robot sliding 0.25 m sideways per metre: it
    # ends 0.10 m to the left of the line's end. That is inside the paper's ±25 cm band,
    # and outside a ±5 cm one. Ending outside the band is not a success either: the macro ran
    # to its end, but the segment's end was not reached (docs/metrics.md).
    start, end = (1.0, 2.0), (1.4, 2.0)
    sk = sketch_of(top_camera, [start, end])
    robot = DriftingRobot((*start, 0.0), drift=0.25)
    run = run_job(Job(sk, camera=top_camera, params={"mode": "paper", "adherence_band_m": band_m}), robot)
    (o,) = run.result.segments
    assert o.macro == "forward" and o.status == "completed" and o.success is adherent
    assert robot.pose().y_m == pytest.approx(2.10, abs=1e-3)  # the drift really happened
    assert o.max_deviation_m == pytest.approx(0.10, abs=2e-3)
    assert o.end_error_m == pytest.approx(0.10, abs=2e-3)
    assert o.adherent is adherent
    assert run.result.adherence_rate == (1.0 if adherent else 0.0)
    assert run.result.status == ("completed" if adherent else "partial")


def test_adherent_straight_run_has_no_deviation(top_camera):
    sk = sketch_of(top_camera, [(1.0, 2.0), (1.4, 2.0)])
    run = run_job(Job(sk, camera=top_camera, params={"adherence_band_m": 0.01}),
                  KinematicRobot((1.0, 2.0, 0.0)))
    (o,) = run.result.segments
    assert o.adherent is True and o.max_deviation_m <= 1e-6 and o.end_error_m <= 1e-6


def test_one_failed_segment_makes_the_run_partial(top_camera):
    # Three one-segment strokes; the middle one runs past the workspace's east edge
    # (x = 2.0), so the translator refuses it there. The first and the last are driven.
    strokes = [[(1.0, 1.0), (1.4, 1.0)], [(1.7, 1.0), (2.1, 1.0)], [(1.0, 2.0), (1.4, 2.0)]]
    sk = sketch_of(top_camera, *strokes)
    robot = KinematicRobot((1.0, 1.0, 0.0), bounds_m=(0.5, 0.5, 2.0, 3.0))
    run = run_job(Job(sk, camera=top_camera), robot)
    res = run.result
    assert [o.index for o in res.segments] == [0, 1, 2]
    assert res.status == "partial"
    assert [o.success for o in res.segments] == [True, False, True]
    bad = res.segments[1]
    assert bad.status == "refused" and "workspace" in bad.detail
    assert 2.0 - 0.1 <= bad.end_pose[0] <= 2.0  # driven up to the edge, never past it
    assert res.success_rate == pytest.approx(2 / 3)
    assert robot.pose().xy == pytest.approx((1.4, 2.0), abs=0.01)  # the last stroke was driven


def test_a_wall_in_front_at_a_corner_is_not_on_the_next_segments_way(top_camera):
    # The route runs east to a corner where the robot's front is 0.32 m from a solid cabinet
    # (inside the 0.35 m look-ahead, outside the 0.30 m safety distance), then turns north: at
    # the corner the robot faces the cabinet, but the segment it is about to run leaves it.
    cabinet = Box("cabinet", (2.85, 1.0), (0.3, 0.8), height_m=0.9)
    path = [(0.8, 1.0), (2.13, 1.0), (2.13, 2.6)]
    sk = sketch_of(top_camera, path)
    run = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}),
                  KinematicRobot((0.8, 1.0, 0.0), [cabinet]))
    assert "check_under" not in [o.macro for o in run.result.segments]
    assert run.result.status == "completed"
    assert np.hypot(*(run.result.trajectory[-1, :2] - path[-1])) < 0.1


@pytest.mark.parametrize("past_m", [0.004, -0.03])
def test_a_goal_just_behind_or_ahead_is_reached_along_the_heading_not_by_a_half_turn(past_m):
    # a real base overshoots a stroke's start by millimetres: turning to face it would be a
    # half turn (the AIDAL's pads sweep 0.7 m doing it); the step back is along the heading
    from anyuser.macro import MacroContext, RecordingRobot, drive_to
    from anyuser.policy.base import Decision

    robot = RecordingRobot(KinematicRobot((1.0 + past_m, 1.0, 0.0)))
    out = drive_to(MacroContext(robot, ExecutionParams(), Decision("approach", 1.0)), (1.0, 1.0),
                   heading_rad=0.0)
    assert out.status == "completed"
    yaws = np.array(robot.trajectory)[:, 2]
    assert np.abs(yaws).max() < 1e-6  # never turned
    assert abs(robot.inner.pose().x_m - 1.0) <= 1e-3


def test_the_drawn_piece_under_a_table_is_still_decided_and_an_interaction_runs_from_where_it_is(top_camera):
    # the stroke turns under a table the base cannot pass: the first segment meets it, measures it
    # and works the tool under it; the piece under it is decided too (Algorithm 1 decides every
    # segment): a motion cannot get there (not driven, the decision said), an interaction runs
    # from here, measuring again without sending the tool under a second time
    table = Box("table", (2.4, 1.0), (0.8, 0.8), clearance_m=0.45)
    sk = sketch_of(top_camera, [(1.0, 1.0), (2.5, 1.0), (2.5, 1.3)])

    def run(overrides):
        robot = KinematicRobot((1.0, 1.0, 0.0), [table])
        r = run_job(Job(sk, camera=top_camera, params={"mode": "closed_loop"}, overrides=overrides), robot)
        return robot, r.result.segments

    robot, segs = run({})
    first = next(o for o in segs if o.macro == "check_under")
    assert first.traversable is False and first.status == "completed"
    rest = segs[first.index + 1:]
    assert rest and all(o.status == "unreachable" and "decided)" in o.detail for o in rest)
    sweeps = len(robot.under_swept)
    robot, segs = run({o.index: "check_under" for o in rest})
    again = [o for o in segs if o.index > first.index]
    assert again and all(o.macro == "check_under" and o.status == "completed" for o in again)
    assert all(o.clearance_m == pytest.approx(0.45) and "from here already" in o.detail for o in again)
    assert len(robot.under_swept) == sweeps  # the tool went under once


class SeesALegAfterWorkingUnder(KinematicRobot):
    """A robot whose cameras, once its tool has worked under something, see a leg of it ahead
    (the AIDAL turned to reach under a table: 0.03 m), not its underside."""

    def clearance_under(self, region=None):
        return 0.03 if self.under_swept and region is None else super().clearance_under(region)


def test_the_next_piece_under_the_same_table_reports_the_clearance_measured_before_the_tool_went(top_camera):
    # seen on seed 63841's "look under the table" (63841192013-0): the second check_under, from
    # where the tool had worked under the table, measured again and reported a leg's 0.03 m
    # for a table top measured 0.72 m before (scored clearance_wrong)
    table = Box("table", (2.4, 1.0), (0.8, 0.8), clearance_m=0.45)
    sk = sketch_of(top_camera, [(1.0, 1.0), (2.5, 1.0), (2.5, 1.3)])
    robot = SeesALegAfterWorkingUnder((1.0, 1.0, 0.0), [table])
    loop = {"mode": "closed_loop"}
    plain = run_job(Job(sk, camera=top_camera, params=loop), KinematicRobot((1.0, 1.0, 0.0), [table]))
    first = next(o for o in plain.result.segments if o.macro == "check_under")
    rest = {o.index: "check_under" for o in plain.result.segments[first.index + 1:]}
    segs = run_job(Job(sk, camera=top_camera, params=loop, overrides=rest), robot).result.segments
    again = [o for o in segs if o.index > first.index]
    assert again and all(o.macro == "check_under" and o.status == "completed" for o in again)
    assert all(o.clearance_m == pytest.approx(0.45) and o.traversable is False for o in again), \
        [(o.clearance_m, o.detail) for o in again]
    assert len(robot.under_swept) == 1  # the tool went under once


class SeesNothingAfterWorkingUnder(KinematicRobot):
    """A robot whose cameras see nothing ahead once its tool has worked under something."""

    def clearance_under(self, region=None):
        return None if self.under_swept and region is None else super().clearance_under(region)


def test_the_next_piece_from_there_runs_its_macro_when_a_fresh_look_finds_nothing_in_the_way(top_camera):
    # the first clearance is reused only while something is still in the way: a look that finds
    # nothing (or room to pass) runs the macro, as anywhere else
    table = Box("table", (2.4, 1.0), (0.8, 0.8), clearance_m=0.45)
    sk = sketch_of(top_camera, [(1.0, 1.0), (2.5, 1.0), (2.5, 1.3)])
    loop = {"mode": "closed_loop"}
    plain = run_job(Job(sk, camera=top_camera, params=loop), KinematicRobot((1.0, 1.0, 0.0), [table]))
    first = next(o for o in plain.result.segments if o.macro == "check_under")
    rest = {o.index: "check_under" for o in plain.result.segments[first.index + 1:]}
    robot = SeesNothingAfterWorkingUnder((1.0, 1.0, 0.0), [table])
    segs = run_job(Job(sk, camera=top_camera, params=loop, overrides=rest), robot).result.segments
    again = [o for o in segs if o.index > first.index]
    assert again and not any("from here already" in o.detail for o in again), [o.detail for o in again]


def test_a_goal_close_beside_the_robot_is_still_reached_by_turning_to_it():
    # the next coverage lane, 4 cm to the side: not "on the line", so turned to and driven
    from anyuser.macro import MacroContext, RecordingRobot, drive_to
    from anyuser.policy.base import Decision

    robot = RecordingRobot(KinematicRobot((1.0, 1.0, 0.0)))
    out = drive_to(MacroContext(robot, ExecutionParams(), Decision("cover", 1.0)), (1.0, 1.04))
    assert out.status == "completed"
    assert math.dist(robot.inner.pose().xy, (1.0, 1.04)) <= 1e-3


def test_the_short_step_to_a_goal_just_ahead_still_looks_for_obstacles():
    # the step along the heading to a goal a few cm ahead is a motion like any other: an unseen box
    # within d_safety stops it (the robot once crept into unseen obstacles this way)
    from anyuser.macro import MacroContext, RecordingRobot, drive_to
    from anyuser.policy.base import Decision

    box = Box("unseen", (1.43, 1.0), (0.3, 0.3), known=False)  # 3 cm before the robot's front
    robot = RecordingRobot(KinematicRobot((1.0, 1.0, 0.0), [box]))
    out = drive_to(MacroContext(robot, ExecutionParams(), Decision("approach", 1.0)), (1.04, 1.0))
    assert out.status == "blocked"
    assert robot.inner.pose().x_m == pytest.approx(1.0)


def test_a_goal_farther_behind_than_an_overshoot_is_turned_to_and_looked_at():
    # nothing senses behind a base: 4.7 cm back toward an unseen box is turned to (and the box seen),
    # never stepped into blind (the robot's own guard refused that step: a run into the box)
    from anyuser.macro import MacroContext, RecordingRobot, drive_to
    from anyuser.policy.base import Decision

    box = Box("unseen", (0.585, 1.0), (0.27, 0.3), known=False)  # 3 cm behind the robot's back
    robot = RecordingRobot(KinematicRobot((1.0, 1.0, 0.0), [box]))
    out = drive_to(MacroContext(robot, ExecutionParams(), Decision("approach", 1.0)), (0.953, 1.0))
    assert out.status == "blocked"
    assert not [e for e in robot.events if e["type"] == "safety" and e.get("refused")]
