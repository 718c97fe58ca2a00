"""Structure-aware fuzzing of the wire's parsers (issue 23): whatever arrives, the answer is one
of our structured errors (code, message, field) or a valid message, never another exception."""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import HealthCheck, given, settings

from anyuser.errors import AnyuserError
from anyuser.testing.fuzz import encoded, jobs, payloads, registers
from anyuser.wire import parse_job, parse_register

DEMO = Path(__file__).resolve().parents[2] / "anyuser" / "demos" / "living_room"
VALID = [json.dumps({"schema": "anyuser.job/1", "sketch": json.loads((DEMO / "sketch.json").read_text()),
                     "camera": json.loads((DEMO / "camera.json").read_text())}).encode(),
         b'{"schema": "anyuser.register/1", "image": {"data_b64": "QUJD", "media_type": "image/png"}, '
         b'"snapshot": {"camera": "room", "id": "x"}}']
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _structured(fn, payload: bytes) -> None:
    try:
        fn(payload)
    except AnyuserError as exc:
        assert exc.code and exc.message  # what a client is told: a code and why
        assert exc.field is None or isinstance(exc.field, str)


@FUZZ
@given(payloads(VALID))
def test_any_payload_gets_a_structured_answer_from_the_job_parser(payload):
    _structured(parse_job, payload)


@FUZZ
@given(encoded(jobs))
def test_a_job_shaped_message_gets_a_structured_answer(payload):
    _structured(parse_job, payload)


@FUZZ
@given(st_payload=payloads(VALID) | encoded(registers))
def test_any_payload_gets_a_structured_answer_from_the_registration_parser(st_payload):
    _structured(parse_register, st_payload)
