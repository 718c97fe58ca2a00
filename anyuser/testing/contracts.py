"""Contract tests every robot plugin's tests reuse.

Subclass :class:`RobotContract` in your plugin's tests and provide a ``robot`` fixture
that returns a fresh robot at rest with free space ahead::

    class TestMyRobot(RobotContract):
        @pytest.fixture
        def robot(self):
            return MyRobot()
"""

from __future__ import annotations

import math

import pytest

from anyuser.robot import ManeuverResult, MotionResult, Pose2D, Robot


class RobotContract:
    """Behaviour every :class:`anyuser.robot.Robot` must show."""

    step_m = 0.05
    tol_m = 0.01
    tol_rad = math.radians(1.0)

    @pytest.fixture
    def robot(self) -> Robot:  # pragma: no cover - overridden
        raise NotImplementedError

    def test_is_a_robot(self, robot: Robot) -> None:
        assert isinstance(robot, Robot)
        assert isinstance(robot.name, str) and robot.name
        assert isinstance(robot.pose(), Pose2D)

    def test_move_step_advances_along_heading(self, robot: Robot) -> None:
        p0 = robot.pose()
        r = robot.move_step(self.step_m)
        assert isinstance(r, MotionResult) and not r.refused
        p1 = robot.pose()
        moved = math.hypot(p1.x_m - p0.x_m, p1.y_m - p0.y_m)
        assert moved == pytest.approx(r.done, abs=self.tol_m)
        heading = math.atan2(p1.y_m - p0.y_m, p1.x_m - p0.x_m)
        assert abs(math.remainder(heading - p0.yaw_rad, math.tau)) < 0.05

    def test_rotate_turns_in_place(self, robot: Robot) -> None:
        p0 = robot.pose()
        r = robot.rotate(math.pi / 2)
        assert isinstance(r, MotionResult) and not r.refused
        p1 = robot.pose()
        assert math.hypot(p1.x_m - p0.x_m, p1.y_m - p0.y_m) < self.tol_m
        assert abs(math.remainder(p1.yaw_rad - p0.yaw_rad - math.pi / 2, math.tau)) < self.tol_rad

    def test_sensing_answers(self, robot: Robot) -> None:
        assert isinstance(robot.obstacle_ahead(0.3), bool)
        c = robot.clearance_under()
        assert c is None or (isinstance(c, float) and c >= 0)

    def test_under_obstacle_maneuver_reports(self, robot: Robot) -> None:
        assert isinstance(robot.under_obstacle_maneuver(), ManeuverResult)

    def test_halt(self, robot: Robot) -> None:
        robot.halt()
        p = robot.pose()
        robot.halt()
        assert robot.pose() == p
