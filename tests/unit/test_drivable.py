"""Where the robot's tool can be, as the scorer judges a route's drivable parts."""

from __future__ import annotations

import math

import numpy as np
import shapely

from anyuser.benchmark.drivable import along, tool_reach
from anyuser.robot import Pose2D


class Corridor:
    """A base with its tool 0.6 m ahead, fitting where its base point is inside a 1 m wide
    corridor along x (0 <= x <= 5) and the base is not across it (a 1.2 m body turned across
    a 1 m corridor does not fit)."""

    tool_ahead_m = 0.6

    def fits_at(self, pose: Pose2D) -> bool:
        inside = 0.0 <= pose.x_m <= 5.0 and abs(pose.y_m) <= 0.5
        return inside and abs(math.sin(pose.yaw_rad)) < 0.5


class Arm:
    def workspace(self):
        return shapely.Point(0, 0).buffer(0.7).difference(shapely.Point(0, 0).buffer(0.2))


def test_a_base_with_its_tool_ahead_reaches_a_point_where_some_heading_fits():
    reach = tool_reach(Corridor())
    ok = reach(np.array([[2.0, 0.0],    # base behind it along the corridor
                         [0.3, 0.0],    # base 0.6 m behind would stand outside: ahead of it then
                         [2.0, 0.9],    # beside the corridor: no heading puts the base inside
                         [7.0, 0.0]]))  # 2 m past its end
    assert ok.tolist() == [True, True, False, False]


def test_an_arm_reaches_its_workspace_and_a_route_is_judged_every_5_cm():
    reach = tool_reach(Arm())
    pts, ok = along(reach, np.array([[0.12, 0.0], [0.62, 0.0]]))
    assert len(pts) == 11 and np.allclose(pts[[0, -1]], [[0.12, 0.0], [0.62, 0.0]])
    assert ok.tolist() == [False, False] + [True] * 9  # the reach-min circle, then the table


def test_a_robot_that_says_nothing_of_its_reach_is_not_judged():
    assert tool_reach(object()) is None


def test_the_part_of_an_area_the_tool_can_sweep_exact_for_an_arm_from_below_for_a_base():
    from anyuser.benchmark.drivable import Workspace, sweepable

    arm = tool_reach(Arm())
    assert isinstance(arm, Workspace)
    region = shapely.box(0.3, -0.5, 1.2, 0.5)  # its far part beyond the arm's 0.7 m
    part = sweepable(arm, region, 0.1)
    exact = region.intersection(Arm().workspace().buffer(0.1))
    assert part.symmetric_difference(exact).area < 1e-9
    # the corridor base: its tool, 0.6 m ahead of a base inside |y| <= 0.5 at one of the 16
    # headings within 30° of the corridor (0°, ±22.5°), reaches |y| <= 0.5 + 0.6 sin 22.5°
    base = tool_reach(Corridor())
    room = shapely.box(1.0, -1.5, 2.0, 1.5)
    part = sweepable(base, room, 0.2)
    y = 0.5 + 0.6 * math.sin(math.radians(22.5))
    truth = room.intersection(shapely.box(0.0, -y, 5.6, y).buffer(0.2))
    assert part.difference(truth).area < 1e-6  # never claims what the tool cannot sweep
    assert part.area >= 0.95 * truth.area  # and misses little of it
    assert sweepable(base, shapely.box(8, 3, 9, 4), 0.2).is_empty
    assert sweepable(base, shapely.Polygon(), 0.2).is_empty  # (an empty region: no grid)
