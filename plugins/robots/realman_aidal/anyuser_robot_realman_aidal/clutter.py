"""How close an arm comes to what stands on a table: 3-D gaps between points along the arm
(:func:`~anyuser_robot_realman_aidal.wholebody.arm_points`) and the clutter, modelled as boxes
over their footprints up to their height."""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely

LINK_RADIUS_M = 0.045
STICK_RADIUS_M = 0.012
# arm_points' samples (5 per link): shoulder to flange, then the stick down to the pad's top
RIGHT_RADII_M = np.array([LINK_RADIUS_M] * (6 * 5 + 1) + [STICK_RADIUS_M] * 5)


def nearest_clutter(table: Any, pts_base: np.ndarray, radii_m: Any) -> tuple[float, str]:
    """Smallest 3-D gap between points along an arm (base frame of the parked ``table``, a
    :class:`~anyuser_robot_realman_aidal.tablework.ParkedTable`; each point of radius
    ``radii_m``) and the clutter on it, and that object's name (inf, "" with none)."""
    best, name = float("inf"), ""
    if not table.clutter:
        return best, name
    pts = table.to_world(pts_base)
    top = table.top_z_m
    for c in table.clutter:
        flat = shapely.distance(c.footprint, shapely.points(pts[:, :2]))
        dz = np.maximum(0.0, pts[:, 2] - (top + c.height_m))
        gap = float(np.min(np.hypot(flat, dz) - radii_m))
        if gap < best:
            best, name = gap, c.name
    return best, name
