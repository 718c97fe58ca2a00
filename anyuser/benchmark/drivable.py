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
from typing import Any

import numpy as np

from anyuser.polyline import sample
from anyuser.robot import HasToolAhead, HasWorkspace, Pose2D

STEP_M = 0.05  # the intended route is judged every 5 cm
HEADINGS = 16  # of the base about a point of the tool (every 22.5°)

Reach = Callable[[np.ndarray], np.ndarray]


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
        import shapely

        ws = robot.workspace()
        if ws is None:
            return None

        def inside(points: np.ndarray) -> np.ndarray:
            p = np.asarray(points, float)
            return np.asarray(shapely.contains_xy(ws, p[:, 0], p[:, 1]), bool)

        return inside
    return None


def along(reach: Reach, piece: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The piece sampled every :data:`STEP_M` (its ends included), and which samples are drivable."""
    _, pts = sample(np.asarray(piece, float).reshape(-1, 2), STEP_M)
    return pts, reach(pts)
