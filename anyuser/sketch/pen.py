"""What a pen delivers, brought to the drawing it means, before anything is measured.

* **The resolution-relative form** (:func:`prepare`): every stroke resampled along its arc
  length at a fixed fraction of the image diagonal and smoothed with a Gaussian of a fixed
  fraction, repeated while that still shortens the stroke (pen jitter on densely sampled
  input makes arc length grow without the drawing changing). A 240 Hz stylus and a 30 Hz
  finger, a photo at 640 px and at 4000 px, give the same geometry. The raw arc length of
  each sample is kept, so the input points (and their timestamps) can be partitioned.
* **Loops drawn in several strokes** (:func:`assemble_loops`): people draw a triangle as
  three sides, a square as two halves. Strokes whose ends meet in a chain that closes on
  itself become one closed stroke (some taken backwards); strokes that do not close a
  loop are left as they were drawn (a path's direction matters).

Pure numpy; no sketch types (the segmenter in :mod:`anyuser.sketch` uses these).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from anyuser.grounding.base import Grounding
from anyuser.polyline import arclength, area_px, bounds, interp, nearest_pair, smooth_z


def is_closed(P: np.ndarray, close_gap_frac: float, loop_area_frac: float) -> bool:
    """The polyline comes back to where it began and encloses a region (:func:`loop_span`)."""
    P = np.asarray(P, dtype=float)
    return loop_span(P, arclength(P), close_gap_frac, loop_area_frac) is not None


def loop_span(P: np.ndarray, s: np.ndarray, close_gap_frac: float, loop_area_frac: float,
              ) -> tuple[int, int] | None:
    """The vertices ``[a, b]`` of ``P`` (arc lengths ``s``) that close a loop, or None.

    A stroke closes when it comes back to where it began within ``g = close_gap_frac`` of
    its length, counting what it draws twice: from a point of its last stretch to a point
    of its first, the gap between them plus the arc from each to its end is at most ``g``.
    An end that falls short of the start spends it on the gap alone; an end that runs
    on past the start, along the first side or across the corner, or a start drawn a
    little before the loop, spends the tolerance on the overlap instead: people overshoot
    as often as they fall short, and neither says more about the drawing. The loop is the
    stroke between the two nearest such points, so the overlap leaves no spur at the seam
    (a spur reads as corners), and it must enclose ``loop_area_frac`` of its length² (a
    loop, not a line drawn there and back).
    """
    n = len(P)
    if n < 4:
        return None
    L = float(s[-1])
    if L <= 0:
        return None
    g = close_gap_frac * L
    # cheapest first (most strokes are open): a pair within g needs the ends themselves
    # within g (the chord to each end is no longer than the arc); a margin far above
    # rounding, so this never refuses what the full test below would take
    if math.hypot(P[-1, 0] - P[0, 0], P[-1, 1] - P[0, 1]) > g * (1 + 1e-9) + 1e-9:
        return None
    nh = max(1, int(s.searchsorted(g, side="right")))  # the first g of arc...
    a_h = s[:nh]
    # A pair within g needs each of its points within g of the other stroke's end, counting
    # its own arc (the chord from its partner to that end is no longer than the arc): cheap
    # (most strokes are open and stop here), and it leaves only the points about the seam.
    head = np.flatnonzero(a_h + np.hypot(P[:nh, 0] - P[-1, 0], P[:nh, 1] - P[-1, 1]) <= g)
    if len(head) == 0:
        return None
    nt = min(n - 1, int(s.searchsorted(L - g, side="left")))  # ...and the last
    a_t = L - s[nt:]
    tail = np.flatnonzero(a_t + np.hypot(P[nt:, 0] - P[0, 0], P[nt:, 1] - P[0, 1]) <= g)
    pair = nearest_pair(P[head], P[nt + tail], a_h[head], a_t[tail], g)
    if pair is None:
        return None
    a, b = int(head[pair[0]]), nt + int(tail[pair[1]])
    if b - a < 3:
        return None
    L_loop = float(s[b] - s[a])
    return (a, b) if area_px(P[a:b + 1]) >= loop_area_frac * L_loop * L_loop else None


@dataclass
class Stroke:
    """One stroke in its resolution-relative form, computed once.

    ``S`` is the stroke resampled every ``resample_frac`` of the image diagonal along its
    raw arc length and smoothed with a Gaussian of ``smooth_frac``: pen noise and the
    sampling rate no longer change its geometry. ``u`` is the raw arc length of each
    sample of ``S``, which maps positions on ``S`` back to the input points they own.
    """

    P: np.ndarray  # input points (n, 2) px
    s_raw: np.ndarray  # raw cumulative arc length per input point
    S: np.ndarray  # smoothed samples (m, 2) px
    u: np.ndarray  # raw arc length of each sample
    s_px: np.ndarray  # arc length along S (px)
    s_w: np.ndarray  # arc length along S in the work frame (m with a camera, else px)
    G: np.ndarray | None  # S on the work plane (m), with a camera
    sigma_px: float  # the smoothing used: the configured one, or more for a noisy pen

    def at_px(self, q: np.ndarray) -> np.ndarray:
        return interp(q, self.s_px, self.S, None)

    def px_of_w(self, q_w: np.ndarray) -> np.ndarray:
        return np.interp(q_w, self.s_w, self.s_px)

    def w_of_px(self, q_px: np.ndarray) -> np.ndarray:
        return np.interp(q_px, self.s_px, self.s_w)

    def raw_of_px(self, q_px: np.ndarray) -> np.ndarray:
        return np.interp(q_px, self.s_px, self.u)


def prepare(P: np.ndarray, grounding: Grounding | None, si: int, step_px: float, sigma_px: float,
            close_gap_frac: float, loop_area_frac: float) -> tuple[Stroke, bool]:
    """A stroke in its resolution-relative form, and whether it is closed."""
    s_raw = arclength(P)
    L_raw = float(s_raw[-1])
    closed = False
    sigma = sigma_px
    if L_raw <= 1e-9:  # a dot: one sample twice, length 0
        S, u = np.vstack([P[:1], P[:1]]), np.zeros(2)
        s = arclength(S)
    else:
        Z = P[:, 0] + 1j * P[:, 1]  # complex points: both coordinates in one pass of each step
        z, s, u, noise = _smooth_passes(Z, s_raw, step_px, sigma)
        if NOISE_SIGMAS * noise > sigma:
            # A noisy pen (jitter comparable to the point spacing): smooth at its own scale,
            # so that what is measured afterwards is the drawing, not the noise.
            sigma = NOISE_SIGMAS * noise
            z, s, u, _ = _smooth_passes(Z, s_raw, max(step_px, sigma / 3), sigma)
        S = _points(z)
        span = loop_span(S, s, close_gap_frac, loop_area_frac)
        closed = span is not None
        if span is not None:  # a loop has no ends: one more pass, around the seam
            a, b = span
            _, z, s, u = _resample_smooth(z[a:b + 1], s[a:b + 1] - s[a], u[a:b + 1], step_px, sigma,
                                          closed=True)
            S = _points(z)
    s_px = s  # the arc length of S, from the pass that made it
    if grounding is not None:
        G = grounding.pixel_to_plane(S, field_name=f"sketch.strokes[{si}]")
        s_w = arclength(G)
    else:
        G, s_w = None, s_px
    return Stroke(P, s_raw, S, u, s_px, s_w, G, sigma), closed


def _points(z: np.ndarray) -> np.ndarray:
    """Complex points as an (N, 2) array of x, y (a view: no copy)."""
    return np.ascontiguousarray(z).view(np.float64).reshape(-1, 2)


MAX_SMOOTHING_PASSES = 4
NOISE_SIGMAS = 3.0  # smoothing sigma per sigma of measured pen noise


def _smooth_passes(Z: np.ndarray, s_raw: np.ndarray, step_px: float, sigma_px: float,
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Resample along the arc and smooth; again while that shortens the stroke by more than
    10 %: then the arc length was pen jitter (dense samples wandering about the line), which
    each pass removes, until what is left is the drawing. Also the pen noise: the median
    distance of the first resampled points from their smoothed copy (Rayleigh: 1.18 σ).
    Points are complex (x + iy)."""
    z, s, u = Z, s_raw, s_raw
    noise = 0.0
    for k in range(MAX_SMOOTHING_PASSES):
        L_before = float(s[-1])
        r, z, s, u = _resample_smooth(z, s, u, step_px, sigma_px)
        if k == 0 and len(r) == len(z):
            d = np.abs(r - z)
            d.partition(len(d) // 2)  # in place (a temporary): the same order statistic, no copy
            noise = float(d[len(d) // 2]) / 1.18  # the median
        if s[-1] > 0.9 * L_before:
            break
    return z, s, u, noise


def _resample_smooth(z: np.ndarray, s: np.ndarray, u: np.ndarray, step_px: float, sigma_px: float,
                     closed: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Complex points ``z`` resampled every ``step_px`` of their arc length ``s`` and
    smoothed (sigma in px): (resampled, smoothed, its arc length, the raw arc length ``u``
    of the input carried along to the new samples)."""
    L = float(s[-1])
    if L <= 1e-9:  # smoothed away (a there-and-back scribble): nothing left to resample
        return z, z, s, u
    m = max(2, math.ceil(L / step_px) + 1)
    q = np.arange(m, dtype=float) * (L / (m - 1))  # np.linspace(0, L, m), without its overhead
    q[-1] = L
    r = np.interp(q, s, z)
    if closed and abs(r[-1] - r[0]) <= 1e-9:
        r = r[:-1]
        q = q[:-1]
    out = smooth_z(r, sigma_px / (L / (m - 1)), closed=closed)
    return r, out, _arclength_z(out), np.interp(q, s, u)


def _arclength_z(z: np.ndarray) -> np.ndarray:
    """:func:`arclength` of complex points (the same hypot of the same differences)."""
    s = np.zeros(len(z))
    if len(z) > 1:
        d = z[1:] - z[:-1]
        np.hypot(d.real, d.imag).cumsum(out=s[1:])
    return s


def join_pieces(pieces: Sequence[np.ndarray], reach: float) -> np.ndarray:
    """The outline of a loop drawn in pieces (in order, each the right way round): where
    one piece meets the next, both are cut at their nearest points within ``reach`` of arc
    length of the ends (at most half of either piece). Pieces that stop short of each other
    are joined end to end; pieces that run on across each other (sides drawn past the
    corner) meet at the crossing, so no spur at a corner reads as corners of its own. The
    seam (last piece to first) is :func:`loop_span`'s."""
    cut = [[0, len(p)] for p in pieces]
    s = [arclength(p) for p in pieces]
    for k in range(len(pieces) - 1):
        A, B = pieces[k], pieces[k + 1]
        ra = min(reach, float(s[k][-1]) / 2)
        rb = min(reach, float(s[k + 1][-1]) / 2)
        na = max(cut[k][0], int(np.searchsorted(s[k], s[k][-1] - ra, side="left")))
        nb = max(1, int(np.searchsorted(s[k + 1], rb, side="right")))
        pair = nearest_pair(A[na:], B[:nb])
        if pair is None:
            continue
        cut[k][1] = na + pair[0] + 1
        cut[k + 1][0] = pair[1]
    return np.vstack([p[a:b] for p, (a, b) in zip(pieces, cut, strict=True)])


@dataclass(frozen=True)
class WorkStroke:
    """A stroke as segmentation sees it: one drawn stroke, or a loop joined from several.

    Attributes:
        members: The input strokes it is made of, in order along it, with whether each
            was taken backwards.
        points: Their points, joined (N, 2).
        t_ms: Their timestamps, joined, when the sketch has them.
    """

    members: tuple[tuple[int, bool], ...]
    points: np.ndarray
    t_ms: np.ndarray | None
    form: object | None = None  # what ``closes`` returned for a joined loop (reused, not redone)

    @property
    def stroke(self) -> int:
        return self.members[0][0]


LOOKAHEAD_STROKES = 8  # a loop's pieces are drawn one after another, not across the sketch


def assemble_loops(strokes: Sequence[np.ndarray], t_ms: Sequence[np.ndarray] | None, *, alone: Sequence[bool],
                   join_frac: float,
                   closes: Callable[[np.ndarray, list[tuple[int, bool]]], object | None]) -> list[WorkStroke]:
    """Join strokes whose ends meet into closed loops; leave every other stroke alone.

    From each stroke not yet used (and not closed by itself), a chain grows at its tail by
    the nearest end of a later stroke (among the next :data:`LOOKAHEAD_STROKES`) within
    ``join_frac`` of the chain's size (bounding-box diagonal); a stroke whose end meets
    the tail is taken backwards. When the tail comes back to the head and ``closes`` says
    the joined polyline is a loop, the chain is one stroke; otherwise nothing is joined.

    Args:
        strokes: The input strokes (px).
        t_ms: Their timestamps, if any.
        alone: Which strokes are closed by themselves (never joined).
        join_frac: How near two ends must be, as a fraction of the chain's size.
        closes: Whether a joined polyline (and the chain it joins) is a loop, by the
            segmenter's own closure test: None if not, else anything worth keeping (the
            segmenter's prepared form).

    Returns:
        The work strokes in drawing order (a loop at the place of its first stroke).
    """
    n = len(strokes)
    used = [False] * n
    # per stroke, once: bounding box (lo, hi) and ends (first, last)
    if all(len(p) for p in strokes):  # every box at once: one pass over all the points
        at = np.cumsum([0, *(len(p) for p in strokes[:-1])])
        pts = np.concatenate(strokes)
        box = np.stack((np.minimum.reduceat(pts, at), np.maximum.reduceat(pts, at)), axis=1)
    else:
        box = np.array([bounds(p) for p in strokes]).reshape(n, 2, 2)
    ends = np.array([[p[0], p[-1]] for p in strokes]).reshape(n, 2, 2)
    out: list[WorkStroke] = []
    # which strokes have any end near another's (within join_frac of the two together): only
    # those can start a loop; one vectorised pass instead of growing chains from every stroke
    near = np.zeros(n, bool)
    d = np.zeros((n, n, 2, 2))  # d[i, j, a, b]: from end a of stroke i to end b of stroke j
    if n > 1:
        d = np.hypot(*(ends[:, None, :, None, :] - ends[None, :, None, :, :]).transpose(4, 0, 1, 2, 3))
        size = np.hypot(*(np.maximum(box[:, None, 1], box[None, :, 1])
                          - np.minimum(box[:, None, 0], box[None, :, 0])).transpose(2, 0, 1))
        close = d.min(axis=(2, 3)) <= join_frac * size
        np.fill_diagonal(close, False)
        near = close.any(axis=1)
    for i in range(n):
        if used[i]:
            continue
        used[i] = True
        chain = [(i, False)]
        form = None
        if near[i] and not alone[i] and len(strokes[i]) >= 2:
            grown = _grow(strokes, i, used, alone, join_frac, closes, box, ends, d)
            if grown is not None:
                chain, form = grown
        for j, _ in chain:
            used[j] = True
        if len(chain) == 1:  # a stroke by itself: its own points (a copy, as a loop's joined are)
            pts, ts = np.array(strokes[i], float), None if t_ms is None else np.array(t_ms[i])
        else:
            pts = np.vstack([strokes[j][::-1] if rev else strokes[j] for j, rev in chain])
            ts = None if t_ms is None else np.concatenate(
                [np.asarray(t_ms[j])[::-1] if rev else np.asarray(t_ms[j]) for j, rev in chain])
        out.append(WorkStroke(tuple(chain), np.asarray(pts, float), ts, form))
    return out


def _grow(strokes: Sequence[np.ndarray], i: int, used: list[bool], alone: Sequence[bool], join_frac: float,
          closes: Callable[[np.ndarray, list[tuple[int, bool]]], object | None], box: np.ndarray,
          ends: np.ndarray, dist: np.ndarray) -> tuple[list[tuple[int, bool]], object] | None:
    """The loop that grows from stroke ``i``, with what ``closes`` made of it, or None.

    The chain's own head competes with the free pieces' ends: it closes when the head is
    the nearest end to its tail, not merely near enough (a star drawn in five strokes whose
    fourth piece already ends within reach of the first must not close over the fifth). A
    chain that then fails to close falls back to the latest place where it could have.
    """
    tail = (i, 1)  # (stroke, which end): its distances to every end are dist[tail]
    lo, hi = box[i, 0], box[i, 1]
    chain = [(i, False)]
    free = [j for j in range(i + 1, min(len(strokes), i + 1 + LOOKAHEAD_STROKES))
            if not used[j] and not alone[j] and len(strokes[j]) >= 2]
    could_close: list[list[tuple[int, bool]]] = []  # chains whose tail came back to the head

    def joined(ch: list[tuple[int, bool]]) -> np.ndarray:
        return np.asarray(np.vstack([strokes[k][::-1] if r else strokes[k] for k, r in ch]), float)

    while True:
        best: tuple[float, int, bool] | None = None
        if free:  # every free end at once: its distance to the tail, and the reach
            f = np.array(free)
            ext = np.maximum(hi, box[f, 1]) - np.minimum(lo, box[f, 0])
            reach = (join_frac * np.hypot(ext[:, 0], ext[:, 1])).tolist()
            # the nearest end within reach, the first of equals (argmin's), on a few floats
            for m, ends_m in enumerate(dist[tail[0], f, tail[1]].tolist()):  # to its first, last point
                for e, dm in enumerate(ends_m):
                    if dm <= reach[m] and (best is None or dm < best[0]):
                        best = (dm, free[m], bool(e))  # a piece whose last point meets the tail: backwards
        if len(chain) > 1:
            d_head = float(dist[tail[0], i, tail[1], 0])
            if d_head <= join_frac * float(np.hypot(*(hi - lo))):
                if best is None or d_head <= best[0]:
                    form = closes(joined(chain), chain)
                    if form is not None:
                        return chain, form
                    break
                could_close.append(list(chain))
        if best is None:
            break
        _, j, rev = best
        chain.append((j, rev))
        free.remove(j)
        lo, hi = np.minimum(lo, box[j, 0]), np.maximum(hi, box[j, 1])
        tail = (j, 0 if rev else 1)
    for ch in reversed(could_close):
        form = closes(joined(ch), ch)
        if form is not None:
            return ch, form
    return None
