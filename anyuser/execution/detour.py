"""Detours: when a stroke is blocked, a way through free space to the first point of the stroke
beyond the obstacle that the robot can reach.

Free space is what the robot knows for its base this job (:class:`FreeSpace`): the scene it
was given (:class:`anyuser.robot.HasFreeSpace`, already inflated by its footprint), what it has
sensed on the way (where a corridor check stopped it), and the user's keep-outs, all inflated
by a planning margin. The way is the shortest one in that polygon, from a visibility graph
(extremitypathfinder); ``bench/detour.py`` measures it against OMPL's sampling planners.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient
from shapely.ops import nearest_points

from anyuser.polyline import arclength, sample

log = logging.getLogger(__name__)

MARGIN_M = 0.05  # beyond the footprint: a way that grazes an inflated corner is not driven
SAMPLE_M = 0.05  # rejoin candidates along the stroke


@dataclass
class Detour:
    """One detour: its own record in a job's result.

    Attributes:
        index: Detours of the job, in order.
        after_segment: The segment whose way was blocked.
        why: What blocked it (the segment's status and detail).
        status: ``driven`` (it reached the stroke again), ``no_way`` (none in free space),
            ``stopped`` (blocked on the way, and no way around that either), ``approach``
            (the way to a stroke's start, not scored).
        rejoin_segment: Where it joined the stroke again (None: it did not).
        rejoin_xy: The point of the stroke it joined at.
        length_m: The planned way's length.
        driven_m: How far the robot drove on it.
        waypoints: The planned way, [[x, y], …].
        trajectory_range: [first, last) indices of the detour in the job's trajectory.
    """

    index: int
    after_segment: int
    why: str
    status: str = "no_way"
    rejoin_segment: int | None = None
    rejoin_xy: list[float] | None = None
    length_m: float = 0.0
    driven_m: float = 0.0
    waypoints: list[list[float]] = field(default_factory=list)
    trajectory_range: tuple[int, int] = (0, 0)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["trajectory_range"] = list(self.trajectory_range)
        return d


class FreeSpace:
    """Where the robot's pose point may go this job.

    Args:
        known: The robot's own free space (None: it knows none; then everything within
            ``extent`` is free until sensed otherwise).
        keepouts: The user's keep-outs (never entered).
        body_radius_m: The footprint as a disc: keep-outs and sensed obstacles are inflated by it.
        extent: Where to plan when the robot knows no free space (a shapely geometry).
        margin_m: Planning margin beyond the footprint.
    """

    def __init__(self, known: BaseGeometry | None, keepouts: Sequence[BaseGeometry], *,
                 body_radius_m: float, extent: BaseGeometry | None = None, margin_m: float = MARGIN_M):
        self.body_radius_m = body_radius_m
        self.margin_m = margin_m
        base = known if known is not None else extent
        if base is None:
            raise ValueError("a free space needs the robot's own or an extent to plan in")
        self._base = base
        inflate = body_radius_m + margin_m
        self._blocked: list[BaseGeometry] = [k.buffer(inflate, quad_segs=4) for k in keepouts]
        self._region: BaseGeometry | None = None
        self._graphs: dict[int, Any] = {}  # the region's visibility graphs, until it changes

    def way(self, start: Sequence[float] | np.ndarray,
            goal: Sequence[float] | np.ndarray) -> np.ndarray | None:
        """:func:`shortest_way` in the free region now (its graphs prepared once)."""
        return shortest_way(self.region, start, goal, graphs=self._graphs)

    def add_obstacle(self, at_xy: Sequence[float] | np.ndarray, radius_m: float | None = None) -> None:
        """Something sensed at ``at_xy`` (a point of it): pose points within the footprint of it
        are not free."""
        r = (radius_m if radius_m is not None else self.body_radius_m) + self.margin_m
        self._blocked.append(shapely.Point(*at_xy[:2]).buffer(r, quad_segs=4))
        self._region = None
        self._graphs = {}

    @property
    def region(self) -> BaseGeometry:
        """The free region now (planning margin applied)."""
        if self._region is None:
            free = self._base.buffer(-self.margin_m, quad_segs=4) if self.margin_m > 0 else self._base
            if self._blocked:
                free = free.difference(shapely.union_all(self._blocked))
            self._region = free.simplify(0.005)
            shapely.prepare(self._region)
        return self._region

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Which of the points (N×2) are free."""
        xy = np.atleast_2d(np.asarray(xy, float))
        return shapely.contains_xy(self.region, xy[:, 0], xy[:, 1])


def _component(region: BaseGeometry, xy: np.ndarray, snap_m: float) -> tuple[int, Any, np.ndarray] | None:
    """The polygon of ``region`` that holds ``xy`` (or one within ``snap_m`` of it, with the
    point moved just inside): (its index, it, the point)."""
    polys = list(getattr(region, "geoms", [region]))
    p = shapely.Point(*xy)
    if not polys:
        return None
    k = min(range(len(polys)), key=lambda i: polys[i].distance(p))
    best = polys[k]
    if best.is_empty or best.distance(p) > snap_m:
        return None
    if best.contains(p):
        return k, best, np.asarray(xy, float)
    # just inside: the nearest boundary point, nudged toward the inside
    inner = best.buffer(-0.005)
    if inner.is_empty:
        return None
    q = nearest_points(inner, p)[0]
    return k, best, np.array([q.x, q.y])


def _graph(poly: Any) -> Any:
    """The visibility graph of one free polygon, prepared (the costly part: once per polygon)."""
    from extremitypathfinder import PolygonEnvironment

    poly = orient(poly, 1.0)  # exterior counter-clockwise, holes clockwise
    env = PolygonEnvironment()
    env.store(np.asarray(poly.exterior.coords[:-1]), [np.asarray(h.coords[:-1]) for h in poly.interiors],
              validate=False)
    env.prepare()
    return env


def shortest_way(region: BaseGeometry, start: Sequence[float] | np.ndarray,
                 goal: Sequence[float] | np.ndarray, *, snap_m: float = 0.10,
                 graphs: dict[int, Any] | None = None) -> np.ndarray | None:
    """The shortest way from ``start`` to ``goal`` inside ``region`` (visibility graph), as
    waypoints (N×2, from start to goal), or None when there is none.

    A start within ``snap_m`` outside the region (a robot stopped beside what it sensed) is
    joined to it first. ``graphs``: prepared graphs by the region's polygon index, reused (and
    filled) across queries in the same region."""
    found = _component(region, np.asarray(start[:2], float), snap_m)
    if found is None:
        return None
    k, poly, s_xy = found
    g = np.asarray(goal[:2], float)
    if not poly.contains(shapely.Point(*g)):
        return None
    if poly.contains(shapely.LineString([s_xy, g])):
        way = np.array([s_xy, g])
    else:
        env = graphs.get(k) if graphs is not None else None
        if env is None:
            env = _graph(poly)
            if graphs is not None:
                graphs[k] = env
        try:
            path, length = env.find_shortest_path(tuple(s_xy), tuple(g), verify=False)
        except Exception as exc:  # a degenerate polygon: no way rather than a crash
            log.info("visibility graph failed: %s", exc)
            return None
        if length is None or not path:
            return None
        way = np.asarray(path, float)
    if np.hypot(*(way[0] - np.asarray(start[:2], float))) > 1e-6:
        way = np.vstack([np.asarray(start[:2], float), way])
    return way


def ompl_way(region: BaseGeometry, start: Sequence[float], goal: Sequence[float], *,
             time_s: float = 0.25, planner: str = "RRTConnect", seed: int = 1) -> np.ndarray | None:
    """The same question answered by an OMPL sampling planner (for ``bench/detour.py``'s
    comparison): states valid inside ``region``, motions checked every 1 cm, the path simplified."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    x0, y0, x1, y1 = region.bounds
    space = ob.RealVectorStateSpace(2)
    b = ob.RealVectorBounds(2)
    b.setLow(0, x0)
    b.setHigh(0, x1)
    b.setLow(1, y0)
    b.setHigh(1, y1)
    space.setBounds(b)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda st: bool(shapely.contains_xy(region, st[0], st[1])))
    span = max(x1 - x0, y1 - y0, 1e-3)
    ss.getSpaceInformation().setStateValidityCheckingResolution(0.01 / span)
    st, gl = space.allocState(), space.allocState()
    st[0], st[1] = float(start[0]), float(start[1])
    gl[0], gl[1] = float(goal[0]), float(goal[1])
    ss.setStartAndGoalStates(st, gl)
    ss.setPlanner(getattr(og, planner)(ss.getSpaceInformation()))
    if not ss.solve(time_s) or not ss.haveExactSolutionPath():
        return None
    ss.simplifySolution()
    path = ss.getSolutionPath()
    return np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())])


def way_length(way: np.ndarray) -> float:
    return float(arclength(np.asarray(way, float))[-1]) if len(way) > 1 else 0.0


def rejoin_candidates(pieces: Sequence[tuple[int, np.ndarray]], free: FreeSpace, *,
                      beyond_m: float = 0.0) -> list[tuple[int, np.ndarray, float]]:
    """Where a detour may join the stroke again: points of the rest of the stroke (``pieces``:
    (segment index, its polyline from here on), in order) that are free and lie past the part
    of it that is not, each with the stroke's heading there. The first point of each free run
    past the obstacle comes first, then the others of that run every 0.25 m.

    Args:
        beyond_m: Along the rest of the stroke, candidates start no nearer than this (when what
            blocked the robot is not in the free space, it is at least this far on).
    """
    seq: list[tuple[int, np.ndarray, float, float]] = []  # (segment, xy, heading, s)
    offset = 0.0
    for idx, poly in pieces:
        poly = np.asarray(poly, float)
        if len(poly) < 2:
            continue
        s, pts = sample(poly, SAMPLE_M)
        d = np.gradient(pts, axis=0) if len(pts) > 1 else np.zeros_like(pts)
        for k in range(len(s)):
            seq.append((idx, pts[k], math.atan2(d[k, 1], d[k, 0]), offset + float(s[k])))
        offset += float(arclength(poly)[-1])
    if not seq:
        return []
    ok = free.contains(np.array([q[1] for q in seq]))
    # past the first part of the stroke that is not free; when all of it is (what stopped the
    # robot is not in the free space), from ``beyond_m`` on
    first_blocked = int(np.argmin(ok)) if not ok.all() else None
    out: list[tuple[int, np.ndarray, float]] = []
    last_s = -math.inf
    for k, ((idx, xy, head, at), fr) in enumerate(zip(seq, ok, strict=True)):
        if not fr:
            last_s = -math.inf  # a new free run starts after this
            continue
        if (first_blocked is not None and k < first_blocked) or (first_blocked is None and at < beyond_m):
            continue
        if at - last_s >= 0.25:
            out.append((idx, xy, head))
            last_s = at
    return out
