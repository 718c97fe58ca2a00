"""The AIDAL at a table: right-arm wiping with the left arm tucked and the arms kept apart."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from anyuser_robot_realman_aidal import TABLE_PARAMS
from anyuser_robot_realman_aidal.arms import YIELD_CLEARANCE_M
from anyuser_robot_realman_aidal.table import TableLimits
from anyuser_robot_realman_aidal.wholebody import ARM_JOINTS, arm_clearance_m, head_pose

from anyuser.pipeline import run_job
from anyuser.sketch import Sketch
from anyuser.wire import Job

pytestmark = pytest.mark.sim


def test_pad_tracks_placo_on_the_table_and_caps_hold(aidal_table):
    r = aidal_table
    r.reset((8.60, 0.72))
    r.tracking_errors_m.clear()
    for _ in range(10):
        assert not r.move_step(0.02).refused
    p = r.pose()
    assert np.hypot(p.x_m - 8.80, p.y_m - 0.72) <= 0.005
    assert r.pad_xyz()[2] == pytest.approx(r.scene.top_z_m, abs=0.005)  # on the table top
    assert max(r.tracking_errors_m) <= 0.005
    assert r.max_tool_speed_mps <= TableLimits().tool_speed_mps * 1.1
    assert r.contacts == []


def test_the_left_arm_yields_to_the_right_and_the_arms_keep_their_clearance(aidal_table):
    r = aidal_table
    r.reset((8.55, 0.55))
    r.arm_clearances_m.clear()
    tuck = r.left.tuck_head[:3, 3].copy()
    for heading in (0.0, np.pi / 2, np.pi, -np.pi / 2):
        r.rotate(heading - r.pose().yaw_rad)
        for _ in range(8):
            r.move_step(0.02)
    assert min(r.arm_clearances_m) >= TableLimits().min_arm_clearance_m
    # toward the left arm's side: once the arms come within the yield clearance, the left pad
    # moves away from the right one (solved with placo each tick), velocity-capped
    r.reset((8.52, 0.56))
    r.rotate(np.pi / 2 - r.pose().yaw_rad)
    q0 = r.left.q()
    while not r.move_step(0.03).refused and r.pose().y_m < 1.05:
        pass
    head = np.asarray(r.left.robot.get_T_world_frame("l_mop_head"))[:3, 3]
    pad = r.pose()
    assert min(r.arm_clearances_m) < YIELD_CLEARANCE_M  # the right arm did come close
    away = (head[:2] - tuck[:2]) @ (tuck[:2] - (np.array([pad.x_m, pad.y_m]) - r.origin))
    assert away > 0 and np.hypot(*(head[:2] - tuck[:2])) > 0.02, (head, tuck)
    assert r.left.q() != q0 and min(r.arm_clearances_m) >= TableLimits().min_arm_clearance_m
    assert r.contacts == []


def test_where_the_arms_would_meet_the_guards_keep_them_apart(aidal_table):
    # the left arm caught out of its tuck, its pad 24 cm left of the right one and 6 cm up
    # (as between the floor and the table): the right pad's next 8 cm toward it would bring
    # the arms within the minimum clearance; the guards keep them apart
    r, w = aidal_table, aidal_table.work
    need = TableLimits().min_arm_clearance_m
    at = lambda bx, by: (r.origin[0] + bx, r.origin[1] + by)  # noqa: E731 (base frame → world)
    r.reset(at(0.52, -0.12))
    left = w.wb.solve({"l": head_pose(0.52, 0.12, w.pad_z_m + 0.06)}, lift_m=w.lift_m, seed_q=w.q(),
                      restarts=8)
    assert left.ok
    ql = {n: left.q[n] for n in ARM_JOINTS["l"]}
    assert arm_clearance_m(w.wb, {**w.nearest_posture(at(0.52, -0.04)).q, **ql}) < need  # unguarded
    r.reset(at(0.52, -0.12), np.pi / 2, left_q=ql)
    assert need <= arm_clearance_m(w.wb, w.q()) < YIELD_CLEARANCE_M
    r.arm_clearances_m.clear()
    # the refusal: with the left arm still in the way, that step is not taken at all
    m = r.move_step(0.08)
    assert m.refused and m.reason.startswith("arm clearance") and m.done == 0.0, m
    # the yield: step by step the left arm gets out of the way and the right pad goes on
    done = sum(r.move_step(0.02).done for _ in range(3))
    moved = np.abs([w.q()[n] - ql[n] for n in ARM_JOINTS["l"]]).max()
    assert done >= 0.04 and moved > 0.1
    assert min(r.arm_clearances_m) >= need and r.contacts == []


def test_refusals_outside_the_reach_and_near_the_cup(aidal_table):
    r = aidal_table
    r.reset((8.80, 0.80))
    before = r.pose()
    out = r.move_step(0.5)  # off the table's far side, past the arm's reach
    assert out.refused and "workspace" in out.reason
    assert np.hypot(r.pose().x_m - before.x_m, r.pose().y_m - before.y_m) <= 1e-3
    r.reset((8.52, 0.70))
    assert not r.move_step(0.14).refused
    assert r.obstacle_ahead(0.25)  # the cup at (8.99, 0.70), just past the arm's reach
    out = r.move_step(0.20)
    assert out.refused and "cup" in out.reason


def test_table_coverage_with_the_right_arm(aidal_table):
    r = aidal_table
    cam = r.camera_model()
    area = [(8.52, 0.50), (8.80, 0.50), (8.80, 0.80), (8.52, 0.80), (8.52, 0.50)]
    assert shapely.Polygon(area).within(r.allowed)
    r.reset((8.52, 0.56))
    r.arm_clearances_m.clear()
    px = cam.plane_to_pixel(np.array(area))
    dense = np.vstack([np.linspace(a, b, 30, endpoint=False) for a, b in itertools.pairwise(px)])
    sk = Sketch(cam.width, cam.height, (np.vstack([dense, px[-1:]]),))
    run = run_job(Job(sk, camera=cam), r, robot_defaults=TABLE_PARAMS)
    (o,) = run.result.segments
    assert (o.macro, o.status) == ("cover_area", "completed")
    assert o.covered_fraction >= 0.95 and o.adherent
    assert min(r.arm_clearances_m) >= TableLimits().min_arm_clearance_m and r.contacts == []
    from anyuser.pipeline import result_message

    figures = result_message("job", run).metrics["robot"]  # reported per job
    assert figures["min_arm_clearance_m"] >= TableLimits().min_arm_clearance_m
    assert figures["min_clutter_clearance_m"] >= 0.10 and figures["max_tracking_error_m"] <= 0.01


def test_a_sweeping_arrow_is_wiped_along_its_direction_beside_the_cup(aidal_table):
    r = aidal_table
    cam = r.camera_model()
    tail, tip = np.array([8.50, 0.62]), np.array([8.80, 0.62])  # toward the cup at (8.99, 0.70)
    barbs = [tip + np.array([-0.06, 0.04]), tip, tip + np.array([-0.06, -0.04])]

    def drawn(pts):
        return cam.plane_to_pixel(np.vstack([np.linspace(a, b, 40) for a, b in itertools.pairwise(pts)]))

    sk = Sketch(cam.width, cam.height, (drawn([tail, tip]), drawn(barbs)))
    r.reset((8.52, 0.56))
    r.arm_clearances_m.clear()
    run = run_job(Job(sk, camera=cam, params={"arrow_sweeps": True}), r, robot_defaults=TABLE_PARAMS)
    (seg,) = run.plan.segmentation.segments
    assert seg.is_area and abs(seg.sweep_deg) < 2.0
    (o,) = run.result.segments
    assert (o.macro, o.status) == ("cover_area", "completed"), o.detail
    assert o.covered_fraction >= 0.95  # of the band, clipped to the reach (docs/formats.md)
    a, b = o.trajectory_range
    legs = np.diff(run.result.trajectory[a:b, :2], axis=0)
    moved = np.hypot(*legs.T) > 1e-4
    heads = np.degrees(np.arctan2(legs[moved, 1], legs[moved, 0]))
    along = np.abs((heads - seg.sweep_deg + 90) % 180 - 90) <= 5.0
    assert np.hypot(*legs[moved][along].T).sum() >= 0.6 * np.hypot(*legs[moved].T).sum()  # the lanes
    assert min(r.arm_clearances_m) >= TableLimits().min_arm_clearance_m and r.contacts == []
    from anyuser.pipeline import result_message

    figures = result_message("job", run).metrics["robot"]  # reported per job
    assert figures["min_arm_clearance_m"] >= TableLimits().min_arm_clearance_m
    assert figures["min_clutter_clearance_m"] >= 0.10 and figures["max_tracking_error_m"] <= 0.01


def test_the_right_arm_keeps_its_links_and_stick_off_the_clutter(aidal_table):
    """Every arm link keeps 0.10 m from what stands on the table, the right arm's and its
    stick's too: the reach cells whose posture brings them closer join that object's keep-out
    (checked once, per posture), so the pad never goes there and a refusal names the object."""
    from dataclasses import replace

    from anyuser_robot_realman_aidal.tablework import TableWork

    r = aidal_table
    bare = TableWork(r.world, r.art, replace(r.work.table, clutter=()))
    assert bare.cells_near_clutter == 0 and r.work.cells_near_clutter > 0  # the cup's
    (cup,) = r.work.table.clutter
    (name, keepout), = r.work.planar.keepouts
    own = cup.footprint.buffer(TableLimits().keepout_margin_m)
    assert name == cup.name and keepout.difference(own).area > 0.001  # grown by the arm's cells
    base = {**r.work.tuck.q, "lift": r.work.lift_m}
    gaps = {k: r.work._right_arm_gap_m({**base, **p.q}) for k, p in r.work.reach.items()}
    free = r.work.workspace().buffer(-0.021)
    kept = [k for k in gaps if free.contains(shapely.Point(r.work.table.to_world(
        np.array([[*r.work._cell_xy(*k), 0.0]]))[0, :2]))]
    assert min(gaps.values()) < 0.10 and kept  # the check is live: some posture would pass closer
    assert all(gaps[k] >= 0.10 for k in kept)


def test_the_arms_gap_computed_only_near_a_threshold_changes_nothing(aidal_table, monkeypatch):
    # issue 30: the gap is bounded from the last one computed (chain length × joint travel) and
    # computed again only where the bound nears the yield or the minimum clearance; toward the
    # left arm (inside the yield clearance) the run is the same as computing it every tick
    r, work = aidal_table, aidal_table.work

    def run() -> tuple[list[float], dict[str, float]]:
        r.reset((8.52, 0.56))
        r.rotate(np.pi / 2 - r.pose().yaw_rad)
        r.arm_clearances_m.clear()
        while not r.move_step(0.03).refused and r.pose().y_m < 1.05:
            pass
        return list(r.arm_clearances_m), r.left.q()

    bounded = run()
    floors = []
    real = work._gap_floor_m
    monkeypatch.setattr(work, "_gap_floor_m",
                        lambda q: floors.append((real(q), arm_clearance_m(work.wb, q))) or -np.inf)
    exact = run()
    assert min(exact[0]) < YIELD_CLEARANCE_M  # the yield did engage
    assert bounded[0] == pytest.approx(exact[0], abs=1e-9)
    assert bounded[1] == pytest.approx(exact[1], abs=1e-9)
    assert len(floors) > 50 and all(f <= g for f, g in floors)  # a floor: never above the gap
