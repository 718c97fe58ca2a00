"""The AIDAL's floor mode: the base drives, the pads mop the floor ahead of it.

:class:`FloorDrive` is the translator of the primitives on the floor (a step is a straight drive
of the base with its swept footprint checked first; a turn sweeps the pads on a 0.645 m radius,
or, where that does not fit, turns with the pads up) and what else the robot is asked in that
mode (its free space, its look along a path, stowing the pads). The robot delegates to it while
it is on the floor and to :class:`~anyuser_robot_realman_aidal.tablework.TableWork` while it
is parked at a table (:class:`~anyuser_robot_realman_aidal.bodies.WorkMode`, the one object per
mode). It reaches the robot through
:class:`~anyuser_robot_realman_aidal.bodies.FloorBody`, the things of the body it needs.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from anyuser.polyline import wrap_rad
from anyuser.robot import ManeuverResult, MotionResult, Pose2D
from anyuser.sim.planar import Translator
from anyuser_robot_realman_aidal.bodies import FloorBody
from anyuser_robot_realman_aidal.travel import lane_opening
from anyuser_robot_realman_aidal.urdf_gen import BASE_SIZE, MOP_PAD_SIZE
from anyuser_robot_realman_aidal.wholebody import MOP_X_M


class FloorDrive:
    """The floor mode of the AIDAL (a :class:`~anyuser_robot_realman_aidal.bodies.WorkMode`; its
    own primitives' translator)."""

    tool_footprint = None  # the mop's width is the job's (no footprint of its own on the floor)
    tool_ahead_m = MOP_X_M  # the mop's centre is this far ahead of the base's

    def __init__(self, body: FloorBody):
        self.body = body

    @property
    def translator(self) -> Translator:
        return self

    # -- the mode -----------------------------------------------------------------------
    def workspace(self) -> Any:
        return None

    def free_space(self) -> Any:
        """Where the stowed robot fits: the room and its furniture."""
        return self.body.travel.free_space()

    def clear_along_m(self, path_xy: Any) -> float | None:
        """The corridor the footprint sweeps along ``path_xy`` against what the cameras see."""
        return self.body.travel.clear_along_m(path_xy)

    def stow_tool(self, stowed: bool) -> str | None:
        return self.body.travel.stow(stowed)

    def start_metrics(self) -> None:
        return None

    def job_metrics(self) -> dict[str, float]:
        return {}

    # -- primitives ---------------------------------------------------------------------
    def pose(self) -> Pose2D:
        return Pose2D(*self.body.base_pose())

    def move_step(self, d_m: float) -> MotionResult:
        b = self.body
        b.travel.settle()
        d = float(d_m)
        x0, y0, yaw = b.commanded_base()
        nx, ny = x0 + d * math.cos(yaw), y0 + d * math.sin(yaw)
        swept = b.footprint(x0, y0, yaw).union(b.footprint(nx, ny, yaw)).convex_hull
        arms = None if b.travel.stowed else b.elbows(x0, y0, yaw).union(b.elbows(nx, ny, yaw)).convex_hull
        if (why := b.refusal(swept, arms=arms)) is not None:
            return MotionResult(0.0, d, refused=True, reason=why)
        ticks = max(1, math.ceil(abs(d) / (b.limits.v_max_mps * b.control_dt_s) - 1e-9))
        if (why := b.drive_ticks(d / (ticks * b.control_dt_s), 0.0, ticks)) is not None:
            x, y, _ = b.commanded_base()
            return MotionResult(math.hypot(x - x0, y - y0) * math.copysign(1, d), d, refused=True, reason=why)
        return MotionResult(d, d)

    def rotate(self, dtheta_rad: float) -> MotionResult:
        b, travel = self.body, self.body.travel
        travel.settle()
        d = float(dtheta_rad)
        x, y, yaw0 = b.commanded_base()
        # the pads swing on a 0.645 m radius: check the whole sweep, every 10°; stowed, everything
        # stays in the disc free space is planned in (the conservative box's corners reach 2 cm
        # further: a robot started where the disc fits could not turn there)
        n = max(1, math.ceil(abs(d) / math.radians(10)))
        arms = None
        if travel.stowed:
            swept = travel.stowed_footprint(x, y)
        else:
            swept = shapely.union_all([b.footprint(x, y, yaw0 + d * k / n) for k in range(n + 1)])
            arms = shapely.union_all([b.elbows(x, y, yaw0 + d * k / n) for k in range(n + 1)])
        stow = False
        if (why := b.refusal(swept, arms=arms)) is not None:
            # no room for the mop's sweep: pads up over the base, turn, pads down, where both fit
            stow = (not travel.stowed and b.refusal(travel.stowed_footprint(x, y)) is None
                    and b.refusal_at(x, y, yaw0 + d, stowed=False) is None)
            if not stow:
                return MotionResult(0.0, d, refused=True, reason=why)
            if (why := travel.stow(True)) is not None:
                return MotionResult(0.0, d, refused=True, reason=f"cannot stow the pads to turn: {why}")
        ticks = max(1, math.ceil(abs(d) / (b.limits.w_max_rps * b.control_dt_s) - 1e-9))
        if (why := b.drive_ticks(0.0, d / (ticks * b.control_dt_s), ticks)) is not None:
            return MotionResult(wrap_rad(b.commanded_base()[2] - yaw0), d, refused=True, reason=why)
        if stow and (why := travel.stow(False)) is not None:
            return MotionResult(d, d, refused=True, reason=f"turned with the pads up; {why}")
        return MotionResult(d, d)

    def obstacle_ahead(self, d_m: float) -> bool:
        r = self.body.range_ahead()
        return r is not None and r <= d_m

    def clearance_under(self, region: Any = None) -> float | None:
        """Free height under the nearest thing ahead, from the points the cameras see on it
        within 25 cm past its front: across the lane, the best opening one pad wide (a table
        leg at one side is not the height under the table). ``region`` a path (a shapely
        LineString, world x, y): under what the footprint first meets along it, in the frame
        of the pose where it meets it (:meth:`Travel.clearance_along`)."""
        if region is not None and region.geom_type == "LineString":
            return self.body.travel.clearance_along(np.asarray(region.coords, float))
        pts = self.body.corridor_points()
        if len(pts) == 0:
            return None
        band = pts[pts[:, 0] <= pts[:, 0].min() + 0.25]
        half = BASE_SIZE[1] / 2 + self.body.limits.footprint_margin_m
        return lane_opening(band[:, 1], band[:, 2], half, MOP_PAD_SIZE[1])

    def under_obstacle_maneuver(self) -> ManeuverResult:
        from anyuser_robot_realman_aidal.maneuver import under_obstacle

        return under_obstacle(self.body)

    def halt(self) -> None:
        """Stop now: hold the measured base pose."""
        self.body.hold_base(self.body.base_pose())
