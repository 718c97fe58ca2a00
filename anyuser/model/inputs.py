"""The network's inputs, built the same way from a dataset sample (training) and from a live
task (a user's job): per-segment points, geometry and place in the photo; the text channel.

**Text channel.** The paper feeds L_0 with the user's words appended. L_0 is ~380 tokens (the
one-shot variant more) and MiniLM reads 256, so appended words would be cut off, and so would
the worked example of the one-shot prompt; the text feature is therefore the vector of L_0 (the
mean of its lines' vectors: every rule and the example reach the encoder) next to the vector of
the words (zeros without words): both always present, nothing truncated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from anyuser.polyline import resample
from anyuser.sketch.sweep import RAISED_PLANE_M, is_straight

POINTS = 32  # points per segment given to φ_S
GEOMETRY_DIM = 20


def geometry(dpsi_deg: float, is_area: bool, index: int, n: int, length_m: float | None, *,
             arrow: bool = False, straight: bool = False, plane_z_m: float = 0.0) -> list[float]:
    """What φ_S cannot see in a segment's own normalised points: the turn into it, whether
    it is an area, its place in the sketch, its length on the plane; and what rule R7 reads
    of its stroke and the work plane: the stroke ends in an arrowhead, the stroke is straight,
    the plane is raised (a table top).

    The turn is also given as rule R2 reads it (its band, signed, and the margins to the
    band edges in units of the small turn): an MLP finds a sharp threshold in a raw angle
    only with many examples near it, and R2's bands are what a person's corner is drawn
    against."""
    from anyuser.policy.vocab import TURN_BIG_DEG, TURN_SMALL_DEG

    r = math.radians(dpsi_deg)
    a, sign = abs(dpsi_deg), (1.0 if dpsi_deg >= 0 else -1.0)
    band = 2 if a >= TURN_BIG_DEG else 1 if a >= TURN_SMALL_DEG else 0
    return [dpsi_deg / 180.0, a / 180.0, math.sin(r), math.cos(r), float(is_area),
            float(index == n - 1), float(index == 0), index / max(n - 1, 1),
            math.log1p(length_m) if length_m is not None else 0.0, float(length_m is not None),
            float(band == 0), sign * float(band == 1), sign * float(band == 2),
            max(-2.0, min(2.0, (a - TURN_SMALL_DEG) / TURN_SMALL_DEG)),
            max(-2.0, min(2.0, (a - TURN_BIG_DEG) / TURN_SMALL_DEG)), float(n > 1),
            math.log1p(n) / 3.0, float(arrow), float(straight), float(plane_z_m >= RAISED_PLANE_M)]


def stroke_flags(segs: Sequence[dict[str, Any]]) -> dict[int, tuple[bool, bool]]:
    """Per stroke: (it ends in an arrowhead, it is straight: open, and straight as rule R7
    reads it, :func:`anyuser.sketch.sweep.is_straight`)."""
    by: dict[int, list[dict[str, Any]]] = {}
    for s in segs:
        by.setdefault(int(s.get("stroke", 0)), []).append(s)
    return {k: (any(bool(s.get("arrow")) for s in ss),
                not any(s["is_area"] for s in ss) and is_straight([float(s["dpsi_deg"]) for s in ss[1:]]))
            for k, ss in by.items()}


def segment_arrays(segs: Sequence[dict[str, Any]], width: int, height: int, plane_z_m: float = 0.0
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points M×P×2, geometry M×G, ends M×4) from per-segment dicts with ``normalized``
    (points in [-1, 1]²), ``ends_px`` (start and end, px), ``dpsi_deg``, ``is_area``,
    ``length_m``, ``stroke`` and ``arrow`` (the segment carries its stroke's arrowhead);
    ``plane_z_m``: the work plane's height (the photo's grounding)."""
    n = len(segs)
    flags = stroke_flags(segs)
    pts = np.zeros((n, POINTS, 2), np.float32)
    geo = np.zeros((n, GEOMETRY_DIM), np.float32)
    ends = np.zeros((n, 4), np.float32)
    for j, s in enumerate(segs):
        p = np.asarray(s["normalized"], np.float32).reshape(-1, 2)
        pts[j] = resample(p, POINTS) if len(p) > 1 else np.repeat(p[:1], POINTS, axis=0)
        arrow, straight = flags[int(s.get("stroke", 0))]
        geo[j] = geometry(float(s["dpsi_deg"]), bool(s["is_area"]), j, n, s.get("length_m"), arrow=arrow,
                          straight=straight, plane_z_m=plane_z_m)
        e = np.asarray(s["ends_px"], np.float32).reshape(2, 2) / np.array([width, height], np.float32)
        ends[j] = np.clip(e, 0, 1).ravel()
    return pts, geo, ends


def live_segments(segmentation: Any) -> list[dict[str, Any]]:
    """Per-segment dicts of a :class:`anyuser.sketch.Segmentation` (a user's job)."""
    out = []
    for s in segmentation.segments:
        own = np.asarray(s.points, float).reshape(-1, 2)
        line = own if len(own) >= 2 else np.asarray(s.polyline, float)
        out.append({"normalized": s.normalized, "ends_px": [line[0], line[-1]], "dpsi_deg": s.dpsi_deg,
                    "is_area": s.is_area, "length_m": s.length_m, "area_px": line if s.is_area else None,
                    "stroke": s.stroke, "arrow": s.arrowhead is not None and not s.is_area})
    return out


def sample_segments(sample: Any) -> list[dict[str, Any]]:
    """Per-segment dicts of a dataset sample (its sketch strokes give the place in the photo)."""
    strokes = [np.asarray(s, float).reshape(-1, 2) for s in sample.sketch["strokes"]]
    # the arrowhead the segmenter read ends the path: its last stroke (the barbs are no segment)
    headed = max((s.stroke for s in sample.segments if not s.is_area), default=-1) \
        if getattr(sample, "arrowhead_read", False) else -1
    out = []
    for s in sample.segments:
        st = strokes[s.stroke]
        a, b = s.point_range
        own = st[a:b] if b - a >= 2 else st[max(0, a - 1):min(len(st), max(b, a + 1) + 1)]
        if len(own) == 0:
            own = st[-1:]
        out.append({"normalized": s.points, "ends_px": [own[0], own[-1]], "dpsi_deg": s.dpsi_deg,
                    "is_area": s.is_area, "length_m": s.length_m, "area_px": own if s.is_area else None,
                    "stroke": s.stroke, "arrow": s.stroke == headed})
    return out


def area_grid(segs: Sequence[dict[str, Any]], width: int, height: int, grid: int) -> np.ndarray:
    """G² share of each patch inside the drawn areas (what "avoid the X" / "the left half"
    cut a region out of): the grounding head reads it beside the patch features."""
    import shapely

    polys = []
    for s in segs:
        a = s.get("area_px")
        if a is not None and len(a) >= 3:
            polys.append(shapely.Polygon(np.asarray(a, float).reshape(-1, 2)).buffer(0))
    return patch_mask(polys, width, height, grid).ravel()


def keypoint_targets(sample_segment: Any, kp_types: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Per-point keypoint class (P) and offset (P×2) targets of one dataset segment: each
    labelled keypoint goes to its nearest resampled point."""
    p = np.asarray(sample_segment.points, np.float32).reshape(-1, 2)
    pts = resample(p, POINTS) if len(p) > 1 else np.repeat(p[:1], POINTS, axis=0)
    cls = np.zeros(POINTS, np.int64)
    off = np.zeros((POINTS, 2), np.float32)
    for k in sample_segment.keypoints:
        xy = np.asarray(k.xy, np.float32)
        i = int(np.argmin(((pts - xy) ** 2).sum(axis=1)))
        cls[i] = kp_types.index(k.type)
        off[i] = xy - pts[i]
    return cls, off


PROMPTS = ("zero_shot", "one_shot")  # the variants of L_0 (anyuser.policy.prompt.build_prompt)


def text_of(words: str | None, prompt: str = "zero_shot") -> tuple[str, str]:
    """The text channel's two sentences: the prompt L_0 (``zero_shot`` or ``one_shot``) and
    the user's words ("" if none)."""
    from anyuser.policy.prompt import build_prompt

    return build_prompt(prompt), (words or "").strip()  # type: ignore[arg-type]


def prompt_vector(encoder: Any, prompt: str) -> Any:
    """φ_L of L_0: the mean of the encoder's vectors of its non-empty lines (see the module
    docstring: a sentence encoder reads a few hundred tokens, L_0 is longer)."""
    lines = [x.strip() for x in prompt.splitlines() if x.strip()]
    return encoder.encode(lines).mean(0)


def patch_mask(polygons_px: Sequence[Any], width: int, height: int, grid: int) -> np.ndarray:
    """grid×grid share of each patch covered by image-space polygons (shapely), in [0, 1]."""
    import shapely

    geoms = [g for g in polygons_px if g is not None and not g.is_empty]
    if not geoms:
        return np.zeros((grid, grid), np.float32)
    u = shapely.union_all(geoms)
    sw, sh = width / grid, height / grid
    j, i = np.meshgrid(np.arange(grid), np.arange(grid))
    cells = shapely.box(j * sw, i * sh, (j + 1) * sw, (i + 1) * sh)  # row-major, one call for all
    return (shapely.area(shapely.intersection(cells, u)) / (sw * sh)).astype(np.float32)
