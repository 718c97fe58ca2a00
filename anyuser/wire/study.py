"""``anyuser.study/1``: one participant's one task of a user study, as the tablet page records it
(only with the participant's consent) and ``anyuser study report`` reads it.

Nothing personal: a participant code and a group label, never a name; the photo kept is the
robot's (or the one the participant took of the room), for the expert's fidelity rating. The
drawing, the plan and the executed path are in that photo's pixels.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

from anyuser.errors import ValidationError
from anyuser.wire.decode import decode_json, error_from_msgspec

STUDY_SCHEMA = "anyuser.study/1"
QUESTIONS = ("ease", "confidence", "understood", "satisfaction")  # five-point, after each task
MAX_STUDY_BYTES = 16 * 1024 * 1024  # the photo in base64 and the drawing

Code = Annotated[str, Meta(pattern=r"^[A-Za-z0-9_-]{1,32}$")]
Label = Annotated[str, Meta(min_length=1, max_length=64)]
Count = Annotated[int, Meta(ge=0, le=10_000)]
Likert = Annotated[int, Meta(ge=1, le=5)]
Px = Annotated[list[Annotated[list[float], Meta(min_length=2, max_length=2)]], Meta(max_length=100_000)]


class Attempts(msgspec.Struct, forbid_unknown_fields=True):
    """What the participant changed before the instruction was confirmed (Go accepted)."""

    undo: Count = 0
    clear: Count = 0
    restart: Count = 0  # a new photo, another robot or camera, their own photo: drawing again
    step_changes: Count = 0  # a step's macro changed in the read-back (not a sketch change)
    refused: Count = 0  # Go pressed and refused (the words of why were shown)


class Answers(msgspec.Struct, forbid_unknown_fields=True):
    """The five-point questions after the task (1: not at all … 5: completely); None: skipped."""

    ease: Likert | None = None
    confidence: Likert | None = None
    understood: Likert | None = None
    satisfaction: Likert | None = None


class StudyRecordMsg(msgspec.Struct, forbid_unknown_fields=True):
    """One task of one participant.

    ``spec_time_s``: from the task shown to the instruction confirmed (the paper's specification
    time); ``attempts``: 1 + every undo, clear and restart before it (the paper's "how often the
    sketch was modified or restarted before confirming", counting the first try as one).
    """

    consent: Literal[True]
    participant: Code
    group: Label
    task: Code
    robot: Label
    spec_time_s: Annotated[float, Meta(ge=0, le=86_400)]
    attempts: Attempts
    strokes: Annotated[list[Px], Meta(max_length=64)]
    words: Annotated[str, Meta(max_length=500)] | None = None
    job_id: Annotated[str, Meta(max_length=64)] | None = None
    job_state: Literal["completed", "partial", "cancelled", "failed", "interrupted"] | None = None
    segments: Annotated[list[dict[str, str | float | bool | None]], Meta(max_length=4096)] = msgspec.field(
        default_factory=list)
    plan_px: Annotated[list[Px], Meta(max_length=4096)] = msgspec.field(default_factory=list)
    keepouts_px: Annotated[list[Px], Meta(max_length=64)] = msgspec.field(default_factory=list)
    executed_px: Px = msgspec.field(default_factory=list)
    answers: Answers = msgspec.field(default_factory=Answers)
    photo_b64: Annotated[str, Meta(max_length=MAX_STUDY_BYTES)] | None = None
    photo_media: Literal["image/png", "image/jpeg"] = "image/png"
    photo_size: Annotated[list[int], Meta(min_length=2, max_length=2)] | None = None
    t_ms: int = 0  # when it was recorded (set by the server)
    schema: Literal["anyuser.study/1"] = "anyuser.study/1"

    @property
    def attempts_total(self) -> int:
        a = self.attempts
        return 1 + a.undo + a.clear + a.restart


def parse_study_record(data: bytes | str | dict[str, Any]) -> StudyRecordMsg:
    """An ``anyuser.study/1`` record from JSON (or from the JSON object a server already decoded).

    Raises:
        ValidationError: Not one (code, message and the offending field, as for a job); a record
            without the participant's consent is refused (``consent``).
    """
    if isinstance(data, dict):
        raw: Any = data
    else:
        if len(data) > MAX_STUDY_BYTES + 1024 * 1024:
            raise ValidationError(f"a study record is at most {MAX_STUDY_BYTES} bytes",
                                  code="payload_too_large", field="$")
        raw = decode_json(data)
    if isinstance(raw, dict) and raw.get("consent") is not True:
        raise ValidationError("nothing is recorded without the participant's consent", code="no_consent",
                              field="consent")
    try:
        return msgspec.convert(raw, StudyRecordMsg)
    except msgspec.ValidationError as exc:
        err = error_from_msgspec(exc)
        raise ValidationError(err.message, code=err.code, field=err.field) from None
