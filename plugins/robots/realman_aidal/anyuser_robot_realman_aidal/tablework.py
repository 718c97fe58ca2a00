"""The AIDAL's arm work at one table it is parked at: the right arm wipes, the left arm yields.

:class:`TableWork` is the table translator (g_translate) of a parked AIDAL, whatever brought
the base there: the stand-alone ``realman_aidal_table`` robot builds a table cell and parks at
its origin; the two-plane ``realman_aidal`` parks at a household table by itself
(:mod:`.parking`). It takes the table as an input (top outline in the world, top height, what
stands on it) and the base's parked pose (x, y, yaw), and works in the base frame inside:
the right pad's reach map (:func:`anyuser_robot_realman_aidal.reachmap.table_postures`) is solved
once per table height.

Asymmetric dual-arm coordination as in the paper: the left arm's posture is solved with placo
every control tick (:class:`LeftArmYield`): a joint-space task holds it near its tuck while its
pad is pulled away from the right pad as soon as the arms' 3-D clearance falls below
:data:`YIELD_CLEARANCE_M`. Every right-arm target is checked for the minimum 3-D clearance
between the two arms before it is accepted, a left-arm step that would bring the arms closer
than that is not taken, and the left arm's clearance from the clutter is measured each tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely import affinity

from anyuser.polyline import arclength
from anyuser.robot import ManeuverResult
from anyuser.sim.planar import PlanarToolLimits, PlanarToolTranslator, Translator
from anyuser_robot_realman_aidal.arms import YIELD_CLEARANCE_M, LeftArmYield, RightArmStream
from anyuser_robot_realman_aidal.clutter import LINK_RADIUS_M, RIGHT_RADII_M, nearest_clutter
from anyuser_robot_realman_aidal.reachmap import (
    MIN_ARM_CLEARANCE_M,
    REACH_STEP_M,
    cell_xy,
    lift_for_top,
    table_postures,
)
from anyuser_robot_realman_aidal.urdf_gen import MOP_PAD_SIZE
from anyuser_robot_realman_aidal.wholebody import (
    ARM_JOINTS,
    ARM_VEL_RAD_S,
    WholeBody,
    arm_clearance_m,
    arm_points,
    both_arm_points,
    points_gap_m,
)

__all__ = ["YIELD_CLEARANCE_M", "ParkedTable", "TableLimits", "TableWork"]

TABLE_TOOL_WIDTH_M = MOP_PAD_SIZE[0]  # the pad's narrow side: true in any wiping direction
START_ROOM_M = 0.05  # the pad comes down at least this far inside the free reach, where it can
CELL_CLEARANCE_MARGIN_M = 0.01  # a reach cell's posture is refined by IK within the cell: some room


@dataclass(frozen=True)
class TableLimits:
    """Limits of the table translator."""

    tool_speed_mps: float = 0.10
    yaw_rate_rps: float = 1.0
    min_arm_clearance_m: float = MIN_ARM_CLEARANCE_M
    edge_margin_m: float = 0.02
    keepout_margin_m: float = 0.13  # the pad's half-diagonal: its centre this far off keeps it clear
    ik_tol_m: float = 2e-3
    press_m: float = 0.002


@dataclass(frozen=True)
class ParkedTable:
    """The table a parked AIDAL works at, and where its base stands.

    Attributes:
        outline: The table top (shapely polygon, world x, y).
        top_z_m: The top's height (measured, for a household table).
        clutter: What stands on it (:class:`anyuser.sim.tabletop.Clutter`).
        top_names: Scene entity names that are the table top itself (sensing looks past them).
        base_xy: The parked base's position (world).
        base_yaw_rad: The parked base's heading (world).
        name: The table's name in the scene.
    """

    outline: Any
    top_z_m: float
    clutter: tuple[Any, ...]
    top_names: frozenset[str]
    base_xy: tuple[float, float]
    base_yaw_rad: float
    name: str = "table"

    def to_base(self, xy: Any) -> np.ndarray:
        """World plane points (…×2) into the base frame."""
        c, s = math.cos(self.base_yaw_rad), math.sin(self.base_yaw_rad)
        d = np.asarray(xy, float) - np.asarray(self.base_xy, float)
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)

    def to_world(self, b: Any) -> np.ndarray:
        """Base-frame points (…×2 or …×3: z unchanged) into the world."""
        b = np.asarray(b, float)
        c, s = math.cos(self.base_yaw_rad), math.sin(self.base_yaw_rad)
        x = self.base_xy[0] + c * b[..., 0] - s * b[..., 1]
        y = self.base_xy[1] + s * b[..., 0] + c * b[..., 1]
        return np.stack([x, y, *([b[..., 2]] if b.shape[-1] == 3 else [])], axis=-1)


class _Sensing:
    """``TableSensing`` with the table top known by name (a household table's entity)."""

    def __init__(self, world: Any, top_z_m: float, skip: set[Any], top_names: frozenset[str]):
        from anyuser.sim.tabletop import TableSensing

        self.inner = TableSensing(world, top_z_m, skip)
        self.top_names = top_names

    def height_at(self, xy: np.ndarray) -> float | None:
        return self.inner.height_at(xy, top_names=self.top_names)

    def obstacle_ahead(self, xy: np.ndarray, yaw_rad: float, half_width_m: float, d_m: float) -> bool:
        return self.inner.obstacle_ahead(xy, yaw_rad, half_width_m, d_m, top_names=self.top_names)

    def clearance_under(self, xy: np.ndarray, yaw_rad: float, half_width_m: float) -> float | None:
        return self.inner.clearance_under(xy, yaw_rad, half_width_m)


class TableWork:
    """The right arm wiping a table the base is parked at, the left arm yielding.

    Args:
        world: The SAPIEN world.
        art: The AIDAL articulation (parked: its base joints hold ``table.base_*``).
        table: The table and the parked base pose.
        limits: Translator limits.
        control_dt_s: Control period.
        time_scale: Wall pacing (see :class:`anyuser.sim.planar.PlanarToolLimits`).
        halt_requested: Polled every tick (the robot's own attribute, read through a lambda).

    It takes over the arms with :meth:`begin` (after the caller put them there: the cell
    teleports them, the two-plane robot lowers the pad onto the table).
    """

    def __init__(self, world: Any, art: Any, table: ParkedTable, *, limits: TableLimits | None = None,
                 control_dt_s: float = 1 / 60, time_scale: float = 0.0,
                 halt_requested: Callable[[], bool] = lambda: False):

        self.world, self.art, self.table = world, art, table
        self.limits = L = limits or TableLimits()
        self.joints = {j.name: j for j in art.get_active_joints()}
        self._names = list(self.joints)
        self._pad = next(link for link in art.get_links() if link.name == "r_mop_head")
        self._robot_entities = {link.entity for link in art.get_links()}
        self.control_dt_s = control_dt_s
        self.substeps = max(1, round(control_dt_s / world.timestep_s))
        self.lift_m = lift_for_top(table.top_z_m)
        self.pad_z_m = table.top_z_m - L.press_m  # base frame = world z (the base stands on z = 0)
        self.tuck, self.reach = table_postures(round(self.pad_z_m, 4), round(self.lift_m, 4))
        self._cell_xy, self._step = cell_xy, REACH_STEP_M
        self.wb = WholeBody()
        # an arm point moves at most (chain length) × Σ|Δq| when the joints move by Δq (every
        # lever is shorter than the chain): the arms' gap known at one configuration bounds it
        # at the next, so it is computed only where that bound comes near a threshold
        zero = {n: 0.0 for n in (*ARM_JOINTS["l"], *ARM_JOINTS["r"])}
        self._chain_m = 1.1 * max(float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
                                  for p in both_arm_points(self.wb, zero))
        self._gap_at: tuple[dict[str, float], float] | None = None  # (configuration, its gap)
        self._tick_cap = [float(c) for c in ARM_VEL_RAD_S * control_dt_s]  # rad per control tick
        # the pad keeps its yaw (x along the base's heading): coverage is its sweep, world-aligned
        hx, hy = MOP_PAD_SIZE[0] / 2, MOP_PAD_SIZE[1] / 2
        pad = shapely.box(-hx, -hy, hx, hy)
        self.tool_footprint = affinity.rotate(pad, table.base_yaw_rad, origin=(0, 0), use_radians=True)
        self.halt_requested = halt_requested
        self.tracking_errors_m: list[float] = []
        self.arm_clearances_m: list[float] = []
        self.clutter_clearances_m: list[float] = []  # the left arm and its mop
        self.right_clutter_clearances_m: list[float] = []  # the right arm and its stick (the pad: keep-outs)
        self.contacts: list[str] = []
        self.max_tool_speed_mps = 0.0
        self.sensing = _Sensing(world, table.top_z_m, self._robot_entities, table.top_names)
        arm = self._arm_keepouts()
        keepouts = [(c.name, c.footprint.buffer(L.keepout_margin_m + (0.06 if c.height_m > 0.12 else 0.0))
                     .union(arm.get(c.name, shapely.Polygon()))) for c in table.clutter]
        self.planar = PlanarToolTranslator(
            PlanarToolLimits(L.tool_speed_mps, L.yaw_rate_rps, control_dt_s=control_dt_s,
                             tool_half_width_m=TABLE_TOOL_WIDTH_M / 2, time_scale=float(time_scale)),
            allowed=self._workspace(), keepouts=keepouts, sensing=self.sensing, tick=self._tick,
            halt=self.halt, halt_requested=lambda: bool(self.halt_requested()),
            extra_refusal=self._clearance_refusal,
            workspace_reason="workspace: outside the table or the right arm's reach",
            measured=lambda: self.pad_xyz()[:2],
            under_obstacle=lambda: ManeuverResult(False, 0.0, "the pad does not reach under table objects"))

    # -- set-up ----------------------------------------------------------------------
    def _workspace(self) -> Any:
        h = self._step / 2
        cells = [shapely.box(x - h, y - h, x + h, y + h) for x, y in (self._cell_xy(*k) for k in self.reach)]
        if not cells:
            return shapely.Polygon()
        return self._place(shapely.union_all(cells)).intersection(self._top_for_pad())

    def _top_for_pad(self) -> Any:
        pad = max(MOP_PAD_SIZE[:2]) / 2 + self.limits.edge_margin_m
        return self.table.outline.buffer(-pad, join_style="mitre")

    def _place(self, cells_base: Any) -> Any:
        """Reach cells' union (base frame, where their shared edges are exact) in the world."""
        reach = cells_base.buffer(1e-6).buffer(-0.01)
        reach = affinity.rotate(reach, self.table.base_yaw_rad, origin=(0, 0), use_radians=True)
        return affinity.translate(reach, *self.table.base_xy)

    def _arm_keepouts(self) -> dict[str, Any]:
        """Per object on the table, the reach cells whose posture brings the right arm or its
        stick within the minimum clearance of it (checked once, per posture): the pad may not
        go there, as into the object's own keep-out."""
        h = self._step / 2
        need = self.limits.min_arm_clearance_m + CELL_CLEARANCE_MARGIN_M
        base = {**self.tuck.q, "lift": self.lift_m, "base_x": 0.0, "base_y": 0.0, "base_yaw": 0.0}
        near: dict[str, list[Any]] = {}
        for k, p in self.reach.items():
            q = {**base, **p.q, "lift": self.lift_m}
            gap, name = nearest_clutter(self.table, arm_points(self.wb, q, "r"), RIGHT_RADII_M)
            if gap < need:
                x, y = self._cell_xy(*k)
                near.setdefault(name, []).append(shapely.box(x - h, y - h, x + h, y + h))
        self.cells_near_clutter = sum(len(v) for v in near.values())
        return {name: self._place(shapely.union_all(v)).buffer(0.011) for name, v in near.items()}

    def workspace(self) -> Any:
        """Where the pad may go (:class:`anyuser.robot.HasWorkspace`): the table within reach,
        minus the clutter's keep-outs."""
        return self.planar.reachable()

    @property
    def allowed(self) -> Any:
        return self.planar.allowed

    @property
    def keepouts(self) -> list[Any]:
        return [k for _, k in self.planar.keepouts]

    def start_point(self) -> tuple[float, float]:
        """Where the pad starts: the middle of the free reach (its centroid), clear of the
        clutter's keep-outs by :data:`START_ROOM_M`; else (the reach is not convex, or the
        centroid is near a keep-out) the point farthest inside it, so the pad comes down with
        room on every side."""
        from shapely.ops import polylabel

        free = self.workspace()
        if free.is_empty:
            free = self.allowed
        c = free.centroid
        if not free.covers(c) or free.boundary.distance(c) < START_ROOM_M:
            part = max(getattr(free, "geoms", [free]), key=lambda g: g.area)
            c = polylabel(part, 0.005)
        return (c.x, c.y)

    def nearest_posture(self, xy: Any) -> Any:
        bx, by = self.table.to_base(xy)
        i, j = round((bx - self._cell_xy(0, 0)[0]) / self._step), round(by / self._step)
        key = min(self.reach, key=lambda k: (k[0] - i) ** 2 + (k[1] - j) ** 2)
        return self.reach[key]

    def arm_q(self, xy: Any, left_q: dict[str, float] | None = None) -> dict[str, float]:
        """The arms' joints with the pad on the table at ``xy`` (the reach map's posture refined
        by the stream's IK), the left arm at ``left_q`` (default the tuck), the lift set."""
        xy = np.asarray(xy, float)
        q = {**self.nearest_posture(xy).q, **{n: self.tuck.q[n] for n in ARM_JOINTS["l"]},
             "lift": self.lift_m, **(left_q or {})}
        for n in ("base_x", "base_y", "base_yaw"):
            q[n] = 0.0  # the placo models work in the base frame
        self.ik = RightArmStream(q, self.control_dt_s)
        b = self.table.to_base(xy)
        for _ in range(40):
            self.ik.step(np.array([*b, self.pad_z_m]), iterations=5)
        q.update(self.ik.q())
        return q

    def begin(self, xy: Any, q: dict[str, float], yaw_rad: float = 0.0) -> None:
        """Take over with the arms at ``q`` (base-frame joints, the pad at ``xy`` on the table)."""
        self._q = dict(q)
        self._gap_at = None
        self.ik.set_q({n: q[n] for n in ARM_JOINTS["r"]})
        self.left = LeftArmYield(self._q, self.tuck.q, self.control_dt_s)
        self.planar.place(np.asarray(xy, float), yaw_rad)
        self.contacts.clear()

    def q(self) -> dict[str, float]:
        """The arms' and lift's joint values (base frame)."""
        return dict(self._q)

    # -- control ---------------------------------------------------------------------
    def pad_xyz(self) -> np.ndarray:
        return np.asarray(self._pad.entity.pose.p, float)

    def _tick(self, xy: np.ndarray) -> None:
        q_prev = {**self.ik.q(), **self.left.q()}
        bx, by = self.table.to_base(xy)
        q = self.ik.step(np.array([bx, by, self.pad_z_m]))
        cap = self._tick_cap
        q = {n: q_prev[n] + min(max(q[n] - q_prev[n], -c), c)  # (no numpy per joint and tick)
             for n, c in zip(ARM_JOINTS["r"], cap, strict=True)}
        self.ik.set_q(q)
        self._q.update(q)
        q.update(self._yield_left(np.array([bx, by, self.pad_z_m])))
        for n in (*ARM_JOINTS["r"], *ARM_JOINTS["l"]):
            self.joints[n].set_drive_target(q[n])
            self.joints[n].set_drive_velocity_target((q[n] - q_prev[n]) / self.control_dt_s)
        before = self.pad_xyz()
        self.world.step(self.substeps)
        after = self.pad_xyz()
        self.max_tool_speed_mps = max(self.max_tool_speed_mps,
                                      float(np.linalg.norm(after[:2] - before[:2])) / self.control_dt_s)
        planned = self.table.to_world(self.ik.robot.get_T_world_frame("r_mop_head")[:3, 3])
        self.tracking_errors_m.append(float(np.linalg.norm(after - planned)))
        # both arms' points once a tick: the arm–arm gap and each arm's gap to the clutter
        left, right = both_arm_points(self.wb, self._q)
        self.arm_clearances_m.append(points_gap_m(left, right))
        self._gap_at = (dict(self._q), self.arm_clearances_m[-1])
        self.clutter_clearances_m.append(nearest_clutter(self.table, left, LINK_RADIUS_M)[0])
        self.right_clutter_clearances_m.append(nearest_clutter(self.table, right, RIGHT_RADII_M)[0])
        skip = self.table.top_names | {"ground"}
        self.contacts += self.world.touching(self._robot_entities, skip)

    def _yield_left(self, right_pad_base: np.ndarray) -> dict[str, float]:
        """The left arm's step this tick (velocity-capped); not taken if it would bring the arms
        closer than the minimum clearance (and closer than they are now)."""
        q_prev = self.left.q()
        floor = self._gap_floor_m(self._q)  # (≤ the gap now)
        # the gap itself only where it matters: the yield pushes only inside YIELD_CLEARANCE_M
        bounded = floor >= YIELD_CLEARANCE_M
        now = floor if bounded else arm_clearance_m(self.wb, self._q)
        want = self.left.step(right_pad_base, now)
        cap = self._tick_cap
        q = {n: q_prev[n] + min(max(want[n] - q_prev[n], -c), c)
             for n, c in zip(ARM_JOINTS["l"], cap, strict=True)}
        moved = sum(abs(q[n] - q_prev[n]) for n in q)
        if now - self._chain_m * moved < self.limits.min_arm_clearance_m:  # it could come too close
            if bounded:
                now = arm_clearance_m(self.wb, self._q)
            after = arm_clearance_m(self.wb, {**self._q, **q})
            if after < self.limits.min_arm_clearance_m and after < now:
                q = q_prev
        self.left.set_q(q)
        self._q.update(q)
        return q

    def _gap_floor_m(self, q: dict[str, float]) -> float:
        """A lower bound of the arms' gap at ``q``, from the last one computed (−inf: none)."""
        if self._gap_at is None:
            return -math.inf
        q0, gap = self._gap_at
        return gap - self._chain_m * sum(abs(q.get(n, 0.0) - q0.get(n, 0.0)) for n in q0)

    def _right_arm_gap_m(self, q: dict[str, float]) -> float:
        """Smallest 3-D gap between the right arm with its stick and the clutter. The pad is
        not among them: it wipes beside the clutter, kept off it by the keep-outs."""
        return nearest_clutter(self.table, arm_points(self.wb, q, "r"), RIGHT_RADII_M)[0]

    def start_metrics(self) -> None:
        self._marks = (len(self.arm_clearances_m), len(self.clutter_clearances_m),
                       len(self.tracking_errors_m))

    def job_metrics(self) -> dict[str, float]:
        """Since :meth:`start_metrics`: the smallest arm–arm clearance; the smallest arm–clutter
        clearance (``min_clutter_clearance_m``: both arms' links and the left mop), and each
        arm's (``_left_m``, ``_right_m``); the largest pad tracking error (metres)."""
        a, c, t = getattr(self, "_marks", (0, 0, 0))
        out: dict[str, float] = {}
        if self.arm_clearances_m[a:]:
            out["min_arm_clearance_m"] = round(min(self.arm_clearances_m[a:]), 4)
        left = [x for x in self.clutter_clearances_m[c:] if np.isfinite(x)]
        right = [x for x in self.right_clutter_clearances_m[c:] if np.isfinite(x)]
        if left or right:
            out["min_clutter_clearance_m"] = round(min(left + right), 4)
        if left:
            out["min_clutter_clearance_left_m"] = round(min(left), 4)
        if right:
            out["min_clutter_clearance_right_m"] = round(min(right), 4)
        if self.tracking_errors_m[t:]:
            out["max_tracking_error_m"] = round(max(self.tracking_errors_m[t:]), 4)
        return out

    def _clearance_refusal(self, xy: np.ndarray) -> str | None:
        # the right arm as the reach map has it there, the left arm where it is now (the map's
        # postures carry the tucked left arm: laid over the present one, they hid it)
        there = self.nearest_posture(xy).q
        q = {**self._q, **{n: there[n] for n in ARM_JOINTS["r"]}}
        if arm_clearance_m(self.wb, q) < self.limits.min_arm_clearance_m:
            return "arm clearance: the right arm would come too close to the left"
        return None

    # -- the table mode (anyuser_robot_realman_aidal.floor.WorkMode) ---------------------
    # the pad keeps its yaw: turning changes the working heading, in place (the translator's)
    tool_ahead_m = 0.0  # the pose is the pad's own

    @property
    def translator(self) -> Translator:
        """The primitives' translator: the pad's point on the table."""
        return self.planar

    def free_space(self) -> Any:
        """Where the pad may go (:meth:`workspace`)."""
        return self.workspace()

    def clear_along_m(self, path_xy: Any) -> float | None:
        """The translator's look ahead, in steps, as far as the path goes."""
        length = float(arclength(np.asarray(path_xy, float))[-1])
        last = 0.0
        for d in (0.02, 0.05, 0.1, 0.2, 0.35, 0.5):
            if d > length + 1e-9:
                break
            if self.planar.obstacle_ahead(d):
                return last
            last = d
        return None

    def stow_tool(self, stowed: bool) -> str | None:
        """Nothing to stow at a table: the left arm yields by itself."""
        return None

    def halt(self) -> None:
        """Hold both arms where they are commanded now (the translator's ``halt``)."""
        for n in (*ARM_JOINTS["r"], *ARM_JOINTS["l"]):
            self.joints[n].set_drive_target(self._q[n])
            self.joints[n].set_drive_velocity_target(0.0)

