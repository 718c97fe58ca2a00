from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from anyuser.executor import Executor
from anyuser.params import ExecutionParams
from anyuser.pipeline import plan, run_job
from anyuser.policy import get_policy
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
    run = run_job(Job(sk, camera=top_camera, params={"perception": False}), robot)
    assert any(o.status == "refused" for o in run.result.segments)
    assert robot.pose().x_m < 2.0 - 0.1 - robot.radius_m + 0.11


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
    p = plan(sk, camera=top_camera)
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

    with pytest.raises(AnyuserError) as e:
        run_job(Job(sk), KinematicRobot())
    assert e.value.code == "not_grounded"
    assert math.isfinite(0.0)
