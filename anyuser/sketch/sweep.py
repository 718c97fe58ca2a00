"""Sweeping arrows: an open stroke that means "wipe the surface it spans, this way".

A stroke is a **sweep** when the user marked it so (stroke kind ``sweep``); when the job says
every straight arrow is one (execution parameter ``arrow_sweeps`` true); or, by default
(``arrow_sweeps`` unset), when the policy answers ``cover_area`` for most of an open stroke: the
rules policy does for a **straight arrow** on a raised work plane (rule R7: a table, a desk),
the learned one where its training data taught it to. A straight arrow is a path that ends in
an arrowhead and whose segments' headings all keep within :data:`SWEEP_MAX_TURN_DEG` of
their mean (:func:`is_straight`). ``arrow_sweeps`` false: only marked strokes are sweeps.

The region a sweep covers (docs/formats.md, "Sweeping arrows") is the **band centred on the
arrow's chord**, as long as the arrow, and as wide as the larger of the tool and
:data:`SWEEP_WIDTH_FRAC` of the arrow's length; at execution it is clipped to what the robot can
reach (the table top and the arm's reach map, for a robot that says so). Its lanes run along
the arrow, the first from its tail: the arrow's direction is the lane direction. A stroke marked
``sweep`` that is not straight sweeps its own extent: along its chord from its first to its last
point, across as wide as it is (and at least as above).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from anyuser.grounding.base import renamed_camera
from anyuser.polyline import arclength
from anyuser.sketch.types import Keypoint, Segment, Segmentation, length_category

SWEEP_MAX_TURN_DEG = 30.0  # a straight arrow's segments head within this of their mean heading
SWEEP_WIDTH_FRAC = 0.5  # the band is this share of the arrow's length wide (at least the tool)
RAISED_PLANE_M = 0.30  # a work plane this far above the floor is a table or a desk (rule R7)


@dataclass(frozen=True)
class SweepRegion:
    """What a sweep covers, on the work plane.

    Attributes:
        outline: The band's corners (4×2, metres), counter-clockwise from the tail's right.
        direction_deg: The arrow's heading: the lane direction.
        tail: Where the arrow starts (the first lane starts there).
        length_m: The band's length (the arrow's chord).
        width_m: The band's width.
    """

    outline: np.ndarray
    direction_deg: float
    tail: tuple[float, float]
    length_m: float
    width_m: float


def sweep_region(shaft: np.ndarray, tool_width_m: float) -> SweepRegion:
    """The band a sweep along ``shaft`` (its ground polyline, N×2 metres) covers: along the
    tail-to-tip chord, from the stroke's first to its last point along it; across, centred on
    what the stroke spans (the chord, for a straight arrow) and as wide as the larger of the tool,
    half the band's length and the stroke's own width across it."""
    pts = np.asarray(shaft, float)
    a, b = pts[0], pts[-1]
    d = b - a
    chord = float(np.hypot(*d))
    u = d / chord if chord > 0 else np.array([1.0, 0.0])
    n = np.array([-u[1], u[0]])
    along, across = (pts - a) @ u, (pts - a) @ n
    s0, s1 = float(along.min()), float(along.max())
    length = s1 - s0
    mid = float(across.min() + across.max()) / 2
    width = max(tool_width_m, SWEEP_WIDTH_FRAC * length, float(np.ptp(across)))
    h = width / 2
    o = a + mid * n
    outline = np.array([o + s0 * u - h * n, o + s1 * u - h * n, o + s1 * u + h * n, o + s0 * u + h * n])
    tail = o + s0 * u
    return SweepRegion(
        outline, math.degrees(math.atan2(u[1], u[0])), (float(tail[0]), float(tail[1])), length, width
    )


def is_straight(turns_deg: Sequence[float]) -> bool:
    """Rule R7's "straight", its one definition (the rules that run, the network's inputs and
    the evaluation all call it): a stroke's segment headings, from the turns between them
    (``turns_deg``: each segment's ``dpsi_deg`` but the first's), all within
    :data:`SWEEP_MAX_TURN_DEG` of their mean. Turns, not headings: the same whether the
    segments were grounded or read in pixels (whose y points down)."""
    heading = np.cumsum([0.0, *(float(t) for t in turns_deg)])
    return float(np.abs(heading - heading.mean()).max()) <= SWEEP_MAX_TURN_DEG


def is_straight_arrow(segs: list[Segment]) -> bool:
    """A path that ends in an arrowhead and is straight (:func:`is_straight`)."""
    if not segs or segs[-1].arrowhead is None or any(not s.is_path for s in segs):
        return False
    return is_straight([s.dpsi_deg for s in segs[1:]])


def by_stroke(segmentation: Segmentation) -> dict[int, list[Segment]]:
    """Each stroke's segments, in order."""
    out: dict[int, list[Segment]] = {}
    for s in segmentation.segments:
        out.setdefault(s.stroke, []).append(s)
    return out


def open_strokes(segmentation: Segmentation) -> dict[int, list[Segment]]:
    """The strokes that could be sweeps: all paths, going somewhere (a dot has no direction)."""
    return {si: segs for si, segs in by_stroke(segmentation).items()
            if all(s.is_path for s in segs) and _spans(segs)}


def marked_sweeps(segmentation: Segmentation, kinds: Sequence[str], *, arrows: bool) -> set[int]:
    """The strokes that are sweeps whatever the policy says: those marked ``sweep`` and, with
    ``arrows`` (the job's ``arrow_sweeps`` true), every straight arrow."""
    return {si for si, segs in open_strokes(segmentation).items()
            if (si < len(kinds) and kinds[si] == "sweep") or (arrows and is_straight_arrow(segs))}


def straight_arrows(segmentation: Segmentation) -> set[int]:
    """The strokes that are straight arrows (:func:`is_straight_arrow`)."""
    return {si for si, segs in open_strokes(segmentation).items() if is_straight_arrow(segs)}


def decided_sweeps(segmentation: Segmentation, macros: list[str]) -> set[int]:
    """The open strokes the policy answered ``cover_area`` for: most of their length (its
    answer per segment, ``macros`` in segment order)."""
    answer = {s.index: m for s, m in zip(segmentation.segments, macros, strict=True)}
    out = set()
    for si, segs in open_strokes(segmentation).items():
        total = sum(s.length_px for s in segs)
        swept = sum(s.length_px for s in segs if answer[s.index] == "cover_area")
        if total > 0 and swept >= 0.5 * total:
            out.add(si)
    return out


def apply_sweeps(
    segmentation: Segmentation, sweeps: set[int], *, tool_width_m: float, grounding: Any = None,
    camera: Any = None
) -> Segmentation:
    """The path segments of each stroke in ``sweeps`` replaced by one area segment: its band.
    Every other segment keeps its order; indices are renumbered (:func:`swept_indices`).

    Args:
        segmentation: The sketch's segments.
        sweeps: The strokes that are sweeps (:func:`marked_sweeps`, :func:`decided_sweeps`).
        tool_width_m: The tool's width (the narrowest band).
        grounding: The grounding (the band's outline is drawn back into the image); None: the
            pixel proxy, the band in pixels.
        camera: The old name of ``grounding`` (deprecated, removed in 0.3).
    """
    grounding = renamed_camera(grounding, camera, "apply_sweeps")
    sweeps = set(sweeps) & set(open_strokes(segmentation))
    if not sweeps:
        return segmentation
    strokes = by_stroke(segmentation)
    out: list[Segment] = []
    corners = segmentation.corners
    done: set[int] = set()
    for s in segmentation.segments:
        if s.stroke not in sweeps:
            out.append(replace(s, index=len(out)))
            continue
        if s.stroke in done:
            continue
        done.add(s.stroke)
        segs = strokes[s.stroke]
        corners -= sum(x.corners for x in segs)
        out.append(_band_segment(segs, len(out), tool_width_m, grounding))
    return replace(
        segmentation, segments=tuple(out), corners=corners, length_category=length_category(corners)
    )


def swept_indices(segmentation: Segmentation, sweeps: set[int]) -> list[int]:
    """For each segment of ``apply_sweeps(segmentation, sweeps)``, the index of the segment it
    came from (a band: its stroke's first segment)."""
    sweeps = set(sweeps) & set(open_strokes(segmentation))
    out: list[int] = []
    done: set[int] = set()
    for s in segmentation.segments:
        if s.stroke in sweeps:
            if s.stroke in done:
                continue
            done.add(s.stroke)
        out.append(s.index)
    return out


def _spans(segs: list[Segment]) -> bool:
    """The stroke goes somewhere (a dot has no direction to sweep in: it stays what it was)."""
    first, last = segs[0], segs[-1]
    a = (first.ground if first.ground is not None else first.polyline)[0]
    b = (last.ground if last.ground is not None else last.polyline)[-1]
    return bool(np.hypot(*(np.asarray(b, float) - np.asarray(a, float))) > 1e-6)


def _band_segment(segs: list[Segment], index: int, tool_width_m: float, grounding: Any) -> Segment:
    first, last = segs[0], segs[-1]
    points = np.vstack([s.points for s in segs])
    if first.ground is not None:
        shaft = np.vstack([s.ground for s in segs if s.ground is not None])
        region = sweep_region(shaft, tool_width_m)
        ground = np.vstack([region.outline, region.outline[:1]])
        poly = grounding.plane_to_pixel(ground) if grounding is not None else ground
        heading = region.direction_deg
    else:  # planning without a camera: the band in pixels (its width from the drawing's scale)
        shaft = np.vstack([s.polyline for s in segs])
        px_region = sweep_region(shaft, 0.0)
        poly = np.vstack([px_region.outline, px_region.outline[:1]])
        ground, region = None, None
        d = shaft[-1] - shaft[0]
        heading = math.degrees(math.atan2(-d[1], d[0]))
    kps = tuple(Keypoint("corner", (float(x), float(y)), (0.0, 0.0)) for x, y in poly[:-1])
    return Segment(
        index=index,
        stroke=first.stroke,
        start=first.start,
        stop=last.stop,
        points=points,
        polyline=poly,
        ground=ground,
        length_px=float(arclength(poly)[-1]),
        length_m=None if ground is None else float(arclength(ground)[-1]),
        heading_deg=heading,
        heading_in_deg=heading,
        dpsi_deg=0.0,
        mean_curvature=0.0,
        corners=0,
        cut="stroke_end",
        is_closed=False,
        is_area=True,
        is_path=False,
        keypoints=kps,
        t_ms=None,
        strokes=first.strokes,
        arrowhead=last.arrowhead,
        sweep_deg=heading if region is not None else None,
    )
