"""Where on the work plane the robot's tool can be at all: the scorer's "drivable" (docs/metrics.md).

The paper's full-task completion asks for a route's every *drivable* part driven and its end
reached. A part of a drawn route where the robot's body cannot be, at any heading (a gap
between a sofa and a wall narrower than the robot, a point beyond an arm's reach), is not
drivable by that robot however it is driven: FTCR does not ask for it (the stricter
``ftcr_as_drawn`` does). Judged from the robot's own geometry in its scene, never from what
it did.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from anyuser.benchmark.metrics import SegmentScore, Thresholds, sweep
from anyuser.polyline import sample
from anyuser.robot import HasToolAhead, HasWorkspace, Pose2D

STEP_M = 0.05  # the intended route is judged every 5 cm
HEADINGS = 16  # of the base about a point of the tool (every 22.5°)

Reach = Callable[[np.ndarray], np.ndarray]
AREA_EPS_M2 = 1e-4  # an area part smaller than a square centimetre is none


@dataclass(frozen=True)
class Workspace:
    """An arm's reach as a predicate on points (a :data:`Reach`) that also keeps its polygon:
    the part of an area its tool can sweep is then exact, not sampled."""

    polygon: Any

    def __call__(self, points: np.ndarray) -> np.ndarray:
        import shapely

        p = np.asarray(points, float).reshape(-1, 2)
        return np.asarray(shapely.contains_xy(self.polygon, p[:, 0], p[:, 1]), bool)


def tool_reach(robot: Any) -> Reach | None:
    """Which points (N, 2) the robot's tool can be at: a mobile base with its tool ahead, where
    its footprint fits with the tool there at some heading (:meth:`HasToolAhead.fits_at`, what its
    translator refuses); an arm, its workspace (:class:`HasWorkspace`); None when the robot
    says neither (every point then counts as drivable)."""
    if isinstance(robot, HasToolAhead):
        ahead = float(robot.tool_ahead_m)
        headings = np.linspace(-math.pi, math.pi, HEADINGS, endpoint=False)

        def fits(points: np.ndarray) -> np.ndarray:
            return np.array([any(robot.fits_at(Pose2D(float(x - ahead * math.cos(a)),
                                                      float(y - ahead * math.sin(a)), float(a)))
                                 for a in headings) for x, y in np.asarray(points, float)], bool)

        return fits
    if isinstance(robot, HasWorkspace):
        ws = robot.workspace()
        return None if ws is None else Workspace(ws)
    return None


def sweepable(reach: Reach, region: Any, tool_radius_m: float) -> Any:
    """The part of ``region`` the tool can sweep at all: within ``tool_radius_m`` of a point where
    it can be. An arm's: its workspace grown by the radius (exact). A base's: the points of a grid
    over the region grown by the radius (every :data:`STEP_M`, at most a fifth of the radius) where
    the tool can be, each grown by the radius: every such disc is swept with the tool there, so
    nothing is claimed that the tool cannot sweep; what lies between the grid's drivable points
    and the true edge of where the tool can be is missed (a few per cent: FTCR then asks that much
    less of a base than exactly)."""
    import shapely

    if region.is_empty or region.area <= 0 or tool_radius_m <= 0:
        return shapely.Polygon()
    if isinstance(reach, Workspace):
        return region.intersection(reach.polygon.buffer(tool_radius_m))
    step = min(STEP_M, tool_radius_m / 5)
    grown = region.buffer(tool_radius_m)
    x0, y0, x1, y1 = grown.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1 + step, step), np.arange(y0, y1 + step, step))
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    pts = pts[shapely.contains_xy(grown, pts[:, 0], pts[:, 1])]
    ok = reach(pts) if len(pts) else np.zeros(0, bool)
    if not ok.any():
        return shapely.Polygon()
    discs = shapely.buffer(shapely.points(pts[ok]), tool_radius_m, quad_segs=8)
    return region.intersection(shapely.union_all(discs))


def along(reach: Reach, piece: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The piece sampled every :data:`STEP_M` (its ends included), and which samples are drivable."""
    _, pts = sample(np.asarray(piece, float).reshape(-1, 2), STEP_M)
    return pts, reach(pts)


def judge_route(sc: SegmentScore, piece: np.ndarray, pts: np.ndarray | None, reach: Reach,
                band_m: float) -> None:
    """Whether the tool can be anywhere on the piece, and, its end out of reach, whether the tool
    came within the band of the piece's last drivable point (``pts``: what it drove there)."""
    at, ok = along(reach, piece)
    sc.drivable = bool(ok.any())
    if sc.end_ok is False and sc.drivable and not ok[-1]:
        q = at[np.flatnonzero(ok)[-1]]
        sc.drivable_end_ok = pts is not None and len(pts) > 0 and \
            bool(np.hypot(*(pts[:, :2] - q).T).min() <= band_m)


def judge_area(sc: SegmentScore, region: Any, pts: np.ndarray | None, reach: Reach, tool: Any,
               tool_radius_m: float, th: Thresholds) -> None:
    """An area covered below the threshold: how much of the part of it the tool can sweep at
    all it swept (``pts``: the tool's path over it; None: not driven), and whether that is the
    threshold; no such part: not drivable."""
    part = sweepable(reach, region, tool_radius_m)
    if part.is_empty or part.area <= AREA_EPS_M2:
        sc.drivable = False
        return
    sc.drivable = True
    swept = sweep(pts[:, :2], tool) if pts is not None and len(pts) else None
    got = 0.0 if swept is None else float(swept.intersection(part).area / part.area)
    sc.drivable_coverage = round(got, 4)
    sc.drivable_objective = sc.drivable_coverage >= th.coverage_min
