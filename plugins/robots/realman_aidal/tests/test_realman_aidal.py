from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from anyuser_robot_realman_aidal.robot import FRONT_X_M
from anyuser_robot_realman_aidal.urdf_gen import LIFT_TRAVEL_M, RM65B, URDF_PATH
from anyuser_robot_realman_aidal.wholebody import MOP_X_M, MOP_Y_M, MOP_Z_M

pytestmark = pytest.mark.sim
FACTS = Path(__file__).resolve().parent / "data" / "realman_rm65b_joints.json"


def _placo():
    import placo

    r = placo.RobotWrapper(str(URDF_PATH), placo.Flags.ignore_collisions)
    r.update_kinematics()
    return r


def test_rm65b_flange_at_zero_pose_and_lift_travel():
    r = _placo()
    for side in ("l", "r"):
        T = np.linalg.inv(r.get_T_world_frame(f"{side}_link_0")) @ r.get_T_world_frame(f"{side}_flange")
        # the facts give rpy as 1.5708 (not exactly π/2): a few µm off the axis
        assert T[:3, 3] == pytest.approx([0, 0, 0.8505], abs=1e-5)  # straight up in the arm frame
    z0 = r.get_T_world_frame("lift_platform")[2, 3]
    r.set_joint("lift", LIFT_TRAVEL_M)
    r.update_kinematics()
    assert r.get_T_world_frame("lift_platform")[2, 3] - z0 == pytest.approx(0.80)
    # arms 0.20 m apart laterally, tilted 45° outward
    axis_l = r.get_T_world_frame("l_link_0")[:3, 2]
    assert math.degrees(math.acos(axis_l @ [0, 0, 1])) == pytest.approx(45, abs=0.1) and axis_l[1] > 0


def test_rm65b_joints_equal_the_public_facts():
    facts = {j["name"]: j for j in json.loads(FACTS.read_text())}
    for name, xyz, rpy, lim, vel in RM65B:
        f = facts[name]
        assert list(xyz) == pytest.approx(f["origin_xyz"])
        assert list(rpy) == pytest.approx(f["origin_rpy"], abs=1e-4)
        assert (lim, vel) == (f["upper_deg"], f["velocity_deg_s"])


def test_forward_and_turn_land_within_1_cm_and_1_degree(aidal):
    aidal.reset((0.6, 1.8, 0.0))
    for _ in range(20):
        assert not aidal.move_step(0.05).refused
    p = aidal.pose()
    assert math.hypot(p.x_m - 1.6, p.y_m - 1.8) <= 0.01
    aidal.rotate(math.pi / 2)
    aidal.rotate(-math.pi / 4)
    p = aidal.pose()
    assert abs(math.degrees(math.remainder(p.yaw_rad - math.pi / 4, math.tau))) <= 1.0
    assert math.hypot(p.x_m - 1.6, p.y_m - 1.8) <= 0.01
    assert aidal.max_v_cmd <= 0.30 + 1e-9 and aidal.max_w_cmd <= 0.8 + 1e-9


def test_velocity_commands_cover_v_times_the_time_asked_for(aidal):
    # (anyuser sim-ros2 drives the base at 50 Hz; its physics ticks at 60 Hz: a tick rounding
    # per call drove it at 83 % of the command)
    aidal.reset((0.6, 1.8, 0.0))
    for _ in range(100):
        assert aidal.drive(0.2, 0.0, 0.02) is None
    p = aidal.pose()
    assert abs(p.x_m - (0.6 + 0.2 * 2.0)) <= 0.2 / 60 + 0.005 and abs(p.y_m - 1.8) < 0.005
    assert aidal.drive(1.0, 5.0, 0.02) is None and aidal.max_v_cmd <= 0.30 + 1e-9  # clamped to the caps
    assert aidal.max_w_cmd <= 0.8 + 1e-9


def _approach_table(aidal, d_safety=0.30, d_step=0.05, from_south=False):
    table = next(f for f in aidal.scene.furniture if f.kind == "table")
    tx, ty = table.center_xy
    # from the west along its long axis, or from the south (where neither pad meets a leg)
    aidal.reset((tx, ty - 2.0, math.pi / 2) if from_south else (tx - 2.0, ty, 0.0))
    for _ in range(100):
        if aidal.obstacle_ahead(d_safety + d_step):
            break
        assert not aidal.move_step(d_step).refused
    return table


def test_obstacle_stops_the_base_before_d_safety(aidal):
    table = _approach_table(aidal)
    # the rendered depth cameras measure from the pads' leading edge
    gap = aidal.range_ahead()
    assert 0.30 <= gap <= 0.35 + 0.01
    true_gap = table.footprint.exterior.distance(shapely.Point(aidal.pose().xy)) - FRONT_X_M
    assert gap == pytest.approx(true_gap, abs=0.03)
    # ...and what stopped it has the table's free height under it, within 3 cm.
    assert aidal.clearance_under() == pytest.approx(table.clearance_m, abs=0.03)
    assert aidal.contacts == []
    # the head camera's P_t: colour and depth, the table ~1 m ahead in view
    rgb, depth = aidal.sensors.head_rgbd()
    assert rgb.shape == (100, 160, 3) and depth.shape == (100, 160)
    assert 0.3 < float(np.median(depth[depth > 0])) < 4.0


def test_the_free_height_along_a_path_is_measured_where_the_path_meets_the_table(aidal):
    # a base trailing its mop through a bend faces away from what its way meets: measured
    # along the way, in the frame of the pose where the footprint meets the table
    table = _approach_table(aidal, from_south=True)
    p = aidal.pose()
    aidal.reset((p.x_m, p.y_m, p.yaw_rad - math.radians(30)))
    way = shapely.LineString([p.xy, (p.x_m, p.y_m + 1.0)])
    assert aidal.clearance_under(way) == pytest.approx(table.clearance_m, abs=0.03)
    # nothing on a way that stays clear
    assert aidal.clearance_under(shapely.LineString([p.xy, (p.x_m, p.y_m - 0.5)])) is None


def test_a_reused_render_answers_as_a_fresh_one_would(aidal):
    # straight at the table: each check from the last render agrees with a fresh render
    table = next(f for f in aidal.scene.furniture if f.kind == "table")
    tx, ty = table.center_xy
    aidal.reset((tx - 2.0, ty, 0.0))
    renders, reused, gaps = aidal.sensors.renders, aidal.sensors.reused, []
    for _ in range(14):
        gap = aidal.range_ahead()
        aidal.sensors.forget()
        gaps.append((gap, aidal.range_ahead()))
        aidal.range_ahead()  # from the render just taken
        assert not aidal.move_step(0.05).refused
    assert any(g is not None for g, _ in gaps)
    for cached, fresh in gaps:
        assert (cached is None) == (fresh is None)
        assert cached is None or cached == pytest.approx(fresh, abs=0.01)
    # the straight drive reused most of its renders (each fresh one is three pictures)
    assert aidal.sensors.reused - reused >= 14
    assert aidal.sensors.renders - renders == 3 * 14 + 3
    # a turn is a new view
    before = aidal.sensors.renders
    aidal.rotate(math.radians(20))
    aidal.range_ahead()
    assert aidal.sensors.renders == before + 3


def test_what_appears_after_a_render_is_seen_at_the_next_check(aidal):
    aidal.reset((1.0, 1.0, 0.0))
    assert aidal.range_ahead() is None or aidal.range_ahead() > 0.5
    box = aidal.world.add_box("late", (1.0 + FRONT_X_M + 0.25, 1.0, 0.15), (0.05, 0.3, 0.15),
                              (0.9, 0.1, 0.1))
    try:
        assert aidal.range_ahead() == pytest.approx(0.20, abs=0.03)
    finally:
        aidal.world.scene.remove_actor(box)
    # taken away through SAPIEN itself (not the world): the count of entities says so
    assert aidal.range_ahead() is None or aidal.range_ahead() > 0.5


def test_mop_heads_stay_on_the_floor_while_the_base_drives(aidal):
    aidal.reset((1.0, 1.8, 0.0))
    aidal.mop_height_err_m = 0.0
    for _ in range(10):
        aidal.move_step(0.05)
    aidal.rotate(math.radians(90))
    aidal.rotate(math.radians(-45))
    heads = aidal.mop_heads_world()
    assert all(h[2] == pytest.approx(MOP_Z_M, abs=0.005) for h in heads.values())
    assert aidal.mop_height_err_m <= 0.005
    # side by side, 0.23 m apart, ahead of the base along its heading
    p = aidal.pose()
    mid = (heads["l"][:2] + heads["r"][:2]) / 2
    assert np.linalg.norm(heads["l"][:2] - heads["r"][:2]) == pytest.approx(2 * MOP_Y_M, abs=0.005)
    ahead = [p.x_m + MOP_X_M * math.cos(p.yaw_rad), p.y_m + MOP_X_M * math.sin(p.yaw_rad)]
    assert mid == pytest.approx(ahead, abs=0.01)


def test_mop_posture_is_placo_exact():
    from anyuser_robot_realman_aidal.wholebody import WholeBody, mop_posture

    post = mop_posture()
    assert post.ok
    wb = WholeBody()
    for side, y in (("l", MOP_Y_M), ("r", -MOP_Y_M)):
        T = wb.fk(post.q, f"{side}_mop_head")
        assert T[:3, 3] == pytest.approx([MOP_X_M, y, MOP_Z_M], abs=2e-3)
        assert T[:3, 2] == pytest.approx([0, 0, 1], abs=1e-3)  # pad flat


def test_under_obstacle_maneuver_reaches_under_the_table_without_touching_it(aidal):
    table = _approach_table(aidal)
    before = aidal.pose()
    m = aidal.under_obstacle_maneuver()
    lg = aidal.last_maneuver
    assert m.ok, (m.reason, lg.steps)
    assert m.reach_m >= 0.10 and lg.measured_reach_m == pytest.approx(lg.planned_reach_m, abs=0.01)
    assert lg.stick_margin_m >= 0.03 and lg.contacts == [] and aidal.contacts == []
    assert "lower the lift" in lg.steps and "tuck the left arm" in lg.steps
    # back where it started, mops down again
    assert math.dist(aidal.pose().xy, before.xy) <= 0.01
    assert all(h[2] == pytest.approx(MOP_Z_M, abs=0.005) for h in aidal.mop_heads_world().values())
    # both ways, within the depth rig's tolerance (a clearance fixed at 0.30 m passed the one-sided check)
    assert lg.clearance_m == pytest.approx(table.clearance_m, abs=0.03)


def test_a_contact_tucking_one_arm_in_tries_the_other_mop(aidal, monkeypatch):
    # the left arm tucking in swings its stick into something beside the robot (a wall, a cabinet):
    # the right mop's way is given up before it went under, and the left mop (the right arm tucking
    # away from it) works under the table instead
    from anyuser_robot_realman_aidal import maneuver

    real = maneuver._move_to

    def move_to(robot, q, lg, label):
        if label == "tuck the left arm":
            lg.contacts.append("wall_s")
            lg.steps.append(f"{label}: stopped by contact with wall_s")
            return False
        return real(robot, q, lg, label)

    monkeypatch.setattr(maneuver, "_move_to", move_to)
    _approach_table(aidal, from_south=True)
    before = aidal.pose()
    m = aidal.under_obstacle_maneuver()
    lg = aidal.last_maneuver
    assert m.ok, (m.reason, lg.steps)
    assert lg.side == "l" and "tuck the right arm" in lg.steps and m.reach_m >= 0.10
    assert math.dist(aidal.pose().xy, before.xy) <= 0.01  # backed off after each attempt
    # a contact once the mop went under is not retried: its way is the stopped one
    monkeypatch.setattr(maneuver, "_move_to", lambda robot, q, lg, label: (
        lg.steps.append(f"{label}: stopped by contact with table_0") or False)
        if label.startswith("extend") else real(robot, q, lg, label))
    _approach_table(aidal, from_south=True)
    m = aidal.under_obstacle_maneuver()
    assert not m.ok and "extend the right mop" in m.reason and aidal.last_maneuver.side == "r"


def test_a_contact_stops_the_base(aidal):
    # an obstacle the translator's map does not know about: only the contact can stop it
    aidal.reset((1.0, 1.0, 0.0))
    box = aidal.world.add_box("surprise", (1.0 + FRONT_X_M + 0.12, 1.0, 0.15), (0.05, 0.3, 0.15),
                              (0.9, 0.1, 0.1))
    try:
        results = [aidal.move_step(0.05) for _ in range(6)]
        stopped = [r for r in results if r.refused]
        assert stopped and "contact with surprise" in stopped[0].reason
        assert aidal.pose().x_m < 1.0 + 0.12 + 0.01
        # against it, it may back off it (a detour backs out the way it came), not press on
        x = aidal.pose().x_m
        back = aidal.move_step(-0.10)
        assert not back.refused, back.reason
        assert aidal.pose().x_m == pytest.approx(x - 0.10, abs=0.02)
    finally:
        aidal.world.scene.remove_actor(box)
        aidal.reset((1.0, 1.0, 0.0))


def test_refusals_change_nothing(aidal):
    aidal.reset((0.6, 1.8, math.pi))  # facing the west wall, 0.6 m away
    before = aidal.pose()
    r = aidal.move_step(0.5)
    assert r.refused and "workspace" in r.reason
    assert aidal.pose().x_m == pytest.approx(before.x_m, abs=1e-3)


def test_room_camera_model_grounds_on_the_floor(aidal):
    cam = aidal.camera_model()
    assert (cam.width, cam.height, cam.plane_z_m) == (640, 480, 0.0)
    uv = cam.plane_to_pixel([[2.0, 2.5]])
    assert cam.pixel_to_plane(uv)[0] == pytest.approx([2.0, 2.5], abs=1e-9)
    eye = cam.T_world_camera[:3, 3]
    assert eye == pytest.approx(aidal.scene.camera_eye, abs=1e-6)


def test_floor_coverage_over_1_m2(aidal):
    from anyuser_robot_realman_aidal import DEFAULT_PARAMS

    from anyuser.demo import draw_on_camera
    from anyuser.pipeline import run_job
    from anyuser.wire import Job

    aidal.reset((2.0, 1.6, 0.0))
    rect = [[2.4, 1.2], [3.6, 1.2], [3.6, 2.1], [2.4, 2.1]]
    sketch = draw_on_camera({"strokes": [{"points": rect, "closed": True}], "jitter_px": 0.0},
                            aidal.camera_model())
    job = Job(sketch, job_id="cover", robot="realman_aidal", camera=aidal.camera_model(),
              params={"mode": "paper"})
    run = run_job(job, aidal, robot_defaults=dict(DEFAULT_PARAMS))
    o = run.result.segments[-1]
    assert shapely.Polygon(rect).area >= 1.0
    assert (o.macro, o.status) == ("cover_area", "completed") and o.covered_fraction >= 0.95
    assert aidal.max_v_cmd <= 0.30 + 1e-9 and aidal.max_w_cmd <= 0.8 + 1e-9 and aidal.contacts == []
