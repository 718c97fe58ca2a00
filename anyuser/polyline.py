"""Polyline math: arc length, interpolation, resampling, projection, turning angles, corners.

Every polyline computation of the project lives here (segmentation, the executor, macros,
the dataset), so each is written once. Pure numpy on (N, 2) arrays; no sketch or camera types.
"""

from __future__ import annotations

import math

import numpy as np


def arclength(P: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each point of a polyline (0 at the first)."""
    s = np.zeros(len(P))
    if len(P) > 1:
        s[1:] = np.cumsum(np.hypot(*np.diff(P, axis=0).T))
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
    i = np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(s) - 2)
    span = s[i + 1] - s[i]
    t = np.clip(np.divide(q - s[i], span, out=np.zeros_like(q), where=span > 0), 0.0, 1.0)
    return P[i] + t[:, None] * (P[i + 1] - P[i])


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
    half = math.ceil(3 * sigma)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    k /= k.sum()
    z = P[:, 0] + 1j * P[:, 1]  # one convolution for both coordinates
    n = len(z)
    if half >= n - 1:  # a kernel as long as the polyline: numpy's padding repeats as needed
        pad = np.pad(z, half, mode="wrap") if closed else np.pad(z, half, mode="reflect", reflect_type="odd")
    elif closed:
        pad = np.concatenate((z[n - half:], z, z[:half]))
    else:
        pad = np.concatenate((2 * z[0] - z[half:0:-1], z, 2 * z[-1] - z[n - 2:n - 2 - half:-1]))
    out = np.convolve(pad, k, mode="valid")
    return np.column_stack((out.real, out.imag))


def vertex_turning(P: np.ndarray) -> np.ndarray:
    """Absolute turning angle (rad) at each vertex of a polyline (0 at both ends)."""
    out = np.zeros(len(P))
    if len(P) < 3:
        return out
    d = np.diff(P, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    out[1:-1] = np.abs((np.diff(h) + np.pi) % (2 * np.pi) - np.pi)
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
    X = interp(np.concatenate([q - g, q - g - w, q + g + w, q + g]), sd, Pd, period)  # one pass
    v1 = X[:n] - X[n:2 * n]
    v2 = X[2 * n:3 * n] - X[3 * n:]
    cross = v1[:, 0] * v2[:, 1] - v1[:, 1] * v2[:, 0]
    dot = (v1 * v2).sum(axis=1)
    ang = np.degrees(np.abs(np.arctan2(cross, dot)))
    ok = valid & (np.hypot(*v1.T) > 1e-9) & (np.hypot(*v2.T) > 1e-9)
    return np.where(ok, ang, 0.0)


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
    edges = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    peaks = np.maximum.reduceat(theta, starts)  # the largest angle of each run, all at once
    seam = closed and len(starts) > 1 and starts[0] == 0 and stops[-1] == len(theta)
    runs: list[np.ndarray] = []
    for j in range(len(starts)):
        if seam and j == 0:
            continue  # the run across the seam is the last one, joined with the first
        a, b = int(starts[j]), int(stops[j])
        if seam and j == len(starts) - 1:  # a corner at the seam
            r = np.concatenate([np.arange(a, b), np.arange(0, int(stops[0]))])
            if theta[r].max() >= on_deg:
                runs.append(r)
        elif peaks[j] >= on_deg:
            runs.append(np.arange(a, b))
    out: list[int] = []
    for r in runs:
        out.extend(int(r[i]) for i in _peaks(theta[r], on_deg, prominence_deg))
    return sorted(out)


def _peaks(t: np.ndarray, on_deg: float, prominence_deg: float | None) -> list[int]:
    """The corners of one run: its largest angle, or its prominent peaks."""
    best = [int(np.argmax(t))]
    if prominence_deg is None or len(t) < 3:
        return best
    interior = (t[1:-1] >= t[:-2]) & (t[1:-1] > t[2:]) & (t[1:-1] >= on_deg)
    cand = (np.flatnonzero(interior) + 1).tolist()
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


def normalize(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Scale into [-1, 1]² about the bounding-box centre, aspect kept: (points, centre, scale)."""
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    center = (lo + hi) / 2
    half = float((hi - lo).max()) / 2
    scale = 1.0 / half if half > 0 else 0.0
    return np.clip((poly - center) * scale, -1.0, 1.0), center, scale


def area_px(P: np.ndarray) -> float:
    """Area enclosed by the polyline closed on itself (shoelace)."""
    x, y = P[:, 0], P[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
