"""Issue 23, finding 10 (in part): the tablet's plan overlay bounds its text and refuses a NaN
registration matrix, each with the field that is wrong (nothing is planned)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from anyuser.errors import ValidationError
from anyuser.service.tablet.plan import plan_payload
from anyuser.wire.messages import MAX_TEXT_CHARS

ROOT = Path(__file__).resolve().parents[2]
SKETCH = json.loads((ROOT / "examples/sketches/line.json").read_text())
CAMERA = json.loads((ROOT / "anyuser/demos/living_room/camera.json").read_text())


def test_a_plan_with_words_and_a_camera_works():
    out = plan_payload({"sketch": SKETCH, "camera": CAMERA, "text": "mop along here"})
    assert out["segments"]


def test_text_over_the_protocols_limit_is_refused():
    with pytest.raises(ValidationError) as e:
        plan_payload({"sketch": SKETCH, "camera": CAMERA, "text": "mop " * MAX_TEXT_CHARS})
    assert e.value.field == "text"


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_a_registration_matrix_with_nan_or_inf_is_refused(bad):
    reg = {"H_plane_user": [[1, 0, 0], [0, 1, 0], [0, 0, bad]], "robot_outline_px": [[0, 0], [640, 480]]}
    with pytest.raises(ValidationError) as e:
        plan_payload({"sketch": SKETCH, "registration": reg})
    assert e.value.field == "registration.H_plane_user"


def test_a_registration_matrix_of_the_wrong_shape_is_refused():
    reg = {"H_plane_user": [[1, 0], [0, 1]], "robot_outline_px": [[0, 0], [640, 480]]}
    with pytest.raises(ValidationError) as e:
        plan_payload({"sketch": SKETCH, "registration": reg})
    assert e.value.field == "registration"
