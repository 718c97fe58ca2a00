"""Segmentation: strokes → ordered atomic segments (the algorithm; the types it produces are
in :mod:`anyuser.sketch`, which re-exports :func:`segment_sketch`).

Per stroke: the resolution-relative form (:mod:`anyuser.sketch.pen`), turning angles and corners
(:mod:`anyuser.polyline`; every stroke's at once: :mod:`anyuser.sketch.turning`), loops drawn in
pieces joined, arrowheads taken off (:mod:`anyuser.sketch.arrowhead`), then cuts at corners and
by L_max, and one segment per interval, everything per cut computed at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from anyuser.grounding.base import Grounding, renamed_camera
from anyuser.polyline import (
    arc_intervals,
    arclength,
    area_px,
    bounds,
    corner_indices,
    merge_short_intervals,
    turning_angles,
    wrap_deg,
)
from anyuser.sketch import heads as heads_mod
from anyuser.sketch import pen
from anyuser.sketch.arrowhead import Arrowhead
from anyuser.sketch.turning import corners_at_once, vertex_turnings
from anyuser.sketch.types import (
    KeepOut,
    Keypoint,
    Segment,
    Segmentation,
    SegmentationConfig,
    Sketch,
    length_category,
)

_new = object.__new__  # a Segment built field by field (_path_segments)
_DEFAULTS = SegmentationConfig()  # frozen: one for every call that gives none


@dataclass(frozen=True)
class _StrokeCtx:
    """What the segment builders of one work stroke share."""

    si: int
    members: tuple[int, ...]
    P: np.ndarray
    T: np.ndarray | None
    st: pen.Stroke
    grounding: Grounding | None
    first_index: int


def _keypoints(poly: np.ndarray, corners_xy: np.ndarray) -> tuple[Keypoint, ...]:
    """Start, corners and end of a polyline, with positions normalised as ``normalized`` is."""
    lo, hi = bounds(poly)
    half = float(max(hi[0] - lo[0], hi[1] - lo[1])) / 2
    sc = 1.0 / half if half > 0 else 0.0
    # every keypoint at once: the same differences, products and clipping as one at a time
    xy = np.concatenate((poly[:1], corners_xy, poly[-1:]))
    at, norm = xy.tolist(), np.minimum(np.maximum((xy - (lo + hi) / 2) * sc, -1.0), 1.0).tolist()
    last = len(at) - 1
    return tuple(Keypoint("start" if k == 0 else "end" if k == last else "corner", (x, y), (nx, ny))
                 for k, ((x, y), (nx, ny)) in enumerate(zip(at, norm, strict=True)))


def _area_segment(c: _StrokeCtx, corners_px: np.ndarray, area_min_px2: float, turns: np.ndarray) -> Segment:
    # An area keeps the outline as drawn (smoothing would round off the region to clean);
    # its corners and closure were measured on the smoothed form.
    P, st = c.P, c.st
    poly = _closed_outline(P)
    ground = None if c.grounding is None else \
        c.grounding.pixel_to_plane(poly, field_name=f"sketch.strokes[{c.si}]")
    length_px = float(arclength(poly)[-1])
    # the work frame is the image with y up: its chord is (dx, -dy)
    d = (ground[-1] - ground[0]) if ground is not None else (poly[-1] - poly[0]) * (1.0, -1.0)
    heading = float(np.degrees(np.arctan2(d[1], d[0]))) if len(poly) > 1 else 0.0
    kps = _keypoints(poly, st.at_px(corners_px) if len(corners_px) else np.zeros((0, 2)))
    is_area = area_px(poly) >= area_min_px2
    turning = float(turns.sum())  # turns: the turning at each vertex of S
    return Segment(
        index=c.first_index, stroke=c.si, start=0, stop=len(P), points=P, polyline=poly, ground=ground,
        length_px=length_px, length_m=None if ground is None else float(arclength(ground)[-1]),
        heading_deg=heading, heading_in_deg=heading, dpsi_deg=0.0,
        mean_curvature=turning / float(st.s_px[-1]) if st.s_px[-1] > 0 else 0.0, corners=len(corners_px),
        cut="stroke_end", is_closed=True, is_area=is_area, is_path=not is_area, keypoints=kps, t_ms=c.T,
        strokes=c.members)


@dataclass
class _Cuts:
    """Where an open stroke is cut, and what of it is measured stroke by stroke (on its own
    arrays; the camera): :func:`_path_segments` does the rest for all strokes at once."""

    c: _StrokeCtx
    intervals: list[tuple[float, float, str]]
    head: Arrowhead | None
    cuts_w: np.ndarray  # work-frame arc length of every cut
    cuts_px: np.ndarray  # the same on S
    cut_z: np.ndarray  # the cuts as drawn (complex px)
    cut_wxy: np.ndarray  # ... in the work frame
    owner: np.ndarray  # the first input point each segment owns (and one past the last)
    lo: np.ndarray  # samples of S strictly inside each (cut_k, cut_k+1): [lo, hi)
    hi: np.ndarray
    turning: np.ndarray  # the turning of S within each interval (rad)


def _cuts(c: _StrokeCtx, intervals: list[tuple[float, float, str]], head: Arrowhead | None,
          turns: np.ndarray) -> _Cuts:
    """``turns``: the turning at each vertex of the form (:func:`vertex_turnings`)."""
    P, st, grounding = c.P, c.st, c.grounding
    cuts_w = np.array([intervals[0][0], *(b for _, b, _ in intervals)])
    cuts_px = st.px_of_w(cuts_w)
    cuts_raw = st.raw_of_px(cuts_px)
    # Cuts sit on the stroke as drawn (a corner's vertex, not the inside of its rounded
    # copy), so chords and headings are the drawn ones.
    z = np.interp(cuts_raw, st.s_raw, P[:, 0] + 1j * P[:, 1])
    cut_wxy = (grounding.pixel_to_plane(np.column_stack((z.real, z.imag)),
                                        field_name=f"sketch.strokes[{c.si}]")
               if grounding is not None else np.column_stack((z.real, -z.imag)))
    owner = st.s_raw.searchsorted(cuts_raw, "left")
    owner[0], owner[-1] = 0, len(P)
    lo = st.s_px.searchsorted(cuts_px[:-1] + 1e-9, side="right")
    hi = np.maximum(st.s_px.searchsorted(cuts_px[1:] - 1e-9, side="left"), lo)
    turn_cum = np.concatenate([[0.0], turns.cumsum()])
    return _Cuts(c, intervals, head, cuts_w, cuts_px, z, cut_wxy, owner, lo, hi, turn_cum[hi] - turn_cum[lo])


def _path_segments(strokes: list[_Cuts]) -> list[list[Segment]]:
    """The segments of the open strokes, everything per cut computed at once for all of them
    (a typical sketch cuts a few strokes into a few segments each: numpy's overhead per call,
    not its arithmetic, is what a stroke at a time would cost)."""
    ncut = np.array([len(k.cuts_w) for k in strokes])
    c0 = np.concatenate(([0], np.cumsum(ncut)))  # each stroke's first cut
    begins = np.ones(int(c0[-1]), bool)
    begins[c0[1:] - 1] = False  # every cut but a stroke's last begins a segment; the next ends it
    seg = np.flatnonzero(begins)
    cz = np.concatenate([k.cut_z for k in strokes])
    cut_xy = np.column_stack((cz.real, cz.imag))
    wxy = np.concatenate([k.cut_wxy for k in strokes])
    cpx, cw = np.concatenate([k.cuts_px for k in strokes]), np.concatenate([k.cuts_w for k in strokes])
    chord = wxy[seg + 1] - wxy[seg]
    chord_len = np.hypot(chord[:, 0], chord[:, 1])
    headings = np.degrees(np.arctan2(chord[:, 1], chord[:, 0]))
    lengths_px = cpx[seg + 1] - cpx[seg]
    turning = np.concatenate([k.turning for k in strokes])
    curvature = np.divide(turning, lengths_px, out=np.zeros(len(lengths_px)), where=lengths_px > 0)
    lengths_w = cw[seg + 1] - cw[seg]
    # Every segment's polyline (its start cut, the samples inside, its end cut) gathered at
    # once from all samples followed by all cuts: one copy, then a slice per segment.
    m = np.array([len(k.c.st.S) for k in strokes])
    s0 = np.concatenate(([0], np.cumsum(m)))  # each stroke's first sample
    lo = np.concatenate([k.lo + s0[i] for i, k in enumerate(strokes)])
    inner = np.concatenate([k.hi - k.lo for k in strokes])
    ends = np.cumsum(inner + 2)
    starts = ends - inner - 2
    idx = np.arange(int(ends[-1])) - np.repeat(starts, inner + 2) + np.repeat(lo - 1, inner + 2)
    idx[starts] = s0[-1] + seg
    idx[ends - 1] = s0[-1] + seg + 1
    polys = np.concatenate([*(k.c.st.S for k in strokes), cut_xy])[idx]
    metric = strokes[0].c.st.G is not None
    grounds = np.concatenate([*(k.c.st.G for k in strokes), wxy])[idx] if metric else None
    # bounding boxes of every segment at once (its polyline): normalisation
    box_lo, box_hi = np.minimum.reduceat(polys, starts), np.maximum.reduceat(polys, starts)
    center = (box_lo + box_hi) / 2
    size = box_hi - box_lo
    half = np.maximum(size[:, 0], size[:, 1]) / 2
    scale = np.divide(1.0, half, out=np.zeros(len(half)), where=half > 1e-9)[:, None]
    start_n, end_n = np.minimum(np.maximum((np.array((cut_xy[seg], cut_xy[seg + 1])) - center) * scale, -1.0),
                                1.0).tolist()
    xy = cut_xy.tolist()
    head, cl = headings.tolist(), chord_len.tolist()
    at, inn, own = starts.tolist(), inner.tolist(), [k.owner.tolist() for k in strokes]
    len_px, len_w, curv, sg = lengths_px.tolist(), lengths_w.tolist(), curvature.tolist(), seg.tolist()
    # headings: a degenerate chord keeps the previous segment's; the first of a stroke
    # arrives aligned with its own chord (the approach turns the robot onto it)
    h_in: list[float] = []
    g = 0
    for k in strokes:
        n = len(k.intervals)
        for j in range(g, g + n):
            if cl[j] <= 0:
                head[j] = head[j - 1] if j > g else 0.0
        h_in.extend((head[g], *head[g:g + n - 1]))
        g += n
    dpsi = wrap_deg(np.array(head) - np.array(h_in)).tolist()
    out: list[list[Segment]] = []
    g = 0  # segments so far, over all strokes
    for i, k in enumerate(strokes):
        c, n = k.c, len(k.intervals)
        P, T, si, members, first, mine = c.P, c.T, c.si, c.members, c.first_index, own[i]
        new = []
        for j, (_, _, reason) in enumerate(k.intervals):
            e = g + j
            a, b, i0, i1 = at[e], at[e] + inn[e] + 2, mine[j], mine[j + 1]
            # Every field set at once: what the frozen dataclass's __init__ does one
            # object.__setattr__ at a time (most of a typical sketch's segments' cost), the same
            # object (tests/unit/test_sketch_segment_fields.py holds the two alike).
            s = _new(Segment)
            s.__dict__.update(
                index=first + j, stroke=si, start=i0, stop=i1, points=P[i0:i1], polyline=polys[a:b],
                ground=None if grounds is None else grounds[a:b], length_px=len_px[e],
                length_m=len_w[e] if metric else None, heading_deg=head[e], heading_in_deg=h_in[e],
                dpsi_deg=dpsi[e], mean_curvature=curv[e], corners=int(reason == "corner"),
                cut=reason, is_closed=False, is_area=False, is_path=True,
                keypoints=(Keypoint("start", tuple(xy[sg[e]]), tuple(start_n[e])),
                           Keypoint("end", tuple(xy[sg[e] + 1]), tuple(end_n[e]))),
                t_ms=None if T is None else T[i0:i1], strokes=members,
                arrowhead=k.head if j == n - 1 else None, sweep_deg=None)
            new.append(s)
        out.append(new)
        g += n
    return out


def segment_sketch(sketch: Sketch, config: SegmentationConfig | None = None,
                   grounding: Grounding | None = None, *, camera: Grounding | None = None) -> Segmentation:
    """Segment a sketch into its ordered atomic segments.

    Each stroke is first brought to a resolution-relative form (resampled along its arc
    length every ``resample_frac`` of the image diagonal and smoothed with a Gaussian of
    ``smooth_frac``), so that a 240 Hz stylus, a 30 Hz finger and the same drawing at
    another size segment alike; corners, cuts, lengths and headings are measured on that
    form. The input points (and their timestamps) are partitioned among the segments.

    Args:
        sketch: The strokes.
        config: Segmentation parameters; paper defaults if omitted.
        grounding: How the image the sketch was drawn on maps to the work plane (its camera
            model, a plane homography). With it, lengths are metric and segments carry their
            ground polylines.
        camera: The old name of ``grounding`` (deprecated, removed in 0.3).

    Returns:
        The segmentation. Pure and deterministic.

    Raises:
        CameraError: A stroke point does not look at the work plane.
    """
    grounding = renamed_camera(grounding, camera, "segment_sketch")
    cfg = config or _DEFAULTS
    sc = _Scales.of(cfg, sketch.diagonal_px, metric=grounding is not None)
    sigma_px, gap_px, window, step_px = sc.sigma_px, sc.gap_px, sc.window_px, sc.step_px
    on, off = cfg.theta_turn_deg, cfg.theta_turn_deg - cfg.hysteresis_deg

    def prep(P: np.ndarray, si: int) -> tuple[pen.Stroke, bool]:
        return pen.prepare(P, grounding, si, step_px, sigma_px, cfg.close_gap_frac, cfg.loop_area_frac)

    raw = [np.asarray(s, dtype=float).reshape(-1, 2) for s in sketch.strokes]
    prepared = [prep(P, si) for si, P in enumerate(raw)]
    def loop(P: np.ndarray, chain: list[tuple[int, bool]]) -> pen.Stroke | None:
        # cheap first: the pieces' own smoothed forms, joined, must close; then the real thing
        joined = np.vstack([prepared[j][0].S[::-1] if rev else prepared[j][0].S for j, rev in chain])
        if not pen.is_closed(joined, cfg.close_gap_frac, cfg.loop_area_frac):
            return None
        pieces = [raw[j][::-1] if rev else raw[j] for j, rev in chain]
        lo, hi = bounds(P)
        outline = pen.join_pieces(pieces, cfg.join_frac * float(np.hypot(*(hi - lo))))
        st, closed = prep(outline, chain[0][0])
        return st if closed else None

    kinds = [sketch.kind(i) for i in range(len(raw))]
    # a stroke the user marked (an area, a keep-out) is whole by itself: never a loop's piece
    alone = [c or k != "path" for (_, c), k in zip(prepared, kinds, strict=True)]
    work = pen.assemble_loops(raw, sketch.t_ms, alone=alone, join_frac=cfg.join_frac, closes=loop)
    keepouts = _keepouts(raw, kinds, grounding)

    def corners_of(st: pen.Stroke, closed: bool) -> np.ndarray:
        """Corner positions (arc length on S)."""
        # a noisy pen was smoothed more: its gap and legs grow in proportion
        grow = st.sigma_px / sigma_px
        if st.s_px[-1] <= 0:
            return np.zeros(0)
        theta = turning_angles(st.S, st.s_px, st.s_px, window * grow, closed, gap=gap_px * grow)
        return st.s_px[corner_indices(theta, on, off, closed, cfg.prominence_deg)]

    def form_of(ws: pen.WorkStroke) -> tuple[pen.Stroke, bool]:
        if len(ws.members) > 1:
            return ws.form, True  # type: ignore[return-value]
        st, closed = prepared[ws.stroke]
        return st, closed or kinds[ws.stroke] == "area"  # the user said: the region inside it

    forms = [None if kinds[ws.stroke] == "keepout" else form_of(ws) for ws in work]
    corners_at = corners_at_once(forms, window, gap_px, sigma_px, (on, off, cfg.prominence_deg))

    # First every path's arrowhead, so that a head drawn before its shaft is known when its
    # strokes come up; then the segments, in drawing order.
    read = heads_mod.read_strokes(work, forms, kinds, corners_at, corners_of, prep,
                                  reach_px=gap_px + window, sigma_px=sigma_px)

    segments, total_corners, heads = _build(read, work, grounding, sc)
    return Segmentation(tuple(segments), total_corners, length_category(total_corners),
                        grounding is not None, sc.l_max_px, sketch.width, sketch.height, tuple(heads),
                        tuple(keepouts))


@dataclass(frozen=True)
class _Scales:
    """The lengths a segmentation measures with, relative to the image, with floors in pixels
    (a digitiser's own noise is about a pixel, however small the picture)."""

    sigma_px: float  # the pen's smoothing
    gap_px: float  # the legs a turning angle compares
    window_px: float  # the turning angle's window
    step_px: float  # the resampling step
    l_max_px: float | None  # the longest segment in pixels (no camera), else None
    l_max: float  # ... in the units lengths are measured in (metres with a camera)
    min_len: float | None  # segments shorter than this are merged (``merge_short_m``)
    area_min_px2: float  # a closed stroke smaller than this is not an area

    @classmethod
    def of(cls, cfg: SegmentationConfig, diag: float, *, metric: bool) -> _Scales:
        sigma_px = max(cfg.smooth_frac * diag, cfg.min_smooth_px)
        l_max_px = None if metric else cfg.kappa * diag
        min_len = None
        if cfg.merge_short_m:
            min_len = cfg.merge_short_m if l_max_px is None else cfg.merge_short_m / cfg.l_max_m * l_max_px
        return cls(sigma_px, max(cfg.gap_frac * diag, 2 * sigma_px),
                   max(cfg.window_frac * diag, cfg.min_window_px),
                   max(min(cfg.resample_frac * diag, sigma_px / 2), 0.25), l_max_px,
                   cfg.l_max_m if l_max_px is None else l_max_px, min_len, (0.02 * diag) ** 2)


def _build(read: dict[int, tuple], work: Sequence[pen.WorkStroke], grounding: Grounding | None,
           sc: _Scales) -> tuple[list[Segment], int, list[Arrowhead]]:
    """The segments of the strokes as read (their forms, corners and heads), in drawing order:
    (the segments, the corners counted, the arrowheads)."""
    order: list[Segment | _Cuts] = []  # an area's segment, or a path's cuts: its segments come later
    paths: list[_Cuts] = []
    heads: list[Arrowhead] = []
    n_segments = total_corners = 0
    order_wi = sorted(read)
    turns = vertex_turnings([read[wi][2].S for wi in order_wi])  # every form's at once
    for wi, turns_wi in zip(order_wi, turns, strict=True):
        P, T, st, closed, corners_px, head = read[wi]
        si, members = work[wi].stroke, tuple(j for j, _ in work[wi].members)
        ctx = _StrokeCtx(si, members, P, T, st, grounding, n_segments)
        if closed:
            area = _area_segment(ctx, corners_px, sc.area_min_px2, turns_wi)
            order.append(area)
            total_corners += area.corners
            n_segments += 1
        else:
            intervals = arc_intervals(st.w_of_px(corners_px).tolist(), float(st.s_w[-1]), sc.l_max)
            if sc.min_len is not None:
                intervals = merge_short_intervals(intervals, sc.min_len)
            # measured now, in drawing order (a camera may refuse)
            cuts = _cuts(ctx, intervals, head, turns_wi)
            if head is not None:
                cuts.head = head = replace(head, heading_deg=_heading_of(head, grounding, si))
                heads.append(head)
            order.append(cuts)
            paths.append(cuts)
            total_corners += sum(r == "corner" for _, _, r in intervals)
            n_segments += len(intervals)
    built = iter(_path_segments(paths) if paths else [])
    return [s for x in order for s in ([x] if isinstance(x, Segment) else next(built))], total_corners, heads


def _keepouts(raw: list[np.ndarray], kinds: Sequence[str], grounding: Grounding | None) -> list[KeepOut]:
    """The strokes the user marked as keep-outs, closed, on the plane with a grounding."""
    out = []
    for i in (i for i, k in enumerate(kinds) if k == "keepout"):
        outline = _closed_outline(raw[i])
        ground = None if grounding is None else \
            grounding.pixel_to_plane(outline, field_name=f"sketch.strokes[{i}]")
        out.append(KeepOut(i, outline, ground))
    return out


def _closed_outline(P: np.ndarray) -> np.ndarray:
    return P if len(P) and np.hypot(*(P[-1] - P[0])) <= 1e-9 else np.vstack([P, P[:1]])


def _heading_of(head: Arrowhead, grounding: Grounding | None, si: int) -> float:
    """The arrow's heading in the work frame (on the plane with a camera, else image y up)."""
    tip = np.array(head.tip)
    back = tip - 5.0 * np.array(head.direction)
    if grounding is not None:
        a, b = grounding.pixel_to_plane(np.vstack([back, tip]), field_name=f"sketch.strokes[{si}]")
        return math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))
    return math.degrees(math.atan2(-head.direction[1], head.direction[0]))
