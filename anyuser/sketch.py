"""Strokes → ordered atomic segments, deterministically (DESIGN §5).

A boundary is cut where the turning angle measured over a short arc-length window
exceeds ``theta_turn_deg`` (with hysteresis, so a noisy bend near the threshold gives
one cut, not a chatter of cuts), and wherever a segment would be longer than
``l_max_m`` (metric through the camera model, or the pixel proxy κ·√(H²+W²)).
Closed strokes are kept whole as one area segment; their corners become keypoints.

Segments partition the input: every point of every stroke belongs to exactly one
segment, in drawing order. Cuts fall at arc lengths along the stroke (interpolated
between input points), so a segment's geometry (its ``polyline``) runs from cut to cut
without gaps even when the input points are sparse.

Angles are in the work frame: the ground plane when a camera is given, otherwise the
image with y flipped up, so that a positive ``dpsi_deg`` is a left (counter-clockwise)
turn in both.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from anyuser import arrowhead, pen
from anyuser.arrowhead import Arrowhead
from anyuser.camera import CameraModel
from anyuser.polyline import (
    arclength,
    area_px,
    corner_indices,
    normalize,
    turning_angles,
    vertex_turning,
)

SKETCH_SCHEMA = "anyuser.sketch/1"
LengthCategory = Literal["short", "medium", "long"]
KeypointType = Literal["start", "end", "corner"]


@dataclass(frozen=True)
class Sketch:
    """Strokes drawn on an image, in pixels (x right, y down), in drawing order.

    Attributes:
        width: Image width in px.
        height: Image height in px.
        strokes: One (N, 2) float array per stroke.
        t_ms: Optional per-point timestamps, one array per stroke.
    """

    width: int
    height: int
    strokes: tuple[np.ndarray, ...]
    t_ms: tuple[np.ndarray, ...] | None = None

    @classmethod
    def from_points(cls, width: int, height: int, strokes: Sequence[Sequence[Sequence[float]]],
                    t_ms: Sequence[Sequence[float]] | None = None) -> Sketch:
        """Build from nested lists (no validation: use :func:`anyuser.wire.parse_sketch`)."""
        arrs = tuple(np.asarray(s, dtype=float).reshape(-1, 2) for s in strokes)
        ts = None if t_ms is None else tuple(np.asarray(t, dtype=float) for t in t_ms)
        return cls(int(width), int(height), arrs, ts)

    @property
    def diagonal_px(self) -> float:
        return math.hypot(self.width, self.height)

    @property
    def n_points(self) -> int:
        return sum(len(s) for s in self.strokes)

    def to_dict(self) -> dict[str, Any]:
        """The ``anyuser.sketch/1`` JSON object."""
        d: dict[str, Any] = {"schema": SKETCH_SCHEMA, "width": self.width, "height": self.height,
                             "strokes": [s.tolist() for s in self.strokes]}
        if self.t_ms is not None:
            d["t_ms"] = [t.tolist() for t in self.t_ms]
        return d


@dataclass(frozen=True)
class SegmentationConfig:
    """Parameters of segmentation (defaults from the paper).

    Attributes:
        theta_turn_deg: Turning angle that opens a corner.
        hysteresis_deg: A corner closes once the angle falls below theta_turn - hysteresis.
        window_frac: Turning-angle window (arc length each side) as a fraction of the
            image diagonal.
        resample_frac: Strokes are resampled along their arc length at this fraction of
            the image diagonal before anything is measured...
        smooth_frac: ...and smoothed with a Gaussian of this standard deviation (same
            unit), so sampling rate and pen jitter do not change the geometry.
        gap_frac: The turning angle at a point compares the legs that start this far
            from it (two smoothing sigmas: beyond the rounding, so a drawn 31° bend
            measures 31°).
        min_smooth_px: Floor of the smoothing sigma in pixels (the gap is at least two of
            them, the window four): on a small picture one pixel of digitiser noise is a
            large angle.
        l_max_m: Longest segment on the ground, metres (metric mode).
        kappa: Pixel proxy: L_max_px = kappa * sqrt(H² + W²) (no camera).
        prominence_deg: Within one hysteresis run, peaks of turning separated by a valley
            this much below both are separate corners (two corners of a short side), while
            an angle hovering about theta_turn stays one corner (θ_turn / 2).
        join_frac: Strokes whose ends are this near (a fraction of their joined size) and
            that together close a loop are one closed stroke.
        merge_short_m: If set, merge segments shorter than this on the ground (0.20 in the
            paper) into a neighbour of the same stroke.
        close_gap_frac: A stroke is closed when its end is within this fraction of its
            length from its start...
        loop_area_frac: ...and it encloses at least this fraction of length² (a loop,
            not a line drawn there and back).
    """

    theta_turn_deg: float = 30.0
    hysteresis_deg: float = 5.0
    window_frac: float = 0.02
    resample_frac: float = 0.0025
    smooth_frac: float = 0.0075
    gap_frac: float = 0.015
    min_smooth_px: float = 2.0
    join_frac: float = 0.15
    prominence_deg: float = 15.0
    l_max_m: float = 0.5
    kappa: float = 0.08
    merge_short_m: float | None = None
    close_gap_frac: float = 0.15
    loop_area_frac: float = 0.01


@dataclass(frozen=True)
class Keypoint:
    """A keypoint of a segment: pixel position and segment-normalised position."""

    type: KeypointType
    xy: tuple[float, float]
    xy_norm: tuple[float, float]


@dataclass(frozen=True)
class Segment:
    """One atomic segment.

    Attributes:
        index: Position in the sketch's segment sequence.
        stroke: Index of the stroke it comes from.
        start: First owned input point index within the stroke.
        stop: One past the last owned input point index.
        points: The owned input points, ``stroke[start:stop]`` (px). Every input point is
            owned by exactly one segment.
        polyline: Drawn geometry in px, in the stroke's resolution-relative form (resampled
            and smoothed): from the cut where the segment begins to the cut where it ends.
        ground: ``polyline`` on the work plane in metres, when a camera was given.
        length_px: Polyline length in px.
        length_m: Ground length in metres, or None without a camera.
        heading_deg: Chord heading in the work frame.
        heading_in_deg: Heading the robot arrives with: the previous segment's chord, or
            this segment's own chord for the first segment of a stroke (the approach
            aligns the robot with it).
        dpsi_deg: Signed heading change, wrap(heading - heading_in); 0 for areas.
        mean_curvature: Mean absolute turning per unit length of the polyline, rad/px.
        corners: Turning-angle corners this segment holds: the cut at its end, or the
            corners of an area.
        cut: Why the segment ends: ``corner``, ``l_max`` or ``stroke_end``.
        is_closed: The stroke closes on itself and encloses a region.
        is_area: Closed and large enough to cover.
        is_path: Not an area: a path to follow.
        keypoints: Start, corners, end.
        t_ms: Timestamps of the owned input points, when the sketch has them.
        strokes: The input strokes the segment is drawn from: its own, or every piece of
            a loop drawn in several strokes (``stroke`` is the first; the points follow
            the loop, a piece drawn the other way round reversed).
        arrowhead: The arrowhead that ends this path, on its last segment (its barbs are
            not segments: an arrowhead is a direction mark, not a place to go).
    """

    index: int
    stroke: int
    start: int
    stop: int
    points: np.ndarray
    polyline: np.ndarray
    ground: np.ndarray | None
    length_px: float
    length_m: float | None
    heading_deg: float
    heading_in_deg: float
    dpsi_deg: float
    mean_curvature: float
    corners: int
    cut: str
    is_closed: bool
    is_area: bool
    is_path: bool
    keypoints: tuple[Keypoint, ...]
    t_ms: np.ndarray | None = None
    strokes: tuple[int, ...] = ()
    arrowhead: Arrowhead | None = None

    @functools.cached_property
    def normalized(self) -> np.ndarray:
        """``polyline`` scaled into [-1, 1]² about its bounding-box centre (aspect kept)."""
        return normalize(self.polyline)[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON form (DESIGN §6)."""
        return {
            "index": self.index, "stroke": self.stroke, "strokes": list(self.strokes or (self.stroke,)),
            "point_range": [self.start, self.stop],
            "points": self.points.tolist(), "length_px": round(self.length_px, 3),
            "length_m": None if self.length_m is None else round(self.length_m, 4),
            "heading_deg": round(self.heading_deg, 3), "dpsi_deg": round(self.dpsi_deg, 3),
            "mean_curvature": round(self.mean_curvature, 6), "corners": self.corners,
            "cut": self.cut, "is_closed": self.is_closed, "is_area": self.is_area,
            "is_path": self.is_path,
            "keypoints": [{"type": k.type, "xy": [round(k.xy[0], 2), round(k.xy[1], 2)]}
                          for k in self.keypoints],
            **({"arrowhead": self.arrowhead.to_dict()} if self.arrowhead is not None else {}),
        }


@dataclass(frozen=True)
class Segmentation:
    """The ordered segments of one sketch, plus sketch-level facts.

    Attributes:
        segments: All segments, strokes concatenated in drawing order.
        corners: Turning-angle corners of the whole sketch (never L_max cuts).
        length_category: ``short`` (≤ 2 corners), ``medium`` (3–5) or ``long`` (≥ 6).
        metric: Whether lengths are metric (a camera was given).
        l_max_px: The pixel proxy of L_max used (None in metric mode).
        arrowheads: The arrowheads that end paths (each also on its path's last segment).
    """

    segments: tuple[Segment, ...]
    corners: int
    length_category: LengthCategory
    metric: bool
    l_max_px: float | None
    width: int
    height: int
    arrowheads: tuple[Arrowhead, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"corners": self.corners, "length_category": self.length_category,
                "metric": self.metric, "width": self.width, "height": self.height,
                "segments": [s.to_dict() for s in self.segments]}


def length_category(corners: int) -> LengthCategory:
    """Task length category by number of corners: Short ≤ 2, Medium 3–5, Long ≥ 6."""
    return "short" if corners <= 2 else "medium" if corners <= 5 else "long"


def wrap_deg(a: float) -> float:
    """Wrap an angle to (-180, 180]."""
    a = math.fmod(a + 180.0, 360.0)
    a = a + 360.0 if a <= 0 else a
    return a - 180.0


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
    camera: CameraModel | None
    first_index: int


def _keypoints(poly: np.ndarray, corners_xy: np.ndarray) -> tuple[Keypoint, ...]:
    """Start, corners and end of a polyline, with positions normalised as ``normalized`` is."""
    lo, hi = np.minimum.reduce(poly, axis=0), np.maximum.reduce(poly, axis=0)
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
    poly = P if np.hypot(*(P[-1] - P[0])) <= 1e-9 else np.vstack([P, P[:1]])
    ground = None if c.camera is None else c.camera.pixel_to_plane(poly, field_name=f"sketch.strokes[{c.si}]")
    length_px = float(arclength(poly)[-1])
    wpoly = ground if ground is not None else np.column_stack([poly[:, 0], -poly[:, 1]])
    heading = float(np.degrees(np.arctan2(*(wpoly[-1] - wpoly[0])[::-1]))) if len(wpoly) > 1 else 0.0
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
    chord = np.diff(cut_wxy, axis=0)
    chord_len = np.hypot(chord[:, 0], chord[:, 1])
    headings = np.degrees(np.arctan2(chord[:, 1], chord[:, 0]))
    # samples of S strictly inside each (cut_k, cut_k+1), and the turning at them
    lo = np.searchsorted(st.s_px, cuts_px[:-1] + 1e-9, side="right")
    hi = np.maximum(np.searchsorted(st.s_px, cuts_px[1:] - 1e-9, side="left"), lo)
    turn_cum = np.concatenate([[0.0], np.cumsum(vertex_turning(st.S))])
    lengths_px = np.diff(cuts_px)
    curvature = np.divide(turn_cum[hi] - turn_cum[lo], lengths_px, out=np.zeros(len(lengths_px)),
                          where=lengths_px > 0)
    lengths_w = np.diff(cuts_w)
    # bounding boxes of every segment at once (inner samples and both cuts): normalisation
    S_pad = np.vstack([st.S, st.S[-1:]])  # reduceat needs an index past the last sample
    pairs = np.column_stack([lo, hi]).ravel()
    has_inner = (hi > lo)[:, None]
    big = np.inf
    box_lo = np.minimum(np.minimum(cut_xy[:-1], cut_xy[1:]),
                        np.where(has_inner, np.minimum.reduceat(S_pad, pairs)[::2], big))
    box_hi = np.maximum(np.maximum(cut_xy[:-1], cut_xy[1:]),
                        np.where(has_inner, np.maximum.reduceat(S_pad, pairs)[::2], -big))
    center = (box_lo + box_hi) / 2
    half = np.max(box_hi - box_lo, axis=1) / 2
    scale = np.divide(1.0, half, out=np.zeros(len(half)), where=half > 0)[:, None]
    start_n = np.clip((cut_xy[:-1] - center) * scale, -1, 1).tolist()
    end_n = np.clip((cut_xy[1:] - center) * scale, -1, 1).tolist()
    start_xy, end_xy = cut_xy[:-1].tolist(), cut_xy[1:].tolist()
    # headings: a degenerate chord keeps the previous segment's; the first of a stroke
    # arrives aligned with its own chord (the approach turns the robot onto it)
    head = headings.tolist()
    for k in range(len(head)):
        if chord_len[k] <= 0:
            head[k] = head[k - 1] if k > 0 else 0.0
    head_in = [head[0], *head[:-1]]
    dpsi = [wrap_deg(h - hi_) for h, hi_ in zip(head, head_in, strict=True)]
    lo_l, hi_l, own = lo.tolist(), hi.tolist(), owner.tolist()
    len_px, len_w, curv = lengths_px.tolist(), lengths_w.tolist(), curvature.tolist()
    G, T, metric = st.G, c.T, st.G is not None
    out: list[Segment] = []
    for k, (_, _, reason) in enumerate(intervals):
        poly = np.concatenate((cut_xy[k:k + 1], st.S[lo_l[k]:hi_l[k]], cut_xy[k + 1:k + 2]))
        ground = None if G is None else np.concatenate((cut_wxy[k:k + 1], G[lo_l[k]:hi_l[k]],
                                                        cut_wxy[k + 1:k + 2]))
        kps = (Keypoint("start", tuple(start_xy[k]), tuple(start_n[k])),
               Keypoint("end", tuple(end_xy[k]), tuple(end_n[k])))
        i0, i1 = own[k], own[k + 1]
        out.append(Segment(
            index=c.first_index + k, stroke=c.si, start=i0, stop=i1, points=P[i0:i1], polyline=poly,
            ground=ground, length_px=len_px[k],
            length_m=len_w[k] if metric else None, heading_deg=head[k], heading_in_deg=head_in[k],
            dpsi_deg=dpsi[k], mean_curvature=curv[k], corners=int(reason == "corner"), cut=reason,
            is_closed=False, is_area=False, is_path=True, keypoints=kps,
            t_ms=None if T is None else T[i0:i1], strokes=c.members))
    return out


def segment_sketch(sketch: Sketch, config: SegmentationConfig | None = None,
                   camera: CameraModel | None = None) -> Segmentation:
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
        st, closed = prep(P, chain[0][0])
        return st if closed else None

    work = pen.assemble_loops(raw, sketch.t_ms, alone=[c for _, c in prepared], join_frac=cfg.join_frac,
                              closes=loop)
    def corners_of(st: pen.Stroke, closed: bool) -> tuple[np.ndarray, np.ndarray]:
        """Corner positions (arc length on S) and the turning angle at every sample."""
        # a noisy pen was smoothed more: its gap and legs grow in proportion
        grow = st.sigma_px / sigma_px
        if st.s_px[-1] <= 0:
            return np.zeros(0), np.zeros(len(st.S))
        theta = turning_angles(st.S, st.s_px, st.s_px, window * grow, closed, gap=gap_px * grow)
        return st.s_px[corner_indices(theta, on, off, closed, cfg.prominence_deg)], theta

    heads: list[Arrowhead] = []
    taken: set[int] = set()  # work strokes that are another path's arrowhead
    for wi, ws in enumerate(work):
        if wi in taken:
            continue
        si = ws.stroke
        P, T = ws.points, ws.t_ms
        if len(ws.members) == 1:
            st, closed = prepared[si]
        else:
            st, closed = ws.form, True  # type: ignore[assignment]
        members = tuple(j for j, _ in ws.members)
        corners_px, _ = corners_of(st, closed)
        head = None
        if not closed and len(P) > 2:
            hook = arrowhead.hook_in_stroke(P, st.s_raw, st.S, st.s_px, st.u, diag)
            if hook is not None:  # the path ends at the tip; the barbs after it are the arrowhead
                k, d, barbs = hook
                cut = k + 1  # the path keeps the tip; the arrowhead owns what follows
                head = Arrowhead((float(P[k, 0]), float(P[k, 1])), (float(d[0]), float(d[1])), barbs, "hook",
                                 (si,), start=cut)
                P, T = P[:cut], None if T is None else T[:cut]
                st, closed = prep(P, si)
                corners_px, _ = corners_of(st, closed)
            else:
                nxt = [j for j in (wi + 1, wi + 2) if j < len(work) and len(work[j].members) == 1
                       and not prepared[work[j].stroke][1]]
                shaft = arrowhead.shaft_direction(st.S, st.s_px, float(st.s_px[-1]), diag)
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
                        camera is not None, l_max_px, sketch.width, sketch.height, tuple(heads))


def _heading_of(head: Arrowhead, camera: CameraModel | None, si: int) -> float:
    """The arrow's heading in the work frame (on the plane with a camera, else image y up)."""
    tip = np.array(head.tip)
    back = tip - 5.0 * np.array(head.direction)
    if camera is not None:
        a, b = camera.pixel_to_plane(np.vstack([back, tip]), field_name=f"sketch.strokes[{si}]")
        return math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))
    return math.degrees(math.atan2(-head.direction[1], head.direction[0]))
