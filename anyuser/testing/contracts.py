"""Contract tests every robot plugin's tests reuse.

Subclass :class:`RobotContract` in your plugin's tests and provide a ``robot`` fixture
that returns a robot at rest with free space ahead (``long_step_m`` along its heading,
and room to turn in place)::

    class TestMyRobot(RobotContract):
        @pytest.fixture
        def robot(self):
            return MyRobot()

A simulated robot also overrides :meth:`RobotContract.let_time_pass` to advance its
physics without commanding anything, so that the halt checks see whether a halted robot
stays where it stopped. A robot with the optional ``halt_requested`` hook
(:class:`anyuser.robot.HasHaltHook`) is checked for stopping within a control tick when
it returns True; the fixture should restore the hook afterwards if the robot is shared.
"""

from __future__ import annotations

import itertools
import math

import pytest

from anyuser.polyline import wrap_rad
from anyuser.robot import HasHaltHook, ManeuverResult, MotionResult, Pose2D, Robot


def _dist(a: Pose2D, b: Pose2D) -> float:
    return math.hypot(b.x_m - a.x_m, b.y_m - a.y_m)


def _dyaw(a: Pose2D, b: Pose2D) -> float:
    return wrap_rad(b.yaw_rad - a.yaw_rad)


class RobotContract:
    """Behaviour every :class:`anyuser.robot.Robot` must show.

    Attributes:
        step_m: An ordinary step.
        long_step_m: A step that takes several control ticks (the halt-hook checks stop
            one part-way).
        huge_m: A step far beyond any workspace, step cap or sensible command.
        max_step_m: The longest motion one ``move_step`` may execute when it clamps a
            command instead of refusing it.
        halt_after_polls: How many polls of ``halt_requested`` pass before it asks for a halt.
        tol_m: Position tolerance.
        tol_rad: Heading tolerance.
    """

    step_m = 0.05
    long_step_m = 0.10
    huge_m = 1000.0
    max_step_m = 1.0
    halt_after_polls = 3
    tol_m = 0.01
    tol_rad = math.radians(1.0)

    @pytest.fixture
    def robot(self) -> Robot:  # pragma: no cover - overridden
        raise NotImplementedError

    def let_time_pass(self, robot: Robot) -> None:
        """Advance the robot's world by a while (half a second or so) without commanding
        anything: a simulator steps its physics here. The default does nothing (a
        kinematic robot has no time of its own)."""

    # -- the primitives ----------------------------------------------------------------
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
        assert abs(wrap_rad(heading - p0.yaw_rad)) < 0.05

    def test_rotate_turns_in_place(self, robot: Robot) -> None:
        p0 = robot.pose()
        r = robot.rotate(math.pi / 2)
        assert isinstance(r, MotionResult) and not r.refused
        p1 = robot.pose()
        assert math.hypot(p1.x_m - p0.x_m, p1.y_m - p0.y_m) < self.tol_m
        assert abs(wrap_rad(p1.yaw_rad - p0.yaw_rad - math.pi / 2)) < self.tol_rad

    def test_huge_step_is_clamped_or_refused(self, robot: Robot) -> None:
        # Velocity caps, step caps and workspace limits hold on every command: a step of
        # a kilometre is refused (nothing moves) or clamped to a step (and says so), never
        # executed as asked.
        for d in (self.huge_m, -self.huge_m):
            p0 = robot.pose()
            r = robot.move_step(d)
            p1 = robot.pose()
            assert isinstance(r, MotionResult) and r.requested == d
            assert r.refused or r.clamped, f"move_step({d}) was executed blindly: {r}"
            assert r.reason, "a clamped or refused command says why"
            if r.refused:
                assert abs(r.done) <= self.tol_m and _dist(p0, p1) <= self.tol_m, r
            else:
                assert 0 < abs(r.done) <= self.max_step_m and math.copysign(1, r.done) == math.copysign(1, d)
                assert _dist(p0, p1) == pytest.approx(abs(r.done), abs=self.tol_m)

    def test_sensing_answers(self, robot: Robot) -> None:
        assert isinstance(robot.obstacle_ahead(0.3), bool)
        c = robot.clearance_under()
        assert c is None or (isinstance(c, float) and c >= 0)

    def test_under_obstacle_maneuver_reports(self, robot: Robot) -> None:
        assert isinstance(robot.under_obstacle_maneuver(), ManeuverResult)

    # -- halting ---------------------------------------------------------------------
    def test_halt(self, robot: Robot) -> None:
        assert not robot.move_step(self.step_m).refused  # it has just been moving
        robot.halt()
        p = robot.pose()
        self.let_time_pass(robot)
        robot.halt()  # halting a halted robot is harmless
        self.let_time_pass(robot)
        q = robot.pose()
        assert _dist(p, q) <= self.tol_m, "the halted robot did not stay where it stopped"
        assert abs(_dyaw(p, q)) <= self.tol_rad
        # a halt stops the motion in progress; it does not latch: the next command runs
        r = robot.move_step(self.step_m)
        assert not r.refused and r.done == pytest.approx(self.step_m, abs=self.tol_m)
        assert _dist(q, robot.pose()) == pytest.approx(r.done, abs=self.tol_m)

    @staticmethod
    def _needs_hook(robot: Robot) -> None:
        if not isinstance(robot, HasHaltHook):
            pytest.skip("the robot has no halt_requested hook (anyuser.robot.HasHaltHook)")

    def test_halt_requested_refuses_motion_until_cleared(self, robot: Robot) -> None:
        self._needs_hook(robot)
        hook = robot.halt_requested  # type: ignore[attr-defined]
        p0 = robot.pose()
        try:
            robot.halt_requested = lambda: True  # type: ignore[attr-defined]
            r = robot.move_step(self.step_m)
            assert r.refused and r.reason, f"move_step ran with a halt requested: {r}"
            assert abs(r.done) <= self.tol_m
            r = robot.rotate(math.pi / 4)
            assert r.refused and r.reason, f"rotate ran with a halt requested: {r}"
            assert abs(r.done) <= self.tol_rad
            self.let_time_pass(robot)
            p1 = robot.pose()
            assert _dist(p0, p1) <= self.tol_m and abs(_dyaw(p0, p1)) <= self.tol_rad
        finally:
            robot.halt_requested = hook  # type: ignore[attr-defined]
        r = robot.move_step(self.step_m)  # cleared: motion goes on
        assert not r.refused and r.done == pytest.approx(self.step_m, abs=self.tol_m)
        assert _dist(p1, robot.pose()) == pytest.approx(r.done, abs=self.tol_m)

    def test_halt_requested_stops_a_motion_within_a_tick(self, robot: Robot) -> None:
        # The hook is polled every control tick, not only between primitives: a halt
        # requested part-way through a long step stops it there, and the robot stays.
        self._needs_hook(robot)
        hook = robot.halt_requested  # type: ignore[attr-defined]
        polls = itertools.count(1)
        p0 = robot.pose()
        try:
            robot.halt_requested = lambda: next(polls) > self.halt_after_polls  # type: ignore[attr-defined]
            r = robot.move_step(self.long_step_m)
            p1 = robot.pose()
            assert r.refused and r.reason, f"the step ran to its end through a halt: {r}"
            assert 0 <= r.done < self.long_step_m - self.tol_m
            assert _dist(p0, p1) == pytest.approx(r.done, abs=self.tol_m)
            self.let_time_pass(robot)
            p2 = robot.pose()
            assert _dist(p1, p2) <= self.tol_m, "the halted robot drifted on"
            assert abs(_dyaw(p1, p2)) <= self.tol_rad
        finally:
            robot.halt_requested = hook  # type: ignore[attr-defined]
        r = robot.move_step(self.step_m)
        assert not r.refused and r.done == pytest.approx(self.step_m, abs=self.tol_m)

    def test_halt_requested_none_means_no_hook(self, robot: Robot) -> None:
        # HasHaltHook: ``halt_requested: Callable[[], bool] | None``.
        self._needs_hook(robot)
        hook = robot.halt_requested  # type: ignore[attr-defined]
        try:
            robot.halt_requested = None  # type: ignore[attr-defined]
            assert not robot.move_step(self.step_m).refused
            assert not robot.rotate(math.pi / 4).refused
        finally:
            robot.halt_requested = hook  # type: ignore[attr-defined]
