"""A check_under measures what the path meets, not what the base happens to face."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from anyuser.execution.proxy import RecordingRobot
from anyuser.macro import MacroContext, measure_clearance
from anyuser.params import ExecutionParams
from anyuser.policy.base import Decision
from anyuser.robot import MotionResult
from anyuser.testing.kinematic import Box, KinematicRobot

# the base faces a wall to the east; its path turns south, under a table
WALL = Box("wall", (0.9, 0.0), (0.2, 3.0), clearance_m=0.0, height_m=2.0)
TABLE = Box("table", (0.0, -0.95), (1.0, 0.6), clearance_m=0.5)
PATH = SimpleNamespace(ground=np.array([[0.0, 0.0], [0.0, -0.3], [0.0, -1.2]]))


class NoTurn(KinematicRobot):
    """A base with no room to turn where it stands (the AIDAL in a narrow corridor)."""

    def rotate(self, dtheta_rad: float) -> MotionResult:
        return MotionResult(0.0, dtheta_rad, refused=True, reason="workspace: outside the room")


@pytest.mark.parametrize("robot_type", [KinematicRobot, NoTurn])
def test_check_under_measures_under_what_the_path_meets_round_a_bend(robot_type):
    inner = robot_type((0.0, 0.0, 0.0), [WALL, TABLE])
    assert inner.clearance_under(None) == 0.0  # straight ahead: the wall
    robot = RecordingRobot(inner)
    ctx = MacroContext(robot, ExecutionParams(mode="closed_loop"), Decision("check_under", 1.0))
    assert measure_clearance(ctx, PATH) == pytest.approx(0.5)  # the table the path goes under
    if robot_type is KinematicRobot:  # it turned to face it (so a maneuver goes under it)
        assert inner.pose().yaw_rad == pytest.approx(-np.pi / 2, abs=0.1)


def test_in_paper_mode_the_robot_measures_straight_ahead():
    inner = KinematicRobot((0.0, 0.0, 0.0), [WALL, TABLE])
    ctx = MacroContext(RecordingRobot(inner), ExecutionParams(mode="paper"), Decision("check_under", 1.0))
    assert measure_clearance(ctx, PATH) == 0.0
    assert inner.pose().yaw_rad == 0.0
