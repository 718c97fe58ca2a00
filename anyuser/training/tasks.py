"""Dataset samples as padded arrays the network trains on (built once, kept in memory).

Per sample: segments' points, geometry and place (:mod:`anyuser.model.inputs`), macro labels,
keypoint targets, the constraint class and the grounded region on the patch grid (for
"avoid the X" the keep-outs, for "the left half" the kept region), from the annotation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from anyuser.model.encoders import KP_TYPES
from anyuser.model.inputs import (
    GEOMETRY_DIM,
    POINTS,
    area_grid,
    keypoint_targets,
    patch_mask,
    sample_segments,
    segment_arrays,
)
from anyuser.model.net import CONSTRAINTS

IGNORE = -100


@dataclass
class TaskArrays:
    """Everything but the frozen features, for N samples padded to M segments."""

    ids: list[str]
    texts: list[str | None]
    points: np.ndarray  # N×M×P×2
    geometry: np.ndarray  # N×M×G
    ends: np.ndarray  # N×M×4
    seg_mask: np.ndarray  # N×M bool
    labels: np.ndarray  # N×M (IGNORE on padding)
    kp_cls: np.ndarray  # N×M×P
    kp_off: np.ndarray  # N×M×P×2
    constraint: np.ndarray  # N
    region: np.ndarray  # N×G²  in [0, 1]
    has_region: np.ndarray  # N bool
    area: np.ndarray  # N×G²  share of each patch inside the drawn areas
    meta: list[dict[str, Any]]
    check_under: int = -1  # the vocabulary id of check_under (perception augmentation)
    cover_area: int = -1  # the vocabulary id of cover_area (areas meet no obstacle on a route)
    forward: int = -1  # the vocabulary id of forward

    def __len__(self) -> int:
        return len(self.ids)


def _region_px(sample: Any) -> list[Any]:
    """The annotated region in image px: the keep-outs (avoid), or the kept region (half)."""
    import shapely
    from shapely.geometry import shape

    from anyuser.grounding.camera import CameraModel

    cam = CameraModel.from_dict({**sample.camera, "schema": "anyuser.camera/1"})
    if sample.constraint == "avoid":
        geoms = [shape(k) for k in sample.intended.get("keepouts") or []]
    elif sample.constraint == "half" and sample.intended.get("region"):
        geoms = [shape(sample.intended["region"])]
    else:
        return []
    out = []
    for g in geoms:
        for poly in getattr(g, "geoms", [g]):
            if poly.geom_type != "Polygon" or poly.is_empty:
                continue
            try:
                out.append(shapely.Polygon(cam.plane_to_pixel(np.asarray(poly.exterior.coords))).buffer(0))
            except Exception:  # a polygon partly behind the camera: not in the photo
                continue
    return out


def build(samples: list[Any], vocab: tuple[str, ...], grid: int = 14) -> TaskArrays:
    """Arrays for ``samples`` (each keeps all its segments)."""
    n = len(samples)
    m = max((len(s.segments) for s in samples), default=1)
    a = TaskArrays([s.id for s in samples], [s.text for s in samples],
                   np.zeros((n, m, POINTS, 2), np.float32), np.zeros((n, m, GEOMETRY_DIM), np.float32),
                   np.zeros((n, m, 4), np.float32), np.zeros((n, m), bool), np.full((n, m), IGNORE, np.int64),
                   np.zeros((n, m, POINTS), np.int64), np.zeros((n, m, POINTS, 2), np.float32),
                   np.zeros(n, np.int64), np.zeros((n, grid * grid), np.float32), np.zeros(n, bool),
                   np.zeros((n, grid * grid), np.float32), [])
    for i, s in enumerate(samples):
        w, h = s.sketch["width"], s.sketch["height"]
        segs = sample_segments(s)
        pts, geo, ends = segment_arrays(segs, w, h, float(s.camera.get("plane_z_m", 0.0)))
        a.area[i] = area_grid(segs, w, h, grid)
        k = len(s.segments)
        a.points[i, :k], a.geometry[i, :k], a.ends[i, :k] = pts, geo, ends
        a.seg_mask[i, :k] = True
        for j, seg in enumerate(s.segments):
            a.labels[i, j] = vocab.index(seg.macro) if seg.macro in vocab else IGNORE
            a.kp_cls[i, j], a.kp_off[i, j] = keypoint_targets(seg, KP_TYPES)
        a.constraint[i] = CONSTRAINTS.index(s.constraint) if s.constraint in CONSTRAINTS else 0
        if s.constraint in ("avoid", "half"):
            region = _region_px(s)
            if region:
                a.region[i] = patch_mask(region, w, h, grid).ravel()
                a.has_region[i] = True
        if "check_under" in vocab:
            a.check_under = vocab.index("check_under")
        a.cover_area = vocab.index("cover_area") if "cover_area" in vocab else -1
        a.forward = vocab.index("forward") if "forward" in vocab else -1
        a.meta.append({"length": s.length_category, "constraint": s.constraint,
                       "template": s.text_template, "instruction_class": s.instruction_class})
    return a
