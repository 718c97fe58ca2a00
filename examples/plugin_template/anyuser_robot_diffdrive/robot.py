"""The robot: AnyUser primitives translated into (v, ω) commands (g_translate).

Every primitive becomes a sequence of velocity commands at ``dt_s``; each command is
clamped to ``v_max_mps`` and ``w_max_rps`` and integrated with unicycle kinematics.
A step that would leave the workspace is refused before anything moves.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from anyuser.robot import ManeuverResult, MotionResult, Pose2D


class DiffDriveRobot:
    """Unicycle model driven by clamped (v, ω) commands.

    Args:
        start: Initial pose (x, y, yaw).
        bounds_m: Workspace (xmin, ymin, xmax, ymax).
        v_max_mps: Linear velocity cap.
        w_max_rps: Yaw-rate cap.
        dt_s: Control period.
    """

    name = "diffdrive"

    def __init__(self, start: Sequence[float] = (0.0, 0.0, 0.0), *,
                 bounds_m: tuple[float, float, float, float] = (-5.0, -5.0, 5.0, 5.0),
                 v_max_mps: float = 0.4, w_max_rps: float = 1.2, dt_s: float = 0.05):
        self.x, self.y, self.yaw = (float(v) for v in start)
        self.bounds_m = bounds_m
        self.v_max_mps = v_max_mps
        self.w_max_rps = w_max_rps
        self.dt_s = dt_s
        self.commands: list[tuple[float, float]] = []  # every (v, ω) sent, for inspection

    def _send(self, v: float, w: float) -> None:
        v = max(-self.v_max_mps, min(self.v_max_mps, v))
        w = max(-self.w_max_rps, min(self.w_max_rps, w))
        self.commands.append((v, w))
        self.yaw = math.atan2(math.sin(self.yaw + w * self.dt_s), math.cos(self.yaw + w * self.dt_s))
        self.x += v * self.dt_s * math.cos(self.yaw)
        self.y += v * self.dt_s * math.sin(self.yaw)

    def pose(self) -> Pose2D:
        return Pose2D(self.x, self.y, self.yaw)

    def move_step(self, d_m: float) -> MotionResult:
        nx, ny = self.x + d_m * math.cos(self.yaw), self.y + d_m * math.sin(self.yaw)
        x0, y0, x1, y1 = self.bounds_m
        if not (x0 <= nx <= x1 and y0 <= ny <= y1):
            return MotionResult(0.0, d_m, refused=True, reason="workspace: outside bounds")
        ticks = max(1, math.ceil(abs(d_m) / (self.v_max_mps * self.dt_s) - 1e-9))
        for _ in range(ticks):
            self._send(d_m / (ticks * self.dt_s), 0.0)
        return MotionResult(d_m, d_m)

    def rotate(self, dtheta_rad: float) -> MotionResult:
        ticks = max(1, math.ceil(abs(dtheta_rad) / (self.w_max_rps * self.dt_s) - 1e-9))
        for _ in range(ticks):
            self._send(0.0, dtheta_rad / (ticks * self.dt_s))
        return MotionResult(dtheta_rad, dtheta_rad)

    def obstacle_ahead(self, d_m: float) -> bool:
        return False  # this template has no range sensor

    def clearance_under(self, region: object = None) -> float | None:
        return None

    def under_obstacle_maneuver(self) -> ManeuverResult:
        return ManeuverResult(False, 0.0, "this robot has no tool that reaches under obstacles")

    def halt(self) -> None:
        self._send(0.0, 0.0)
