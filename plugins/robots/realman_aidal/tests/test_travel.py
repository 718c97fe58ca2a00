"""The AIDAL where its mop does not fit: turning in place beside a wall with the pads stowed, a
detour around furniture that drives the stroke's far side, the corridor its cameras see."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from anyuser_robot_realman_aidal.travel import stow_radius_m
from anyuser_robot_realman_aidal.wholebody import MOP_Z_M

from anyuser.robot import Pose2D

pytestmark = pytest.mark.sim


def _free_spot(aidal, pred):
    free = aidal.free_space()
    W, D = aidal.scene.room_xy
    for x in np.arange(0.6, W - 0.6, 0.1):
        for y in np.arange(0.5, D - 0.5, 0.1):
            if free.contains(shapely.Point(x, y)) and pred(x, y):
                return float(x), float(y)
    pytest.skip("no such spot in this room")


def test_stowed_the_robot_fits_in_half_the_mops_sweep():
    assert 0.40 < stow_radius_m() < 0.47  # the base's corners 0.39 m out; the mop's sweep 0.645 m


def test_turning_in_place_beside_a_wall_stows_the_pads_and_lowers_them(aidal):
    # near the south wall, facing east, where the pads fit but their sweep of a half turn would
    # cross the wall (the nearest such place from 0.45 m out)
    def sweep(x, y):
        return shapely.union_all([aidal.footprint(x, y, k * math.pi / 18, stowed=False) for k in range(19)])

    def beside_wall(x, y):
        return aidal.refusal(aidal.footprint(x, y, math.pi, stowed=False)) is None and \
            aidal.refusal(sweep(x, y)) is not None

    free = aidal.free_space()
    W, _ = aidal.scene.room_xy
    # (found, not skipped: every room has a south wall with floor along it)
    spots = ((float(x), float(y)) for y in np.arange(0.45, 0.75, 0.01) for x in np.arange(0.6, W - 0.6, 0.1))
    x, y = next((x, y) for x, y in spots if free.contains(shapely.Point(x, y)) and beside_wall(x, y))
    aidal.reset((x, y, 0.0))
    assert aidal.refusal(sweep(x, y)) is not None  # with the mop down there is no room to turn
    aidal.contacts.clear()
    r = aidal.rotate(math.pi)
    assert not r.refused, r.reason
    p = aidal.pose()
    assert abs(math.degrees(math.remainder(p.yaw_rad - math.pi, math.tau))) < 1.0
    assert math.hypot(p.x_m - x, p.y_m - y) < 0.01 and not aidal.contacts
    assert not aidal.travel.stowed  # lowered again to mop
    for head in aidal.mop_heads_world().values():
        assert head[2] == pytest.approx(MOP_Z_M, abs=0.01)


def test_the_corridor_check_sees_furniture_on_the_way_and_not_beside_it(aidal):
    name, fp = next((n, f) for n, f in aidal.blocking if f.area > 0.2)
    c = np.asarray(fp.centroid.coords[0])
    free = aidal.free_space()
    # from a free spot 1.2–2 m off the furniture, straight at it
    for ang in np.linspace(0, 2 * math.pi, 24, endpoint=False):
        d = np.array([math.cos(ang), math.sin(ang)])
        start = c + d * (fp.exterior.distance(shapely.Point(c)) + 1.4)
        if free.contains(shapely.Point(*start)):
            break
    else:
        pytest.skip("no free spot facing the furniture")
    yaw = math.atan2(*(c - start)[::-1])
    aidal.reset((start[0], start[1], yaw))
    toward = np.array([start, c])
    d = aidal.clear_along_m(toward)
    gap = fp.distance(shapely.Point(*start))
    assert d is not None and 0.0 < d < gap, (name, d, gap)


def test_a_detour_around_furniture_drives_the_far_side_of_the_stroke(aidal):
    from anyuser.pipeline import run_job
    from anyuser.sketch import Sketch
    from anyuser.wire import Job

    free = aidal.free_space()
    cam = aidal.camera_model()
    W, D = aidal.scene.room_xy
    grid = [np.array([x, y]) for x in np.arange(0.5, W - 0.4, 0.25) for y in np.arange(0.5, D - 0.4, 0.25)]
    inner = free.buffer(-0.10)  # well inside: the planner keeps a margin
    grid = [g for g in grid if inner.contains(shapely.Point(*g))]

    def through_furniture():
        # a straight stroke 1.5–3 m long between two free points, crossing furniture the base cannot
        # pass under, the mop's footprint clear at both ends by the safety distance
        for a in grid:
            for b in grid:
                length = float(np.hypot(*(b - a)))
                if not 1.5 <= length <= 3.0:
                    continue
                line = shapely.LineString([a, b])
                hit = [n for n, fp in aidal.blocking if line.intersects(fp)]
                ang = math.atan2(*(b - a)[::-1])
                ahead = (b - a) / length * 0.35
                # the mop on each end: the base a mop's distance behind it
                back = (b - a) / length * aidal.tool_ahead_m
                clear = [aidal.refusal(aidal.footprint(*(p - back + k * ahead), ang, stowed=False)) is None
                         for p in (a, b) for k in (0, 1)]
                if hit and all(clear):
                    return hit[0], dict(aidal.blocking)[hit[0]], a, b
        pytest.fail("no stroke through furniture with both ends free in this room")

    name, fp, a, b = through_furniture()
    pts = np.linspace(a, b, 60)
    px = cam.plane_to_pixel(pts)
    if not ((px >= 0) & (px <= [cam.width, cam.height])).all():
        pytest.skip("the stroke is outside the room camera's picture")
    u = (b - a) / np.hypot(*(b - a))
    base = a - aidal.tool_ahead_m * u  # the mop on the stroke's start
    aidal.reset((base[0], base[1], math.atan2(*(b - a)[::-1])))
    aidal.contacts.clear()
    sk = Sketch(cam.width, cam.height, (px,))
    run = run_job(Job(sk, camera=cam, params={"mode": "closed_loop"}), aidal)
    driven = [dt for dt in run.result.detours if dt.status == "driven"]
    assert driven, (name, [(dt.status, dt.why) for dt in run.result.detours])
    xy = run.result.trajectory[:, :2]
    assert np.hypot(*(xy[-1] - b)) < 0.25, (name, xy[-1], b)  # the far side: driven to its end
    assert not aidal.contacts
    assert not shapely.LineString(xy).intersects(fp)


def test_stowing_lifts_the_pads_along_straight_lines_not_out_to_the_side(aidal):
    # the pads' way up stays within a few cm of the straight line from the floor to the stowed
    # posture (a swing out to the side touched a power strip beside the robot)
    x, y = _free_spot(aidal, lambda x, y: aidal.refusal(aidal.travel.stowed_footprint(x, y)) is None)
    aidal.reset((x, y, 0.0))
    start = {s: np.asarray(h, float) for s, h in aidal.mop_heads_world().items()}
    seen = {s: [] for s in start}
    orig = aidal.contacts_now

    def record(expected):
        for s, h in aidal.mop_heads_world().items():
            seen[s].append(np.asarray(h, float))
        return orig(expected)

    aidal.contacts_now = record
    try:
        assert aidal.travel.stow(True) is None
    finally:
        del aidal.contacts_now
    end = {s: np.asarray(h, float) for s, h in aidal.mop_heads_world().items()}
    for s in start:
        a, b = start[s][:2], end[s][:2]
        u = (b - a) / np.linalg.norm(b - a)
        off = [abs(float(u[0] * (p[1] - a[1]) - u[1] * (p[0] - a[0]))) for p in seen[s]]
        assert max(off) <= 0.03, (s, max(off))
    assert aidal.travel.stow(False) is None


def test_the_stowed_robot_turns_wherever_its_disc_fits(aidal):
    # free space is planned for the stowed disc; the turn's sweep was checked with the stowed box,
    # whose corners reach 2 cm further: a robot started where the disc fits could not turn there
    free = aidal.travel.free_space()
    _, D = aidal.scene.room_xy
    x = aidal.travel.radius_m + 0.005  # just inside the disc's room from the west wall
    y = next((y for y in np.arange(0.6, D - 0.6, 0.05) if free.contains(shapely.Point(x, y))), None)
    if y is None:
        pytest.skip("no free spot along the west wall in this room")
    before, was_stowed = aidal.base_pose(), aidal.travel.stowed
    try:
        aidal.reset((x, y, math.pi), stowed=True)
        r = aidal.rotate(math.pi / 2)
        assert not r.refused, r.reason
    finally:
        aidal.reset(before, stowed=was_stowed)


def test_a_robot_put_down_stowed_lowers_its_pads(aidal):
    # a benchmark start where the mop does not fit puts the robot down stowed; its posture was
    # a free IK solve whose right arm sat on the mirrored branch, from which the pads' straight
    # way down was out of reach ("did not reach their posture (11 cm off)"): it never mopped
    x, y = _free_spot(aidal, lambda x, y: True)
    before, was_stowed = aidal.base_pose(), aidal.travel.stowed
    try:
        for yaw in (0.0, math.pi / 2):
            aidal.reset((x, y, yaw), stowed=True)
            assert aidal.travel.stow(False) is None
            assert not aidal.travel.stowed
            for head in aidal.mop_heads_world().values():
                assert head[2] == pytest.approx(MOP_Z_M, abs=0.01)
    finally:
        aidal.reset(before, stowed=was_stowed)


def test_the_pads_are_not_stowed_where_the_arms_way_up_would_touch_a_wall(aidal):
    # 0.30 m from the south wall, along it (the base and the pads fit): the arms swing 0.41 m
    # sideways on their way up and in. Asked to stow there (a detour's drive), it refuses before
    # anything moves; it used to move them until they touched the wall and stop them halfway,
    # neither stowed nor mopping, while the base went on checking the mop's footprint
    y = 0.30
    W, _ = aidal.scene.room_xy
    x = next((float(x) for x in np.arange(0.8, W - 0.8, 0.05)
              if aidal.refusal(aidal.footprint(x, y, 0.0, stowed=False)) is None), None)
    if x is None:
        pytest.skip("no spot beside the south wall")
    aidal.reset((x, y, 0.0))
    before = aidal.joint_positions()
    aidal.contacts.clear()
    why = aidal.stow_tool(True)
    assert why is not None and "cannot go up" in why, why
    assert not aidal.contacts and not aidal.travel.stowed
    after = aidal.joint_positions()
    assert max(abs(after[k] - before[k]) for k in before) < 1e-3


def test_the_mop_postures_elbows_are_checked_against_what_stands_as_high_as_them(aidal):
    # the shoulders and elbows pass wider than the base and the pads (links 3 met desks, cabinets
    # and consoles beside the base in the benchmark's SAPIEN runs: motions the footprint allowed)
    from anyuser_robot_realman_aidal.travel import mop_elbows

    x0, x1, h, z0, z1 = mop_elbows()
    side = aidal.footprint_half_width_m()
    assert h > side + 0.05 and 0.5 < z0 < 0.8 < z1 < 1.1

    def cabinet(x, y):  # just past the footprint's side, beside the base's front, 0.3 m deep
        return shapely.box(x + x0 + 0.03, y + side + 0.01, x + x1 - 0.03, y + side + 0.31)

    def fits_beside(x, y):
        cab = cabinet(x, y)
        return aidal.refusal_at(x, y, 0.0, stowed=False) is None and aidal.room.contains(cab) and \
            not any(cab.intersects(b) for _, b in aidal.blocking)

    x, y = _free_spot(aidal, fits_beside)
    saved = aidal.blocking, aidal.tall
    try:
        aidal.blocking = [*saved[0], ("test_cabinet", cabinet(x, y))]
        aidal.tall = [*saved[1], ("test_cabinet", cabinet(x, y))]
        assert aidal.refusal(aidal.footprint(x, y, 0.0, stowed=False)) is None  # base and pads clear it
        why = aidal.refusal_at(x, y, 0.0, stowed=False)
        assert why is not None and "the arms would hit test_cabinet" in why
        assert not aidal.fits_at(Pose2D(x, y, 0.0))
        aidal.tall = saved[1]  # as low as a bed: the elbows pass over it
        assert aidal.refusal_at(x, y, 0.0, stowed=False) is None
    finally:
        aidal.blocking, aidal.tall = saved
