"""Polyline math: arc length, interpolation, resampling, projection, turning angles, corners,
intervals of arc length.

Every polyline computation of the project lives here (segmentation, the executor, macros,
the dataset), so each is written once. Pure numpy on (N, 2) arrays; no sketch or camera types.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def arclength(P: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each point of a polyline (0 at the first)."""
    P = np.asarray(P, dtype=float)
    s = np.zeros(len(P))
    if len(P) > 1:
        d = P[1:] - P[:-1]  # np.diff without its overhead: this runs for every stroke, often
        np.hypot(d[:, 0], d[:, 1]).cumsum(out=s[1:])
    return s


def interp(q: np.ndarray, s: np.ndarray, P: np.ndarray, period: float | None) -> np.ndarray:
    """Points at arc lengths ``q`` along polyline ``P`` (cumulative lengths ``s``).

    A handful of queries on a long stroke is answered by bisection, O(len(q) log len(P)),
    not by a pass over the whole stroke as ``np.interp`` does.
    """
    q = np.asarray(q, dtype=float)
    if len(q) > 64:  # many queries: numpy's sweep beats bisection
        return np.column_stack([np.interp(q, s, P[:, 0], period=period),
                                np.interp(q, s, P[:, 1], period=period)])
    if period is not None:  # a closed loop: the last point joins the first
        s = np.append(s, period)
        P = np.vstack([P, P[:1]])
        q = np.mod(q, period)
    if len(P) == 1:
        return np.repeat(P, len(q), axis=0)
    # np.clip spelled as maximum/minimum: the same numbers without its wrapper's overhead
    i = np.minimum(np.maximum(s.searchsorted(q, side="right") - 1, 0), len(s) - 2)
    j = i + 1
    span = s[j] - s[i]
    t = np.minimum(np.maximum(np.divide(q - s[i], span, out=np.zeros_like(q), where=span > 0), 0.0), 1.0)
    a = P[i]
    return a + t[:, None] * (P[j] - a)


def bounds(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box of the points ``P`` (N ≥ 1): (lo, hi), each (x, y). Column by
    column: numpy reduces an (N, 2) array along its first axis several times slower."""
    x, y = P[:, 0], P[:, 1]
    return np.array([x.min(), y.min()]), np.array([x.max(), y.max()])


def resample(P: np.ndarray, n: int) -> np.ndarray:
    """``P`` resampled to ``n`` points evenly spaced along its length (a point or a
    zero-length polyline repeats its first point)."""
    P = np.asarray(P, dtype=float)
    s = arclength(P)
    if len(P) == 1 or s[-1] <= 0:
        return np.repeat(P[:1], n, axis=0)
    return interp(np.linspace(0.0, s[-1], n), s, P, None)


def project(P: np.ndarray, q: np.ndarray, s: np.ndarray | None = None) -> float:
    """Arc length along ``P`` of the point of ``P`` nearest to ``q`` (``s``: its cumulative
    lengths, computed when omitted)."""
    s = arclength(P) if s is None else s
    if len(P) == 1:
        return 0.0
    a, b = P[:-1], P[1:]
    ab = b - a
    L2 = np.maximum((ab * ab).sum(axis=1), 1e-18)
    t = np.clip(((q - a) * ab).sum(axis=1) / L2, 0.0, 1.0)
    d = np.hypot(*(a + t[:, None] * ab - q).T)
    i = int(np.argmin(d))
    return float(s[i] + t[i] * math.sqrt(L2[i]))


def point_at(P: np.ndarray, at: float, s: np.ndarray | None = None) -> np.ndarray:
    """The point at arc length ``at`` along ``P`` (clamped to its ends)."""
    s = arclength(P) if s is None else s
    return interp(np.array([at]), s, P, None)[0]


def sample(P: np.ndarray, step: float, upto: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Arc lengths every ``step`` along ``P`` (its end included; at most ``upto``), and the
    points there: (s, points)."""
    cum = arclength(P)
    total = float(cum[-1]) if upto is None else min(float(cum[-1]), upto)
    s = np.append(np.arange(0.0, total, step), total) if total > 0 else np.zeros(1)
    return s, interp(s, cum, P, None)


def split_at(P: np.ndarray, at: float, s: np.ndarray | None = None) -> np.ndarray:
    """The part of ``P`` after arc length ``at``: the point there, then the vertices beyond it."""
    s = arclength(P) if s is None else s
    rest = np.vstack([point_at(P, at, s), P[s > at + 1e-9]])
    return rest if len(rest) >= 2 else np.vstack([rest, P[-1:]])


def smooth(P: np.ndarray, sigma: float, closed: bool = False) -> np.ndarray:
    """Gaussian smoothing of an evenly sampled polyline, ``sigma`` in samples.

    Open polylines are padded by point reflection about their ends, so the end points stay
    where they are and a straight end stays straight; closed ones wrap around.
    """
    if sigma <= 0 or len(P) < 3:
        return P.copy()
    out = smooth_z(P[:, 0] + 1j * P[:, 1], sigma, closed)
    return np.column_stack((out.real, out.imag))


def smooth_z(z: np.ndarray, sigma: float, closed: bool = False) -> np.ndarray:
    """:func:`smooth` of complex points (x + iy): one convolution for both coordinates."""
    if sigma <= 0 or len(z) < 3:
        return z.copy()
    half = math.ceil(3 * sigma)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    k /= k.sum()
    n = len(z)
    if half >= n - 1:  # a kernel as long as the polyline: numpy's padding repeats as needed
        pad = np.pad(z, half, mode="wrap") if closed else np.pad(z, half, mode="reflect", reflect_type="odd")
    elif closed:
        pad = np.concatenate((z[n - half:], z, z[:half]))
    else:
        pad = np.concatenate((2 * z[0] - z[half:0:-1], z, 2 * z[-1] - z[n - 2:n - 2 - half:-1]))
    return np.convolve(pad, k, mode="valid")


def vertex_turning(P: np.ndarray) -> np.ndarray:
    """Absolute turning angle (rad) at each vertex of a polyline (0 at both ends)."""
    out = np.zeros(len(P))
    if len(P) < 3:
        return out
    d = P[1:] - P[:-1]
    h = np.arctan2(d[:, 1], d[:, 0])
    out[1:-1] = np.abs(wrap_rad(h[1:] - h[:-1]))
    return out


def turning_angles(Pd: np.ndarray, sd: np.ndarray, q: np.ndarray, window: float,
                   closed: bool, gap: float = 0.0) -> np.ndarray:
    """Unsigned turning angle (deg) at arc lengths ``q`` over ±window of arc length.

    Args:
        Pd: Polyline without repeated consecutive points.
        sd: Its cumulative arc length.
        q: Arc lengths to evaluate at.
        window: Length of the leg measured on each side, same units as ``sd``.
        closed: Treat the polyline as a loop (angles wrap over the seam).
        gap: The legs start this far from the point on either side: a smoothed corner is
            rounded within about two sigmas, and the legs beyond it keep the drawn angle.

    Points within one window of an open stroke's ends get 0: a hook at the very end
    is not a corner.
    """
    if len(Pd) < 3:
        return np.zeros(len(q))
    legs, valid = _legs(Pd, sd, q, window, closed, gap)
    return _angles(*legs, valid)


def open_turning_angles(strokes: Sequence[tuple[np.ndarray, np.ndarray, float, float]],
                        closed: Sequence[bool] = ()) -> np.ndarray:
    """:func:`turning_angles` of open polylines at each of their vertices, ``(Pd, sd,
    window, gap)`` each, joined end to end: the legs stroke by stroke, the angles of all at
    once (the same numbers; numpy's overhead per call is what a sketch's few strokes cost).
    ``closed``: which of them (the first ``len(closed)``) are loops, measured as such."""
    legs: list[list[np.ndarray]] = [[], [], [], [], []]
    for k, (Pd, sd, window, gap) in enumerate(strokes):
        if len(Pd) < 3:
            part: tuple[np.ndarray, ...] = (*(np.zeros(len(sd)),) * 4, np.zeros(len(sd), bool))
        else:
            four, valid = _legs(Pd, sd, sd, window, k < len(closed) and closed[k], gap)
            part = (*four, valid)
        for store, x in zip(legs, part, strict=True):
            store.append(x)
    return _angles(*(np.concatenate(x) for x in legs))


def _legs(Pd: np.ndarray, sd: np.ndarray, q: np.ndarray, window: float, closed: bool, gap: float,
          ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """The legs before and after each ``q`` (x, y of each) and where they are measurable."""
    if closed:
        total = sd[-1] + float(np.hypot(*(Pd[0] - Pd[-1])))
        w, period = min(window, total / 4), total
        g = min(gap, total / 8)
        valid = np.ones(len(q), bool)
    else:
        w, period = min(window, sd[-1] / 4), None
        g = min(gap, sd[-1] / 8)
        valid = (q - w - g >= -1e-9) & (q + w + g <= sd[-1] + 1e-9)
    n = len(q)
    Q = np.concatenate([q - g, q - g - w, q + g + w, q + g])  # all four leg ends: one pass
    if len(Q) > 64:  # interp's sweep, a coordinate at a time (no (N, 2) array in between)
        x, y = _sweep(Q, sd, Pd, period)
    else:
        X = interp(Q, sd, Pd, period)
        x, y = X[:, 0], X[:, 1]
    before = (x[:n] - x[n:2 * n], y[:n] - y[n:2 * n])
    return (*before, x[2 * n:3 * n] - x[3 * n:], y[2 * n:3 * n] - y[3 * n:]), valid


def _angles(v1x: np.ndarray, v1y: np.ndarray, v2x: np.ndarray, v2y: np.ndarray, valid: np.ndarray,
            ) -> np.ndarray:
    ang = np.degrees(np.abs(np.arctan2(v1x * v2y - v1y * v2x, v1x * v2x + v1y * v2y)))
    ok = valid & (np.hypot(v1x, v1y) > 1e-9) & (np.hypot(v2x, v2y) > 1e-9)
    return np.where(ok, ang, 0.0)


def _sweep(q: np.ndarray, s: np.ndarray, P: np.ndarray, period: float | None,
           ) -> tuple[np.ndarray, np.ndarray]:
    """``np.interp`` of both coordinates; a period's wrapping (what ``np.interp`` does for
    ``period``, step by step) done once for the two."""
    if period is None:
        return np.interp(q, s, P[:, 0]), np.interp(q, s, P[:, 1])
    period = abs(period)
    # q % period for q in (-period, 2 period), the leg ends about a loop: what np.remainder
    # returns there (q, q + period below 0, q - period from period on: exact by Sterbenz),
    # several times faster
    if -period < q.min() and q.max() < 2 * period:
        q = np.where(q < 0, q + period, np.where(q >= period, q - period, q))
    else:
        q = q % period
    s = s % period
    order = np.argsort(s)
    s = s[order]
    s = np.concatenate((s[-1:] - period, s, s[0:1] + period))
    x, y = P[order, 0], P[order, 1]
    return (np.interp(q, s, np.concatenate((x[-1:], x, x[0:1]))),
            np.interp(q, s, np.concatenate((y[-1:], y, y[0:1]))))


def corner_indices(theta: np.ndarray, on_deg: float, off_deg: float, closed: bool,
                   prominence_deg: float | None = None) -> list[int]:
    """Hysteresis corner picking: one corner per run of angles ≥ off that reaches ≥ on.

    Returns the index of the largest angle of each such run, sorted. With
    ``prominence_deg``, a run holds several corners where it has several peaks ≥ on
    separated by valleys at least that much below the lower of two neighbouring peaks: two
    real corners close together (a short side) stay two, while an angle hovering about
    ``on`` still gives one.
    """
    above = theta >= off_deg
    if not above.any():
        return []
    runs = np.concatenate((_NO, above.view(np.int8), _NO))
    edges = np.flatnonzero(runs[1:] != runs[:-1])  # np.diff's nonzeros, without its overhead
    starts, stops = edges[::2], edges[1::2]  # the runs of angles >= off: [start, stop)
    peaks = np.maximum.reduceat(theta, starts)  # the largest angle of each run, all at once
    seam = closed and len(starts) > 1 and starts[0] == 0 and stops[-1] == len(theta)
    # Peaks of turning ≥ on inside a run (not at its first or last sample), all at once: a
    # run with fewer than two of them is just its largest angle.
    several = np.zeros(len(starts), bool)
    if prominence_deg is not None and len(theta) >= 3:
        interior = np.zeros(len(theta), bool)
        mid = theta[1:-1]
        interior[1:-1] = (mid >= theta[:-2]) & (mid > theta[2:]) & (mid >= on_deg)
        interior[starts] = False
        interior[stops - 1] = False
        several = np.add.reduceat(interior, starts) >= 2
    out: list[int] = []
    last = len(starts) - 1
    for j in (range(len(starts)) if seam else np.flatnonzero(peaks >= on_deg).tolist()):
        a, b = int(starts[j]), int(stops[j])
        if seam and j in (0, last):
            if j == last:  # the run across the seam: the last one, joined with the first
                r = np.concatenate([np.arange(a, b), np.arange(0, int(stops[0]))])
                t = theta[r]
                if t.max() >= on_deg:
                    out.extend(int(r[i]) for i in _peaks(t, on_deg, prominence_deg))
        elif peaks[j] < on_deg:
            continue
        elif several[j]:
            out.extend(a + i for i in _peaks(theta[a:b], on_deg, prominence_deg))
        else:
            out.append(a + int(theta[a:b].argmax()))
    return sorted(out)


_NO = np.zeros(1, np.int8)  # the edge before the first sample and after the last: not a run


def _peaks(t: np.ndarray, on_deg: float, prominence_deg: float | None) -> list[int]:
    """The corners of one run: its largest angle, or its prominent peaks."""
    best = [int(t.argmax())]
    if prominence_deg is None or len(t) < 3:
        return best
    mid = t[1:-1]
    cand = (np.flatnonzero((mid >= t[:-2]) & (mid > t[2:]) & (mid >= on_deg)) + 1).tolist()
    if len(cand) < 2:
        return best
    kept = [cand[0]]
    for p in cand[1:]:
        q = kept[-1]
        valley = float(t[q:p + 1].min())
        if min(t[q], t[p]) - valley >= prominence_deg:
            kept.append(p)
        elif t[p] > t[q]:
            kept[-1] = p  # not separated: the larger peak of the two is the corner
    return kept


def nearest_pair(A: np.ndarray, B: np.ndarray, wa: np.ndarray | None = None, wb: np.ndarray | None = None,
                 bound: float = math.inf) -> tuple[int, int, float] | None:
    """The vertices ``(i, j)`` of ``A`` and ``B`` nearest each other, and their distance.

    With weights ``wa``, ``wb`` (one per vertex), only pairs with ``wa[i] + wb[j] +
    distance <= bound`` count; None if no pair does. Long polylines are searched on every
    ``k``-th vertex first, then around the best pair at full resolution (two dense stretches
    of a stroke are smooth at that scale): about 256² distances however dense they are.
    """
    if len(A) == 0 or len(B) == 0:
        return None
    k = max(1, math.ceil(max(len(A), len(B)) / 256))
    r = _closest(A[::k], B[::k], None if wa is None else wa[::k], None if wb is None else wb[::k], bound)
    if r is None:
        return None
    i, j = r[0] * k, r[1] * k
    if k > 1:
        i0, j0 = max(0, i - k), max(0, j - k)
        ia, jb = slice(i0, i + k + 1), slice(j0, j + k + 1)
        r = _closest(A[ia], B[jb], None if wa is None else wa[ia], None if wb is None else wb[jb], bound)
        if r is not None:  # (i, j) itself is in the window: always
            i, j = i0 + r[0], j0 + r[1]
    return i, j, math.hypot(*(A[i] - B[j]))


def _closest(a: np.ndarray, b: np.ndarray, wa: np.ndarray | None, wb: np.ndarray | None,
             bound: float) -> tuple[int, int] | None:
    d = np.sqrt((a[:, None, 0] - b[None, :, 0]) ** 2 + (a[:, None, 1] - b[None, :, 1]) ** 2)
    if wa is not None and wb is not None:
        d = np.where(wa[:, None] + wb[None, :] + d <= bound, d, np.inf)
    flat = int(np.argmin(d))
    if not np.isfinite(d.flat[flat]):
        return None
    i, j = divmod(flat, d.shape[1])
    return i, j


def arc_intervals(cuts_w: list[float], total_w: float, l_max: float) -> list[tuple[float, float, str]]:
    """Intervals of work-frame arc length: split at corners, then by l_max into equal parts."""
    out: list[tuple[float, float, str]] = []
    a = 0.0
    for c, reason in [*((c, "corner") for c in cuts_w), (total_w, "stroke_end")]:
        if c <= a + 1e-12 and reason == "corner":
            continue
        L = max(c - a, 0.0)
        parts = max(1, math.ceil(L / l_max - 1e-9)) if l_max > 0 else 1
        for k in range(1, parts):
            out.append((a + (k - 1) * L / parts, a + k * L / parts, "l_max"))
        out.append((a + (parts - 1) * L / parts, c, reason))
        a = c
    return out


def merge_short_intervals(iv: list[tuple[float, float, str]], min_len: float,
                          ) -> list[tuple[float, float, str]]:
    """Intervals shorter than ``min_len`` absorbed into their predecessor (the first into its
    successor)."""
    out = list(iv)
    i = 0
    while len(out) > 1 and i < len(out):
        a, b, _ = out[i]
        if b - a >= min_len:
            i += 1
        elif i > 0:  # absorb into the predecessor, which now ends where this one did
            out[i - 1:i + 1] = [(out[i - 1][0], b, out[i][2])]
        else:
            out[0:2] = [(a, out[1][1], out[1][2])]
    return out


def normalize(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Scale into [-1, 1]² about the bounding-box centre, aspect kept: (points, centre, scale)."""
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    center = (lo + hi) / 2
    half = float((hi - lo).max()) / 2
    scale = 1.0 / half if half > 1e-9 else 0.0  # a point (or a sub-nanopixel speck)
    return np.clip((poly - center) * scale, -1.0, 1.0), center, scale


def area_px(P: np.ndarray) -> float:
    """Area enclosed by the polyline closed on itself (shoelace)."""
    x, y = P[:, 0], P[:, 1]
    if len(P) == 0:
        return 0.0
    # np.roll(., -1) by hand: the same products and sums, without its overhead
    x1, y1 = np.concatenate((x[1:], x[:1])), np.concatenate((y[1:], y[:1]))
    return 0.5 * abs(float(np.dot(x, y1) - np.dot(y, x1)))


def wrap_deg(a: Any) -> Any:
    """An angle (degrees; a float or an array) wrapped to (-180, 180]: the one definition every
    module uses (the segmenter's turns, the executor's headings, the scorer's errors)."""
    return _wrap(a, 180.0)


def wrap_rad(a: Any) -> Any:
    """An angle (radians; a float or an array) wrapped to (-π, π], as :func:`wrap_deg`."""
    return _wrap(a, math.pi)


def _wrap(a: Any, half: float) -> Any:
    """``a`` wrapped to (-half, half]: C's fmod, then the shift (the same numbers for a float and
    for each element of an array)."""
    if isinstance(a, np.ndarray):
        w = np.fmod(a + half, 2 * half)
        return np.where(w <= 0, w + 2 * half, w) - half
    x = math.fmod(float(a) + half, 2 * half)
    return (x + 2 * half if x <= 0 else x) - half
