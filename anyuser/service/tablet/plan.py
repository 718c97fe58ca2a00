"""The plan overlay the tablet page draws while the user sketches (nothing moves)."""

from __future__ import annotations

import json
from typing import Any

from anyuser.errors import ValidationError
from anyuser.wire.messages import MAX_TEXT_CHARS


def _finite(value: Any, field: str) -> Any:
    """A list of numbers as an array, every one finite (a NaN matrix would plan nonsense)."""
    import numpy as np

    try:
        arr = np.asarray(value, float)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{field} must be numbers", code="invalid_value", field=field) from exc
    if not np.isfinite(arr).all():
        raise ValidationError(f"{field} holds a NaN or an infinity", code="invalid_value", field=field)
    return arr


def plan_payload(body: dict[str, Any], defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """The plan overlay for a sketch on a photo: segments (px polylines) and their macros, and
    the arrowheads that end paths (drawn as direction marks, not driven)."""
    from anyuser.grounding.homography import PlaneHomography
    from anyuser.params import ExecutionParams
    from anyuser.pipeline import plan
    from anyuser.viz import macro_color
    from anyuser.wire import parse_camera, parse_sketch

    text = body.get("text")
    if text is not None and (not isinstance(text, str) or len(text) > MAX_TEXT_CHARS):
        raise ValidationError(f"text must be a string of at most {MAX_TEXT_CHARS} characters",
                              code="invalid_value", field="text")
    sketch = parse_sketch(json.dumps(body["sketch"]))
    grounding: Any = parse_camera(json.dumps({**body["camera"], "schema": "anyuser.camera/1"})) \
        if body.get("camera") else None
    if grounding is None and body.get("registration"):  # the user's own photo, as registered
        reg = body["registration"]
        H, outline = (_finite(reg.get(k), f"registration.{k}") for k in ("H_plane_user", "robot_outline_px"))
        if H.size != 9 or outline.size < 2 or outline.size % 2:
            raise ValidationError("registration.H_plane_user must be 3×3 and robot_outline_px [[u, v], …]",
                                  code="invalid_value", field="registration")
        grounding = PlaneHomography.from_matrix(sketch.width, sketch.height, H, outline,
                                                source="registration")
    params = ExecutionParams().updated(**(defaults or {}))
    p = plan(sketch, grounding=grounding, params=params, policy=str(body.get("policy") or "rules"), text=text)
    return {"corners": p.segmentation.corners, "length_category": p.segmentation.length_category,
            "segments": [{"index": s.index, "points": [[round(float(u), 1), round(float(v), 1)]
                                                       for u, v in s.polyline],
                          "is_area": s.is_area, "macro": d.macro, "confidence": round(d.confidence, 3),
                          "color": css_rgb(macro_color(d.macro)),
                          **_size(s, grounding)}
                         for s, d in zip(p.segmentation.segments, p.decisions, strict=True)],
            "macros": offered_macros(params.action_set),
            "arrowheads": [h.to_dict() for h in p.segmentation.arrowheads],
            "keepouts": [[[round(float(u), 1), round(float(v), 1)] for u, v in k.polygon]
                         for k in p.segmentation.keepouts]}


def _size(segment: Any, grounding: Any) -> dict[str, float]:
    """How long a path segment is, or how large an area, on the work plane (the read-back's
    "go forward 1.2 m"); nothing when the sketch is not grounded or leaves the plane."""
    import shapely

    from anyuser.errors import AnyuserError

    if grounding is None:
        return {}
    try:
        xy = grounding.pixel_to_plane(segment.polyline)
    except AnyuserError:
        return {}
    if segment.is_area and len(xy) >= 3:
        return {"area_m2": round(float(shapely.Polygon(xy).buffer(0).area), 2)}
    return {"length_m": round(float(shapely.LineString(xy).length), 2)} if len(xy) >= 2 else {}


def offered_macros(action_set: str) -> list[dict[str, Any]]:
    """The macros a user may choose for a segment instead of the policy's (the job's
    ``macro_overrides``): those of the job's action resolution, with their category, turn and
    colour, in the catalog's order."""
    from anyuser.plugins import get_catalog
    from anyuser.viz import macro_color

    cat = get_catalog()
    out = []
    for name, reg in cat.macros.items():
        spec = reg.spec
        if action_set in spec.action_sets:
            out.append({"name": name, "category": spec.category, "turn_deg": spec.turn_deg,
                        "regressed": spec.regressed, "description": spec.description,
                        "color": css_rgb(macro_color(name, cat))})
    return out


def css_rgb(rgb: tuple[int, int, int]) -> str:
    """A colour as the page's canvas takes it."""
    return "rgb({},{},{})".format(*rgb)
