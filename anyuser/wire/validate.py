"""Job validation: wire JSON → a validated :class:`Job`, or a structured error.

The message structs live in :mod:`anyuser.wire.messages` (re-exported here). Validation
turns every problem into a :class:`JobError` with ``code``, ``message`` and the
offending ``field``; nothing is changed by a rejected job.
"""

from __future__ import annotations

import base64
import binascii
import io
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np

from anyuser.errors import CameraError, JobError, ValidationError
from anyuser.grounding.camera import CAMERA_SCHEMA, CameraModel
from anyuser.grounding.homography import Grounding, PlaneHomography
from anyuser.params import ExecutionParams
from anyuser.sketch import SKETCH_SCHEMA, SegmentationConfig, Sketch
from anyuser.wire.decode import decode_json, error_from_msgspec
from anyuser.wire.messages import (
    ACK_SCHEMA,
    ERROR_SCHEMA,
    EVENT_SCHEMA,
    JOB_SCHEMA,
    MAX_IMAGE_BYTES,
    MAX_IMAGE_SIDE_PX,
    MAX_JOB_BYTES,
    MAX_POINTS_PER_STROKE,
    MAX_STROKES,
    MAX_TEXT_CHARS,
    MESSAGES,
    RESULT_SCHEMA,
    AckMsg,
    CameraMsg,
    ErrorMsg,
    EventMsg,
    ImageMsg,
    JobMsg,
    PlanePointMsg,
    RegisterMsg,
    RegistrationMsg,
    ResultMsg,
    SketchMsg,
    json_schema,
)

__all__ = [
    "ACK_SCHEMA", "ERROR_SCHEMA", "EVENT_SCHEMA", "JOB_SCHEMA", "MAX_IMAGE_BYTES", "MAX_IMAGE_SIDE_PX",
    "MAX_JOB_BYTES", "MAX_POINTS_PER_STROKE", "MAX_STROKES", "MAX_TEXT_CHARS", "MESSAGES",
    "RESULT_SCHEMA", "AckMsg", "CameraMsg", "ErrorMsg", "EventMsg", "Job", "JobError", "JobMsg",
    "PlanePointMsg", "RegisterMsg", "RegistrationMsg", "ResultMsg", "SketchMsg", "encode", "error_message",
    "json_schema", "parse_camera", "parse_job", "parse_plane_points", "parse_register", "parse_sketch",
]

@dataclass(frozen=True)
class Job:
    """A validated job.

    Attributes:
        sketch: The strokes.
        job_id: Client job id, if the client gave one.
        robot: Robot type the job names, if any.
        camera: Camera model of the image, if given.
        image_png: The photo as given (PNG/JPEG bytes), if any.
        snapshot: Snapshot reference (camera name, id): the photo is the robot's, or,
            with ``image_png`` (and no camera or plane points), the robot photo the user's
            own photo is registered to (:attr:`registers`).
        text: The language cue.
        policy: Policy name.
        params: Parameter overrides given by the job (only the fields it set).
        overrides: Macro per segment index chosen by the user.
        plane: The photo's plane mapping from four or more ``plane_points`` (no camera model).
        policy_options: The options the job asks its policy to run with (a worker accepts
            only those it was started with: ``anyuser serve --policy-option``).
        owner: Who submitted it, as the bridge that authenticated them says (None: not said).
    """

    sketch: Sketch
    job_id: str | None = None
    robot: str | None = None
    camera: CameraModel | None = None
    image_png: bytes | None = None
    snapshot: tuple[str, str | None] | None = None
    text: str | None = None
    policy: str = "rules"
    params: dict[str, Any] = field(default_factory=dict)
    overrides: dict[int, str] = field(default_factory=dict)
    plane: PlaneHomography | None = None
    policy_options: dict[str, Any] = field(default_factory=dict)
    owner: str | None = None

    @property
    def registers(self) -> bool:
        """The job's photo is the user's own, to be registered to the robot snapshot it names."""
        return self.image_png is not None and self.snapshot is not None and self.grounding is None

    @property
    def grounding(self) -> Grounding | None:
        """What the job itself grounds its sketch through (a camera model, or point pairs)."""
        return self.camera if self.camera is not None else self.plane

    def execution_params(self, defaults: dict[str, Any] | None = None) -> ExecutionParams:
        """ExecutionParams: paper defaults, then ``defaults`` (the robot's), then the job's."""
        return ExecutionParams().updated(**{**(defaults or {}), **self.params})


def _check_strokes(sk: SketchMsg, prefix: str) -> Sketch:
    arrays = [np.asarray(s, dtype=float) for s in sk.strokes]
    every = np.concatenate(arrays) if arrays else np.zeros((0, 2))
    # all points at once (a submission's check is on the ack's path); stroke by stroke only to
    # name the first bad point
    if (np.isfinite(every).all() and (every[:, 0] >= 0).all() and (every[:, 0] <= sk.width).all()
            and (every[:, 1] >= 0).all() and (every[:, 1] <= sk.height).all()):
        strokes = arrays
    else:
        strokes = _checked_strokes(arrays, sk, prefix)
    return _with_times_and_kinds(strokes, sk, prefix)


def _checked_strokes(arrays: list[np.ndarray], sk: SketchMsg, prefix: str) -> list[np.ndarray]:
    strokes = []
    for i, arr in enumerate(arrays):
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            j = int(np.argmax(bad))
            raise JobError("numbers must be finite", code="non_finite",
                           field=f"{prefix}strokes[{i}][{j}]")
        out = (arr[:, 0] < 0) | (arr[:, 0] > sk.width) | (arr[:, 1] < 0) | (arr[:, 1] > sk.height)
        if out.any():
            j = int(np.argmax(out))
            raise JobError(f"point {arr[j].tolist()} lies outside the {sk.width}x{sk.height} "
                           f"image", code="point_outside_image", field=f"{prefix}strokes[{i}][{j}]")
        strokes.append(arr)
    return strokes


def _with_times_and_kinds(strokes: list[np.ndarray], sk: SketchMsg, prefix: str) -> Sketch:
    ts = None
    if sk.t_ms is not None:
        if len(sk.t_ms) != len(sk.strokes):
            raise JobError("t_ms needs one array per stroke", code="invalid_value",
                           field=f"{prefix}t_ms")
        ts = []
        for i, (t, s) in enumerate(zip(sk.t_ms, sk.strokes, strict=True)):
            tt = np.asarray(t, dtype=float)
            if len(tt) != len(s) or not np.isfinite(tt).all() or np.any(np.diff(tt) < 0):
                raise JobError("t_ms must have one finite, non-decreasing time per point",
                               code="invalid_value", field=f"{prefix}t_ms[{i}]")
            ts.append(tt)
    kinds = None
    if sk.kinds is not None:
        if len(sk.kinds) != len(sk.strokes):
            raise JobError("kinds needs one entry per stroke", code="invalid_value", field=f"{prefix}kinds")
        kinds = tuple(sk.kinds)
        _check_keepouts(strokes, kinds, prefix)
    return Sketch(sk.width, sk.height, tuple(strokes), None if ts is None else tuple(ts), kinds)


def _check_keepouts(strokes: list[np.ndarray], kinds: tuple[str, ...], prefix: str) -> None:
    """A keep-out is a closed outline, and it may not cover the whole of an area to clean."""
    import shapely

    from anyuser.sketch.pen import is_closed

    cfg = SegmentationConfig()
    keep = []
    for i, (P, kind) in enumerate(zip(strokes, kinds, strict=True)):
        if kind != "keepout":
            continue
        if not is_closed(P, cfg.close_gap_frac, cfg.loop_area_frac):
            raise JobError(f"keep-out stroke {i} is not a closed outline (its end must come back near "
                           f"its start)", code="keepout_not_closed", field=f"{prefix}strokes[{i}]")
        keep.append(shapely.Polygon(P).buffer(0))
    if not keep:
        return
    no_go = shapely.union_all(keep)
    for i, (P, kind) in enumerate(zip(strokes, kinds, strict=True)):
        if kind == "keepout" or len(P) < 3:
            continue
        region = shapely.Polygon(P).buffer(0)
        if (kind == "area" or is_closed(P, cfg.close_gap_frac, cfg.loop_area_frac)) and region.area > 0 \
                and no_go.covers(region):
            raise JobError(f"the keep-outs cover all of area stroke {i}: nothing would be cleaned",
                           code="keepout_covers_area", field=f"{prefix}kinds")


def _schema_check(obj: Any, expected: str, *, required: bool) -> None:
    if not isinstance(obj, dict):
        raise JobError("expected a JSON object", code="invalid_type", field="$")
    if "schema" not in obj:
        if required:
            raise JobError("missing field 'schema'", code="missing_field", field="schema")
        return
    if obj["schema"] != expected:
        raise JobError(f"unsupported schema {obj['schema']!r}; this version reads {expected!r}",
                       code="unsupported_schema", field="schema")


def parse_sketch(data: bytes | str) -> Sketch:
    """Parse and validate an ``anyuser.sketch/1`` document.

    Raises:
        JobError: With ``code`` and ``field``.
    """
    obj = decode_json(data)
    _schema_check(obj, SKETCH_SCHEMA, required=False)
    try:
        msg = msgspec.convert(obj, SketchMsg)
    except msgspec.ValidationError as exc:
        raise error_from_msgspec(exc, "sketch") from None
    return _check_strokes(msg, "sketch.")


def parse_camera(data: bytes | str) -> CameraModel:
    """Parse and validate an ``anyuser.camera/1`` document."""
    obj = decode_json(data)
    _schema_check(obj, CAMERA_SCHEMA, required=False)
    try:
        msgspec.convert(obj, CameraMsg)
    except msgspec.ValidationError as exc:
        raise error_from_msgspec(exc, "camera") from None
    return CameraModel.from_dict(obj)


def parse_plane_points(data: bytes | str, width: int, height: int) -> PlaneHomography:
    """Parse a plane-points file (the job's ``plane_points``: a JSON list of
    ``{"px": [u, v], "plane": [x, y]}``, four or more) into the photo's plane mapping.

    Raises:
        JobError: Malformed, outside the image, or degenerate (``degenerate_plane_points``).
    """
    obj = decode_json(data)
    try:
        pts = msgspec.convert(obj, list[PlanePointMsg])
    except msgspec.ValidationError as exc:
        raise error_from_msgspec(exc, "plane_points") from None
    return _plane(pts, width, height)


def _plane(pts: list[PlanePointMsg], width: int, height: int) -> PlaneHomography:
    if len(pts) < 4:
        raise JobError(f"four or more plane points are needed, got {len(pts)}",
                       code="degenerate_plane_points", field="plane_points")
    uv = np.array([p.px for p in pts], float)
    out = (uv[:, 0] < 0) | (uv[:, 0] > width) | (uv[:, 1] < 0) | (uv[:, 1] > height)
    if out.any():
        raise JobError("a plane point lies outside the image", code="point_outside_image",
                       field=f"plane_points[{int(np.argmax(out))}].px")
    try:
        return PlaneHomography(width, height, uv, np.array([p.plane for p in pts], float))
    except CameraError as exc:
        raise JobError(exc.message, code=exc.code, field="plane_points") from None


def _decode_image(img: ImageMsg) -> tuple[bytes, tuple[int, int]]:
    from PIL import Image, UnidentifiedImageError

    try:
        raw = base64.b64decode(img.data_b64, validate=True)
    except (binascii.Error, ValueError):
        raise JobError("image.data_b64 is not valid base64", code="image_invalid",
                       field="image.data_b64") from None
    if len(raw) > MAX_IMAGE_BYTES:
        raise JobError(f"image is {len(raw)} bytes; the limit is {MAX_IMAGE_BYTES}",
                       code="image_too_large", field="image.data_b64")
    try:
        with Image.open(io.BytesIO(raw)) as im:
            size = im.size
            if max(size) > MAX_IMAGE_SIDE_PX:
                raise JobError(f"image is {size[0]}x{size[1]} px; the limit is "
                               f"{MAX_IMAGE_SIDE_PX} px a side", code="image_too_large",
                               field="image.data_b64")
            if im.format not in ("PNG", "JPEG"):
                raise JobError(f"image format {im.format} is not PNG or JPEG",
                               code="image_invalid", field="image.data_b64")
            im.load()
    except JobError:
        raise
    except (UnidentifiedImageError, Image.DecompressionBombError, OSError, SyntaxError, ValueError) as exc:
        raise JobError(f"image does not decode: {exc}", code="image_invalid",
                       field="image.data_b64") from None
    return raw, size


def _check_grounded(sketch: Sketch, grounding: Any) -> None:
    """Every stroke point lands on the work plane (below the horizon), so an accepted job can be
    grounded when it runs (a snapshot job is checked against the robot's photo when it is made)."""
    if sketch.strokes:
        try:  # all points at once; stroke by stroke only to name the first that fails
            grounding.pixel_to_plane(np.concatenate(sketch.strokes), field_name="sketch.strokes")
            return
        except CameraError:
            pass
    for i, stroke in enumerate(sketch.strokes):
        try:
            grounding.pixel_to_plane(stroke, field_name=f"sketch.strokes[{i}]")
        except CameraError as exc:
            raise JobError(f"stroke {i}: {exc.message}", code=exc.code, field=exc.field) from None


def parse_job(data: bytes | str, *, catalog: Any = None, robot_names: Any = None) -> Job:
    """Parse and validate an ``anyuser.job/1`` message.

    Args:
        data: The JSON text.
        catalog: Plugin catalog to check robot and macro names against (the process
            catalog if omitted).
        robot_names: Names the ``robot`` field may take (a worker: its id and robot name);
            default the catalog's robot names.

    Raises:
        JobError: The first problem found, with ``code``, ``message`` and ``field``.
    """
    if len(data) > MAX_JOB_BYTES:
        raise JobError(f"the job is {len(data)} bytes; the limit is {MAX_JOB_BYTES}",
                       code="payload_too_large", field="$")
    obj = decode_json(data)
    _schema_check(obj, JOB_SCHEMA, required=True)
    try:
        msg = msgspec.convert(obj, JobMsg)
    except msgspec.ValidationError as exc:
        raise error_from_msgspec(exc) from None
    _schema_check(obj["sketch"], SKETCH_SCHEMA, required=False)
    sketch = _check_strokes(msg.sketch, "sketch.")
    from anyuser.plugins import get_catalog
    from anyuser.policy.base import policy_names

    cat = catalog or get_catalog()
    names = list(robot_names) if robot_names is not None else cat.robots.names()
    if msg.robot is not None and msg.robot not in names:
        raise JobError(f"unknown robot {msg.robot!r}; known: {', '.join(names)}",
                       code="unknown_robot", field="robot")
    if msg.policy not in policy_names():
        raise JobError(f"unknown policy {msg.policy!r}; known: {', '.join(policy_names())}",
                       code="unknown_policy", field="policy")
    overrides: dict[int, str] = {}
    for i, o in enumerate(msg.macro_overrides):
        if o.macro not in cat.macros:
            raise JobError(f"unknown macro {o.macro!r}; known: {', '.join(cat.macros.names())}",
                           code="unknown_macro", field=f"macro_overrides[{i}].macro")
        overrides[o.segment] = o.macro
    image, camera = None, None
    if msg.image is not None:
        image, size = _decode_image(msg.image)
        if size != (sketch.width, sketch.height):
            raise JobError(f"sketch is {sketch.width}x{sketch.height} but the image is "
                           f"{size[0]}x{size[1]}", code="size_mismatch", field="sketch.width")
    if msg.camera is not None:
        try:
            camera = CameraModel.from_dict(obj["camera"])
        except CameraError as exc:
            raise JobError(exc.message, code=exc.code, field=f"camera.{exc.field}") from None
        if (camera.width, camera.height) != (sketch.width, sketch.height):
            raise JobError("camera resolution differs from the sketch's image",
                           code="size_mismatch", field="camera.width")
    plane = None
    if msg.plane_points is not None:
        if camera is not None:
            raise JobError("give a camera model or plane points, not both", code="invalid_value",
                           field="plane_points")
        plane = _plane(msg.plane_points, sketch.width, sketch.height)
    if camera is not None or plane is not None:
        _check_grounded(sketch, camera if camera is not None else plane)
    if msg.snapshot is not None and (camera is not None or plane is not None):
        raise JobError("a snapshot job is grounded by the robot's photo (or, with an image, by "
                       "registering it to that photo): give no camera or plane points with it",
                       code="invalid_value", field="snapshot")
    params = {k: getattr(msg.params, k) for k in msg.params.__struct_fields__
              if getattr(msg.params, k) is not None}
    if "action_set" in params and params["action_set"] not in (sets := cat.action_set_names()):
        raise JobError(f"unknown action set {params['action_set']!r}; known: {', '.join(sets)}",
                       code="unknown_action_set", field="params.action_set")
    snapshot = None if msg.snapshot is None else (msg.snapshot.camera, msg.snapshot.id)
    return Job(sketch, msg.job_id, msg.robot, camera, image, snapshot, msg.text, msg.policy,
               params, overrides, plane, dict(msg.policy_options or {}), msg.owner)


def enc_hook(obj: Any) -> Any:
    """What msgspec does not encode by itself: numpy scalars and arrays (a plugin's figures, a
    robot's pose) become Python numbers and lists, instead of failing the job mid-macro."""
    if hasattr(obj, "tolist") and callable(obj.tolist):
        return obj.tolist()
    raise NotImplementedError(f"cannot encode {type(obj).__name__}")


def encode(msg: msgspec.Struct) -> bytes:
    """Serialise a wire message to JSON bytes."""
    return msgspec.json.encode(msg, enc_hook=enc_hook)


def error_message(exc: ValidationError, job_id: str | None = None) -> ErrorMsg:
    """The ``anyuser.error/1`` message for an error (with its ``details``, if it has any)."""
    details = exc.to_dict().get("details")
    return ErrorMsg(exc.code, exc.message, exc.field, job_id, details)


def parse_register(data: bytes | str) -> tuple[bytes, tuple[str, str | None]]:
    """Parse an ``anyuser.register/1`` request: (the user's photo, (camera, snapshot id)).

    Raises:
        JobError: Malformed, or the image is invalid or too large.
    """
    obj = decode_json(data)
    _schema_check(obj, "anyuser.register/1", required=True)
    try:
        msg = msgspec.convert(obj, RegisterMsg)
    except msgspec.ValidationError as exc:
        raise error_from_msgspec(exc) from None
    image, _ = _decode_image(msg.image)
    return image, (msg.snapshot.camera, msg.snapshot.id)
