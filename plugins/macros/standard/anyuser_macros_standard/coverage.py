"""Boustrophedon coverage planning inside a work-plane polygon (shapely).

The allowed region is the area minus keep-outs. Lane centre lines run inside the
region inset by half the tool width, ``spacing_m`` apart, in the sweep direction that
needs the fewest lanes. Lane pieces are grouped into cells (a boustrophedon cell
decomposition: consecutive lanes whose pieces overlap one-to-one), each cell is swept
as a serpentine, and cells are joined by shortest paths inside the region.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry.base import BaseGeometry

from anyuser.polyline import arclength

EPS = 1e-6
OUTLINE_INSET = 0.25  # of the tool's width: how far inside the drawn outline its centre keeps
WITHIN_MARGIN_M = 0.005  # lanes along a workspace's edge keep this inside it: the tool tracks its
# commands to a few millimetres, and a chord of a reach circle's edge runs just outside it
EDGE_MISS = 0.05  # lanes leaving more of the region than this get an edge pass (a disc on a
# rectangle leaves ~4 % at its corners: no pass needed there)


@dataclass(frozen=True)
class CoveragePlan:
    """A coverage path.

    Attributes:
        region: The allowed region (area minus keep-outs).
        waypoints: The path, (N, 2) metres: lanes and their connections in order.
        is_lane: For each leg i (waypoint i → i+1), whether it is a sweep lane.
        sweep_deg: Lane direction.
        spacing_m: Distance between lane centre lines.
        n_lanes: Number of lane pieces.
        drawn_area_m2: The area minus the keep-outs before it was cut to what the tool reaches
            (``within``): more than the region's where part of the drawing is out of reach.
    """

    region: BaseGeometry
    waypoints: np.ndarray
    is_lane: tuple[bool, ...]
    sweep_deg: float
    spacing_m: float
    n_lanes: int
    drawn_area_m2: float = 0.0

    @property
    def beyond_reach(self) -> float:
        """The share of the drawn area (minus keep-outs) the tool cannot reach from here."""
        if self.drawn_area_m2 <= 0:
            return 0.0
        return max(0.0, 1.0 - self.region.area / self.drawn_area_m2)

    @property
    def length_m(self) -> float:
        if len(self.waypoints) < 2:
            return 0.0
        return float(arclength(self.waypoints)[-1])


def allowed_region(area: BaseGeometry, keepouts: Iterable[BaseGeometry] = ()) -> BaseGeometry:
    """The area (made valid) minus the union of the keep-outs."""
    region = shapely.make_valid(area).buffer(0)
    ko = [shapely.make_valid(k) for k in keepouts]
    if ko:
        region = region.difference(shapely.union_all(ko))
    return region


def covered_fraction(region: BaseGeometry, path_xy: np.ndarray, tool_width_m: float,
                     footprint: BaseGeometry | None = None) -> float:
    """Fraction of ``region`` swept by the tool moved along ``path_xy``: a disc of
    ``tool_width_m``, or ``footprint`` (a non-turning shape centred on the path point,
    whose sweep along each straight leg is the hull of its two ends)."""
    if region.is_empty or region.area <= 0:
        return 0.0
    pts = np.asarray(path_xy, float)
    if len(pts) == 0:
        return 0.0
    geom = shapely.LineString(pts) if len(pts) > 1 else shapely.Point(pts[0])
    if footprint is None:
        swath = geom.buffer(tool_width_m / 2)
    else:
        corners = np.asarray(footprint.convex_hull.exterior.coords, float)
        line = geom.simplify(1e-4) if len(pts) > 1 else geom
        xy = np.asarray(line.coords, float)
        pairs = itertools.pairwise(xy) if len(xy) > 1 else [(xy[0], xy[0])]
        legs = [shapely.MultiPoint(np.vstack([corners + a, corners + b])).convex_hull for a, b in pairs]
        swath = shapely.union_all(legs)
    return float(swath.intersection(region).area / region.area)


def _lane_pieces(inner: BaseGeometry, angle_deg: float, spacing: float
                 ) -> list[list[tuple[float, float, float]]]:
    """Pieces (x0, x1, y) of each horizontal lane of ``inner`` rotated by -angle."""
    rot = affinity.rotate(inner, -angle_deg, origin=(0, 0))
    xmin, ymin, xmax, ymax = rot.bounds
    # Outer lanes sit a little inside the extremes: a hand-drawn edge is jagged, and a
    # lane through its very extreme point would be a sliver.
    margin = min(0.02 * spacing, (ymax - ymin) / 2)
    height = ymax - ymin - 2 * margin
    n = max(1, math.ceil(height / spacing - 1e-9) + 1) if height > EPS else 1
    ys = [(ymin + ymax) / 2] if n == 1 else list(np.linspace(ymin + margin, ymax - margin, n))
    lanes: list[list[tuple[float, float, float]]] = []
    for y in ys:
        cut = rot.intersection(shapely.LineString([(xmin - 1, y), (xmax + 1, y)]))
        pieces = [g for g in getattr(cut, "geoms", [cut]) if g.geom_type == "LineString"
                  and not g.is_empty and g.length > EPS]
        lanes.append(sorted((min(p.coords[0][0], p.coords[-1][0]),
                             max(p.coords[0][0], p.coords[-1][0]), y) for p in pieces))
    return lanes


def _cells(lanes: list[list[tuple[float, float, float]]]) -> list[list[tuple[float, float, float]]]:
    """Group lane pieces into cells: runs of consecutive lanes overlapping one-to-one."""
    cells: list[list[tuple[float, float, float]]] = []
    open_cells: list[int] = []
    for pieces in lanes:
        matches = {i: [c for c in open_cells if cells[c][-1][0] < p[1] and p[0] < cells[c][-1][1]]
                   for i, p in enumerate(pieces)}
        claimed: dict[int, list[int]] = {}
        for i, cs in matches.items():
            for c in cs:
                claimed.setdefault(c, []).append(i)
        new_open: list[int] = []
        for i, p in enumerate(pieces):
            cs = matches[i]
            if len(cs) == 1 and len(claimed[cs[0]]) == 1:
                cells[cs[0]].append(p)
                new_open.append(cs[0])
            else:
                cells.append([p])
                new_open.append(len(cells) - 1)
        open_cells = new_open
    return cells


class _Free:
    """Where the tool's centre may move, made once per plan: the region grown by a micrometre
    (a move along its edge is inside), prepared, and the vertices a shortest path turns at.
    Every connection and every visibility test of the plan asks this one (re-growing the
    region per test made a plan's connections cost a GEOS buffer per vertex pair)."""

    def __init__(self, region: BaseGeometry):
        self.region = region
        self.grown = region.buffer(1e-6)
        shapely.prepare(self.grown)
        self._corners: list[tuple[float, ...]] | None = None

    def covers(self, a: Sequence[float], b: Sequence[float]) -> bool:
        if math.dist(a, b) <= EPS:
            return True
        return bool(self.grown.covers(shapely.LineString([a, b])))

    def corners(self) -> list[tuple[float, ...]]:
        """The vertices of the region shrunk by 0.1 mm (a path around a corner turns there)."""
        if self._corners is None:
            shrunk = self.region.buffer(-1e-4)
            rings = []
            for poly in getattr(shrunk, "geoms", [shrunk]):
                if poly.geom_type != "Polygon" or poly.is_empty:
                    continue
                rings.append(poly.exterior)
                rings.extend(poly.interiors)
            self._corners = [*{tuple(c) for r in rings for c in r.coords}]
        return self._corners

    def path(self, a: Sequence[float], b: Sequence[float]) -> list[tuple[float, float]]:
        """Shortest path from a to b inside the region (visibility graph over its corners)."""
        a, b = (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))
        if self.covers(a, b):
            return [a, b]
        nodes = [a, b, *self.corners()]
        dist = {0: 0.0}
        prev: dict[int, int] = {}
        heap = [(0.0, 0)]
        done: set[int] = set()
        while heap:
            d, i = heapq.heappop(heap)
            if i in done:
                continue
            done.add(i)
            if i == 1:
                break
            for j, nj in enumerate(nodes):
                if j in done or not self.covers(nodes[i], nj):
                    continue
                nd = d + math.dist(nodes[i], nj)
                if nd < dist.get(j, math.inf):
                    dist[j], prev[j] = nd, i
                    heapq.heappush(heap, (nd, j))
        if 1 not in prev:
            return [a, b]  # not connected: the caller's straight move is checked by the robot
        path = [1]
        while path[-1] != 0:
            path.append(prev[path[-1]])
        return [nodes[i] for i in reversed(path)]


def shortest_path(region: BaseGeometry, a: Sequence[float], b: Sequence[float]
                  ) -> list[tuple[float, float]]:
    """Shortest path from a to b inside ``region`` (visibility graph over its vertices)."""
    return _Free(region).path(a, b)


def _sweep_candidates(region: BaseGeometry) -> list[float]:
    rect = region.minimum_rotated_rectangle
    cands = {0.0, 90.0}
    if rect.geom_type == "Polygon":
        c = np.asarray(rect.exterior.coords)
        for p, q in itertools.pairwise(c):
            cands.add(round(math.degrees(math.atan2(q[1] - p[1], q[0] - p[0])) % 180.0, 6))
    cands.update(float(a) for a in range(0, 180, 15))
    return sorted(cands)


def plan_coverage(area: BaseGeometry, *, tool_width_m: float, spacing_m: float,
                  keepouts: Iterable[BaseGeometry] = (), start_xy: Sequence[float] | None = None,
                  lane_deg: float | None = None, within: BaseGeometry | None = None,
                  outline_inset: float = OUTLINE_INSET) -> CoveragePlan:
    """Plan a boustrophedon over ``area`` minus ``keepouts``.

    The tool's centre keeps half its width from the keep-outs (never entered) and
    ``outline_inset`` of it from the drawn outline (a quarter: a rough hand-drawn edge, no
    wall; a lane half a tool inside it left a small area's edges, or the half of one,
    unmopped), and never leaves ``within``.

    Args:
        area: The grounded area polygon (metres).
        tool_width_m: Tool width.
        spacing_m: Distance between lanes (tool width × (1 − overlap)).
        keepouts: Polygons never to enter.
        start_xy: Where the robot is; the plan starts at the nearest cell corner.
        lane_deg: The lanes' direction when the user gave one (a sweeping arrow's); None:
            the direction that needs the fewest lane pieces.
        within: Where the tool's centre can go (a robot's workspace), if it is bounded:
            the region to cover is what the tool reaches from there, and every lane and
            connection stays inside it.
        outline_inset: How far inside the drawn outline the tool's centre keeps, in tool widths.
    """
    keepouts = [shapely.make_valid(k) for k in keepouts]
    region = allowed_region(area, keepouts)
    drawn = region.area
    if within is not None:
        area = shapely.make_valid(area).intersection(within.buffer(tool_width_m / 2))
        region = allowed_region(area, keepouts)
    if region.is_empty or region.area <= 0:
        return CoveragePlan(region, np.zeros((0, 2)), (), 0.0, spacing_m, 0, drawn)
    moves = region if within is None else region.intersection(within)  # where the centre may go
    if moves.is_empty:  # only the pad's rim reaches it, its centre nowhere: no lane to run
        return CoveragePlan(region, np.zeros((0, 2)), (), 0.0, spacing_m, 0, drawn)
    inner = _lane_region(area, keepouts, within, moves, tool_width_m, outline_inset)
    ang, lanes = _lane_direction(inner, region, lane_deg, spacing_m)
    cells = [c for c in _cells(lanes) if c]
    route = _Route()
    free = _Free(moves)
    _visit_cells(route, cells, ang, free, tuple(start_xy) if start_xy is not None else None)
    # Lanes stop short of holes and keep-outs at arbitrary offsets; one contour pass
    # around each hole (half a tool width away) sweeps the strips they leave. Lanes end half
    # a tool inside a curved outline, which leaves its rim: where they leave more than
    # EDGE_MISS of the region, a pass around the outline too (a robot vacuum's edge pass).
    rim = lane_deg is None and len(route.waypoints) > 0 and \
        covered_fraction(region, np.asarray(route.waypoints), tool_width_m) < 1.0 - EDGE_MISS
    _contours(route, inner, free, rim)
    n_lanes = sum(len(cl) for cl in cells)
    return CoveragePlan(region, np.asarray(route.waypoints, float).reshape(-1, 2), tuple(route.is_lane), ang,
                        spacing_m, n_lanes, drawn)


def _lane_region(area: BaseGeometry, keepouts: list[BaseGeometry], within: BaseGeometry | None,
                 moves: BaseGeometry, tool_width_m: float, outline_inset: float) -> BaseGeometry:
    """Where the lanes run: inside the outline by ``outline_inset`` tool widths, half a tool from
    the keep-outs, inside ``within``. Hand-drawn outlines jitter by a few centimetres on the
    ground; lanes follow the outline simplified to a tenth of the tool width, not every wiggle."""
    clear_m = tool_width_m / 2
    inner = allowed_region(area.simplify(0.1 * tool_width_m).buffer(-outline_inset * tool_width_m,
                                                                      join_style="mitre"),
                           [k.buffer(clear_m, join_style="mitre") for k in keepouts])
    if within is not None:
        inner = inner.intersection(within.buffer(-WITHIN_MARGIN_M, join_style="mitre"))
    if inner.is_empty or inner.area <= EPS:
        inner = moves.buffer(-tool_width_m / 4, join_style="mitre")
        if inner.is_empty:
            inner = moves
    return inner


def _lane_direction(inner: BaseGeometry, region: BaseGeometry, lane_deg: float | None,
                    spacing_m: float) -> tuple[float, list]:
    """The lanes' direction (the user's, or the candidate with the fewest lane pieces; among
    equals, the most lane length: the fullest coverage) and its lane pieces."""
    best = None
    for ang in ([lane_deg % 180.0] if lane_deg is not None else _sweep_candidates(region)):
        lanes = _lane_pieces(inner, ang, spacing_m)
        key = (sum(len(p) for p in lanes), -round(sum(b - a for ln in lanes for a, b, _ in ln), 3))
        if best is None or key < best[0]:
            best = (key, ang, lanes)
    assert best is not None
    return best[1], best[2]


class _Route:
    """The plan's waypoints as they are added, each leg marked a lane or a connection."""

    def __init__(self) -> None:
        self.waypoints: list[tuple[float, float]] = []
        self.is_lane: list[bool] = []

    def go(self, points: Iterable[tuple[float, float]], lane: bool) -> None:
        for p in points:
            if self.waypoints and math.dist(self.waypoints[-1], p) <= EPS:
                continue
            if self.waypoints:
                self.is_lane.append(lane)
            self.waypoints.append(p)


def _visit_cells(route: _Route, cells: list, ang: float, moves: _Free,
                 cur: tuple[float, ...] | None) -> None:
    """Each cell's lanes, boustrophedon, the nearest cell entry (its first or last lane, either
    end) from where the robot is next; connections stay in ``moves``."""
    c, s = math.cos(math.radians(ang)), math.sin(math.radians(ang))

    def world(x: float, y: float) -> tuple[float, float]:
        return (x * c - y * s, x * s + y * c)

    remaining = list(range(len(cells)))
    while remaining:
        options = []
        for ci in remaining:
            cell = cells[ci]
            for rev_lanes in (False, True):
                first = cell[-1] if rev_lanes else cell[0]
                for left_first in (True, False):
                    entry = world(first[0] if left_first else first[1], first[2])
                    d = 0.0 if cur is None else math.dist(cur, entry)
                    options.append((d, ci, rev_lanes, left_first))
        _, ci, rev_lanes, left_first = min(options)
        remaining.remove(ci)
        cell = cells[ci][::-1] if rev_lanes else cells[ci]
        for k, (x0, x1, y) in enumerate(cell):
            ltr = left_first if k % 2 == 0 else not left_first
            a, b = (world(x0, y), world(x1, y)) if ltr else (world(x1, y), world(x0, y))
            if route.waypoints:
                route.go(_connect(moves, route.waypoints[-1], a, cell, k, ltr, world)[1:], False)
            route.go([a], False)
            route.go([b], True)
        cur = route.waypoints[-1] if route.waypoints else cur


def _contours(route: _Route, inner: BaseGeometry, moves: _Free, rim: bool) -> None:
    """One pass around each hole of the lanes' region (and around its outline, with ``rim``),
    entered at its point nearest where the route is."""
    waypoints = route.waypoints
    for poly in getattr(inner, "geoms", [inner]):
        if poly.geom_type != "Polygon":
            continue
        for ring in [*poly.interiors, *([poly.exterior] if rim else [])]:
            loop = np.asarray(ring.coords)[:-1]
            if not len(loop):
                continue
            k = int(np.argmin(np.hypot(*(loop - waypoints[-1]).T))) if waypoints else 0
            loop = np.vstack([np.roll(loop, -k, axis=0), loop[k:k + 1]])
            entry = tuple(loop[0])
            if waypoints:
                route.go(moves.path(waypoints[-1], entry)[1:], False)
            else:
                route.go([entry], False)
            route.go([tuple(q) for q in loop[1:]], True)


def _connect(region: _Free, p: tuple[float, float], q: tuple[float, float],
             cell: list[tuple[float, float, float]], k: int, ltr: bool, world) -> list:
    """Path from the end of the previous lane to the start of lane k.

    Inside a cell this is an L: run on along the lane line to the further of the two
    lane ends, shift by one spacing (a ±90° turn, a short forward, a ±90° turn), so
    the next lane starts where it should. Anything else is a shortest path.
    """
    if k > 0:
        prev = cell[k - 1]
        y0, y1 = prev[2], cell[k][2]
        # The robot arrives at the end of lane k-1; lane k runs the other way.
        end_x = prev[0] if ltr else prev[1]
        start_x = cell[k][0] if ltr else cell[k][1]
        far = min(end_x, start_x) if ltr else max(end_x, start_x)
        near = max(end_x, start_x) if ltr else min(end_x, start_x)
        for x in (far, near):
            legs = [p, world(x, y0), world(x, y1), q]
            if all(region.covers(u, v) for u, v in itertools.pairwise(legs)):
                return legs
    return region.path(p, q)
