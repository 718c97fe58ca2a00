"""The AIDAL's base moving at a table with its arms carried above the top (:mod:`.planes` uses
it): the ways there (turn, drive, turn; backing off first where no turn is free; straight in
under the top's edge), each motion's swept base and arms checked before it starts.
"""

from __future__ import annotations

import math
from typing import Any

from anyuser.errors import JobCancelled, WorkPlaneError
from anyuser.polyline import wrap_rad
from anyuser_robot_realman_aidal import parking as pk
from anyuser_robot_realman_aidal.bodies import CarryBody

BACK_OFF_M = (0.25, 0.5, -0.15)  # where no turn is free, back off (or on) this far first, and retry
SHORT_M = 0.20  # a way this short may be driven along the heading, without turning to it


class CarriedDrive:
    """The base's carried-arms motions of one AIDAL (its floor drive, room and furniture)."""

    def __init__(self, robot: CarryBody):
        self.r = robot

    def drive(self, goal: tuple[float, float, float], v: Any, above: float,
                        straight: bool = False, table: Any = None) -> None:
        """The base to ``goal`` with the arms carried (the pads ``above`` the table's top; with no
        view, ``above`` is their height), along :meth:`route` from where it is (each motion
        checked again before it starts)."""
        table = v.table if v is not None else table
        name = table.name if table is not None else "the table"
        top = (v.top_z_m if v is not None else 0.0) + above  # the carried pads' height
        for kind, val in self.route(self.r.base_pose(), goal, top, name, straight):
            if kind == "turn":
                self.turn(val, top, name)
            else:
                self.go(val, top, name, under=name if kind == "go_under" else None)

    def route(self, start: tuple[float, float, float], goal: tuple[float, float, float], top: float,
               name: str, straight: bool = False) -> list[tuple[str, float]]:
        """The motions from ``start`` to ``goal`` with the arms carried (pads at ``top``): turn
        toward it (or away, backing to it: whichever needs the smaller turn, the other if that
        one is refused; a way under :data:`SHORT_M` may be driven along the heading), drive, turn
        to its heading; where no turn there is free, first back straight off (or drive on) by
        :data:`BACK_OFF_M` (a turn near furniture sweeps the carried arms' 0.8 m). ``straight``:
        along the heading only (in or out of the park pose, the base under the top's edge).
        Every motion's swept base and arms checked.

        Raises:
            WorkPlaneError: No way there, and what is in it (the first refusal met).
        """
        x, y, yaw = start
        if straight:
            gx, gy, _ = goal
            # the base is low enough to pass under the top: only the legs, at its corners, are
            # in the way, and a squared approach stays TABLE_GAP_M off the edge
            along = (gx - x) * math.cos(yaw) + (gy - y) * math.sin(yaw)
            steps: list[tuple[str, float]] = []
            if abs(along) > 0.01:
                self.check_go((x, y, yaw), along, top, name, under=name)
                steps.append(("go_under", along))
                x, y = x + along * math.cos(yaw), y + along * math.sin(yaw)
            self.check_turn((x, y, yaw), goal[2], top, name)
            return [*steps, ("turn", goal[2])]
        first: WorkPlaneError | None = None
        for back in (0.0, *BACK_OFF_M):  # negative: forward
            try:
                pre: list[tuple[str, float]] = []
                px, py = x, y
                if back:
                    self.check_go((x, y, yaw), -back, top, name)
                    pre = [("go", -back)]
                    px, py = x - back * math.cos(yaw), y - back * math.sin(yaw)
                return pre + self.ways((px, py, yaw), goal, top, name)
            except WorkPlaneError as exc:
                first = first or exc
        assert first is not None
        raise first

    def ways(self, start: tuple[float, float, float], goal: tuple[float, float, float], top: float,
              name: str) -> list[tuple[str, float]]:
        """:meth:`route`'s turn, drive and turn from ``start`` (no backing off first)."""
        x, y, yaw = start
        gx, gy, gyaw = goal
        d = math.hypot(gx - x, gy - y)
        steps: list[tuple[str, float]] = []
        if d > 0.01:
            bearing = math.atan2(gy - y, gx - x)
            ways = sorted(((bearing, d), (bearing + math.pi, -d)),
                          key=lambda w: abs(wrap_rad(w[0] - yaw)))
            if d < SHORT_M:  # last: no turn, the goal's share along the heading (off by the rest)
                ways.append((yaw, d * math.cos(bearing - yaw)))
            for i, (face, dist) in enumerate(ways):
                try:
                    self.check_turn((x, y, yaw), face, top, name)
                    self.check_go((x, y, face), dist, top, name)
                except WorkPlaneError:
                    if i == len(ways) - 1:
                        raise
                    continue
                steps += [("turn", face), ("go", dist)]
                yaw = face
                x, y = x + dist * math.cos(face), y + dist * math.sin(face)
                break
        self.check_turn((x, y, yaw), gyaw, top, name)
        steps.append(("turn", gyaw))
        return steps

    def check_turn(self, pose: tuple[float, float, float], yaw_goal: float, top: float, name: str) -> float:
        x, y, yaw = pose
        dth = wrap_rad(yaw_goal - yaw)
        k = max(1, math.ceil(abs(dth) / math.radians(10)))
        self.check([self.carry_shape(x, y, yaw + dth * i / k) for i in range(k + 1)], top, name)
        return dth

    def check_go(self, pose: tuple[float, float, float], d: float, top: float, name: str,
                  under: str | None = None) -> None:
        x, y, yaw = pose
        nx, ny = x + d * math.cos(yaw), y + d * math.sin(yaw)
        self.check([self.carry_shape(x, y, yaw), self.carry_shape(nx, ny, yaw)], top, name, hull=True,
                    under=under)

    def turn(self, yaw_goal: float, top: float, name: str) -> None:
        r = self.r
        dth = self.check_turn(r.base_pose(), yaw_goal, top, name)
        if abs(dth) < 1e-3:
            return
        ticks = max(1, math.ceil(abs(dth) / (r.limits.w_max_rps * r.control_dt_s) - 1e-9))
        self.result(r.drive_ticks(0.0, dth / (ticks * r.control_dt_s), ticks), name)

    def go(self, d: float, top: float, name: str, under: str | None = None) -> None:
        r = self.r
        self.check_go(r.base_pose(), d, top, name, under)
        ticks = max(1, math.ceil(abs(d) / (r.limits.v_max_mps * r.control_dt_s) - 1e-9))
        self.result(r.drive_ticks(d / (ticks * r.control_dt_s), 0.0, ticks), name)

    def carry_shape(self, x: float, y: float, yaw: float) -> tuple[Any, Any]:
        return pk.base_box(x, y, yaw), pk.arms_box(x, y, yaw)

    def check(self, shapes: list[tuple[Any, Any]], top: float, name: str, hull: bool = False,
               under: str | None = None) -> None:
        """Refuse (WorkPlaneError) a carried motion whose base leaves the room or meets anything
        but floor items, or whose arms (pads at ``top``) meet anything taller than they are."""
        import shapely

        r = self.r
        base = shapely.union_all([b for b, _ in shapes])
        arms = shapely.union_all([a for _, a in shapes])
        if hull:
            base, arms = base.convex_hull, arms.convex_hull
        if not (r.room.contains(base) and r.room.contains(arms)):
            raise WorkPlaneError(f"cannot reach {name}: the way leaves the room")
        tall = {f.name for f in r.scene.obstacles() if f.height_m > top - 0.04}
        for fname, fp in r.blocking:
            if (base.intersects(fp) and fname != under) or (fname in tall and arms.intersects(fp)):
                raise WorkPlaneError(f"cannot reach {name}: {fname} is in the way")
        t = next((f for f in r.scene.furniture if f.name == under), None)
        if t is not None:  # under the top's edge: only its legs are in the base's way
            if any(base.intersects(leg) for leg in pk.table_legs(t)):
                raise WorkPlaneError(f"cannot reach {name}: a leg of {under} is in the way")

    def result(self, why: str | None, name: str) -> None:
        if why is None:
            return
        if why.startswith("halted"):
            raise JobCancelled(why)
        raise WorkPlaneError(f"stopped on the way to {name}: {why}")
