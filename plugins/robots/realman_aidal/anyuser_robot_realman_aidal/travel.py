"""The AIDAL where the mop does not fit: the pads stowed over the base (lifted, arms in) to turn
in place or to drive a detour, lowered again to mop; what the base knows of the room for
detours (the free space of the stowed footprint); the corridor a path sweeps, as the depth
cameras see it.

Mopping, the pads sweep a 0.645 m radius when the base turns in place; stowed, everything of the
robot stays within :func:`stow_radius_m` (0.45 m) of the base's centre, so it turns beside a
wall or a sofa where the mop would hit it.
"""

from __future__ import annotations

import itertools
import math
from functools import lru_cache
from typing import Any

import numpy as np
import shapely

from anyuser.errors import WorkPlaneError
from anyuser_robot_realman_aidal.bodies import TravelBody
from anyuser_robot_realman_aidal.body import FRONT_X_M, ROBOT_HEIGHT_M
from anyuser_robot_realman_aidal.urdf_gen import BASE_SIZE, MOP_PAD_SIZE
from anyuser_robot_realman_aidal.wholebody import (
    MOP_LIFT_M,
    MOP_Y_M,
    Posture,
    WholeBody,
    arm_points,
    head_pose,
    mop_posture,
)

STOW_PAD_M = (0.27, 0.15, 0.30)  # the stowed pads' centres, base frame (x, ±y, z): over the base
LINK_RADIUS_M = 0.045  # the arms' links, as arm_points samples their axes
SAMPLE_M = 0.02  # the corridor check's poses along a path
FLOOR_Z_M = 0.025  # points below this are floor (rugs are 6 mm)
# On their way up and in, the arms swing a little wider than either posture (0.41 m sideways
# measured, links 0.045 m thick): the stowed disc has this much more
TRANSIT_M = 0.03
# The stowed robot seen from above: the base (±0.32 × ±0.225 m) and the arms and pads over it
# (measured on the stowed posture: links back to −0.34 m, pads forward to 0.35 m, ±0.32 m across
# with the links' thickness): behind, ahead, to each side of the base's centre
STOW_BOX_M = (0.34, 0.35, 0.32)
STOW_SOLVE_STEPS = 10  # the stowed posture solved along the pads' way up, in this many steps


@lru_cache(maxsize=1)
def stow_posture() -> Posture:
    """Both pads lifted over the base, flat, the lift where it mops (solved once per process).

    Solved the way the arms get there, along the pads' straight lines up from the mop posture
    (each step seeded by the last): the same IK branch a stow reaches, so a robot put down
    stowed lowers its pads as one that stowed itself does (a free solve can land the right arm
    on its mirrored branch, from which the pads' straight way down is out of reach)."""
    wb = WholeBody()
    q = dict(mop_posture().q)
    x, y, z = STOW_PAD_M
    ends = {"l": np.array([x, y, z]), "r": np.array([x, -y, z])}
    starts = {s: wb.fk(q, f"{s}_mop_head")[:3, 3] for s in ends}
    posture = None
    for k in range(1, STOW_SOLVE_STEPS + 1):
        f = k / STOW_SOLVE_STEPS
        targets = {s: head_pose(*(starts[s] + (ends[s] - starts[s]) * f)) for s in ends}
        posture = wb.solve(targets, lift_m=MOP_LIFT_M, seed_q=q, restarts=1)
        q = dict(posture.q)
    assert posture is not None
    return posture


@lru_cache(maxsize=2)
def mop_elbows(margin_m: float = 0.02) -> tuple[float, float, float, float, float]:
    """Where the mop posture's arms pass wider than the footprint of the base and the pads
    (with ``margin_m``): (x0, x1, half width, z0, z1) in the base frame, the links' thickness
    and the margin included: the shoulders and elbows beside the base's front, 0.6-1.0 m up
    (measured: x -0.09 to 0.20 m, ±0.335 m across with the 2 cm margin). The floor footprint
    leaves them out; what stands that high beside the base meets them (a desk's top, a cabinet,
    a wall)."""
    wb = WholeBody()
    q = mop_posture().q
    pts = np.vstack([arm_points(wb, q, s) for s in ("l", "r")])
    half = MOP_Y_M + MOP_PAD_SIZE[1] / 2 + margin_m
    wide = pts[np.abs(pts[:, 1]) + LINK_RADIUS_M > half]  # (never none: the shoulders sit wider)
    r = LINK_RADIUS_M + margin_m
    return (float(wide[:, 0].min() - r), float(wide[:, 0].max() + r), float(np.abs(wide[:, 1]).max() + r),
            float(wide[:, 2].min() - r), float(wide[:, 2].max() + r))


@lru_cache(maxsize=1)
def stow_radius_m() -> float:
    """How far from the base's centre (horizontally) anything of the robot reaches when stowed:
    the arms' links, the pads' corners, the base's corners."""
    wb = WholeBody()
    q = stow_posture().q
    pts = np.vstack([arm_points(wb, q, s) for s in ("l", "r")])
    r = float(np.hypot(pts[:, 0], pts[:, 1]).max()) + LINK_RADIUS_M
    for s in ("l", "r"):
        T = wb.fk(q, f"{s}_mop_head")
        for dx, dy in itertools.product((-1, 1), (-1, 1)):
            c = T[:3, 3] + T[:3, :3] @ np.array([dx * MOP_PAD_SIZE[0] / 2, dy * MOP_PAD_SIZE[1] / 2, 0.0])
            r = max(r, float(np.hypot(c[0], c[1])))
    return max(r, math.hypot(BASE_SIZE[0] / 2, BASE_SIZE[1] / 2))


class Travel:
    """The stowed posture and the base's knowledge of the room, for one AIDAL."""

    def __init__(self, robot: TravelBody):
        self.r = robot
        self.stowed = False
        self.pending_down = False  # asked to lower where the mop did not fit: lowered when it does

    @property
    def radius_m(self) -> float:
        """The stowed footprint as a disc, with the arms' way there and the translator's margin."""
        return stow_radius_m() + TRANSIT_M + self.r.limits.footprint_margin_m

    def stowed_footprint(self, x: float, y: float) -> Any:
        """The disc the stowed robot stays in whatever its heading (a turn's sweep)."""
        return shapely.Point(x, y).buffer(self.radius_m, quad_segs=8)

    def stowed_box(self, x: float, y: float, yaw: float) -> Any:
        """The stowed robot at a heading: the base and the arms over it, with the margin (a
        straight drive's footprint; the arms' way up is the disc's)."""
        m = self.r.limits.footprint_margin_m
        box = shapely.box(-STOW_BOX_M[0] - m, -STOW_BOX_M[2] - m, STOW_BOX_M[1] + m, STOW_BOX_M[2] + m)
        from shapely import affinity

        return affinity.translate(affinity.rotate(box, yaw, origin=(0, 0), use_radians=True), x, y)

    def stow(self, on: bool) -> str | None:
        """Pads up over the base (``on``) or down to mop; None when done, else why not (nothing
        moved). Stowing needs the stowed disc free where the base stands (the arms' way up),
        lowering the mop's footprint.

        Raises:
            JobCancelled: A halt request stopped the arms on the way.
        """
        from anyuser_robot_realman_aidal.armmoves import ArmMoves

        r = self.r
        self.pending_down = False
        if on == self.stowed:
            return None
        x, y, yaw = r.base_pose()
        if on and (why := r.refusal(self.stowed_footprint(x, y))) is not None:
            # the arms' way up and in swings wider than either posture (the disc): beside a wall
            # they would touch it and stop halfway, neither stowed nor mopping
            return f"the pads cannot go up here: {why}"
        if not on and (why := r.refusal_at(x, y, yaw, stowed=False)) is not None:
            self.pending_down = True
            return f"the mop cannot come down here (lowered where it can): {why}"
        target = stow_posture().q if on else r.posture.q
        try:
            ArmMoves(r).move_pads_to(dict(target))
        except WorkPlaneError as exc:
            return str(exc)
        self.stowed = on
        return None

    def settle(self) -> None:
        """Lower the pads asked to come down before, once the mop fits where the base is."""
        if self.pending_down and self.stowed:
            x, y, yaw = self.r.base_pose()
            if self.r.refusal_at(x, y, yaw, stowed=False) is None:
                self.stow(False)

    def start_free(self) -> None:
        """The robot's start moved where it fits (``start_free``): the nearest free pose, stowed,
        facing the start it was given."""
        r = self.r
        x, y, yaw = r.base_pose()
        if r.refusal_at(x, y, yaw) is None:
            return
        free = self.free_space()
        if free.is_empty:
            return
        from shapely.ops import nearest_points

        p = shapely.Point(x, y)
        q = p if free.contains(p) else nearest_points(free.buffer(-0.01), p)[0]
        face = math.atan2(y - q.y, x - q.x) if p.distance(q) > 1e-3 else yaw
        r.reset((q.x, q.y, face), stowed=True)

    def free_space(self) -> Any:
        """Where the base's centre may be with the stowed footprint clear of the room's walls and
        the furniture it cannot pass under (the scene it was given)."""
        rad = self.radius_m
        free = self.r.room.buffer(-rad, quad_segs=4)
        blocking = [fp for _, fp in self.r.blocking]
        if blocking:
            free = free.difference(shapely.union_all(blocking).buffer(rad, quad_segs=4))
        return free

    def clear_along_m(self, path_xy: Any) -> float | None:
        """How far the base can go along ``path_xy`` (the heading along it) before its footprint
        (the mop's, or the stowed disc) would meet a point the depth cameras see now, between
        the floor and the robot's height; None: clear as far as they see."""
        hit = self._first_hit(path_xy)
        return None if hit is None else hit[0]

    def clearance_along(self, path_xy: Any) -> float | None:
        """Free height under what the footprint first meets along ``path_xy``, measured as
        :meth:`AidalRobot.clearance_under` measures straight ahead, but in the frame of the pose
        on the path where the footprint meets it and across the footprint's whole width (what
        it met may be beside the base, at a pad): the points seen within 25 cm past the nearest,
        the best opening one pad wide. None: nothing met."""
        hit = self._first_hit(path_xy)
        if hit is None:
            return None
        _, p, h, world = hit
        c, sn = math.cos(h), math.sin(h)
        d = world[:, :2] - p
        u, v = d[:, 0] * c + d[:, 1] * sn, -d[:, 0] * sn + d[:, 1] * c
        half = self.r.footprint_half_width_m()
        there = (u >= -BASE_SIZE[0] / 2) & (np.abs(v) <= half)
        if not there.any():
            return None
        u, v, z = u[there], v[there], world[there, 2]
        near = u <= u.min() + 0.25
        return lane_opening(v[near], z[near], half, MOP_PAD_SIZE[1])

    def _first_hit(self, path_xy: Any) -> tuple[float, np.ndarray, float, np.ndarray] | None:
        """Where along ``path_xy`` the footprint first meets a point the cameras see: (the
        distance it is clear to, the pose there (xy, heading), the seen points near the path:
        world x, y and height); None: nothing met."""
        from anyuser.polyline import sample

        r = self.r
        path = np.asarray(path_xy, float)
        if len(path) < 2:
            return None
        T = r.T_world_base()
        pts = r.sensors.points_base(T)
        pts = pts[(pts[:, 2] > FLOOR_Z_M) & (pts[:, 2] < ROBOT_HEIGHT_M)]
        if len(pts) == 0:
            return None
        world = np.column_stack([pts[:, :2] @ T[:2, :2].T + T[:2, 3], pts[:, 2]])
        s, poses = sample(path, SAMPLE_M, r.limits.sensor_range_m)
        # only what lies within the footprint's reach of the path can meet it
        reach = max(self.radius_m, math.hypot(FRONT_X_M, r.footprint_half_width_m())) + 0.05
        lo, hi = poses.min(axis=0) - reach, poses.max(axis=0) + reach
        world = world[np.all((world[:, :2] >= lo) & (world[:, :2] <= hi), axis=1)]
        if len(world) == 0:
            return None
        tangent = np.gradient(poses, axis=0)
        heads = np.arctan2(tangent[:, 1], tangent[:, 0])
        m = r.limits.footprint_margin_m
        lx, ly = BASE_SIZE[0] / 2 + m, BASE_SIZE[1] / 2 + m
        pad_y = r.footprint_half_width_m()
        for k, (p, h) in enumerate(zip(poses, heads, strict=True)):
            d = world[:, :2] - p
            c, sn = math.cos(h), math.sin(h)
            u, v = d[:, 0] * c + d[:, 1] * sn, -d[:, 0] * sn + d[:, 1] * c
            if self.stowed:  # the base and the arms over it
                hit = (u >= -STOW_BOX_M[0] - m) & (u <= STOW_BOX_M[1] + m) & (np.abs(v) <= STOW_BOX_M[2] + m)
            else:
                hit = ((np.abs(u) <= lx) & (np.abs(v) <= ly)) | \
                      ((u > BASE_SIZE[0] / 2) & (u <= FRONT_X_M + m) & (np.abs(v) <= pad_y))
            if hit.any():
                j = max(0, k - 1)
                return float(s[j]), poses[j], float(heads[j]), world
        return None


def lane_opening(lateral_m: np.ndarray, height_m: np.ndarray, half_width_m: float,
                 opening_m: float) -> float | None:
    """The free height under something seen across a lane: the lowest point in each 2 cm of
    the lane's width, then the best opening ``opening_m`` wide (a table leg at one side is
    not the height under the table); None: nothing seen."""
    edges = np.arange(-half_width_m, half_width_m + 1e-9, 0.02)
    lowest = np.full(len(edges) - 1, np.inf)
    idx = np.clip(np.digitize(lateral_m, edges) - 1, 0, len(lowest) - 1)
    np.minimum.at(lowest, idx, height_m)
    w = max(1, round(opening_m / 0.02))
    windows = [lowest[i:i + w].min() for i in range(len(lowest) - w + 1)]
    seen = [v for v in windows if np.isfinite(v)]
    return float(max(seen)) if seen else None
