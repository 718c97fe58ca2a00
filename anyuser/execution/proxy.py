"""The recording proxy macros drive through: the robot's primitives, plus the trajectory (the
tool's, for a tool ahead of the base), the event log and cancellation."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from anyuser.errors import JobCancelled
from anyuser.robot import (
    HasCorridorSensing,
    HasToolAhead,
    HasToolFootprint,
    HasWorkspace,
    ManeuverResult,
    MotionResult,
    Pose2D,
    Robot,
)
from anyuser.tracking import tool_xy

_UNASKED = object()


class RecordingRobot:
    """Wraps a robot: same primitives, plus a trajectory, an event log and cancellation.

    Args:
        robot: The platform robot.
        should_stop: Called before every motion; True cancels the running macro.
        on_event: Called with each recorded event dict.
        tool_ahead: Take a tool that works ahead of the base along the drawing
            (:class:`anyuser.robot.HasToolAhead`; the executor's closed loop). Off, the base is
            driven and its poses are the trajectory, as Algorithm 1 (paper mode) moves the paper's
            robot, whose tool is at its centre.
    """

    def __init__(self, robot: Robot, should_stop: Callable[[], bool] = lambda: False,
                 on_event: Callable[[dict[str, Any]], None] | None = None, *, tool_ahead: bool = True):
        self.inner = robot
        self.name = robot.name
        self.tool_footprint = robot.tool_footprint if isinstance(robot, HasToolFootprint) else None
        self._workspace: Any = _UNASKED
        # the robot senses the corridor a path sweeps (else a ray along its heading)
        self.senses_corridor = isinstance(robot, HasCorridorSensing)
        # (off: the base is driven and reported, as Algorithm 1 moves the paper's robot)
        self._ahead = robot if tool_ahead and isinstance(robot, HasToolAhead) else None
        self.should_stop = should_stop
        self.on_event = on_event
        # the tool's poses (a robot whose tool works ahead of its base: where the tool was)
        self.trajectory: list[tuple[float, ...]] = [tuple(self.tool_pose().to_list())]
        self.events: list[dict[str, Any]] = []

    def event(self, kind: str, **data: Any) -> None:
        """Record an event of ``kind`` at the robot's pose (and pass it on to ``on_event``)."""
        p = self.inner.pose()
        ev = {"type": kind, "pose": p.to_list(), **data}
        self.events.append(ev)
        if self.on_event is not None:
            self.on_event(ev)

    def _check(self) -> None:
        if self.should_stop():
            self.inner.halt()
            raise JobCancelled("job stopped by cancel or e-stop")

    def check_stop(self) -> None:
        """Raise :class:`JobCancelled` (the robot halted) if a cancel or e-stop was asked."""
        self._check()

    def _motion(self, kind: str, result: MotionResult) -> MotionResult:
        pose = tuple(self.tool_pose().to_list())
        self.trajectory.append(pose)
        if self.on_event is not None:  # where the tool is now: a live view's, not the result's
            self.on_event({"type": "moved", "pose": list(pose)})
        if result.refused or result.clamped:
            self.event("safety", primitive=kind, refused=result.refused, clamped=result.clamped,
                        requested=result.requested, done=result.done, reason=result.reason)
        return result

    @property
    def workspace(self) -> Any:
        """Where the tool point may go (None: the robot does not say), asked once per job, when a
        macro first needs it (the job's plane was entered before the executor began)."""
        if self._workspace is _UNASKED:
            self._workspace = self.inner.workspace() if isinstance(self.inner, HasWorkspace) else None
        return self._workspace

    def pose(self) -> Pose2D:
        return self.inner.pose()

    @property
    def ahead_m(self) -> float:
        """How far ahead of the pose point the tool works now (:class:`HasToolAhead`; else 0)."""
        return float(self._ahead.tool_ahead_m) if self._ahead is not None else 0.0

    def fits_at(self, pose: Pose2D) -> bool:
        """Whether the robot, its tool down, fits at ``pose`` (:meth:`HasToolAhead.fits_at`; a
        robot that does not say: True, its own checks refuse what does not)."""
        return bool(self._ahead.fits_at(pose)) if self._ahead is not None else True

    def tool_pose(self) -> Pose2D:
        """Where the tool is, with the base's heading: the point that follows the drawing."""
        p = self.inner.pose()
        ahead = self.ahead_m
        if ahead <= 0.0:
            return p
        x, y = tool_xy(p.xy, p.yaw_rad, ahead)
        return Pose2D(float(x), float(y), p.yaw_rad)

    def move_step(self, d_m: float) -> MotionResult:
        self._check()
        return self._motion("move_step", self.inner.move_step(d_m))

    def rotate(self, dtheta_rad: float) -> MotionResult:
        self._check()
        return self._motion("rotate", self.inner.rotate(dtheta_rad))

    def obstacle_ahead(self, d_m: float) -> bool:
        hit = bool(self.inner.obstacle_ahead(d_m))
        if hit:
            self.event("obstacle", within_m=d_m)
        return hit

    def clear_along_m(self, path_xy: Any) -> float | None:
        """:meth:`anyuser.robot.HasCorridorSensing.clear_along_m` (the robot must have it)."""
        return self.inner.clear_along_m(path_xy)  # type: ignore[attr-defined]

    def clearance_under(self, region: Any = None) -> float | None:
        c = self.inner.clearance_under(region)
        self.event("clearance", clearance_m=c)
        return c

    def under_obstacle_maneuver(self) -> ManeuverResult:
        self._check()
        r = self.inner.under_obstacle_maneuver()
        self.trajectory.append(tuple(self.tool_pose().to_list()))
        self.event("under_obstacle", ok=r.ok, reach_m=r.reach_m, reason=r.reason)
        return r

    def halt(self) -> None:
        self.inner.halt()
