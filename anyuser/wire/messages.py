"""Versioned wire messages (DESIGN §6) as msgspec structs: the one source of the formats.

The JSON Schema files in ``anyuser/wire/schemas/`` are generated from these structs
(``anyuser schema --write anyuser/wire/schemas``); a test checks the committed files match.
Validation with structured errors is in :mod:`anyuser.wire`.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

from anyuser.grounding.camera import CAMERA_SCHEMA
from anyuser.params import PARAM_RANGES, ExecutionParams
from anyuser.sketch import SKETCH_SCHEMA
from anyuser.wire.study import STUDY_SCHEMA, StudyRecordMsg

JOB_SCHEMA = "anyuser.job/1"
ACK_SCHEMA = "anyuser.ack/1"
ERROR_SCHEMA = "anyuser.error/1"
EVENT_SCHEMA = "anyuser.event/1"
RESULT_SCHEMA = "anyuser.result/1"
CONTROL_SCHEMA = "anyuser.control/1"
CONTROL_REPLY_SCHEMA = "anyuser.control_reply/1"
STATE_SCHEMA = "anyuser.state/1"
PHOTO_SCHEMA = "anyuser.photo/1"
JOBS_SCHEMA = "anyuser.jobs/1"
REGISTER_SCHEMA = "anyuser.register/1"
REGISTRATION_SCHEMA = "anyuser.registration/1"

MAX_STROKES = 64
MAX_POINTS_PER_STROKE = 10_000
MAX_IMAGE_SIDE_PX = 4096
MAX_IMAGE_BYTES = 10 * 1024 * 1024
MAX_TEXT_CHARS = 500
# A whole job message: the image's base64 (≤ 10 MiB decoded: ~13.4 MiB) and room for the rest;
# checked on the bytes before anything is decoded.
MAX_JOB_BYTES = 16 * 1024 * 1024
MAX_NAME_CHARS = 64  # robot, policy, macro, camera, action-set names; option keys
MAX_OPTION_CHARS = 4096  # a policy option's string value (a checkpoint path)


def _rng(name: str) -> Meta:
    lo, hi = PARAM_RANGES[name]
    return Meta(ge=lo, le=hi)


Point = tuple[float, float]
Stroke = Annotated[list[Point], Meta(min_length=2, max_length=MAX_POINTS_PER_STROKE)]
Side = Annotated[int, Meta(ge=1, le=MAX_IMAGE_SIDE_PX)]


class SketchMsg(msgspec.Struct, forbid_unknown_fields=True):
    """``anyuser.sketch/1``: strokes in image pixels, drawing order, optional timestamps, and
    optionally what each stroke is (``path``, the default; ``area``; ``keepout``: a closed
    outline the robot must never enter or clean)."""

    width: Side
    height: Side
    strokes: Annotated[list[Stroke], Meta(min_length=1, max_length=MAX_STROKES)]
    t_ms: list[list[float]] | None = None
    kinds: list[Literal["path", "area", "keepout", "sweep"]] | None = None
    schema: Literal["anyuser.sketch/1"] = "anyuser.sketch/1"


Name = Annotated[str, Meta(min_length=1, max_length=MAX_NAME_CHARS)]
# what becomes part of a key expression (a robot id, a camera name): no "*", "/", "$" nor a newline
# ("$" alone would let "id\n" through: Python's "$" matches before a final newline)
KeyName = Annotated[str, Meta(min_length=1, max_length=MAX_NAME_CHARS, pattern=r"^[A-Za-z0-9._-]+\Z")]
JobId = Annotated[str, Meta(pattern=r"^[A-Za-z0-9._-]{1,128}\Z")]
OptionValue = Annotated[str, Meta(max_length=MAX_OPTION_CHARS)] | int | float | bool


class ImageMsg(msgspec.Struct, forbid_unknown_fields=True):
    """The photo the sketch was drawn on, PNG or JPEG, base64."""

    data_b64: Annotated[str, Meta(max_length=4 * MAX_IMAGE_BYTES // 3 + 8)]
    media_type: Literal["image/png", "image/jpeg"] | None = None


class SnapshotMsg(msgspec.Struct, forbid_unknown_fields=True):
    """A photo the robot served earlier (``camera/<name>``), by camera name and snapshot id."""

    camera: KeyName
    id: Annotated[str, Meta(min_length=1, max_length=128)] | None = None


class CameraMsg(msgspec.Struct, forbid_unknown_fields=True):
    """``anyuser.camera/1``: pinhole intrinsics, T_world_camera, work-plane height."""

    width: Side
    height: Side
    fx: Annotated[float, Meta(gt=0)]
    fy: Annotated[float, Meta(gt=0)]
    cx: float
    cy: float
    T_world_camera: Annotated[list[Annotated[list[float], Meta(min_length=4, max_length=4)]],
                              Meta(min_length=4, max_length=4)]
    plane_z_m: float = 0.0
    name: Name = "camera"
    schema: Literal["anyuser.camera/1"] = "anyuser.camera/1"


def _params_struct() -> type[msgspec.Struct]:
    """``ParamsMsg`` derived from :class:`~anyuser.params.ExecutionParams`: every field optional
    (null or omitted: the robot's default), ranged fields bounded by ``PARAM_RANGES``."""
    hints = typing.get_type_hints(ExecutionParams)
    out: list[tuple[str, Any, Any]] = []
    for f in dataclasses.fields(ExecutionParams):
        if f.name in PARAM_RANGES:
            t: Any = Annotated[float, _rng(f.name)]
        elif hints[f.name] is str:
            t = Name
        else:
            t = hints[f.name]
        out.append((f.name, t | None, None))
    return msgspec.defstruct(
        "ParamsMsg", out, forbid_unknown_fields=True, module=__name__,
        namespace={"__doc__": "Execution parameters; omitted or null fields take the robot's defaults."})


# mypy cannot see a struct made at run time; to it, ParamsMsg is any Struct.
ParamsMsg: Any = _params_struct()


class PlanePointMsg(msgspec.Struct, forbid_unknown_fields=True):
    """One point of the photo whose work-plane coordinates are known (metres, world x, y)."""

    px: Point
    plane: Point


class OverrideMsg(msgspec.Struct, forbid_unknown_fields=True):
    """The user's choice of macro for one segment, instead of the policy's."""

    segment: Annotated[int, Meta(ge=0)]
    macro: Name


class JobMsg(msgspec.Struct, forbid_unknown_fields=True):
    """``anyuser.job/1``: a sketch job for one robot."""

    schema: Literal["anyuser.job/1"]
    sketch: SketchMsg
    job_id: JobId | None = None
    robot: KeyName | None = None
    image: ImageMsg | None = None
    snapshot: SnapshotMsg | None = None
    camera: CameraMsg | None = None
    plane_points: Annotated[list[PlanePointMsg], Meta(min_length=4, max_length=64)] | None = None
    text: Annotated[str, Meta(max_length=MAX_TEXT_CHARS)] | None = None
    policy: Name = "rules"
    policy_options: Annotated[dict[Name, OptionValue], Meta(max_length=16)] | None = None
    params: ParamsMsg = msgspec.field(default_factory=ParamsMsg)
    macro_overrides: Annotated[list[OverrideMsg], Meta(max_length=4096)] = msgspec.field(default_factory=list)
    # who submitted it, as the bridge that authenticated them says (the tablet: one id per page);
    # only they or an operator may cancel it or read it there
    owner: KeyName | None = None


class AckMsg(msgspec.Struct):
    """``anyuser.ack/1``: the job was accepted and journaled; ``queue_position`` jobs (running
    or waiting) are ahead of it."""

    job_id: str
    queue_position: int
    accepted_at_ms: int
    schema: Literal["anyuser.ack/1"] = "anyuser.ack/1"


class ErrorMsg(msgspec.Struct):
    """``anyuser.error/1``: why a request was refused."""

    code: str
    message: str
    field: str | None
    job_id: str | None = None
    details: dict[str, Any] | None = None  # figures behind the refusal (registration_failed)
    schema: Literal["anyuser.error/1"] = "anyuser.error/1"


class EventMsg(msgspec.Struct):
    """``anyuser.event/1``: one progress event of a job."""

    job_id: str
    seq: int
    type: str
    t_ms: int
    data: dict[str, Any] = msgspec.field(default_factory=dict)
    schema: Literal["anyuser.event/1"] = "anyuser.event/1"


class ResultMsg(msgspec.Struct):
    """``anyuser.result/1``: the outcome of a job."""

    job_id: str
    state: Literal["completed", "partial", "cancelled", "failed", "interrupted"]
    corners: int
    length_category: str
    segments: list[dict[str, Any]]
    trajectory: list[list[float]]
    metrics: dict[str, Any] = msgspec.field(default_factory=dict)
    # detours around what blocked a stroke (anyuser.execution.detour.Detour as a dict): optional, added
    # within version 1 (a client of before ignores it)
    detours: list[dict[str, Any]] = msgspec.field(default_factory=list)
    schema: Literal["anyuser.result/1"] = "anyuser.result/1"


class ControlMsg(msgspec.Struct, forbid_unknown_fields=True):
    """``anyuser.control/1``: cancel a job (the current one if no id), e-stop, or resume."""

    schema: Literal["anyuser.control/1"]
    command: Literal["cancel", "estop", "resume"]
    job_id: JobId | None = None


class ControlReplyMsg(msgspec.Struct):
    """``anyuser.control_reply/1``: what a control command did."""

    command: str
    ok: bool
    estopped: bool
    job_id: str | None = None
    detail: str = ""
    schema: Literal["anyuser.control_reply/1"] = "anyuser.control_reply/1"


class StateMsg(msgspec.Struct):
    """``anyuser.state/1``: a robot worker's state."""

    robot_id: str
    robot: str
    platform: str
    work_plane: str
    estopped: bool
    current_job: str | None
    queue: list[str]
    queue_max: int
    pose: list[float]
    cameras: list[str]
    default_params: dict[str, Any]
    policies: list[str] = msgspec.field(default_factory=list)  # what a job's ``policy`` may name
    # a robot with several work planes: each {name, z_m, cameras, active, detail}
    work_planes: list[dict[str, Any]] = msgspec.field(default_factory=list)
    schema: Literal["anyuser.state/1"] = "anyuser.state/1"


class PhotoMsg(msgspec.Struct):
    """``anyuser.photo/1``: a fresh photo from a robot's camera, with its model: the image
    users sketch on (submit with ``snapshot: {camera, id}``)."""

    id: str
    camera: CameraMsg
    image: ImageMsg
    t_ms: int
    schema: Literal["anyuser.photo/1"] = "anyuser.photo/1"


class JobsMsg(msgspec.Struct):
    """``anyuser.jobs/1``: the journal's jobs (with ``?job_id=ID``: that one, with its result)."""

    robot_id: str
    jobs: list[dict[str, Any]]
    schema: Literal["anyuser.jobs/1"] = "anyuser.jobs/1"


class RegisterMsg(msgspec.Struct, forbid_unknown_fields=True):
    """``anyuser.register/1``: register a user's photo to a robot snapshot (a preview of what a
    job with ``image`` + ``snapshot`` would be grounded through)."""

    image: ImageMsg
    snapshot: SnapshotMsg
    schema: Literal["anyuser.register/1"] = "anyuser.register/1"


class RegistrationMsg(msgspec.Struct):
    """``anyuser.registration/1``: the user photo's mapping to the robot's work plane.

    ``quality`` holds the figures the thresholds were checked against (inliers, rms_px,
    rms_m, spread, ...); ``robot_outline_px`` is the robot photo's view of the plane drawn
    into the user photo (user px), to show what was matched."""

    snapshot_id: str
    width: int
    height: int
    method: Literal["registration"]
    quality: dict[str, Any]
    H_robot_user: list[list[float]]
    H_plane_user: list[list[float]]
    robot_outline_px: list[list[float]]
    schema: Literal["anyuser.registration/1"] = "anyuser.registration/1"


MESSAGES: dict[str, type[msgspec.Struct]] = {
    SKETCH_SCHEMA: SketchMsg, CAMERA_SCHEMA: CameraMsg, JOB_SCHEMA: JobMsg, ACK_SCHEMA: AckMsg,
    ERROR_SCHEMA: ErrorMsg, EVENT_SCHEMA: EventMsg, RESULT_SCHEMA: ResultMsg,
    CONTROL_SCHEMA: ControlMsg, CONTROL_REPLY_SCHEMA: ControlReplyMsg, STATE_SCHEMA: StateMsg,
    PHOTO_SCHEMA: PhotoMsg, JOBS_SCHEMA: JobsMsg, REGISTER_SCHEMA: RegisterMsg,
    REGISTRATION_SCHEMA: RegistrationMsg, STUDY_SCHEMA: StudyRecordMsg,
}


def json_schema(schema_id: str) -> dict[str, Any]:
    """The JSON Schema of one message, generated from its struct."""
    doc = msgspec.json.schema(MESSAGES[schema_id])
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": f"https://anyuser.dev/schemas/{schema_id.replace('/', '-')}.json",
            "title": schema_id, **doc}
