"""Arrowheads drawn in strokes of their own, next to the path (a caret, a triangle, one barb
each), read by the same shape judgement as a hook (:mod:`anyuser.sketch.arrowhead`, whose
constants and shape tests these are)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from anyuser.sketch.arrowhead import (
    BARB_MAX_FRAC,
    HEAD_PEN_MAX,
    OUTSIDE_FRAC,
    RETURN_FRAC,
    TOUCH_FRAC,
    Barbs,
    _fit,
    _inside,
    _norms,
    _size,
    _tips,
)


def barb_strokes(end: np.ndarray, ds: Sequence[np.ndarray], shaft_px: float, candidates: Sequence[np.ndarray],
                 start: np.ndarray | None = None, lengths: Sequence[float] | None = None,
                 ) -> tuple[int, np.ndarray, np.ndarray, Barbs] | None:
    """How many of the ``candidates`` (the strokes drawn next to the path, nearest first)
    are the path's arrowhead (1: a caret or a triangle, 2: one barb each), the tip, the
    direction and the barbs; None if they are not. Strokes that reach back to the path's
    ``start`` close a shape with it (a hexagon drawn in two halves): never a head.
    ``lengths``: the candidates' pen lengths, if known."""
    # cheap first: a head's pen is at most HEAD_PEN_MAX shafts long, and every head stroke comes
    # within half its size of the path's end (a barb or a caret touches it, a triangle holds it)
    near: list[np.ndarray] = []
    first_size = 0.0  # the first one's size (measured here, needed again below)
    for i, p in enumerate(candidates[:2]):
        if lengths is not None and lengths[i] > HEAD_PEN_MAX * shaft_px:
            break
        p = np.asarray(p, float)
        if len(p) < 2:
            break
        gap = float(_norms(p - end).min())
        if gap > 1.1 * BARB_MAX_FRAC * shaft_px:
            break
        size = _size(p)
        if gap > 0.5 * size + 2.0:
            break
        if i == 0:
            first_size = size
        near.append(p)
    for n in range(1, len(near) + 1):
        pieces = near[:n]
        pts = np.vstack(pieces) if n > 1 else pieces[0]
        size = _size(pts) if n > 1 else first_size
        reach = TOUCH_FRAC * size * 0.5 + 2.0
        if start is not None and float(_norms(pts - start).min()) <= reach:
            break
        centroid: list[np.ndarray] = []  # the same points for every tip: their centroid once
        # each barb its own stroke from the tip; a caret with its vertex there; or the head's
        # point farthest ahead (a triangle the path runs into, a caret it falls short of)
        for tip in _tips(end, pts, ds):
            grow = float(max((tip - end) @ d for d in ds))
            fit = None if grow < -1e-9 else _fit(pts, tip, ds, shaft_px + max(grow, 0.0), joined=n == 2,
                                                 centroid=centroid)
            if fit is None:
                continue
            dk, found = fit
            (ba, bb), ia, ib, r = found
            if n == 2:
                ok = all(_touches(p, end) for p in pieces) and _one_side_each(pieces, tip, dk)
            elif tip is end:
                ok = _vertex_at(pts, end, RETURN_FRAC * min(r[ia], r[ib]) + 2.0)
            else:  # the path's end inside the head, not where the head's stroke begins or
                # ends (two strokes that meet end to end are a shape drawn in pieces)
                gap = 0.15 * size + 2.0
                ok = min(math.dist(end, pts[0]), math.dist(end, pts[-1])) > gap and _inside(
                    (end - tip)[None, :], pts[ia] - tip, pts[ib] - tip,
                    OUTSIDE_FRAC * max(r[ia], r[ib]) + 1.5)
            if ok:
                return n, tip, dk, (ba, bb)
    return None


def _touches(P: np.ndarray, end: np.ndarray) -> bool:
    v = P - end
    return float(_norms(v).min()) <= TOUCH_FRAC * _size(P) + 2.0


def _vertex_at(P: np.ndarray, end: np.ndarray, tol: float) -> bool:
    """A caret's vertex at the path's end: the stroke passes within ``tol`` of it, away
    from its own ends."""
    v = P - end
    r = _norms(v)
    k = int(r.argmin())
    s = np.concatenate([[0.0], np.cumsum(_norms(np.diff(P, axis=0)))])
    return bool(r[k] <= tol and 0.2 * s[-1] <= s[k] <= 0.8 * s[-1])


def _one_side_each(pieces: Sequence[np.ndarray], tip: np.ndarray, d: np.ndarray) -> bool:
    sides = []
    for P in pieces:
        v = P - tip
        far = v[int(np.argmax(_norms(v)))]
        sides.append(math.copysign(1.0, d[0] * far[1] - d[1] * far[0]))
    return sides[0] != sides[1]
