"""The segmenter as it was before the resolution-relative form (commit 54e601b), kept for
``bench/segment.py`` to print its speed beside today's in the same run. Not used by the
product.

Strokes → ordered atomic segments, deterministically (DESIGN §5).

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

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from anyuser.grounding.camera import CameraModel
from anyuser.polyline import (
    arclength,
    area_px,
    corner_indices,
    interp,
    normalize,
    turning_angles,
)


# Two helpers only the old segmenter used (no longer in anyuser.polyline).
def chord_heading_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Heading of the chord a → b, degrees CCW from +x."""
    return math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))


def mean_curvature(poly: np.ndarray, spacing: float) -> float:
    """Mean absolute turning per unit length, measured on the polyline resampled at ``spacing``."""
    s = arclength(poly)
    L = s[-1]
    if L <= spacing or spacing <= 0:
        return 0.0
    q = np.linspace(0.0, L, max(3, int(L / spacing) + 1))
    R = interp(q, s, poly, None)
    d = np.diff(R, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(h) + np.pi) % (2 * np.pi) - np.pi)
    return float(turn.sum() / L)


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
        """Build from nested lists (no validation: use :func:`anyuser.job.parse_sketch`)."""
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
        l_max_m: Longest segment on the ground, metres (metric mode).
        kappa: Pixel proxy: L_max_px = kappa * sqrt(H² + W²) (no camera).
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
        polyline: Drawn geometry in px: from the cut where the segment begins, through
            the input points inside, to the cut where it ends (cuts are interpolated).
        normalized: ``polyline`` scaled into [-1, 1]² (aspect kept).
        ground: ``polyline`` on the work plane in metres, when a camera was given.
        length_px: Polyline length in px.
        length_m: Ground length in metres, or None without a camera.
        heading_deg: Chord heading in the work frame.
        heading_in_deg: Heading the robot arrives with: the previous segment's chord, or
            this segment's own chord for the first segment of a stroke (the approach
            aligns the robot with it).
        dpsi_deg: Signed heading change, wrap(heading - heading_in); 0 for areas.
        mean_curvature: Mean absolute turning per unit length, rad/px.
        corners: Turning-angle corners this segment holds: the cut at its end, or the
            corners of an area.
        cut: Why the segment ends: ``corner``, ``l_max`` or ``stroke_end``.
        is_closed: The stroke closes on itself and encloses a region.
        is_area: Closed and large enough to cover.
        is_path: Not an area: a path to follow.
        keypoints: Start, corners, end.
    """

    index: int
    stroke: int
    start: int
    stop: int
    points: np.ndarray
    polyline: np.ndarray
    normalized: np.ndarray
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

    def to_dict(self) -> dict[str, Any]:
        """JSON form (DESIGN §6)."""
        return {
            "index": self.index, "stroke": self.stroke, "point_range": [self.start, self.stop],
            "points": self.points.tolist(), "length_px": round(self.length_px, 3),
            "length_m": None if self.length_m is None else round(self.length_m, 4),
            "heading_deg": round(self.heading_deg, 3), "dpsi_deg": round(self.dpsi_deg, 3),
            "mean_curvature": round(self.mean_curvature, 6), "corners": self.corners,
            "cut": self.cut, "is_closed": self.is_closed, "is_area": self.is_area,
            "is_path": self.is_path,
            "keypoints": [{"type": k.type, "xy": [round(k.xy[0], 2), round(k.xy[1], 2)]}
                          for k in self.keypoints],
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
    """

    segments: tuple[Segment, ...]
    corners: int
    length_category: LengthCategory
    metric: bool
    l_max_px: float | None
    width: int
    height: int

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


def _is_closed(P: np.ndarray, cfg: SegmentationConfig) -> bool:
    if len(P) < 4:
        return False
    L = float(arclength(P)[-1])
    if L <= 0:
        return False
    gap = float(np.hypot(*(P[-1] - P[0])))
    return gap <= cfg.close_gap_frac * L and area_px(P) >= cfg.loop_area_frac * L * L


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


@dataclass
class _Stroke:
    """Per-stroke arrays computed once: deduplicated points and their arc lengths."""

    P: np.ndarray  # input points (n, 2) px
    s_px: np.ndarray  # cumulative px arc length per input point
    Pd: np.ndarray  # deduplicated points
    sd_px: np.ndarray  # their px arc length
    sd_w: np.ndarray  # their work-frame arc length (m with a camera, else px)

    def at_px(self, q: np.ndarray) -> np.ndarray:
        return interp(q, self.sd_px, self.Pd, None)

    def px_of_w(self, q_w: np.ndarray) -> np.ndarray:
        return np.interp(q_w, self.sd_w, self.sd_px)

    def w_of_px(self, q_px: np.ndarray) -> np.ndarray:
        return np.interp(q_px, self.sd_px, self.sd_w)


def _prepare(P: np.ndarray, camera: CameraModel | None, si: int) -> _Stroke:
    n = len(P)
    keep = np.ones(n, bool)
    if n > 1:
        keep[1:] = np.hypot(*np.diff(P, axis=0).T) > 1e-9
    Pd = P[keep]
    sd_px = arclength(Pd)
    s_px = np.zeros(n)
    s_px[np.flatnonzero(keep)] = sd_px
    s_px = np.maximum.accumulate(s_px)  # repeated points share their predecessor's s
    if camera is not None:
        sd_w = arclength(camera.pixel_to_plane(Pd, field_name=f"strokes[{si}]"))
    else:
        sd_w = sd_px
    return _Stroke(P, s_px, Pd, sd_px, sd_w)


def segment_sketch(sketch: Sketch, config: SegmentationConfig | None = None,
                   camera: CameraModel | None = None) -> Segmentation:
    """Segment a sketch into its ordered atomic segments.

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
    window = max(cfg.window_frac * diag, 1.0)
    spacing = window / 4  # dense enough that two corners one window apart separate
    l_max_px = None if camera is not None else cfg.kappa * diag
    l_max = cfg.l_max_m if l_max_px is None else l_max_px
    min_len = None
    if cfg.merge_short_m:
        min_len = cfg.merge_short_m if l_max_px is None else cfg.merge_short_m / cfg.l_max_m * l_max_px
    on, off = cfg.theta_turn_deg, cfg.theta_turn_deg - cfg.hysteresis_deg
    segments: list[Segment] = []
    total_corners = 0
    for si, stroke in enumerate(sketch.strokes):
        st = _prepare(np.asarray(stroke, dtype=float).reshape(-1, 2), camera, si)
        L_px = float(st.sd_px[-1])
        closed = _is_closed(st.Pd, cfg)
        q = np.union1d(st.sd_px, np.arange(0.0, L_px, spacing)) if L_px > 0 else st.sd_px
        theta = turning_angles(st.Pd, st.sd_px, q, window, closed)
        corners_px = [float(q[i]) for i in corner_indices(theta, on, off, closed)]
        if closed:
            intervals = [(0.0, float(st.sd_w[-1]), "stroke_end")]
        else:
            intervals = _split_intervals([float(x) for x in st.w_of_px(np.array(corners_px))]
                                         if corners_px else [], float(st.sd_w[-1]), l_max)
            if min_len is not None:
                intervals = _merge_short(intervals, min_len)
        prev_heading: float | None = None
        last = len(intervals) - 1
        for k, (a_w, b_w, reason) in enumerate(intervals):
            a, b = (float(x) for x in st.px_of_w(np.array([a_w, b_w])))
            if closed:
                poly = st.Pd if np.hypot(*(st.Pd[-1] - st.Pd[0])) <= 1e-9 else \
                    np.vstack([st.Pd, st.Pd[:1]])
            else:
                # Input points strictly inside (a, b), found by bisection: O(log n) per segment.
                lo = int(np.searchsorted(st.sd_px, a + 1e-9, side="right"))
                hi = int(np.searchsorted(st.sd_px, b - 1e-9, side="left"))
                inner = st.Pd[lo:max(lo, hi)]
                poly = np.vstack([st.at_px(np.array([a])), inner, st.at_px(np.array([b]))])
            i0 = int(np.searchsorted(st.s_px, a, "left"))
            i1 = len(st.P) if k == last else int(np.searchsorted(st.s_px, b, "left"))
            ground = None if camera is None else camera.pixel_to_plane(poly, field_name=f"strokes[{si}]")
            wpoly = ground if ground is not None else np.column_stack([poly[:, 0], -poly[:, 1]])
            ws = arclength(wpoly)
            heading = chord_heading_deg(wpoly[0], wpoly[-1]) if ws[-1] > 0 else (prev_heading or 0.0)
            # The approach to a stroke aligns the robot with its first segment, so that
            # segment turns by nothing; later ones turn from the previous chord.
            heading_in = heading if prev_heading is None else prev_heading
            area_corners = [c for c in corners_px] if closed else []
            seg_corners = len(area_corners) if closed else int(reason == "corner")
            total_corners += seg_corners
            is_area = closed and area_px(poly) >= (0.02 * diag) ** 2
            normed, center, scale = normalize(poly)

            def kp(kind: KeypointType, xy: np.ndarray, c: np.ndarray = center,
                   sc: float = scale) -> Keypoint:
                nxy = np.clip((xy - c) * sc, -1, 1)
                return Keypoint(kind, (float(xy[0]), float(xy[1])), (float(nxy[0]), float(nxy[1])))

            corner_xy = st.at_px(np.array(area_corners)) if area_corners else np.zeros((0, 2))
            kps = (kp("start", poly[0]), *(kp("corner", c) for c in corner_xy), kp("end", poly[-1]))
            segments.append(Segment(
                index=len(segments), stroke=si, start=i0, stop=i1, points=st.P[i0:i1],
                polyline=poly, normalized=normed, ground=ground, length_px=float(arclength(poly)[-1]),
                length_m=None if ground is None else float(ws[-1]), heading_deg=heading,
                heading_in_deg=heading_in,
                dpsi_deg=0.0 if closed else wrap_deg(heading - heading_in),
                mean_curvature=mean_curvature(poly, spacing * 2), corners=seg_corners, cut=reason,
                is_closed=closed, is_area=is_area, is_path=not is_area, keypoints=kps))
            prev_heading = heading
    return Segmentation(tuple(segments), total_corners, length_category(total_corners),
                        camera is not None, l_max_px, sketch.width, sketch.height)
