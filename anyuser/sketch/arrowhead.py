"""Arrowheads: two barbs at a path's end mark its direction; they are not a place to go.

People end routes with arrowheads in several ways, all recognised here, deterministically:

* **in the same stroke**: the pen folds back at the tip and draws the barbs: out along
  one barb, back toward the tip (short of it or a little past), out along the other;
  or out, across to the other barb's end (and back to the tip: an open triangle);
* **one extra stroke**: a caret (``<``) whose vertex is at the path's end, or a triangle
  (open or scribbled in) that the path's end reaches;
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
REST_MAX = 3.5  # what a head draws after the tip in the same stroke: at most this many shafts of pen
HEAD_PEN_MAX = 8.0  # ...and in its own strokes (a triangle scribbled in)
REST_WIND = 5.0  # ...and at most this many times its own reach from the fold (an open triangle: 4)
HEAD_FOLDS = 6  # and at most this many folds (out, back, out: three; a few for a shaky hand)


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
               joined: bool, _vr: tuple[np.ndarray, np.ndarray] | None = None,
               ) -> tuple[Barbs, int, int, np.ndarray] | None:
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
    v, r = _vr if _vr is not None else _from(points, tip)  # the same for every direction tried
    rmax = float(r.max())
    if rmax > 1.1 * bmax or rmax < bmin:
        return None
    found = _first_shape(points, v, r, rmax, [d], shaft_px, joined)
    return None if found is None else found[1]


def _first_shape(points: np.ndarray, v: np.ndarray, r: np.ndarray, rmax: float, dirs: Sequence[np.ndarray],
                 shaft_px: float, joined: bool) -> tuple[int, tuple[Barbs, int, int, np.ndarray]] | None:
    """The first of ``dirs`` in which the points draw a head (:func:`head_shape` past its size
    test; ``v``: the points from the tip, ``r`` their distances, ``rmax`` the largest), its
    index and the head. Each direction's sides are measured for all of them at once (the same
    products, elementwise); every test is the one :func:`head_shape` makes of a direction."""
    bmin = barb_limits(shaft_px)[0]
    D = np.array(dirs)
    side = D[:, :1] * v[:, 1] - D[:, 1:] * v[:, 0]  # (direction, point): left of the shaft > 0
    # each side's farthest point; -inf there: no point on it (distances are >= 0)
    right, left = np.where(side < 0, r, -np.inf), np.where(side > 0, r, -np.inf)
    k_right, k_left = right.argmax(axis=1).tolist(), left.argmax(axis=1).tolist()
    for i, d in enumerate(dirs):
        if float((v @ d).max()) > 0.2 * rmax + 2.0:  # a head lies behind its tip
            continue
        far = []
        for k, on_side in ((k_right[i], right), (k_left[i], left)):  # right of the shaft, then left
            if on_side[i, k] == -np.inf or r[k] < bmin:  # (image y down)
                break
            back = float(-(v[k] @ d))
            ang = math.degrees(math.atan2(abs(float(side[i, k])), back))
            if not BARB_ANGLE_DEG[0] <= ang <= BARB_ANGLE_DEG[1]:
                break
            far.append(k)
        else:
            found = _barbs(points, v, r, far[0], far[1], shaft_px, joined)
            if found is not None:
                return i, found
    return None


def _barbs(points: np.ndarray, v: np.ndarray, r: np.ndarray, a: int, b: int, shaft_px: float, joined: bool,
           ) -> tuple[Barbs, int, int, np.ndarray] | None:
    """The head whose barbs end at points ``a`` (right) and ``b`` (left), if the rest of what a
    head is holds."""
    if min(r[a], r[b]) < BARB_RATIO_MIN * max(r[a], r[b]):
        return None  # one barb and a stray point: the barbs of a head are alike in length
    if not _inside(v, v[a], v[b], OUTSIDE_FRAC * max(r[a], r[b]) + 1.5):
        return None
    if not joined and max(r[a], r[b]) > BARB_OPEN_FRAC * shaft_px:
        i, j = min(a, b), max(a, b)
        near = RETURN_FRAC * min(r[a], r[b])
        if float(r[i:j + 1].min()) > near and float(r[-1]) > near:
            return None  # long barbs that never meet at the tip: an X, a star, not a head
    if min(r[a], r[b]) < NOISE_TIMES * pen_noise(points):  # last: the dearest test
        return None  # a wobble of the pen, not a head
    barbs = ((float(points[a, 0]), float(points[a, 1])), (float(points[b, 0]), float(points[b, 1])))
    return barbs, a, b, r


def head_axis(centroid: np.ndarray, tip: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    """The head's own axis (from its points' ``centroid`` to the tip), if within 35° of the
    shaft's ``d``: where a path's end curls, the head says better where it points."""
    a = tip - centroid
    n = float(np.hypot(a[0], a[1]))
    if n <= 1e-9:
        return None
    a = a / n
    return a if float(a @ d) >= _AXIS_COS else None


_AXIS_COS = math.cos(math.radians(35.0))  # head_axis: within 35° of the shaft


def pen_noise(P: np.ndarray) -> float:
    """The pen's jitter: the median distance of a point from the midpoint of its neighbours."""
    if len(P) < 3:
        return 0.0
    m = 0.5 * (P[:-2] + P[2:]) - P[1:-1]
    return float(np.median(_norms(m)))


def _inside(v: np.ndarray, p: np.ndarray, q: np.ndarray, tol: float) -> bool:
    """Every point ``v`` within ``tol`` of the triangle (0, p, q)."""
    A = np.array((np.zeros(2), p, q))  # each edge's start, and (below) its vector
    E = np.array((p, q, np.zeros(2))) - A
    n = np.hypot(E[:, 0], E[:, 1])
    if bool((n <= 1e-9).any()):
        return False  # a degenerate triangle (an edge of NaN length is not one: as an edge at a time)
    orient = math.copysign(1.0, float(p[0] * q[1] - p[1] * q[0]))
    # every point's inward distance from all three edges at once (the same products and
    # quotients, elementwise, as an edge at a time)
    inward = orient * (E[:, :1] * (v[:, 1] - A[:, 1:]) - E[:, 1:] * (v[:, 0] - A[:, :1])) / n[:, None]
    return not bool((inward.min(axis=1) < -tol).any())  # (each edge's nearest point, as one at a time)


def shaft_directions(S: np.ndarray, s: np.ndarray, at: float, corners_at: Sequence[float] = (),
                     ) -> list[np.ndarray]:
    """Unit directions of a path (points ``S``, arc lengths ``s``) arriving at arc length
    ``at``: over the last stretch of its last straight run (back to the last corner before
    it), and over the last third of the path whatever its corners (a finger's flick at the
    end can read as a corner)."""
    before = [c for c in corners_at if c < at - 1e-6]
    run = at - max(before) if before else at
    out: list[np.ndarray] = []
    probes = (min(at / 3, 0.8 * run), at / 3)
    # both ends of both probes in one interpolation per coordinate
    q = [at - max(probes[0], 1e-3), at, at - max(probes[1], 1e-3), at]
    x, y = np.interp(q, s, S[:, 0]).tolist(), np.interp(q, s, S[:, 1]).tolist()
    for k in (0, 2):
        d = np.array([x[k + 1] - x[k], y[k + 1] - y[k]])
        n = float(np.hypot(d[0], d[1]))
        if n > 1e-9 and not (out and float(out[0] @ d) / n > 0.996):
            out.append(d / n)
    return out


def _fit(points: np.ndarray, tip: np.ndarray, ds: Sequence[np.ndarray], shaft_px: float, joined: bool,
         centroid: list[np.ndarray] | None = None,
         ) -> tuple[np.ndarray, tuple[Barbs, int, int, np.ndarray]] | None:
    """The first direction (each shaft direction, then the head's axis about it) in which
    ``points`` draw a head at ``tip``, and the head. ``centroid``: where the points'
    centroid is kept once measured, when the caller tries several tips on the same points."""
    bmin, bmax = barb_limits(shaft_px)
    v, r = _from(points, tip)
    rmax = float(r.max())
    if rmax > 1.1 * bmax or rmax < bmin:
        return None  # too large or too small in any direction
    if len(points) < 2 or not ds:
        return None  # (what head_shape says of every direction)
    if centroid is None:
        centroid = []
    if not centroid:
        centroid.append(_centroid(points))
    dirs = [dk for d in ds for dk in (d, head_axis(centroid[0], tip, d)) if dk is not None]
    hit = _first_shape(points, v, r, rmax, dirs, shaft_px, joined)
    return None if hit is None else (dirs[hit[0]], hit[1])


def _centroid(points: np.ndarray) -> np.ndarray:
    """The mean of the points (a sum over the length: what ``mean`` computes, without its
    wrapper's overhead)."""
    n = len(points)
    return np.array([points[:, 0].sum() / n, points[:, 1].sum() / n])


def _cusps(P: np.ndarray, s_raw: np.ndarray, step: float, first: int = 0, last_n: int = HEAD_FOLDS,
           ) -> list[int]:
    """Indices (from ``first`` on) where the pen folds back (turns by more than 95° within
    ``step`` of arc), one per fold, the last ``last_n``: each its point farthest along the
    way the pen came. Looked for every quarter step of arc, then found among the points."""
    L = float(s_raw[-1])
    at = np.arange(float(s_raw[first]), L, step / 4)
    q = np.minimum(s_raw.searchsorted(at), len(P) - 1)  # sorted, as ``at`` is: its distinct values
    if len(q):
        q = q[np.concatenate(([True], q[1:] != q[:-1]))]  # are np.unique's, without its sort
    jb = np.maximum(s_raw.searchsorted(s_raw[q] - step, side="right") - 1, 0)
    jf = np.minimum(s_raw.searchsorted(s_raw[q] + step, side="left"), len(P) - 1)
    a, b = P[q] - P[jb], P[jf] - P[q]
    na, nb = _norms(a), _norms(b)
    ok = (na > 1e-9) & (nb > 1e-9)
    cos = np.einsum("ij,ij->i", a, b) / np.where(ok, na * nb, 1.0)
    fold = np.flatnonzero(ok & (cos < CUSP_COS))
    if len(fold) == 0:
        return []
    starts = np.flatnonzero(np.concatenate(([True], fold[1:] - fold[:-1] > 1)))
    ends = np.append(starts[1:], len(fold)) - 1
    out = []
    for i, j in zip(fold[starts[-last_n:]].tolist(), fold[ends[-last_n:]].tolist(), strict=True):
        lo, hi = int(q[max(i - 1, 0)]), int(q[min(j + 1, len(q) - 1)]) + 1
        out.append(lo + int((P[lo:hi] @ a[i]).argmax()))  # a[i]: the way in, before the fold
    return out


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
    # a head folds a few times (a scribbled triangle a dozen): only the last folds can be its tip
    first = int(s_raw.searchsorted(L / (1 + REST_MAX)))  # a tip has a shaft of a head's rest
    folds = _cusps(P, s_raw, max(2.0, 0.04 * L), first)
    if not folds:
        return None
    # a shaft's size: its arc, or its extent where it winds (a head is the size of the drawing)
    lo, hi = np.minimum.accumulate(P[:folds[-1] + 1]), np.maximum.accumulate(P[:folds[-1] + 1])
    for k in folds:
        box = hi[k] - lo[k]
        shaft_raw = min(float(s_raw[k]), math.hypot(float(box[0]), float(box[1])))
        if k >= len(P) - 2 or L - float(s_raw[k]) > REST_MAX * shaft_raw:
            continue  # too early: the rest is too long for a head of this shaft
        reach = (1.1 + RETURN_FRAC) * BARB_MAX_FRAC * shaft_raw + 2.0  # from the fold: a barb
        if math.dist(P[-1], P[k]) > reach:  # and the tip's distance from it
            continue  # the pen ends at a barb or at the tip: never farther than a barb
        w = P[k + 1:] - P[k]
        extent = float(_norms(w).max())
        if extent > reach or L - float(s_raw[k]) > REST_WIND * extent:
            continue  # too far, or the pen winds about: out, back and out is three barbs of pen
        # directions on the points as drawn: the smoothed form is image-relative, and would
        # round a small arrow's head into its shaft
        shaft = float(np.interp(shaft_raw, u, s))
        before = np.interp([c for c in corners_at if c < shaft - reach_px], s, u)
        ds = shaft_directions(P, s_raw, shaft_raw, before.tolist())
        rest = P[k + 1:]
        ahead_of_fold = [float((w @ d).max()) for d in ds]
        if not ds or min(ahead_of_fold) > (0.2 + RETURN_FRAC) * reach + 2.0:
            continue  # the rest goes on ahead of the fold in every direction: no head behind it
        # the tip: the fold, or the head's point farthest ahead (a first barb drawn from
        # short of the tip, out and back to the tip, before the second)
        centroid: list[np.ndarray] = []  # the same points for every tip: their centroid once
        for tip in _tips(P[k], rest, ds, RETURN_FRAC * 1.1 * BARB_MAX_FRAC * shaft_raw):
            grow = float(max((tip - P[k]) @ d for d in ds)) if ds else -1.0
            fit = None if grow < 0 else _fit(rest, tip, ds, shaft_raw + grow, joined=False, centroid=centroid)
            if fit is None:
                continue
            dk, (barbs, ia, ib, r) = fit
            # the fold short of the tip by no more than the pen falls short coming back to it
            if math.dist(tip, P[k]) <= RETURN_FRAC * min(r[ia], r[ib]):
                return k, tip, dk, barbs
    return None


def _tips(at: np.ndarray, pts: np.ndarray, ds: Sequence[np.ndarray], within: float = math.inf,
          ) -> list[np.ndarray]:
    """Where a head's tip may be: ``at`` (the path's end, the fold), then each of the
    head's points farthest ahead along a shaft direction (``within`` of ``at``), each once."""
    out, seen = [at], set()
    for d in ds:
        k = int((pts @ d).argmax())
        if k not in seen and 0.5 < math.dist(pts[k], at) <= within:
            seen.add(k)
            out.append(pts[k])
    return out


def _size(P: np.ndarray) -> float:
    """The diagonal of the points' bounding box."""
    x, y = P[:, 0], P[:, 1]  # by column: numpy reduces an (n, 2) array along axis 0 slowly
    return math.hypot(float(x.max() - x.min()), float(y.max() - y.min()))


def _from(points: np.ndarray, tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = points - tip
    return v, _norms(v)


def _norms(v: np.ndarray) -> np.ndarray:
    """Row lengths of an (n, 2) array (a third of np.hypot's time)."""
    return np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1])
