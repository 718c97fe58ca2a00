"""Parking at a table, the geometry alone (no SAPIEN): which table is in front, the park pose at
its nearest edge, the measured top height."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from anyuser_robot_realman_aidal import parking as pk

from anyuser.sim.household import Furniture


def _table(cx=3.0, cy=2.0, w=1.2, d=0.8, yaw=0.0, name="table_1", h=0.75):
    return Furniture(name, "table", (cx, cy), (w, d), yaw, h, 0.68, (0.5, 0.4, 0.3))


class _Scene:
    def __init__(self, *furniture):
        self.furniture = furniture


ROOM = shapely.box(0, 0, 6, 5)


def test_the_table_in_front_is_found_and_one_behind_or_far_is_not():
    t = _table()  # x 2.4–3.6, y 1.6–2.4
    s = _Scene(t)
    assert pk.find_table(s, (1.5, 2.0, 0.0)) is t  # front 0.58 m from the west edge, facing it
    assert pk.find_table(s, (1.5, 2.0, math.pi)) is None  # facing away
    assert pk.find_table(s, (0.5, 2.0, 0.0)) is None  # 1.58 m from it
    assert pk.find_table(s, (1.5, 2.0, 0.3)) is t  # 17° off the heading: still in front


@pytest.mark.parametrize("yaw", [0.0, 0.4, math.pi / 2 + 0.05])
def test_the_park_pose_is_squared_to_the_nearest_edge_at_the_gap(yaw):
    t = _table(yaw=yaw)
    c = np.array(t.center_xy)
    # the base stands off the table's "west" side (in the table's frame), turned 20° off
    out = np.array([-math.cos(yaw), -math.sin(yaw)])
    p = c + 1.3 * out
    plan = pk.park_pose(t, (*p, yaw + math.radians(20)), ROOM, [(t.name, t.footprint)])
    assert not isinstance(plan, str), plan
    x, y, heading = plan.pose
    assert math.remainder(heading - yaw, math.tau) == pytest.approx(0.0, abs=1e-9)  # facing the edge
    front = np.array([x, y]) + pk.BASE_SIZE[0] / 2 * np.array([math.cos(heading), math.sin(heading)])
    gap = shapely.LineString(plan.edge).distance(shapely.Point(*front))
    assert gap == pytest.approx(pk.TABLE_GAP_M, abs=1e-6)
    assert not pk.base_box(x, y, heading).intersects(t.footprint)  # with its 2 cm margin
    # the right arm's reach (centred 0.30 m right of the base) lies over the top
    right = np.array([math.sin(heading), -math.cos(heading)])
    reach = np.array([x, y]) + 0.30 * right + 0.40 * np.array([math.cos(heading), math.sin(heading)])
    assert t.footprint.contains(shapely.Point(*reach))
    sx, sy, syaw = plan.staging
    assert syaw == heading and math.hypot(sx - x, sy - y) == pytest.approx(pk.STAGING_M)


def test_something_beside_the_edge_slides_the_pose_or_refuses_it_by_name():
    t = _table(w=0.8, d=1.4)  # the west edge is 1.4 m long
    free = pk.park_pose(t, (1.5, 2.0, 0.0), ROOM, [(t.name, t.footprint)])
    assert not isinstance(free, str)
    chair = shapely.Point(free.pose[0] - 0.1, free.pose[1] + 0.3).buffer(0.1)  # at the base's left
    slid = pk.park_pose(t, (1.5, 2.0, 0.0), ROOM, [(t.name, t.footprint), ("chair_2", chair)])
    assert not isinstance(slid, str) and not pk.base_box(*slid.pose).intersects(chair)
    # a sofa all along the west side, and the base west of the table: no edge to park at
    blocked = pk.park_pose(t, (1.5, 2.0, 0.0), ROOM,
                           [(t.name, t.footprint), ("sofa_3", shapely.box(1.7, 0, 2.38, 5))])
    assert isinstance(blocked, str) and "sofa_3" in blocked


def test_the_top_height_is_the_most_common_height_over_the_outline():
    t = _table(h=0.74)
    rng = np.random.default_rng(0)
    top = np.column_stack([rng.uniform(2.5, 3.5, 400), rng.uniform(1.7, 2.3, 400),
                           rng.normal(0.74, 0.002, 400)])
    cup = np.column_stack([rng.uniform(2.9, 3.0, 150), rng.uniform(2.0, 2.1, 150),
                           rng.uniform(0.74, 0.84, 150)])
    floor = np.column_stack([rng.uniform(0, 6, 300), rng.uniform(0, 5, 300), np.zeros(300)])
    pts = np.vstack([top, cup, floor, [[np.nan, np.nan, np.nan]]])
    assert pk.measured_top_m(pts, t.footprint) == pytest.approx(0.74, abs=0.003)
    assert pk.measured_top_m(floor, t.footprint) is None  # the top not seen


def test_raising_the_arms_is_refused_by_name_where_something_on_the_table_is_in_their_reach():
    from types import SimpleNamespace

    from anyuser_robot_realman_aidal.armmoves import ArmMoves

    from anyuser.errors import WorkPlaneError
    from anyuser.sim.tabletop import Clutter

    t = _table()  # x 2.4–3.6, y 1.6–2.4; the base beside its south-west corner, pads clear of the top
    robot = SimpleNamespace(base_pose=lambda: (1.9, 1.35, 0.0), room=ROOM, blocking=[(t.name, t.footprint)],
                            scene=SimpleNamespace(obstacles=lambda: [t]))
    moves = ArmMoves(robot)
    far = Clutter("cup_0", "cup", (3.3, 2.0), shapely.Point(3.3, 2.0).buffer(0.04), 0.1)
    moves.arms_room("raise the arms", but=t.name, table=t, clutter=(far,))  # the table itself is let be
    near = Clutter("plant_1", "plant", (2.48, 1.7), shapely.Point(2.48, 1.7).buffer(0.07), 0.22)
    with pytest.raises(WorkPlaneError, match="plant_1 is within the arms' reach"):
        moves.arms_room("raise the arms", but=t.name, table=t, clutter=(far, near))
    robot.base_pose = lambda: (2.0, 2.0, 0.0)  # the pads (0.53 m ahead) under the top
    with pytest.raises(WorkPlaneError, match="the pads are under its top"):
        moves.arms_room("raise the arms", but=t.name, table=t)
