"""A kinematic planar mobile robot with box obstacles and simulated range sensing.

Pure geometry (shapely), no simulator: the executor and macros are tested against it.
It enforces what every translator must: a linear and a yaw velocity cap (each
command is timed at no more than the cap), a per-step length cap, workspace bounds,
and no motion into an obstacle. Obstacles the robot cannot pass under block motion
and are seen by ``obstacle_ahead``; their free height is what ``clearance_under`` reports.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import shapely
from shapely.geometry.base import BaseGeometry

from anyuser.polyline import wrap_rad
from anyuser.robot import ManeuverResult, MotionResult, Pose2D


@dataclass(frozen=True)
class Box:
    """A box obstacle on the floor.

    Attributes:
        name: For messages.
        center_xy: Footprint centre, metres.
        size_xy: Footprint size, metres.
        yaw_rad: Footprint rotation.
        height_m: Top height.
        clearance_m: Free height under it (a table's under-clearance; 0 = solid to the floor).
        known: It is in the scene the robot was given (the photo shows it); an unknown one
            (put down after the photo) is only sensed, never in :meth:`KinematicRobot.free_space`.
    """

    name: str
    center_xy: tuple[float, float]
    size_xy: tuple[float, float]
    yaw_rad: float = 0.0
    height_m: float = 0.75
    clearance_m: float = 0.0
    known: bool = True

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Box:
        """A box from JSON (``name``, ``center_xy``, ``size_xy``, optional ``yaw_rad``,
        ``height_m``, ``clearance_m``), as ``--option boxes=[...]`` or a demo scene gives it."""
        return cls(str(d.get("name", "box")), tuple(d["center_xy"]), tuple(d["size_xy"]),
                   float(d.get("yaw_rad", 0.0)), float(d.get("height_m", 0.75)),
                   float(d.get("clearance_m", 0.0)), bool(d.get("known", True)))

    def footprint(self) -> BaseGeometry:
        w, h = self.size_xy[0] / 2, self.size_xy[1] / 2
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        pts = [(self.center_xy[0] + x * c - y * s, self.center_xy[1] + x * s + y * c)
               for x, y in ((-w, -h), (w, -h), (w, h), (-w, h))]
        return shapely.Polygon(pts)


class KinematicRobot:
    """Differential-drive-like kinematic robot.

    Args:
        start: Initial pose.
        boxes: Obstacles (:class:`Box` or its JSON dict).
        bounds_m: Workspace (xmin, ymin, xmax, ymax) the robot's centre must stay in.
        radius_m: Footprint radius.
        height_m: Robot height: boxes with less free height under them block it.
        v_max_mps: Linear velocity cap.
        w_max_rps: Yaw-rate cap.
        max_step_m: Longest single move_step; longer requests are clamped.
        sensor_range_m: Range of the simulated depth sensing.
        tool_height_m: Lowest free height the tool can work under.
        tool_reach_m: How far the tool reaches under an obstacle.
        time_scale: Wall-clock seconds slept per second of motion (0: instant). With 1.0
            the robot moves in real time, as a worker's clients would see a real one.
        control_dt_s: The control tick: with a ``halt_requested`` hook set (a worker sets it:
            :class:`anyuser.robot.HasHaltHook`) a motion advances tick by tick and polls it at
            each, so e-stop and cancel stop it part-way, as on the simulated robots.
    """

    name = "kinematic"

    def __init__(self, start: Pose2D | Sequence[float] = (0.0, 0.0, 0.0),
                 boxes: Sequence[Box | Mapping[str, Any]] = (), *,
                 bounds_m: tuple[float, float, float, float] = (-10.0, -10.0, 10.0, 10.0),
                 radius_m: float = 0.25, height_m: float = 1.2, v_max_mps: float = 0.30,
                 w_max_rps: float = 1.0, max_step_m: float = 0.10, sensor_range_m: float = 3.0,
                 tool_height_m: float = 0.10, tool_reach_m: float = 0.40, time_scale: float = 0.0,
                 control_dt_s: float = 1 / 60):
        p = start if isinstance(start, Pose2D) else Pose2D(*map(float, start))
        self._x, self._y, self._yaw = p.x_m, p.y_m, p.yaw_rad
        self.boxes = tuple(b if isinstance(b, Box) else Box.from_dict(b) for b in boxes)
        self._prints = [(b, b.footprint()) for b in self.boxes]
        for _, fp in self._prints:
            shapely.prepare(fp)
        self.bounds_m = bounds_m
        self.radius_m = radius_m
        self.height_m = height_m
        self.v_max_mps = v_max_mps
        self.w_max_rps = w_max_rps
        self.max_step_m = max_step_m
        self.sensor_range_m = sensor_range_m
        self.tool_height_m = tool_height_m
        self.tool_reach_m = tool_reach_m
        self.elapsed_s = 0.0
        self.time_scale = float(time_scale)
        self.halts = 0
        self.under_swept: list[BaseGeometry] = []
        self.control_dt_s = float(control_dt_s)
        self.halt_requested: Callable[[], bool] | None = None

    def scenery_footprints(self) -> list[BaseGeometry]:
        """The boxes' footprints (for plots and recordings)."""
        return [fp for _, fp in self._prints]

    def _spend(self, motion_s: float) -> None:
        self.elapsed_s += motion_s
        if self.time_scale > 0:
            time.sleep(motion_s * self.time_scale)

    # -- primitives ---------------------------------------------------------------
    def pose(self) -> Pose2D:
        return Pose2D(self._x, self._y, self._yaw)

    def move_step(self, d_m: float) -> MotionResult:
        d = float(d_m)
        clamped = abs(d) > self.max_step_m
        step = math.copysign(min(abs(d), self.max_step_m), d)
        nx = self._x + step * math.cos(self._yaw)
        ny = self._y + step * math.sin(self._yaw)
        x0, y0, x1, y1 = self.bounds_m
        if not (x0 <= nx <= x1 and y0 <= ny <= y1):
            return MotionResult(0.0, d, clamped, True, "workspace: outside the room bounds")
        body = shapely.Point(nx, ny)
        for box, fp in self._prints:
            if self._blocks(box) and fp.distance(body) < self.radius_m - 1e-9:
                return MotionResult(0.0, d, clamped, True, f"collision: would hit {box.name}")
        x0, y0, c, s = self._x, self._y, math.cos(self._yaw), math.sin(self._yaw)
        done = self._ticks(step, self.v_max_mps,  # the command never exceeds v_max
                           lambda t: self._move_to(x0 + t * c, y0 + t * s))
        if done != step:
            return MotionResult(done, d, clamped, True, "halted: e-stop or cancel")
        return MotionResult(step, d, clamped, False, "step length capped" if clamped else "")

    def rotate(self, dtheta_rad: float) -> MotionResult:
        d = float(dtheta_rad)
        yaw0 = self._yaw
        done = self._ticks(d, self.w_max_rps, lambda a: self._turn_to(yaw0 + a))
        if done != d:
            return MotionResult(done, d, False, True, "halted: e-stop or cancel")
        return MotionResult(d, d)

    def drive(self, v_mps: float, w_rps: float, dt_s: float) -> str | None:
        """One velocity command (:class:`anyuser.robot.HasVelocityDrive`): (v, ω) clamped to the
        caps, integrated on an arc for ``dt_s``; refused, nothing moved, where it would leave the
        bounds or come within its radius of a box it cannot pass under."""
        v = max(-self.v_max_mps, min(self.v_max_mps, float(v_mps)))
        w = max(-self.w_max_rps, min(self.w_max_rps, float(w_rps)))
        dt = max(0.0, float(dt_s))
        yaw1 = self._yaw + w * dt
        if abs(w * dt) > 1e-9:  # exact arc: the chord at the mean heading, shortened
            chord = 2 * v / w * math.sin(w * dt / 2)
        else:
            chord = v * dt
        mid = self._yaw + w * dt / 2
        nx, ny = self._x + chord * math.cos(mid), self._y + chord * math.sin(mid)
        x0, y0, x1, y1 = self.bounds_m
        if not (x0 <= nx <= x1 and y0 <= ny <= y1):
            return "workspace: outside the room bounds"
        body = shapely.Point(nx, ny)
        for box, fp in self._prints:
            if self._blocks(box) and fp.distance(body) < self.radius_m - 1e-9:
                return f"collision: would hit {box.name}"
        self._x, self._y, self._yaw = nx, ny, wrap_rad(yaw1)
        self._spend(dt)
        return None

    def _move_to(self, x: float, y: float) -> None:
        self._x, self._y = x, y

    def _turn_to(self, yaw: float) -> None:
        self._yaw = wrap_rad(yaw)

    def _ticks(self, total: float, rate: float, place: Callable[[float], None]) -> float:
        """Carry out a motion of ``total`` at ``rate`` (per second) through ``place(done)``:
        at once without a halt hook, else one control tick at a time, polling the hook before
        each tick (a halt stops it where it is). Returns how much was done."""
        hook = self.halt_requested
        if hook is None:
            place(total)
            self._spend(abs(total) / rate)
            return total
        per_tick = rate * self.control_dt_s
        n = max(1, math.ceil(abs(total) / per_tick - 1e-9))
        done = 0.0
        for k in range(1, n + 1):
            if hook():
                self.halt()
                return done
            done = total * k / n
            place(done)
            self._spend(abs(total) / n / rate)
        return total

    def obstacle_ahead(self, d_m: float) -> bool:
        hit = self._nearest_hit(blocking_only=True)
        return hit is not None and hit[1] <= d_m

    def clearance_under(self, region: BaseGeometry | None = None) -> float | None:
        if region is not None:
            under = [b.clearance_m for b, fp in self._prints if fp.intersects(region)]
            return min(under) if under else None
        hit = self._nearest_hit(blocking_only=False)
        return None if hit is None else hit[0].clearance_m

    def under_obstacle_maneuver(self) -> ManeuverResult:
        hit = self._nearest_hit(blocking_only=False)
        if hit is None or hit[1] > self.tool_reach_m + 0.5:
            return ManeuverResult(False, 0.0, "no obstacle ahead to work under")
        box, dist = hit
        if box.clearance_m < self.tool_height_m:
            return ManeuverResult(False, 0.0, f"{box.name}: {box.clearance_m:.2f} m is too low "
                                               f"for the tool ({self.tool_height_m:.2f} m)")
        reach = self.tool_reach_m
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        fx, fy = self._x + self.radius_m * c, self._y + self.radius_m * s
        swept = shapely.LineString([(fx, fy), (fx + (dist + reach) * c, fy + (dist + reach) * s)])
        self.under_swept.append(swept.buffer(0.15, cap_style="flat"))
        self.elapsed_s += 2 * (dist + reach) / self.v_max_mps
        return ManeuverResult(True, reach, "")

    def halt(self) -> None:
        self.halts += 1

    # -- what it knows and senses (detours, the corridor check) -------------------------
    @property
    def body_radius_m(self) -> float:
        return self.radius_m

    def free_space(self) -> BaseGeometry:
        """The room bounds minus the known boxes it cannot pass under, inflated by its radius."""
        blocking = [fp for b, fp in self._prints if self._blocks(b) and b.known]
        room = shapely.box(*self.bounds_m)
        if not blocking:
            return room
        return room.difference(shapely.union_all(blocking).buffer(self.radius_m, quad_segs=4))

    def clear_along_m(self, path_xy: Any) -> float | None:
        """How far along ``path_xy`` (sampled every 1 cm, within the sensor's range) the footprint
        stays clear of the boxes it cannot pass under."""
        import numpy as np

        from anyuser.polyline import sample

        blocking = [fp for b, fp in self._prints if self._blocks(b)]
        path = np.asarray(path_xy, float)
        if not blocking or len(path) < 2:
            return None
        s, pts = sample(path, 0.01, self.sensor_range_m)
        d = shapely.distance(shapely.union_all(blocking), shapely.points(pts))
        hit = np.flatnonzero(d < self.radius_m - 1e-9)
        # the last sample still free: never more than the true distance
        return None if len(hit) == 0 else float(s[max(0, hit[0] - 1)])

    # -- sensing --------------------------------------------------------------------
    def _blocks(self, box: Box) -> bool:
        return box.clearance_m < self.height_m

    def _nearest_hit(self, *, blocking_only: bool) -> tuple[Box, float] | None:
        """Nearest box along three rays from the robot's front (centre and both sides)."""
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        best: tuple[Box, float] | None = None
        for lat in (-0.9 * self.radius_m, 0.0, 0.9 * self.radius_m):
            fwd = math.sqrt(max(self.radius_m ** 2 - lat ** 2, 0.0))
            ox = self._x + fwd * c - lat * s
            oy = self._y + fwd * s + lat * c
            ray = shapely.LineString([(ox, oy), (ox + self.sensor_range_m * c,
                                                 oy + self.sensor_range_m * s)])
            origin = shapely.Point(ox, oy)
            for box, fp in self._prints:
                if blocking_only and not self._blocks(box):
                    continue
                if not fp.intersects(ray):
                    continue
                dist = origin.distance(fp.intersection(ray))
                if best is None or dist < best[1]:
                    best = (box, dist)
        return best
