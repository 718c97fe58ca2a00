"""How the two-plane AIDAL goes from the floor to a table and back: find the table in front of
the base, measure its height, plan the park pose at its nearest edge, carry the arms over it,
drive there and put the right pad down (and the reverse).

The geometry is pure (:func:`find_table`, :func:`park_plans`: shapely, no SAPIEN), so it is
tested on its own; :class:`~anyuser_robot_realman_aidal.planes.AidalPlanes` runs it on the
robot. The table's outline and what stands on it come from the simulated scene, as the floor
translator's own collision refusals do; its height is measured from the head depth camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely import affinity
from shapely.ops import nearest_points

from anyuser_robot_realman_aidal.urdf_gen import BASE_SIZE, MOP_PAD_SIZE
from anyuser_robot_realman_aidal.wholebody import MOP_X_M, MOP_Y_M

TABLE_KINDS = ("table", "desk")
TABLE_RANGE_M = 1.2  # a table whose edge is this close to the base's front is "in front"
TABLE_BEARING_RAD = math.radians(75)  # ...and this far off the heading at most
TABLE_GAP_M = 0.03  # parked: the base's front this far from the edge
STAGING_M = 0.45  # the last approach: straight in from this far back, squared to the edge
REACH_CENTRE_Y_M = -0.30  # the right pad's reach map is centred this far right of the base
REACH_HALF_M = 0.30  # ...and about this wide each side along the edge
# where the arms are while carried or moving between floor and table (base frame x from, x to,
# half width): the elbows reach out to ±0.46 m and back over the column
ARMS_BOX = (-0.25, 0.66, 0.48)
MOP_HALF_M = MOP_PAD_SIZE[0] / 2  # a pad's half length along the heading
CARRY_ABOVE_TOP_M = 0.12  # the pad this far above the top while the base moves at the table


@dataclass(frozen=True)
class ParkPlan:
    """Where the base parks at a table.

    Attributes:
        table: The furniture (:class:`anyuser.sim.household.Furniture`).
        pose: The park pose (x, y, yaw): squared to the edge, the front ``TABLE_GAP_M`` from it.
        staging: The pose ``STAGING_M`` back from it, same heading (the straight last approach).
        edge: The edge's two corners (world).
    """

    table: Any
    pose: tuple[float, float, float]
    staging: tuple[float, float, float]
    edge: tuple[tuple[float, float], tuple[float, float]]


def base_box(x: float, y: float, yaw: float, margin_m: float = 0.02) -> Any:
    lx, ly, _ = BASE_SIZE
    box = shapely.box(-lx / 2 - margin_m, -ly / 2 - margin_m, lx / 2 + margin_m, ly / 2 + margin_m)
    return affinity.translate(affinity.rotate(box, yaw, origin=(0, 0), use_radians=True), x, y)


def arms_box(x: float, y: float, yaw: float) -> Any:
    """Where the carried arms are, over the floor (they are above the table's top)."""
    x0, x1, h = ARMS_BOX
    box = shapely.box(x0, -h, x1, h)
    return affinity.translate(affinity.rotate(box, yaw, origin=(0, 0), use_radians=True), x, y)


def pads_box(x: float, y: float, yaw: float, margin_m: float = 0.02) -> Any:
    """Where the two pads are on the floor in the mop posture."""
    x0, x1 = MOP_X_M - MOP_HALF_M - margin_m, MOP_X_M + MOP_HALF_M + margin_m
    h = MOP_Y_M + MOP_PAD_SIZE[1] / 2 + margin_m
    box = shapely.box(x0, -h, x1, h)
    return affinity.translate(affinity.rotate(box, yaw, origin=(0, 0), use_radians=True), x, y)


def table_legs(table: Any, leg_m: float = 0.025) -> list[Any]:
    """The legs of a top on legs as the household scene builds them: a square post of half
    side ``leg_m`` at each corner, ``leg_m`` in from both sides."""
    w, d = table.size_xy
    c, s = math.cos(table.yaw_rad), math.sin(table.yaw_rad)
    out = []
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        dx, dy = sx * (w / 2 - leg_m), sy * (d / 2 - leg_m)
        fx, fy = table.center_xy[0] + dx * c - dy * s, table.center_xy[1] + dx * s + dy * c
        out.append(shapely.box(fx - leg_m, fy - leg_m, fx + leg_m, fy + leg_m))
    return out


def find_table(scene: Any, pose: tuple[float, float, float]) -> Any | None:
    """The table in front of the base: the nearest top on legs (a table or desk) whose outline
    is within :data:`TABLE_RANGE_M` of the base's front and :data:`TABLE_BEARING_RAD` of its
    heading. None: there is none."""
    x, y, yaw = pose
    h = np.array([math.cos(yaw), math.sin(yaw)])
    front = np.array([x, y]) + BASE_SIZE[0] / 2 * h
    best, best_d = None, math.inf
    for f in scene.furniture:
        if f.kind not in TABLE_KINDS or f.clearance_m <= 0:
            continue
        fp = f.footprint
        d = float(fp.distance(shapely.Point(*front)))
        near = np.asarray(nearest_points(fp, shapely.Point(*front))[0].coords[0])
        v = near - np.array([x, y])
        if d > TABLE_RANGE_M or (np.hypot(*v) > 1e-9 and
                                 abs(math.atan2(h[0] * v[1] - h[1] * v[0], h @ v)) > TABLE_BEARING_RAD):
            continue
        if d < best_d:
            best, best_d = f, d
    return best


def park_pose(table: Any, pose: tuple[float, float, float], room: Any,
              blocking: list[tuple[str, Any]]) -> ParkPlan | str:
    """Where to park at ``table`` from ``pose``: at its edge nearest the base, squared to it, the
    front :data:`TABLE_GAP_M` away, slid along the edge so the right arm's reach lies over the
    top (and clear of anything beside the table). A string: why there is no such pose."""
    plans = park_plans(table, pose, room, blocking)
    return plans[0] if isinstance(plans, list) else plans


def park_plans(table: Any, pose: tuple[float, float, float], room: Any,
               blocking: list[tuple[str, Any]]) -> list[ParkPlan] | str:
    """Every park pose at ``table`` as :func:`park_pose` makes them, best first: the edges the
    base is outside of, nearest first, each at its slides (none first). A string: why none."""
    fp = table.footprint
    ring = np.asarray(fp.exterior.coords)[:-1]
    c = np.asarray(fp.centroid.coords[0])
    p = np.array(pose[:2])
    edges = []
    for i in range(len(ring)):
        a, b = ring[i], ring[(i + 1) % len(ring)]
        e = (b - a) / np.linalg.norm(b - a)
        n = np.array([e[1], -e[0]])
        if (a - c) @ n < 0:
            n = -n  # outward
        if (p - a) @ n <= 0:
            continue  # the base is not on this edge's outer side
        edges.append((float(shapely.LineString([a, b]).distance(shapely.Point(*p))), a, b, e, n))
    if not edges:
        return f"the base stands over {table.name}: no edge to park at"
    reasons: list[str] = []
    plans: list[ParkPlan] = []
    for _, a, b, e, n in sorted(edges, key=lambda t: t[0]):
        L = float(np.linalg.norm(b - a))
        yaw = math.atan2(-n[1], -n[0])
        left = np.array([-math.sin(yaw), math.cos(yaw)])
        off = REACH_CENTRE_Y_M * float(left @ e)  # the reach centre's offset along the edge
        lo, hi = min(REACH_HALF_M, L / 2), max(L - REACH_HALF_M, L / 2)
        s_c = float(np.clip((p - a) @ e + off, lo, hi))
        back = BASE_SIZE[0] / 2 + TABLE_GAP_M
        for shift in (0.0, 0.1, -0.1, 0.2, -0.2, 0.3, -0.3):
            s = float(np.clip(s_c + shift, lo, hi))
            q = a + (s - off) * e + back * n
            body = base_box(q[0], q[1], yaw)
            why = _blocked(body, room, blocking, table.name)
            if why is None:
                st = q + STAGING_M * n
                plan = ParkPlan(table, (float(q[0]), float(q[1]), yaw), (float(st[0]), float(st[1]), yaw),
                                ((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))))
                if all(math.dist(plan.pose[:2], p.pose[:2]) > 0.02 for p in plans):
                    plans.append(plan)
            else:
                reasons.append(why)
    return plans or f"no room to park at {table.name}: {reasons[0]}"


def _blocked(shape: Any, room: Any, blocking: list[tuple[str, Any]], table: str) -> str | None:
    if not room.contains(shape):
        return "the park pose is outside the room"
    for name, b in blocking:
        if name != table and shape.intersects(b):
            return f"{name} is in the way"
    return None


def measured_top_m(points_world: np.ndarray, outline: Any) -> float | None:
    """The top's height from depth points (N×3, world): the most common height (1 cm bins, then
    the median of the points within 1 cm of it) of the points over the table's outline, less 3 cm
    from its edges. Clutter stands above it, the floor below. None: under 20 points there."""
    pts = np.asarray(points_world, float)
    pts = pts[np.isfinite(pts).all(axis=1) & (pts[:, 2] > 0.2) & (pts[:, 2] < 1.3)]
    if not len(pts):
        return None
    inner = outline.buffer(-0.03)
    pts = pts[shapely.contains_xy(inner, pts[:, 0], pts[:, 1])]
    if len(pts) < 20:
        return None
    bins = np.round(pts[:, 2] / 0.01).astype(int)
    vals, counts = np.unique(bins, return_counts=True)
    mode = vals[int(np.argmax(counts))] * 0.01
    return float(np.median(pts[np.abs(pts[:, 2] - mode) <= 0.01, 2]))
