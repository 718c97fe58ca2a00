"""Arrowheads: two barbs at a path's end mark its direction; they are not a place to go.

People end routes with arrowheads in several ways, all recognised here, deterministically:

* **in the same stroke**: the pen folds back at the tip and draws the barbs: out along
  one barb, back toward the tip (short of it or a little past), out along the other;
  or out, across to the other barb's end (and back to the tip: an open triangle), or
  such a triangle scribbled in;
* **one extra stroke**: a caret (``<``) whose vertex is at the path's end, or a triangle
  (open or filled) that the path's end reaches;
* **two extra strokes**: one barb each, each starting or ending at the path's end;

and the extra strokes may be drawn before the path (the shaft drawn last).

The geometry is the same in all of them and is judged relative to the shaft, never the
image, so an arrow that fills the picture reads like a small one: every head point lies
within the triangle of the tip and the two barbs' ends (a little outside allowed), behind
the tip; the farthest head point on each side of the shaft makes 8°–80° with the backward
shaft direction and is :data:`BARB_MIN_FRAC`–:data:`BARB_MAX_FRAC` of the shaft long. Barbs
longer than :data:`BARB_OPEN_FRAC` of the shaft need more evidence than their shape: the pen
coming back to the tip between them (or at the end), or each barb its own stroke from the
tip. A hook with one side only (a curl at the end of a path) is not an arrowhead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

BARB_MAX_FRAC = 1.0  # a barb is at most the shaft's length (people draw up to 0.9)
BARB_OPEN_FRAC = 0.6  # ...and at most this share of it where nothing joins the barbs at the tip
BARB_MIN_FRAC = 0.02  # and at least this share of the shaft (long routes end in small heads)
BARB_MIN_PX = 1.5  # and longer than a pen's noise
BARB_RATIO_MIN = 0.25  # the shorter barb is at least this share of the longer
BARB_ANGLE_DEG = (8.0, 80.0)  # from the backward shaft direction
RETURN_FRAC = 0.35  # the pen comes back within this share of the shorter barb of the tip
OUTSIDE_FRAC = 0.15  # head points lie at most this share of the longer barb outside the triangle
NOISE_TIMES = 4.0  # a barb is at least this many times the pen's jitter (:func:`pen_noise`)
TOUCH_FRAC = 0.35  # an extra stroke passes within this share of its own size of the tip
CUSP_COS = math.cos(math.radians(95.0))  # a fold: the pen turns by more than 95° there
REST_MAX = 4.5  # what a head draws after the tip: at most this many shaft lengths of pen


@dataclass(frozen=True)
class Arrowhead:
    """An arrowhead at the end of a path.

    Attributes:
        tip: Where the barbs meet (px): the path's end, or a triangle's apex ahead of it.
        direction: Unit vector of the shaft at the tip (px frame, y down).
        barbs: The farthest point of each barb (px), right and left of the shaft.
        style: ``hook`` (same stroke), ``stroke`` (one extra stroke: a caret or a
            triangle) or ``strokes`` (two).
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


Barbs = tuple[tuple[float, float], tuple[float, float]]


def barb_limits(shaft_px: float) -> tuple[float, float]:
    """(shortest, longest) barb for a shaft of this length."""
    return max(BARB_MIN_PX, BARB_MIN_FRAC * shaft_px), BARB_MAX_FRAC * shaft_px


def head_shape(points: np.ndarray, tip: np.ndarray, d: np.ndarray, shaft_px: float,
               joined: bool) -> tuple[Barbs, int, int, np.ndarray] | None:
    """The barbs, if ``points`` draw a head at ``tip`` for a shaft arriving along ``d``.

    Args:
        points: The head's points, in drawing order.
        joined: Something other than the shape says the barbs meet at the tip (each is
            its own stroke from it): barbs may then be as long as the shaft without the
            pen coming back to the tip.

    Returns:
        The barbs (right, left of the shaft), the indices of their far points in
        ``points``, and the points' distances from the tip; None if no head.
    """
    if len(points) < 2:
        return None
    bmin, bmax = barb_limits(shaft_px)
    bmin = max(bmin, NOISE_TIMES * pen_noise(points))
    v = points - tip
    r = np.hypot(v[:, 0], v[:, 1])
    rmax = float(r.max())
    if rmax > 1.1 * bmax or rmax < bmin:
        return None
    if float((v @ d).max()) > 0.2 * rmax + 2.0:  # a head lies behind its tip
        return None
    side = d[0] * v[:, 1] - d[1] * v[:, 0]
    far = []
    for mine in (side < 0, side > 0):  # right of the shaft, then left (image y down)
        if not mine.any():
            return None
        k = int(np.where(mine, r, -np.inf).argmax())  # the farthest point on this side
        back = float(-(v[k] @ d))
        ang = math.degrees(math.atan2(abs(float(side[k])), back))
        if r[k] < bmin or not BARB_ANGLE_DEG[0] <= ang <= BARB_ANGLE_DEG[1]:
            return None
        far.append(k)
    a, b = far
    if min(r[a], r[b]) < BARB_RATIO_MIN * max(r[a], r[b]):
        return None  # one barb and a stray point: the barbs of a head are alike in length
    if not _inside(v, v[a], v[b], OUTSIDE_FRAC * max(r[a], r[b]) + 1.5):
        return None
    if not joined and max(r[a], r[b]) > BARB_OPEN_FRAC * shaft_px:
        i, j = min(a, b), max(a, b)
        near = RETURN_FRAC * min(r[a], r[b])
        if float(r[i:j + 1].min()) > near and float(r[-1]) > near:
            return None  # long barbs that never meet at the tip: an X, a star, not a head
    barbs = ((float(points[a, 0]), float(points[a, 1])), (float(points[b, 0]), float(points[b, 1])))
    return barbs, a, b, r


def head_axis(points: np.ndarray, tip: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    """The head's own axis (from its points' centroid to the tip), if within 35° of the
    shaft's ``d``: where a path's end curls, the head says better where it points."""
    a = tip - points.mean(axis=0)
    n = float(np.hypot(a[0], a[1]))
    if n <= 1e-9:
        return None
    a = a / n
    return a if float(a @ d) >= math.cos(math.radians(35.0)) else None


def pen_noise(P: np.ndarray) -> float:
    """The pen's jitter: the median distance of a point from the midpoint of its neighbours."""
    if len(P) < 3:
        return 0.0
    m = 0.5 * (P[:-2] + P[2:]) - P[1:-1]
    return float(np.median(np.hypot(m[:, 0], m[:, 1])))


def _inside(v: np.ndarray, p: np.ndarray, q: np.ndarray, tol: float) -> bool:
    """Every point ``v`` within ``tol`` of the triangle (0, p, q)."""
    tri = (np.zeros(2), p, q)
    orient = math.copysign(1.0, float(p[0] * q[1] - p[1] * q[0]))
    for k in range(3):
        a, b = tri[k], tri[(k + 1) % 3]
        e = b - a
        n = float(np.hypot(e[0], e[1]))
        if n <= 1e-9:
            return False
        inward = orient * (e[0] * (v[:, 1] - a[1]) - e[1] * (v[:, 0] - a[0])) / n
        if float(inward.min()) < -tol:
            return False
    return True


def shaft_directions(S: np.ndarray, s: np.ndarray, at: float, corners_at: Sequence[float] = (),
                     ) -> list[np.ndarray]:
    """Unit directions of a path (points ``S``, arc lengths ``s``) arriving at arc length
    ``at``: over the last stretch of its last straight run (back to the last corner before
    it), and over the last third of the path whatever its corners (a finger's flick at the
    end can read as a corner)."""
    before = [c for c in corners_at if c < at - 1e-6]
    run = at - max(before) if before else at
    out: list[np.ndarray] = []
    for probe in (min(at / 3, 0.8 * run), at / 3):
        q = (at - max(probe, 1e-3), at)  # both ends of the probe in one interpolation per coordinate
        x, y = np.interp(q, s, S[:, 0]), np.interp(q, s, S[:, 1])
        d = np.array([x[1] - x[0], y[1] - y[0]])
        n = float(np.hypot(d[0], d[1]))
        if n > 1e-9 and not (out and float(out[0] @ d) / n > 0.996):
            out.append(d / n)
    return out


def _fit(points: np.ndarray, tip: np.ndarray, ds: Sequence[np.ndarray], shaft_px: float, joined: bool,
         ) -> tuple[np.ndarray, tuple[Barbs, int, int, np.ndarray]] | None:
    """The first direction (each shaft direction, then the head's axis about it) in which
    ``points`` draw a head at ``tip``, and the head."""
    for d in ds:
        for dk in (d, head_axis(points, tip, d)):
            if dk is None:
                continue
            found = head_shape(points, tip, dk, shaft_px, joined)
            if found is not None:
                return dk, found
    return None


def _cusps(P: np.ndarray, s_raw: np.ndarray, step: float) -> np.ndarray:
    """Indices where the pen folds back (turns by more than 95° within ``step`` of arc),
    one per fold: its point farthest along the way the pen came."""
    jb = np.maximum(s_raw.searchsorted(s_raw - step, side="right") - 1, 0)
    jf = np.minimum(s_raw.searchsorted(s_raw + step, side="left"), len(P) - 1)
    a, b = P - P[jb], P[jf] - P
    na, nb = np.hypot(a[:, 0], a[:, 1]), np.hypot(b[:, 0], b[:, 1])
    ok = (na > 1e-9) & (nb > 1e-9)
    cos = np.einsum("ij,ij->i", a, b) / np.where(ok, na * nb, 1.0)
    fold = np.flatnonzero(ok & (cos < CUSP_COS))
    if len(fold) == 0:
        return fold
    runs = np.split(fold, np.flatnonzero(np.diff(fold) > 1) + 1)
    out = []
    for run in runs:
        i0 = int(run[0])
        come = P[i0] - P[jb[i0]]  # the way in, before the fold
        out.append(int(run[(P[run] @ come).argmax()]))
    return np.asarray(out, int)


def hook_in_stroke(P: np.ndarray, s_raw: np.ndarray, S: np.ndarray, s: np.ndarray, u: np.ndarray,
                   corners_at: Sequence[float] = (), reach_px: float = 0.0,
                   ) -> tuple[int, np.ndarray, np.ndarray, Barbs] | None:
    """An arrowhead drawn in the path's own stroke: the index among the input points where
    the path ends (the fold), the tip, the shaft direction and the barbs; None if the
    stroke ends without one.

    The tip is a fold of the stroke (the first, in drawing order, after which the rest of
    the stroke draws a head); the input points are used as drawn: smoothing would round
    off barbs that are a few smoothing widths long.

    Args:
        P: The stroke's input points; ``s_raw`` their arc length.
        S: Its smoothed samples, ``s`` their arc length, ``u`` their raw arc length.
        corners_at: Arc lengths (on ``S``) of the stroke's corners: the shaft's direction is
            measured on its last straight run, on the input points.
        reach_px: How far a corner's measurement reaches (gap + legs): a corner that near the
            tip is the fold of the hook itself, not a corner of the shaft.
    """
    L = float(s_raw[-1]) if len(s_raw) else 0.0
    if L <= 0 or len(P) < 4:
        return None
    for k in _cusps(P, s_raw, max(2.0, 0.04 * L)).tolist():
        shaft_raw = float(s_raw[k])
        if k >= len(P) - 2 or L - shaft_raw > REST_MAX * shaft_raw:
            continue  # too early: the rest is too long for a head of this shaft
        # directions on the points as drawn: the smoothed form is image-relative, and would
        # round a small arrow's head into its shaft
        shaft = float(np.interp(shaft_raw, u, s))
        before = np.interp([c for c in corners_at if c < shaft - reach_px], s, u)
        ds = shaft_directions(P, s_raw, shaft_raw, before.tolist())
        rest = P[k + 1:]
        # the tip: the fold, or the head's point farthest ahead (a first barb drawn from
        # short of the tip, out and back to the tip, before the second)
        for tip in (P[k], *(rest[int((rest @ d).argmax())] for d in ds)):
            grow = float(max((tip - P[k]) @ d for d in ds)) if ds else -1.0
            fit = None if grow < 0 else _fit(rest, tip, ds, shaft_raw + grow, joined=False)
            if fit is None:
                continue
            dk, (barbs, ia, ib, r) = fit
            # the fold short of the tip by no more than the pen falls short coming back to it
            if math.dist(tip, P[k]) <= RETURN_FRAC * min(r[ia], r[ib]):
                return k, tip, dk, barbs
    return None


def barb_strokes(end: np.ndarray, ds: Sequence[np.ndarray], shaft_px: float, candidates: Sequence[np.ndarray],
                 start: np.ndarray | None = None) -> tuple[int, np.ndarray, np.ndarray, Barbs] | None:
    """How many of the ``candidates`` (the strokes drawn next to the path, nearest first)
    are the path's arrowhead (1: a caret or a triangle, 2: one barb each), the tip, the
    direction and the barbs; None if they are not. Strokes that reach back to the path's
    ``start`` close a shape with it (a hexagon drawn in two halves): never a head."""
    for n in (1, 2):
        if len(candidates) < n:
            break
        pieces = [np.asarray(p, float) for p in candidates[:n]]
        if any(len(p) < 2 for p in pieces):
            break
        pts = np.vstack(pieces)
        reach = TOUCH_FRAC * _size(pts) * 0.5 + 2.0
        if start is not None and float(np.hypot(*(pts - start).T).min()) <= reach:
            break
        # each barb its own stroke from the tip; a caret with its vertex there; or the head's
        # point farthest ahead (a triangle the path runs into, a caret it falls short of)
        for tip in (end, *(pts[int((pts @ d).argmax())] for d in ds)):
            grow = float(max((tip - end) @ d for d in ds))
            fit = None if grow < -1e-9 else _fit(pts, tip, ds, shaft_px + max(grow, 0.0), joined=n == 2)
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
                gap = 0.15 * _size(pts) + 2.0
                ok = min(math.dist(end, pts[0]), math.dist(end, pts[-1])) > gap and _inside(
                    (end - tip)[None, :], pts[ia] - tip, pts[ib] - tip,
                    OUTSIDE_FRAC * max(r[ia], r[ib]) + 1.5)
            if ok:
                return n, tip, dk, (ba, bb)
    return None


def _size(P: np.ndarray) -> float:
    return float(np.hypot(*np.ptp(P, axis=0)))


def _touches(P: np.ndarray, end: np.ndarray) -> bool:
    v = P - end
    return float(np.hypot(v[:, 0], v[:, 1]).min()) <= TOUCH_FRAC * _size(P) + 2.0


def _vertex_at(P: np.ndarray, end: np.ndarray, tol: float) -> bool:
    """A caret's vertex at the path's end: the stroke passes within ``tol`` of it, away
    from its own ends."""
    v = P - end
    r = np.hypot(v[:, 0], v[:, 1])
    k = int(r.argmin())
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
    return bool(r[k] <= tol and 0.2 * s[-1] <= s[k] <= 0.8 * s[-1])


def _one_side_each(pieces: Sequence[np.ndarray], tip: np.ndarray, d: np.ndarray) -> bool:
    sides = []
    for P in pieces:
        v = P - tip
        far = v[np.argmax(np.hypot(v[:, 0], v[:, 1]))]
        sides.append(math.copysign(1.0, d[0] * far[1] - d[1] * far[0]))
    return sides[0] != sides[1]
