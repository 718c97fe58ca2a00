"""A planar tool translator for table robots: AnyUser primitives → a commanded tool point.

An arm that wipes, mops or draws on a plane is the same translator whatever the arm: a
commanded contact point and working heading on the plane, a workspace it must stay in,
keep-outs around the things standing on the plane, speed caps that time every motion, a
halt hook polled every control tick, and a depth view of what is ahead of the tool.
:class:`PlanarToolTranslator` is that part; the plugin brings its IK and physics as one
callable that runs one control period toward a point.

Importing this module imports numpy and shapely only; the SAPIEN side (``TableSensing``)
is whatever the plugin passes in.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import shapely
from numpy.typing import ArrayLike
from shapely.geometry.base import BaseGeometry

from anyuser.polyline import wrap_rad
from anyuser.robot import ManeuverResult, MotionResult, Pose2D
from anyuser.sim.world import CameraPhotos

if TYPE_CHECKING:
    from anyuser.sim.tabletop import TabletopScene

__all__ = ["HALT_REASON", "PlanarSensing", "PlanarToolLimits", "PlanarToolRobot", "PlanarToolTranslator",
           "Translator", "named_keepouts"]

HALT_REASON = "halted: e-stop or cancel"


@dataclass(frozen=True)
class PlanarToolLimits:
    """How a planar tool moves.

    Attributes:
        tool_speed_mps: Linear speed cap of the tool point: a step of ``d`` metres is timed
            over ``|d| / tool_speed_mps`` seconds.
        yaw_rate_rps: Heading rate cap: a turn of ``a`` radians is timed over
            ``|a| / yaw_rate_rps`` seconds.
        control_dt_s: Control period: one ``tick`` call simulates this long.
        tool_half_width_m: Half the tool's width across its heading, for sensing (a round
            pad's radius, a rectangular pad's half narrow side).
        settle_ticks: Control periods run on the final target after each motion.
        time_scale: Wall-clock seconds per simulated second of motion (0: as fast as the
            machine goes; 1: real time, as a served robot's users would see it).
    """

    tool_speed_mps: float
    yaw_rate_rps: float
    control_dt_s: float = 1 / 60
    tool_half_width_m: float = 0.05
    settle_ticks: int = 6
    time_scale: float = 0.0


class PlanarSensing(Protocol):
    """What the translator asks of its sensing (:class:`anyuser.sim.tabletop.TableSensing`
    is one)."""

    def obstacle_ahead(self, xy: np.ndarray, yaw_rad: float, half_width_m: float, d_m: float) -> bool:
        ...

    def clearance_under(self, xy: np.ndarray, yaw_rad: float, half_width_m: float) -> float | None:
        ...


class Translator(Protocol):
    """The primitives of :class:`anyuser.robot.Robot` as a translator carries them out for its
    robot (:class:`PlanarToolRobot`): :class:`PlanarToolTranslator` is one."""

    def pose(self) -> Pose2D: ...

    def move_step(self, d_m: float) -> MotionResult: ...

    def rotate(self, dtheta_rad: float) -> MotionResult: ...

    def obstacle_ahead(self, d_m: float) -> bool: ...

    def clearance_under(self, region: Any = None) -> float | None: ...

    def under_obstacle_maneuver(self) -> ManeuverResult: ...

    def halt(self) -> None: ...


def named_keepouts(scene: TabletopScene, margin_m: float) -> list[tuple[str, BaseGeometry]]:
    """A tabletop scene's keep-outs (:meth:`TabletopScene.keepouts`), each with the name of
    the object it is around, as :class:`PlanarToolTranslator` takes them."""
    return list(zip((c.name for c in scene.clutter), scene.keepouts(margin_m), strict=True))


class PlanarToolTranslator:
    """The planar half of a table robot's translator (g_translate), shared by composition.

    The translator owns the commanded tool point ``cmd_xy`` and heading ``yaw_rad`` on the
    work plane; the plugin owns everything physical. Its contract:

    * ``tick(target_xy)`` runs **one control period** (``limits.control_dt_s``) of the
      plugin's IK and physics toward the world point ``target_xy`` (a numpy array, x, y
      on the plane) and returns. The translator calls it once per period along a
      straight line, then ``limits.settle_ticks`` times on the final point. Joint
      velocity caps, tracking and contact bookkeeping belong in ``tick``.
    * ``halt()`` stops the joints where they are. It is called when ``halt_requested``
      returns True, which is polled before every interpolated tick, so an e-stop or
      cancel stops a motion within one control period.
    * The heading is a working direction: :meth:`rotate` changes it in place (the point
      does not move; ``tick`` still runs, so a plugin whose tool turns can read
      ``yaw_rad`` when it does).
    * Before anything moves, :meth:`move_step` checks the target with :meth:`refusal`:
      outside ``allowed`` (covers), inside a keep-out (names the object), or whatever
      ``extra_refusal`` says. A refused command changes nothing.
    * With ``limits.time_scale`` > 0 every tick is paced against the wall clock, so a
      motion takes at least ``time_scale`` × its simulated time.

    It is a whole translator (the primitives of :class:`anyuser.robot.Robot`): :meth:`pose` is
    the *measured* tool point (``measured``) with ``yaw_rad``, :meth:`halt` the plugin's
    ``halt``; a robot built on :class:`PlanarToolRobot` hands its primitives to it. The
    plugin's ``reset`` teleports its joints and calls :meth:`place`.

    Example::

        class MyArm(PlanarToolRobot):
            def __init__(self, ...):
                self.halt_requested = lambda: False  # the worker reassigns it on the robot
                self.planar = PlanarToolTranslator(
                    PlanarToolLimits(0.1, 1.0, control_dt_s=dt, tool_half_width_m=0.05),
                    allowed=workspace, keepouts=named_keepouts(scene, 0.05),
                    sensing=TableSensing(world, scene.top_z_m, robot_entities),
                    tick=self._tick, halt=self._stop_joints, measured=self.tip_xy,
                    halt_requested=lambda: self.halt_requested(),
                    workspace_reason="workspace: outside the table or the arm's reach")

            def translator(self):
                return self.planar

    Args:
        limits: Speed caps, control period, tool width, pacing.
        allowed: Where the tool point may be (a shapely geometry, world x, y).
        keepouts: ``(name, polygon)`` pairs the tool point must stay out of.
        sensing: Answers ``obstacle_ahead`` and ``clearance_under`` (a ``TableSensing``).
        tick: One control period of IK and physics toward a target point.
        halt: Stop the joints now.
        halt_requested: Polled every tick; True halts the motion (None: never). Pass a
            lambda reading the robot's own attribute if the worker reassigns that one.
        extra_refusal: A further check of a target point; a reason string refuses it.
        workspace_reason: The refusal reason for a point outside ``allowed``.
        xy: Initial commanded point.
        yaw_rad: Initial heading.
        measured: The tool point as simulated (x, y on the plane), what :meth:`pose` reports
            (None: the commanded point).
        under_obstacle: What the tool does about an object ahead it might pass under (None: it
            does not reach under objects on the plane).
    """

    def __init__(self, limits: PlanarToolLimits, *, allowed: BaseGeometry,
                 keepouts: Sequence[tuple[str, BaseGeometry]], sensing: PlanarSensing,
                 tick: Callable[[np.ndarray], Any], halt: Callable[[], Any],
                 halt_requested: Callable[[], bool] | None = None,
                 extra_refusal: Callable[[np.ndarray], str | None] | None = None,
                 workspace_reason: str = "workspace: outside the tool's workspace",
                 xy: ArrayLike = (0.0, 0.0), yaw_rad: float = 0.0,
                 measured: Callable[[], ArrayLike] | None = None,
                 under_obstacle: Callable[[], ManeuverResult] | None = None):
        self.limits = limits
        self.allowed = allowed
        self.keepouts: list[tuple[str, BaseGeometry]] = list(keepouts)
        self.sensing = sensing
        self.halt_requested = halt_requested
        self.extra_refusal = extra_refusal
        self.workspace_reason = workspace_reason
        self._tick = tick
        self._halt = halt
        self._measured = measured
        self._under_obstacle = under_obstacle
        self.cmd_xy = np.array(xy, float)
        self.yaw_rad = float(yaw_rad)

    def place(self, xy: ArrayLike, yaw_rad: float = 0.0) -> None:
        """Set the commanded point and heading without moving (after the plugin teleports)."""
        self.cmd_xy = np.array(xy, float)
        self.yaw_rad = float(yaw_rad)

    # -- checks ----------------------------------------------------------------------
    def refusal(self, xy: ArrayLike) -> str | None:
        """Why the tool point may not go to ``xy`` (None: it may)."""
        xy = np.asarray(xy, float)
        p = shapely.Point(*xy)
        if not self.allowed.covers(p):
            return self.workspace_reason
        for name, k in self.keepouts:
            if k.contains(p):
                return f"keep-out: too close to {name}"
        if self.extra_refusal is not None:
            return self.extra_refusal(xy)
        return None

    def reachable(self) -> BaseGeometry:
        """Where the tool point may go: ``allowed`` minus the keep-outs (what
        :class:`anyuser.robot.HasWorkspace` reports)."""
        keep = [k for _, k in self.keepouts]
        return self.allowed.difference(shapely.union_all(keep)) if keep else self.allowed

    def _halting(self) -> bool:
        return self.halt_requested is not None and bool(self.halt_requested())

    # -- motion ----------------------------------------------------------------------
    def run_to(self, xy: ArrayLike, yaw_rad: float, duration_s: float) -> bool:
        """Move the tool point to ``xy`` in a straight line over ``duration_s`` (whole control
        periods, at least one), settle, and take ``yaw_rad`` as the heading.

        Returns:
            False if ``halt_requested`` stopped it: ``cmd_xy`` is then the last point
            commanded, ``halt`` has been called and the heading is unchanged.
        """
        L = self.limits
        dt = L.control_dt_s
        target = np.array(xy, float)
        n = max(1, math.ceil(duration_s / dt - 1e-9))
        start = self.cmd_xy.copy()
        t0 = time.monotonic()

        def pace(k: int) -> None:  # wall ≥ time_scale × the k periods simulated so far
            if L.time_scale > 0:
                time.sleep(max(0.0, t0 + k * dt * L.time_scale - time.monotonic()))

        for k in range(1, n + 1):
            pace(k - 1)
            if self._halting():
                self.cmd_xy = start + (k - 1) / n * (target - start)
                self._halt()
                return False
            self._tick(start + k / n * (target - start))
        for j in range(L.settle_ticks):  # settle onto the final target
            pace(n + j)
            self._tick(target)
        pace(n + L.settle_ticks)
        self.cmd_xy, self.yaw_rad = target.copy(), wrap_rad(yaw_rad)
        return True

    def move_step(self, d_m: float) -> MotionResult:
        """Advance ``d_m`` along the heading at the tool speed cap; refused (nothing moves)
        if the target fails :meth:`refusal`, refused with the distance done if halted."""
        d = float(d_m)
        target = self.cmd_xy + d * np.array([math.cos(self.yaw_rad), math.sin(self.yaw_rad)])
        if (why := self.refusal(target)) is not None:
            return MotionResult(0.0, d, refused=True, reason=why)
        start = self.cmd_xy.copy()
        if not self.run_to(target, self.yaw_rad, abs(d) / self.limits.tool_speed_mps):
            done = float(np.linalg.norm(self.cmd_xy - start)) * math.copysign(1, d)
            return MotionResult(done, d, refused=True, reason=HALT_REASON)
        return MotionResult(d, d)

    def rotate(self, dtheta_rad: float) -> MotionResult:
        """Turn the working heading by ``dtheta_rad`` in place at the yaw-rate cap; a halt
        leaves the heading as it was."""
        d = float(dtheta_rad)
        if not self.run_to(self.cmd_xy, self.yaw_rad + d, abs(d) / self.limits.yaw_rate_rps):
            return MotionResult(0.0, d, refused=True, reason=HALT_REASON)
        return MotionResult(d, d)

    # -- sensing ---------------------------------------------------------------------
    def obstacle_ahead(self, d_m: float) -> bool:
        """Anything standing on the plane within ``d_m`` ahead of the tool."""
        return self.sensing.obstacle_ahead(self.cmd_xy, self.yaw_rad, self.limits.tool_half_width_m, d_m)

    def clearance_under(self, region: Any = None) -> float | None:
        """Free height under the object just ahead of the tool, None if nothing is there
        (``region`` is not used: the tool senses ahead of itself)."""
        return self.sensing.clearance_under(self.cmd_xy, self.yaw_rad, self.limits.tool_half_width_m)

    # -- the rest of the primitives ----------------------------------------------------
    def pose(self) -> Pose2D:
        """The tool point as simulated (``measured``) and the working heading (a round or
        world-aligned pad wipes the same whatever its yaw about the plane's normal)."""
        p = self.cmd_xy if self._measured is None else np.asarray(self._measured(), float)
        return Pose2D(float(p[0]), float(p[1]), self.yaw_rad)

    def under_obstacle_maneuver(self) -> ManeuverResult:
        """``under_obstacle``'s answer; without one the tool does not go under objects."""
        if self._under_obstacle is None:
            return ManeuverResult(False, 0.0, "the tool does not reach under objects on the plane")
        return self._under_obstacle()

    def halt(self) -> None:
        """Stop the joints now (the plugin's ``halt``)."""
        self._halt()


class PlanarToolRobot(CameraPhotos):
    """A simulated robot whose primitives are those of its active translator, written once here
    rather than forwarded by each robot: a table arm's :class:`PlanarToolTranslator`, or, on a
    robot with modes (a mobile manipulator driving its base on the floor or wiping a table it
    parked at), the one translator object of the mode it is in.

    The robot implements :meth:`translator`; its photo abilities are
    :class:`~anyuser.sim.world.CameraPhotos`'.
    """

    def translator(self) -> Translator:
        """The object that carries out the primitives now."""
        raise NotImplementedError

    def pose(self) -> Pose2D:
        return self.translator().pose()

    def move_step(self, d_m: float) -> MotionResult:
        return self.translator().move_step(d_m)

    def rotate(self, dtheta_rad: float) -> MotionResult:
        return self.translator().rotate(dtheta_rad)

    def obstacle_ahead(self, d_m: float) -> bool:
        return self.translator().obstacle_ahead(d_m)

    def clearance_under(self, region: Any = None) -> float | None:
        return self.translator().clearance_under(region)

    def under_obstacle_maneuver(self) -> ManeuverResult:
        return self.translator().under_obstacle_maneuver()

    def halt(self) -> None:
        self.translator().halt()
