"""The types of a sketch and its segmentation (:class:`Sketch`, :class:`Segment`,
:class:`Segmentation`, :class:`KeepOut`); :func:`anyuser.sketch.segment_sketch` (in
:mod:`anyuser.sketch.segment`) turns strokes into ordered atomic segments, deterministically.

Each stroke is first brought to a resolution-relative form (:mod:`anyuser.sketch.pen`). A
boundary is cut where the turning angle exceeds ``theta_turn_deg`` (with hysteresis, so a
noisy bend near the threshold gives one cut, not a chatter of cuts), and wherever a segment
would be longer than ``l_max_m`` (metric through the camera model or plane points, or the
pixel proxy κ·√(H²+W²)). Closed strokes (and loops drawn in pieces) are kept whole as one
area segment; their corners become keypoints. Arrowheads end paths and are not segments;
keep-out strokes are not segments either.

Segments partition the input: every point of every stroke belongs to exactly one segment
(or to an arrowhead), in drawing order.

Angles are in the work frame: the ground plane when a camera is given, otherwise the
image with y flipped up, so that a positive ``dpsi_deg`` is a left (counter-clockwise)
turn in both.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from anyuser.polyline import (
    normalize,
)
from anyuser.sketch.arrowhead import Arrowhead

SKETCH_SCHEMA = "anyuser.sketch/1"
LengthCategory = Literal["short", "medium", "long"]
KeypointType = Literal["start", "end", "corner"]
StrokeKind = Literal["path", "area", "keepout", "sweep"]


@dataclass(frozen=True)
class Sketch:
    """Strokes drawn on an image, in pixels (x right, y down), in drawing order.

    Attributes:
        width: Image width in px.
        height: Image height in px.
        strokes: One (N, 2) float array per stroke.
        t_ms: Optional per-point timestamps, one array per stroke.
        kinds: Optional kind of each stroke: ``path`` (the default: a path, or an area when
            it closes), ``area`` (a region to cover) or ``keepout`` (a closed outline never
            to be entered or cleaned; not a segment).
    """

    width: int
    height: int
    strokes: tuple[np.ndarray, ...]
    t_ms: tuple[np.ndarray, ...] | None = None
    kinds: tuple[StrokeKind, ...] | None = None

    @classmethod
    def from_points(cls, width: int, height: int, strokes: Sequence[Sequence[Sequence[float]]],
                    t_ms: Sequence[Sequence[float]] | None = None,
                    kinds: Sequence[StrokeKind] | None = None) -> Sketch:
        """Build from nested lists (no validation: use :func:`anyuser.wire.parse_sketch`)."""
        arrs = tuple(np.asarray(s, dtype=float).reshape(-1, 2) for s in strokes)
        ts = None if t_ms is None else tuple(np.asarray(t, dtype=float) for t in t_ms)
        return cls(int(width), int(height), arrs, ts, None if kinds is None else tuple(kinds))

    def kind(self, i: int) -> StrokeKind:
        """The kind of stroke ``i``."""
        return "path" if self.kinds is None else self.kinds[i]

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
        if self.kinds is not None:
            d["kinds"] = list(self.kinds)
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
            them)...
        min_window_px: ...and of the turning angle's window: what a 640 × 480 picture has
            (its diagonal is 800 px). A pen's noise is a pixel or so whatever the picture's
            size, so on a smaller one (a 300 px canvas, a thumbnail) the resolution-relative
            form alone would leave it a larger share of every measured angle: there the
            sketch is measured as on a 640 × 480 one. (2 px and 8 px before issue 25: a dense
            pen with a pixel of jitter on a 400 px drawing added corners to 7 % of them.)
        l_max_m: Longest segment on the ground, metres (metric mode).
        kappa: Pixel proxy: L_max_px = kappa * sqrt(H² + W²) (no camera).
        prominence_deg: Within one hysteresis run, peaks of turning separated by a valley
            this much below both are separate corners (two corners of a short side), while
            an angle hovering about theta_turn stays one corner (θ_turn / 2).
        join_frac: Strokes whose ends are this near (a fraction of their joined size) and
            that together close a loop are one closed stroke.
        merge_short_m: If set, merge segments shorter than this on the ground (0.20 in the
            paper) into a neighbour of the same stroke.
        close_gap_frac: A stroke is closed when a point of its last stretch and a point of
            its first stretch (each this fraction of its length) are within this fraction of
            its length of each other, the gap plus what is drawn twice (a person falling
            short of the start or running on past it: docs/formats.md, Segmentation)...
        loop_area_frac: ...and it encloses at least this fraction of length² (a loop,
            not a line drawn there and back).
    """

    theta_turn_deg: float = 30.0
    hysteresis_deg: float = 5.0
    window_frac: float = 0.02
    resample_frac: float = 0.0025
    smooth_frac: float = 0.0075
    gap_frac: float = 0.015
    min_smooth_px: float = 6.0
    min_window_px: float = 16.0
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
        sweep_deg: A sweep (:mod:`anyuser.sketch.sweep`): the area is the band the arrow spans, and its
            lanes run this way (work-frame heading, degrees); None for every other segment.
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
    sweep_deg: float | None = None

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
            **({"sweep_deg": round(self.sweep_deg, 3)} if self.sweep_deg is not None else {}),
        }


@dataclass(frozen=True)
class KeepOut:
    """A region the user marked as not to be entered or cleaned.

    Attributes:
        stroke: The input stroke that outlines it.
        polygon: Its outline in px, closed (last point = first).
        ground: The outline on the work plane in metres, when a camera was given.
    """

    stroke: int
    polygon: np.ndarray
    ground: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"stroke": self.stroke, "polygon": np.round(self.polygon, 2).tolist()}
        if self.ground is not None:
            d["ground"] = np.round(self.ground, 4).tolist()
        return d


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
        keepouts: The keep-out outlines the user drew (strokes of kind ``keepout``).
    """

    segments: tuple[Segment, ...]
    corners: int
    length_category: LengthCategory
    metric: bool
    l_max_px: float | None
    width: int
    height: int
    arrowheads: tuple[Arrowhead, ...] = ()
    keepouts: tuple[KeepOut, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"corners": self.corners, "length_category": self.length_category,
                "metric": self.metric, "width": self.width, "height": self.height,
                "segments": [s.to_dict() for s in self.segments],
                **({"keepouts": [k.to_dict() for k in self.keepouts]} if self.keepouts else {})}


def length_category(corners: int) -> LengthCategory:
    """Task length category by number of corners: Short ≤ 2, Medium 3–5, Long ≥ 6."""
    return "short" if corners <= 2 else "medium" if corners <= 5 else "long"
