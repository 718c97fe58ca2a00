"""One AIDAL on two work planes in SAPIEN: a floor job to a kitchen table, the head camera's photo
grounded on the measured top, a sweeping arrow on it (the robot parks by itself and wipes with
the right arm while the left yields), then back to the floor."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from anyuser_robot_realman_aidal import DEFAULT_PARAMS, TABLE_PARAMS

from anyuser.demo import draw_on_camera
from anyuser.errors import WorkPlaneError
from anyuser.params import ExecutionParams
from anyuser.pipeline import decode_image, run_job
from anyuser.pipeline import plan as plan_sketch
from anyuser.wire import Job

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def kitchen():
    """Kitchen 0: table_1 (x 1.99–2.83, y 2.29–3.40, top 0.74 m) with two objects on it; the base
    south of it, facing it."""
    from anyuser_robot_realman_aidal.robot import AidalRobot

    from anyuser.sim.world import SimWorld

    return AidalRobot(SimWorld(timestep_s=1 / 240), category="kitchen", seed=0, table_clutter=2,
                      start=(2.3, 1.0, math.pi / 2))


def _line(cam, a, b):
    return draw_on_camera({"seed": 3, "jitter_px": 0.5, "strokes": [{"points": [list(a), list(b)]}]}, cam)


def _arrow(cam, tail, tip):
    u = (np.asarray(tip) - tail) / np.linalg.norm(np.asarray(tip) - tail)
    n = np.array([-u[1], u[0]])
    barbs = [tip - 0.06 * u + 0.04 * n, tip, tip - 0.06 * u - 0.04 * n]
    return draw_on_camera({"seed": 4, "jitter_px": 0.5, "strokes": [
        {"points": [list(tail), list(tip)]}, {"points": [list(map(float, p)) for p in barbs]}]}, cam)


def test_floor_job_to_the_table_then_a_sweeping_arrow_on_the_head_photo_then_back(kitchen):
    r = kitchen
    table = next(f for f in r.scene.furniture if f.name == "table_1")
    # 1. a floor job on the room camera's photo, toward the table
    cam = r.camera_model()
    run = run_job(Job(_line(cam, (2.3, 1.05), (2.3, 1.30)), camera=cam), r, robot_defaults=DEFAULT_PARAMS)
    assert run.result.status == "completed"
    planes = {w.name: w for w in r.work_planes()}
    assert set(planes) == {"floor", "table"} and planes["floor"].active and not planes["table"].active
    assert planes["table"].z_m == pytest.approx(table.height_m, abs=0.005)  # measured by the head camera
    assert planes["table"].cameras == ("head",) and "arrow_sweeps" not in planes["table"].params  # R7
    # 2. the head camera, tilted down at the table, grounded on its top (the lift rises for it)
    png, head, depth = r.photo("head", may_move=True)
    assert png[:4] == b"\x89PNG" and head.plane_z_m == planes["table"].z_m and depth.shape == (480, 640)
    ws = r.table_workspace()
    c = np.asarray(ws.representative_point().coords[0])
    x, y, yaw = r.base_pose()
    along = np.array([math.sin(yaw), -math.cos(yaw)])  # along the edge, to the robot's right
    tail, tip = c - 0.12 * along, c + 0.12 * along
    assert ws.covers(shapely.LineString([tail, tip]))
    # the shipped network reads that arrow on that photo as a sweep too: from its training data
    learned = plan_sketch(_arrow(head, tail, tip), grounding=head, policy="learned", image=decode_image(png),
                   params=ExecutionParams(**TABLE_PARAMS))
    (band,) = learned.segmentation.segments
    assert band.is_area and band.sweep_deg is not None and learned.decisions[0].rule == "learned"
    # 3. the arrow on that photo: the robot parks by itself, then wipes the band along the arrow
    run = run_job(Job(_arrow(head, tail, tip), camera=head), r, robot_defaults=DEFAULT_PARAMS)
    assert run.params.arrow_sweeps is None and run.params.tool_width_m == pytest.approx(0.15)
    assert [d.rule for d in run.plan.decisions] == ["R7"]  # the rules policy's sweep, on the table
    plan = r.planes.plan
    bx, by, byaw = r.base_pose()
    assert math.hypot(bx - plan.pose[0], by - plan.pose[1]) <= 0.02
    assert abs(math.degrees(math.remainder(byaw - plan.pose[2], math.tau))) <= 1.0
    (o,) = run.result.segments
    assert (o.macro, o.status) == ("cover_area", "completed"), o.detail
    assert o.covered_fraction >= 0.95
    a, b = o.trajectory_range
    tool = run.result.trajectory[a:b, :2]
    # the wipe begins where the tool first stands at the band's tail end (what comes before is
    # the way there from where the parked arm held it: any direction)
    s_along = tool @ along
    tool = tool[int(np.argmax(s_along <= s_along.min() + 0.01)):]
    assert np.ptp(tool @ along) >= 0.15  # what is left is the wipe: most of the band's 0.24 m
    legs = np.diff(tool, axis=0)
    moved = np.hypot(*legs.T) > 1e-4
    assert np.hypot(*legs[moved].T).sum() >= 0.3  # two lanes, and the step between them
    arrow_deg = math.degrees(math.atan2(along[1], along[0]))
    off = np.abs((np.degrees(np.arctan2(legs[moved, 1], legs[moved, 0])) - arrow_deg + 90) % 180 - 90)
    lanes = off <= 5.0
    assert np.hypot(*legs[moved][lanes].T).sum() >= 0.75 * np.hypot(*legs[moved].T).sum()  # 82 %
    m = run.robot_metrics
    assert m["min_arm_clearance_m"] >= 0.10 and m["min_clutter_clearance_m"] >= 0.10
    assert m["max_tracking_error_m"] <= 0.02
    assert r.planes.work.contacts == [] and r.contacts == []
    assert {w.name: w.active for w in r.work_planes()} == {"floor": False, "table": True}
    # 4. a floor job after it: the robot leaves the table first, pads back on the floor
    r.enter_plane("floor")
    assert {w.name: w.active for w in r.work_planes()}["floor"]
    assert all(abs(p[2] - 0.003) < 0.01 for p in r.mop_heads_world().values())
    x, y, yaw = r.base_pose()
    h = np.array([math.cos(yaw), math.sin(yaw)])
    cam = r.camera_model()
    run = run_job(Job(_line(cam, np.array([x, y]) - 0.05 * h, np.array([x, y]) - 0.25 * h), camera=cam), r,
                  robot_defaults=DEFAULT_PARAMS)
    assert run.result.segments and r.contacts == []


def test_a_table_job_with_no_table_in_front_is_refused_with_the_reason(kitchen):
    r = kitchen
    r.reset((1.0, 1.2, math.pi))  # facing the west wall
    assert [w.name for w in r.work_planes()] == ["floor"]
    cam = r.camera_model()
    table_cam = dataclasses.replace(cam, plane_z_m=0.74)
    with pytest.raises(WorkPlaneError) as e:
        run_job(Job(_line(table_cam, (2.3, 2.5), (2.5, 2.5)), camera=table_cam), r,
                robot_defaults=DEFAULT_PARAMS)
    assert e.value.code == "plane_unreachable" and e.value.field == "camera.plane_z_m"
    assert "floor (z = 0.000 m)" in e.value.message
    with pytest.raises(WorkPlaneError, match="no table within"):
        r.enter_plane("table")
    # in front of the table, but the sketch is at table height elsewhere (another table's photo)
    r.reset((2.3, 1.3, math.pi / 2))
    with pytest.raises(WorkPlaneError, match="not on table_1 in front of the robot"):
        run_job(Job(_line(table_cam, (3.4, 3.0), (3.6, 3.0)), camera=table_cam), r,
                robot_defaults=DEFAULT_PARAMS)
    assert r.planes.work is None and r.planes.carrying is None  # nothing moved


def test_a_halt_while_parking_stops_the_robot_and_the_job_ends_cancelled(kitchen):
    r = kitchen
    r.reset((2.3, 1.3, math.pi / 2))
    _, head, _ = r.photo("head", may_move=True)
    ticks = {"n": 0}

    def halt_after_a_while() -> bool:  # the worker's e-stop flag, set half a second in
        ticks["n"] += 1
        return ticks["n"] > 30

    r.halt_requested = halt_after_a_while
    try:
        ws = r.table_workspace()
        c, dx = np.asarray(ws.representative_point().coords[0]), np.array([0.1, 0.0])
        run = run_job(Job(_arrow(head, c - dx, c + dx), camera=head), r,
                      robot_defaults=DEFAULT_PARAMS, should_stop=r.halt_requested)
    finally:
        r.halt_requested = lambda: False
    assert run.result.status == "cancelled" and r.planes.work is None  # stopped on the way
    assert r.max_v_cmd <= 0.30 + 1e-9 and r.contacts == []


def test_arms_raised_for_a_photo_come_down_before_a_floor_job(kitchen):
    r = kitchen
    r.reset((2.3, 1.3, math.pi / 2))
    r.photo("head", may_move=True)
    assert r.planes.carrying is not None and r.planes.work is None
    assert not {w.name: w.active for w in r.work_planes()}["floor"]  # a floor job moves first
    y0 = r.base_pose()[1]
    r.enter_plane("floor")
    assert r.planes.carrying is None and {w.name: w.active for w in r.work_planes()}["floor"]
    assert all(abs(p[2] - 0.003) < 0.01 for p in r.mop_heads_world().values())
    assert r.base_pose()[1] <= y0 + 1e-3 and r.contacts == []  # backed off (or stayed), no contact
