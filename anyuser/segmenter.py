"""Segmentation: strokes → ordered atomic segments (the algorithm; the types it produces are
in :mod:`anyuser.sketch`, which re-exports :func:`segment_sketch`).

Per stroke: the resolution-relative form (:mod:`anyuser.pen`), turning angles and corners
(:mod:`anyuser.polyline`), loops drawn in pieces joined, arrowheads taken off
(:mod:`anyuser.arrowhead`), then cuts at corners and by L_max, and one segment per
interval, everything per cut computed at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from anyuser import arrowhead, pen
from anyuser.arrowhead import Arrowhead
from anyuser.homography import Grounding
from anyuser.polyline import (
    arclength,
    area_px,
    bounds,
    corner_indices,
    turning_angles,
    vertex_turning,
)
from anyuser.sketch import (
    KeepOut,
    Keypoint,
    KeypointType,
    Segment,
    Segmentation,
    SegmentationConfig,
    Sketch,
    length_category,
    wrap_deg,
)


def _split_intervals(cuts_w: list[float], total_w: float, l_max: float) -> list[tuple[float, float, str]]:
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


def _merge_short(iv: list[tuple[float, float, str]], min_len: float) -> list[tuple[float, float, str]]:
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


@dataclass(frozen=True)
class _StrokeCtx:
    """What the segment builders of one work stroke share."""

    si: int
    members: tuple[int, ...]
    P: np.ndarray
    T: np.ndarray | None
    st: pen.Stroke
    camera: Grounding | None
    first_index: int


def _keypoints(poly: np.ndarray, corners_xy: np.ndarray) -> tuple[Keypoint, ...]:
    """Start, corners and end of a polyline, with positions normalised as ``normalized`` is."""
    lo, hi = bounds(poly)
    cx, cy = (lo + hi) / 2
    half = float(max(hi[0] - lo[0], hi[1] - lo[1])) / 2
    sc = 1.0 / half if half > 0 else 0.0

    def kp(t: KeypointType, x: float, y: float) -> Keypoint:
        return Keypoint(t, (x, y), (min(1.0, max(-1.0, (x - cx) * sc)), min(1.0, max(-1.0, (y - cy) * sc))))

    kps = (kp("start", float(poly[0, 0]), float(poly[0, 1])),
           *(kp("corner", float(x), float(y)) for x, y in corners_xy),
           kp("end", float(poly[-1, 0]), float(poly[-1, 1])))
    return kps


def _area_segment(c: _StrokeCtx, corners_px: np.ndarray, area_min_px2: float) -> Segment:
    # An area keeps the outline as drawn (smoothing would round off the region to clean);
    # its corners and closure were measured on the smoothed form.
    P, st = c.P, c.st
    poly = _closed_outline(P)
    ground = None if c.camera is None else c.camera.pixel_to_plane(poly, field_name=f"sketch.strokes[{c.si}]")
    length_px = float(arclength(poly)[-1])
    # the work frame is the image with y up: its chord is (dx, -dy)
    d = (ground[-1] - ground[0]) if ground is not None else (poly[-1] - poly[0]) * (1.0, -1.0)
    heading = float(np.degrees(np.arctan2(d[1], d[0]))) if len(poly) > 1 else 0.0
    kps = _keypoints(poly, st.at_px(corners_px) if len(corners_px) else np.zeros((0, 2)))
    is_area = area_px(poly) >= area_min_px2
    turning = float(vertex_turning(st.S).sum())
    return Segment(
        index=c.first_index, stroke=c.si, start=0, stop=len(P), points=P, polyline=poly, ground=ground,
        length_px=length_px, length_m=None if ground is None else float(arclength(ground)[-1]),
        heading_deg=heading, heading_in_deg=heading, dpsi_deg=0.0,
        mean_curvature=turning / float(st.s_px[-1]) if st.s_px[-1] > 0 else 0.0, corners=len(corners_px),
        cut="stroke_end", is_closed=True, is_area=is_area, is_path=not is_area, keypoints=kps, t_ms=c.T,
        strokes=c.members)


def _path_segments(c: _StrokeCtx, intervals: list[tuple[float, float, str]]) -> list[Segment]:
    """The segments of an open stroke, everything per cut computed at once."""
    P, st, camera = c.P, c.st, c.camera
    cuts_w = np.array([intervals[0][0], *(b for _, b, _ in intervals)])
    cuts_px = st.px_of_w(cuts_w)
    cuts_raw = st.raw_of_px(cuts_px)
    # Cuts sit on the stroke as drawn (a corner's vertex, not the inside of its rounded
    # copy), so chords and headings are the drawn ones.
    z = np.interp(cuts_raw, st.s_raw, P[:, 0] + 1j * P[:, 1])
    cut_xy = np.column_stack((z.real, z.imag))
    cut_wxy = (camera.pixel_to_plane(cut_xy, field_name=f"sketch.strokes[{c.si}]") if camera is not None
               else np.column_stack([cut_xy[:, 0], -cut_xy[:, 1]]))
    owner = np.searchsorted(st.s_raw, cuts_raw, "left")
    owner[0], owner[-1] = 0, len(P)
    chord = cut_wxy[1:] - cut_wxy[:-1]
    chord_len = np.hypot(chord[:, 0], chord[:, 1])
    headings = np.degrees(np.arctan2(chord[:, 1], chord[:, 0]))
    # samples of S strictly inside each (cut_k, cut_k+1), and the turning at them
    lo = st.s_px.searchsorted(cuts_px[:-1] + 1e-9, side="right")
    hi = np.maximum(st.s_px.searchsorted(cuts_px[1:] - 1e-9, side="left"), lo)
    turn_cum = np.concatenate([[0.0], np.cumsum(vertex_turning(st.S))])
    lengths_px = cuts_px[1:] - cuts_px[:-1]
    curvature = np.divide(turn_cum[hi] - turn_cum[lo], lengths_px, out=np.zeros(len(lengths_px)),
                          where=lengths_px > 0)
    lengths_w = cuts_w[1:] - cuts_w[:-1]
    n, m = len(intervals), len(st.S)
    # Every segment's polyline (its start cut, the samples inside, its end cut) gathered at
    # once from the samples followed by the cuts: one copy, then a slice per segment.
    inner = hi - lo
    ends = np.cumsum(inner + 2)
    starts = ends - inner - 2
    idx = np.arange(int(ends[-1])) - np.repeat(starts, inner + 2) + np.repeat(lo - 1, inner + 2)
    idx[starts] = m + np.arange(n)
    idx[ends - 1] = m + 1 + np.arange(n)
    polys = np.concatenate((st.S, cut_xy))[idx]
    grounds = None if st.G is None else np.concatenate((st.G, cut_wxy))[idx]
    # bounding boxes of every segment at once (its polyline): normalisation
    box_lo, box_hi = np.minimum.reduceat(polys, starts), np.maximum.reduceat(polys, starts)
    center = (box_lo + box_hi) / 2
    size = box_hi - box_lo
    half = np.maximum(size[:, 0], size[:, 1]) / 2
    scale = np.divide(1.0, half, out=np.zeros(len(half)), where=half > 0)[:, None]
    norm = np.minimum(np.maximum((np.array((cut_xy[:-1], cut_xy[1:])) - center) * scale, -1.0), 1.0).tolist()
    start_n, end_n = norm
    xy = cut_xy.tolist()
    # headings: a degenerate chord keeps the previous segment's; the first of a stroke
    # arrives aligned with its own chord (the approach turns the robot onto it)
    head, cl = headings.tolist(), chord_len.tolist()
    for k in range(len(head)):
        if cl[k] <= 0:
            head[k] = head[k - 1] if k > 0 else 0.0
    head_in = [head[0], *head[:-1]]
    dpsi = [wrap_deg(h - hi_) for h, hi_ in zip(head, head_in, strict=True)]
    at, own = starts.tolist(), owner.tolist()
    len_px, len_w, curv = lengths_px.tolist(), lengths_w.tolist(), curvature.tolist()
    T, metric, si, members, first = c.T, st.G is not None, c.si, c.members, c.first_index
    out: list[Segment] = []
    for k, (_, _, reason) in enumerate(intervals):
        a, b = at[k], at[k] + inner[k] + 2
        i0, i1 = own[k], own[k + 1]
        out.append(Segment(
            index=first + k, stroke=si, start=i0, stop=i1, points=P[i0:i1], polyline=polys[a:b],
            ground=None if grounds is None else grounds[a:b], length_px=len_px[k],
            length_m=len_w[k] if metric else None, heading_deg=head[k], heading_in_deg=head_in[k],
            dpsi_deg=dpsi[k], mean_curvature=curv[k], corners=int(reason == "corner"), cut=reason,
            is_closed=False, is_area=False, is_path=True,
            keypoints=(Keypoint("start", tuple(xy[k]), tuple(start_n[k])),
                       Keypoint("end", tuple(xy[k + 1]), tuple(end_n[k]))),
            t_ms=None if T is None else T[i0:i1], strokes=members))
    return out


def segment_sketch(sketch: Sketch, config: SegmentationConfig | None = None,
                   camera: Grounding | None = None) -> Segmentation:
    """Segment a sketch into its ordered atomic segments.

    Each stroke is first brought to a resolution-relative form (resampled along its arc
    length every ``resample_frac`` of the image diagonal and smoothed with a Gaussian of
    ``smooth_frac``), so that a 240 Hz stylus, a 30 Hz finger and the same drawing at
    another size segment alike; corners, cuts, lengths and headings are measured on that
    form. The input points (and their timestamps) are partitioned among the segments.

    Args:
        sketch: The strokes.
        config: Segmentation parameters; paper defaults if omitted.
        camera: The camera model of the image the sketch was drawn on. With it,
            lengths are metric and segments carry their ground polylines.

    Returns:
        The segmentation. Pure and deterministic.

    Raises:
        CameraError: A stroke point does not look at the work plane.
    """
    cfg = config or SegmentationConfig()
    diag = sketch.diagonal_px
    # Scales relative to the image, with floors in pixels: a digitiser's own noise is about
    # a pixel, however small the picture.
    sigma_px = max(cfg.smooth_frac * diag, cfg.min_smooth_px)
    gap_px = max(cfg.gap_frac * diag, 2 * sigma_px)
    window = max(cfg.window_frac * diag, 4 * cfg.min_smooth_px)
    step_px = max(min(cfg.resample_frac * diag, sigma_px / 2), 0.25)
    l_max_px = None if camera is not None else cfg.kappa * diag
    l_max = cfg.l_max_m if l_max_px is None else l_max_px
    min_len = None
    if cfg.merge_short_m:
        min_len = cfg.merge_short_m if l_max_px is None else cfg.merge_short_m / cfg.l_max_m * l_max_px
    on, off = cfg.theta_turn_deg, cfg.theta_turn_deg - cfg.hysteresis_deg
    area_min_px2 = (0.02 * diag) ** 2
    segments: list[Segment] = []
    total_corners = 0

    def prep(P: np.ndarray, si: int) -> tuple[pen.Stroke, bool]:
        return pen.prepare(P, camera, si, step_px, sigma_px, cfg.close_gap_frac, cfg.loop_area_frac)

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
    keepouts = []
    for i in (i for i, k in enumerate(kinds) if k == "keepout"):
        outline = _closed_outline(raw[i])
        ground = None if camera is None else camera.pixel_to_plane(outline, field_name=f"sketch.strokes[{i}]")
        keepouts.append(KeepOut(i, outline, ground))

    def corners_of(st: pen.Stroke, closed: bool, pick: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Corner positions (arc length on S; with ``pick``) and the turning angle at every
        sample."""
        # a noisy pen was smoothed more: its gap and legs grow in proportion
        grow = st.sigma_px / sigma_px
        if st.s_px[-1] <= 0:
            return np.zeros(0), np.zeros(len(st.S))
        theta = turning_angles(st.S, st.s_px, st.s_px, window * grow, closed, gap=gap_px * grow)
        if not pick:
            return np.zeros(0), theta
        return st.s_px[corner_indices(theta, on, off, closed, cfg.prominence_deg)], theta

    def form_of(ws: pen.WorkStroke) -> tuple[pen.Stroke, bool]:
        if len(ws.members) > 1:
            return ws.form, True  # type: ignore[return-value]
        st, closed = prepared[ws.stroke]
        return st, closed or kinds[ws.stroke] == "area"  # the user said: the region inside it

    forms = [None if kinds[ws.stroke] == "keepout" else form_of(ws) for ws in work]
    # The corners of every open stroke in one pass: its turning is 0 within a window of
    # either end, so the strokes' runs of turning never meet when their angles are joined.
    batch = [wi for wi, f in enumerate(forms) if f is not None and not f[1] and len(f[0].S) >= 3
             and f[0].s_px[-1] > 1e-6]
    corners_at: dict[int, np.ndarray] = {}
    if batch:
        thetas = [corners_of(*forms[wi], pick=False)[1] for wi in batch]  # type: ignore[misc]
        start = np.cumsum([0, *(len(t) for t in thetas)])
        at = np.array(corner_indices(np.concatenate(thetas), on, off, False, cfg.prominence_deg), int)
        part = at.searchsorted(start)
        for k, wi in enumerate(batch):
            corners_at[wi] = forms[wi][0].s_px[at[part[k]:part[k + 1]] - start[k]]  # type: ignore[index]

    heads: list[Arrowhead] = []
    taken: set[int] = set()  # work strokes that are another path's arrowhead
    for wi, ws in enumerate(work):
        form = forms[wi]
        if wi in taken or form is None:
            continue
        si = ws.stroke
        P, T = ws.points, ws.t_ms
        st, closed = form
        members = tuple(j for j, _ in ws.members)
        corners_px = corners_at[wi] if wi in corners_at else corners_of(st, closed)[0]
        head = None
        if not closed and len(P) > 2:
            reach = (gap_px + window) * st.sigma_px / sigma_px
            corners_l = corners_px.tolist()
            hook = arrowhead.hook_in_stroke(P, st.s_raw, st.S, st.s_px, st.u, diag, corners_l, reach)
            if hook is not None:  # the path ends at the tip; the barbs after it are the arrowhead
                k, d, barbs = hook
                cut = k + 1  # the path keeps the tip; the arrowhead owns what follows
                head = Arrowhead((float(P[k, 0]), float(P[k, 1])), (float(d[0]), float(d[1])), barbs, "hook",
                                 (si,), start=cut)
                P, T = P[:cut], None if T is None else T[:cut]
                st, closed = prep(P, si)
                corners_px, _ = corners_of(st, closed)
            else:
                # barbs are open path strokes drawn right after this one (never a keep-out or an area)
                nxt = [j for j in (wi + 1, wi + 2) if j < len(work) and len(work[j].members) == 1
                       and not alone[work[j].stroke]]
                shaft = arrowhead.shaft_direction(st.S, st.s_px, float(st.s_px[-1]), diag, corners_l)
                found = None if shaft is None else arrowhead.barb_strokes(
                    P[-1], shaft, float(st.s_px[-1]), [work[j].points for j in nxt], diag)
                if found is not None and shaft is not None:
                    n, barbs = found
                    taken.update(nxt[:n])
                    head = Arrowhead((float(P[-1, 0]), float(P[-1, 1])), (float(shaft[0]), float(shaft[1])),
                                     barbs, "stroke" if n == 1 else "strokes",
                                     tuple(work[j].stroke for j in nxt[:n]))
        ctx = _StrokeCtx(si, members, P, T, st, camera, len(segments))
        if closed:
            new = [_area_segment(ctx, corners_px, area_min_px2)]
        else:
            intervals = _split_intervals([float(x) for x in st.w_of_px(corners_px)],
                                         float(st.s_w[-1]), l_max)
            if min_len is not None:
                intervals = _merge_short(intervals, min_len)
            new = _path_segments(ctx, intervals)
        if head is not None:
            head = replace(head, heading_deg=_heading_of(head, camera, si))
            new[-1] = replace(new[-1], arrowhead=head)
            heads.append(head)
        total_corners += sum(x.corners for x in new)
        segments.extend(new)
    return Segmentation(tuple(segments), total_corners, length_category(total_corners),
                        camera is not None, l_max_px, sketch.width, sketch.height, tuple(heads),
                        tuple(keepouts))


def _closed_outline(P: np.ndarray) -> np.ndarray:
    return P if len(P) and np.hypot(*(P[-1] - P[0])) <= 1e-9 else np.vstack([P, P[:1]])


def _heading_of(head: Arrowhead, camera: Grounding | None, si: int) -> float:
    """The arrow's heading in the work frame (on the plane with a camera, else image y up)."""
    tip = np.array(head.tip)
    back = tip - 5.0 * np.array(head.direction)
    if camera is not None:
        a, b = camera.pixel_to_plane(np.vstack([back, tip]), field_name=f"sketch.strokes[{si}]")
        return math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))
    return math.degrees(math.atan2(-head.direction[1], head.direction[0]))
