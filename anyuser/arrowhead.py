"""Arrowheads: two short barbs at a path's end mark its direction; they are not a place to go.

People end routes with arrowheads in three ways, all recognised here, deterministically:

* **a hook back in the same stroke**: the path folds back sharply at its tip and the rest of
  the stroke draws the barbs (out and back, or out, across and back);
* **one extra stroke**: a caret (``<``) whose vertex touches the path's end;
* **two extra strokes**: one barb each, each starting or ending at the path's end.

The geometry is the same in all three: every barb point lies within a barb's length of the
tip, behind it, and the farthest barb point on each side of the shaft makes 10°–80° with the
backward shaft direction. A barb is at most :data:`BARB_SHAFT_FRAC` of the shaft and
:data:`BARB_DIAG_FRAC` of the image, at least :data:`BARB_MIN_FRAC` of the barb limit. A hook
with one side only (a curl at the end of a path) is not an arrowhead and stays a path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

BARB_SHAFT_FRAC = 0.4  # a barb is at most this share of the shaft...
BARB_DIAG_FRAC = 0.15  # ...and of the image diagonal
BARB_MIN_FRAC = 0.1  # and at least this share of that limit
BARB_ANGLE_DEG = (10.0, 80.0)  # from the backward shaft direction
TOUCH_FRAC = 0.35  # an extra barb stroke passes within this share of the limit of the tip


@dataclass(frozen=True)
class Arrowhead:
    """An arrowhead at the end of a path.

    Attributes:
        tip: The path's end, where the barbs meet (px).
        direction: Unit vector of the shaft at the tip (px frame, y down).
        barbs: The farthest point of each barb (px), left and right of the shaft.
        style: ``hook`` (same stroke), ``stroke`` (one caret stroke) or ``strokes`` (two).
        strokes: Input strokes whose points it owns (for ``hook``: the path's own stroke).
        start: For ``hook``: the index of the path stroke's first point it owns.
        heading_deg: The arrow's heading in the work frame (the plane with a camera, else
            the image with y up).
    """

    tip: tuple[float, float]
    direction: tuple[float, float]
    barbs: tuple[tuple[float, float], tuple[float, float]]
    style: str
    strokes: tuple[int, ...]
    start: int | None = None
    heading_deg: float = 0.0

    def to_dict(self) -> dict[str, object]:
        return {"tip": [round(self.tip[0], 2), round(self.tip[1], 2)],
                "barbs": [[round(x, 2), round(y, 2)] for x, y in self.barbs],
                "heading_deg": round(self.heading_deg, 3), "style": self.style,
                "strokes": list(self.strokes)}


def barb_limits(shaft_px: float, diag_px: float) -> tuple[float, float]:
    """(shortest, longest) barb for a shaft of this length on this image."""
    bmax = min(BARB_SHAFT_FRAC * shaft_px, BARB_DIAG_FRAC * diag_px)
    return BARB_MIN_FRAC * bmax, bmax


def _barbs(points: np.ndarray, tip: np.ndarray, d: np.ndarray, bmin: float, bmax: float,
           ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The farthest point on each side, if the points make two barbs behind the tip."""
    v = points - tip
    r = np.hypot(v[:, 0], v[:, 1])
    if len(points) == 0 or r.max() > 1.25 * bmax:
        return None
    back = -d
    side = d[0] * v[:, 1] - d[1] * v[:, 0]
    out = []
    for mine in (side < 0, side > 0):  # right of the shaft, then left (image y down)
        if not mine.any():
            return None
        k = int(np.where(mine, r, -np.inf).argmax())  # the farthest point on this side
        vk = v[k:k + 1]
        ang = float(np.degrees(np.arctan2(np.abs(vk[:, 0] * back[1] - vk[:, 1] * back[0]), vk @ back))[0])
        if r[k] < bmin or not BARB_ANGLE_DEG[0] <= ang <= BARB_ANGLE_DEG[1]:
            return None
        out.append((float(points[k, 0]), float(points[k, 1])))
    return out[0], out[1]


def shaft_direction(S: np.ndarray, s: np.ndarray, at: float, diag_px: float,
                    corners_at: Sequence[float] = ()) -> np.ndarray | None:
    """Unit direction of a path arriving at arc length ``at``: over its last straight run
    (back to the last corner before it), at most two barb limits long."""
    return _shaft_direction(S, s, at, _probe(at, diag_px, corners_at))


def _probe(at: float, diag_px: float, corners_at: Sequence[float]) -> float:
    before = [c for c in corners_at if c < at - 1e-6]
    run = at - max(before) if before else at
    return max(1e-3, min(at / 2, 2 * barb_limits(at, diag_px)[1], 0.8 * run))


def _shaft_direction(S: np.ndarray, s: np.ndarray, at: float, probe: float) -> np.ndarray | None:
    q = (at - probe, at)  # both ends of the probe in one interpolation per coordinate
    x, y = np.interp(q, s, S[:, 0]), np.interp(q, s, S[:, 1])
    d = np.array([x[1] - x[0], y[1] - y[0]])
    n = float(np.hypot(d[0], d[1]))
    return None if n <= 1e-9 else d / n


def hook_in_stroke(P: np.ndarray, s_raw: np.ndarray, S: np.ndarray, s: np.ndarray, u: np.ndarray,
                   diag_px: float, corners_at: Sequence[float] = (), reach_px: float = 0.0,
                   ) -> tuple[int, np.ndarray, tuple] | None:
    """An arrowhead drawn in the path's own stroke: the index of its tip among the input
    points, the shaft direction and the barbs; None if the stroke ends without one.

    The tip is the input point farthest along the shaft within the part of the stroke that
    barbs could take; the stroke has an arrowhead when what it draws after the tip makes
    two barbs. The input points are used as drawn: smoothing would round off
    barbs that are a few smoothing widths long.

    Args:
        P: The stroke's input points; ``s_raw`` their arc length.
        S: Its smoothed samples, ``s`` their arc length, ``u`` their raw arc length.
        diag_px: The image diagonal.
        corners_at: Arc lengths (on ``S``) of the stroke's corners: the shaft's direction is
            measured on its last straight run.
        reach_px: How far a corner's measurement reaches (gap + legs): a corner that near the
            tip is the fold of the hook itself, not a corner of the shaft.
    """
    L = float(s[-1])
    # barbs drawn out and back take at most 3.5 barb limits, so the shaft is at least this
    # share of the stroke and the tip lies beyond it
    c0 = L / (1 + 3.5 * BARB_SHAFT_FRAC)
    if c0 <= 0 or len(P) < 4:
        return None
    d = _shaft_direction(S, s, c0, _probe(c0, diag_px, corners_at))  # the shaft, before its end
    if d is None:
        return None
    i0 = int(s_raw.searchsorted(float(np.interp(c0, s, u))))
    k = i0 + int((P[i0:] @ d).argmax())
    if k >= len(P) - 2:
        return None  # the stroke ends at its farthest point: no barbs after it
    shaft = float(np.interp(s_raw[k], u, s))
    bmin, bmax = barb_limits(shaft, diag_px)
    shaft_corners = [c for c in corners_at if c < shaft - reach_px]
    d_tip = _shaft_direction(S, s, shaft, _probe(shaft, diag_px, shaft_corners))
    if d_tip is None:
        return None
    barbs = _barbs(P[k + 1:], P[k], d_tip, bmin, bmax)
    return None if barbs is None else (k, d_tip, barbs)


def barb_strokes(tip: np.ndarray, d: np.ndarray, shaft_px: float, candidates: Sequence[np.ndarray],
                 diag_px: float) -> tuple[int, tuple] | None:
    """How many of the ``candidates`` (the strokes drawn next, in order) are the path's
    arrowhead (1: a caret, 2: one barb each), with the barbs; None if they are not."""
    bmin, bmax = barb_limits(shaft_px, diag_px)
    for n in (1, 2):
        if len(candidates) < n:
            break
        pieces = candidates[:n]
        if not all(_touches(p, tip, bmax) for p in pieces):
            continue
        barbs = _barbs(np.vstack(pieces), tip, d, bmin, bmax)
        if barbs is not None and (n == 1 or _one_side_each(pieces, tip, d)):
            return n, barbs
    return None


def _touches(P: np.ndarray, tip: np.ndarray, bmax: float) -> bool:
    P = np.asarray(P, float)
    if len(P) < 2:
        return False
    d, v = P[1:] - P[:-1], P - tip
    length = float(np.hypot(d[:, 0], d[:, 1]).sum())
    near = float(np.hypot(v[:, 0], v[:, 1]).min())
    return length <= 2.6 * bmax and near <= TOUCH_FRAC * bmax


def _one_side_each(pieces: Sequence[np.ndarray], tip: np.ndarray, d: np.ndarray) -> bool:
    sides = []
    for P in pieces:
        v = np.asarray(P, float) - tip
        far = v[np.argmax(np.hypot(v[:, 0], v[:, 1]))]
        sides.append(math.copysign(1.0, d[0] * far[1] - d[1] * far[0]))
    return sides[0] != sides[1]
