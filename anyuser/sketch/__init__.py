"""Strokes to segments: a sketch's types, its segmentation and what reads it.

* :mod:`anyuser.sketch.types`: :class:`Sketch`, :class:`Segment`, :class:`Segmentation`,
  :class:`KeepOut`, :class:`SegmentationConfig` (the public names, re-exported here);
* :mod:`anyuser.sketch.pen`: the resolution-relative form of a stroke, loops drawn in pieces;
* :mod:`anyuser.sketch.arrowhead`: arrowheads (they mark a path's direction, no place to go);
* :mod:`anyuser.sketch.heads`: the arrowheads read off a sketch's strokes, before it is cut;
* :mod:`anyuser.sketch.segment`: :func:`segment_sketch`, strokes → ordered atomic segments;
* :mod:`anyuser.sketch.sweep`: a sweeping arrow's band of lanes over what it crosses.

The modules inside import each other by their own paths (``anyuser.sketch.types``), never
this package, so no import goes in a circle.
"""

from __future__ import annotations

from anyuser.polyline import wrap_deg
from anyuser.sketch.segment import segment_sketch
from anyuser.sketch.types import (
    SKETCH_SCHEMA,
    KeepOut,
    Keypoint,
    KeypointType,
    LengthCategory,
    Segment,
    Segmentation,
    SegmentationConfig,
    Sketch,
    StrokeKind,
    length_category,
)

__all__ = [
    "SKETCH_SCHEMA",
    "KeepOut",
    "Keypoint",
    "KeypointType",
    "LengthCategory",
    "Segment",
    "Segmentation",
    "SegmentationConfig",
    "Sketch",
    "StrokeKind",
    "length_category",
    "segment_sketch",
    "wrap_deg",
]
