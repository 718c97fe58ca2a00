from __future__ import annotations

import base64
import copy
import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from anyuser.cli import main
from anyuser.wire import MESSAGES, Job, JobError, json_schema, parse_job, parse_sketch

ROOT = Path(__file__).resolve().parents[2]


def png(w: int, h: int) -> str:
    buf = io.BytesIO()
    Image.new("RGB", (w, h), (200, 100, 50)).save(buf, "PNG")
    return base64.b64encode(buf.getvalue()).decode()


GOOD = {"schema": "anyuser.job/1", "job_id": "j-1", "robot": "kinematic",
        "sketch": {"width": 64, "height": 48, "strokes": [[[1, 2], [30, 4], [30, 40]]]},
        "image": {"data_b64": png(64, 48)}, "text": "mop here", "policy": "rules",
        "params": {"d_step_m": 0.02, "mode": "closed_loop"},
        "macro_overrides": [{"segment": 0, "macro": "forward"}]}


def with_(path: str, value):
    job = copy.deepcopy(GOOD)
    *parents, leaf = path.split(".")
    node = job
    for p in parents:
        node = node[p]
    if value is DELETE:
        del node[leaf]
    else:
        node[leaf] = value
    return json.dumps(job)


DELETE = object()


def _camera(eye, target, **change):
    from anyuser.grounding.camera import CameraModel

    return {**CameraModel.look_at(eye, target, width=64, height=48).to_dict(), **change}


def _far_camera():
    cam = _camera(*TOP)
    cam["T_world_camera"][0][3] = 1e6
    return cam


TOP = ((1.0, 0.0, 3.0), (1.0, 0.01, 0.0))  # looking down at the floor: every pixel lands on it
LEVEL = ((0.0, 0.0, 1.0), (5.0, 0.0, 0.9))  # looking almost level: the top rows see the sky


def _png_header_only(w: int, h: int) -> str:
    """A PNG whose header claims w × h pixels (a decompression bomb's shape), no pixel data."""
    import struct
    import zlib

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    chunk = struct.pack(">I", len(ihdr)) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    return base64.b64encode(b"\x89PNG\r\n\x1a\n" + chunk).decode()

BAD = [
    ("not json", "{\"schema\": ", "invalid_json", "$"),
    ("list not object", "[1, 2]", "invalid_type", "$"),
    ("unknown schema version", with_("schema", "anyuser.job/2"), "unsupported_schema", "schema"),
    ("missing schema", with_("schema", DELETE), "missing_field", "schema"),
    ("missing sketch", with_("sketch", DELETE), "missing_field", "sketch"),
    ("missing strokes", with_("sketch.strokes", DELETE), "missing_field", "sketch.strokes"),
    ("empty sketch", with_("sketch.strokes", []), "empty_sketch", "sketch.strokes"),
    ("one-point stroke", with_("sketch.strokes", [[[1, 2]]]), "stroke_too_short", "sketch.strokes[0]"),
    ("NaN", json.dumps(GOOD).replace("[30, 4]", "[30, NaN]"), "non_finite", "sketch.strokes[0][1][1]"),
    ("Infinity", json.dumps(GOOD).replace("[30, 4]", "[Infinity, 4]"), "non_finite",
     "sketch.strokes[0][1][0]"),
    ("1e999", json.dumps(GOOD).replace("[30, 4]", "[30, 1e999]"), "non_finite", None),
    ("point outside", with_("sketch.strokes", [[[1, 2], [65, 4]]]), "point_outside_image",
     "sketch.strokes[0][1]"),
    ("negative point", with_("sketch.strokes", [[[1, 2], [-1, 4]]]), "point_outside_image",
     "sketch.strokes[0][1]"),
    ("65 strokes", with_("sketch.strokes", [[[1, 2], [3, 4]]] * 65), "too_many_strokes", "sketch.strokes"),
    ("10001 points", with_("sketch.strokes", [[[1, 2]] * 10_001]), "stroke_too_long", "sketch.strokes[0]"),
    ("image not decodable", with_("image", {"data_b64": base64.b64encode(b"hello").decode()}),
     "image_invalid", "image.data_b64"),
    ("image not base64", with_("image", {"data_b64": "***"}), "image_invalid", "image.data_b64"),
    ("image too wide", with_("image", {"data_b64": png(4097, 2)}), "image_too_large", "image.data_b64"),
    ("image over 10 MB", with_("image", {"data_b64": base64.b64encode(
        b"\x89PNG" + bytes(10 * 2**20)).decode()}), "image_too_large", "image.data_b64"),
    ("image size mismatch", with_("image", {"data_b64": png(32, 48)}), "size_mismatch", "sketch.width"),
    ("sketch wider than 4096", with_("sketch.width", 5000), "image_too_large", "sketch.width"),
    ("text over 500", with_("text", "x" * 501), "text_too_long", "text"),
    ("unknown robot", with_("robot", "r2d2"), "unknown_robot", "robot"),
    ("unknown policy", with_("policy", "oracle"), "unknown_policy", "policy"),
    ("unknown macro", with_("macro_overrides", [{"segment": 0, "macro": "jump"}]), "unknown_macro",
     "macro_overrides[0].macro"),
    ("d_step too big", with_("params", {"d_step_m": 5.0}), "param_out_of_range", "params.d_step_m"),
    ("negative safety", with_("params", {"d_safety_m": -1}), "param_out_of_range", "params.d_safety_m"),
    ("theta over 90", with_("params", {"theta_turn_deg": 120}), "param_out_of_range",
     "params.theta_turn_deg"),
    ("bad mode", with_("params", {"mode": "fast"}), "invalid_value", "params.mode"),
    ("unknown param", with_("params", {"speed": 3}), "unknown_field", "params.speed"),
    ("unknown top-level field", with_("colour", "red"), "unknown_field", "colour"),
    ("wrong type", with_("sketch.strokes", [[[1, "a"], [3, 4]]]), "invalid_type", "sketch.strokes[0][0][1]"),
    ("bad job id", with_("job_id", "a b"), "invalid_value", "job_id"),
    ("camera cx 1e308", with_("camera", _camera(*TOP, cx=1e308)), "out_of_range", "camera.cx"),
    ("camera fx 1e9", with_("camera", _camera(*TOP, fx=1e9)), "out_of_range", "camera.fx"),
    ("camera 1e6 m away", with_("camera", _far_camera()), "out_of_range", "camera.T_world_camera"),
    ("sketch above the horizon", with_("camera", _camera(*LEVEL)), "point_above_horizon",
     "sketch.strokes[0]"),
    ("unknown action set", with_("params", {"action_set": "ultra"}), "unknown_action_set",
     "params.action_set"),
    ("nested 5000 deep", '{"a": ' + "[" * 5000 + "]" * 5000 + "}", "invalid_json", "$"),
    ("decompression bomb", with_("image", {"data_b64": _png_header_only(20000, 20000)}), "image_invalid",
     "image.data_b64"),
]


@pytest.mark.parametrize(("data", "code", "field"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_every_bad_job_gets_a_structured_error(data, code, field):
    with pytest.raises(JobError) as e:
        parse_job(data)
    assert e.value.code == code
    if field is not None:
        assert e.value.field == field
    d = e.value.to_dict()
    assert set(d) == {"code", "message", "field"} and d["message"]


@pytest.mark.parametrize(("data", "code", "field"), [b[1:] for b in BAD[:12]], ids=[b[0] for b in BAD[:12]])
def test_validate_cli_prints_the_error_and_exits_2(tmp_path, capsys, data, code, field):
    f = tmp_path / "job.json"
    f.write_text(data)
    assert main(["validate", str(f)]) == 2
    out = json.loads(capsys.readouterr().out)
    assert out["schema"] == "anyuser.error/1" and out["code"] == code


def test_good_job_parses_and_validate_exits_0(tmp_path, capsys):
    job = parse_job(json.dumps(GOOD))
    assert job.job_id == "j-1" and job.overrides == {0: "forward"}
    assert job.execution_params().mode == "closed_loop"
    assert job.execution_params({"d_step_m": 0.01, "d_safety_m": 0.1}).d_step_m == 0.02  # job wins
    f = tmp_path / "job.json"
    f.write_text(json.dumps(GOOD))
    assert main(["validate", str(f)]) == 0
    assert json.loads(capsys.readouterr().out)["ok"] is True


def test_example_jobs(capsys):
    assert main(["validate", str(ROOT / "examples/jobs/living_room.json")]) == 0
    assert main(["validate", str(ROOT / "examples/jobs/bad_param.json")]) == 2
    assert main(["validate", str(ROOT / "examples/jobs/bad_point_outside.json")]) == 2
    assert main(["validate", str(ROOT / "examples/jobs/missing.json")]) == 2
    capsys.readouterr()


def test_committed_json_schemas_match_the_structs():
    for sid in MESSAGES:
        f = ROOT / "anyuser" / "wire" / "schemas" / f"{sid.replace('/', '-')}.json"
        assert json.loads(f.read_text()) == json_schema(sid), \
            "regenerate with: anyuser schema --write anyuser/wire/schemas"


def test_json_schema_validates_the_example_job():
    jsonschema = pytest.importorskip("jsonschema")
    job = json.loads((ROOT / "examples/jobs/living_room.json").read_text())
    jsonschema.validate(job, json_schema("anyuser.job/1"))
    bad = json.loads(with_("params", {"d_step_m": 5.0}))
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, json_schema("anyuser.job/1"))


def test_sketch_files():
    sk = parse_sketch((ROOT / "examples/sketches/square.json").read_bytes())
    assert sk.width == 640 and len(sk.strokes) == 1
    with pytest.raises(JobError) as e:
        parse_sketch(b'{"schema": "anyuser.sketch/7", "width": 1, "height": 1, "strokes": [[[0,0],[1,1]]]}')
    assert e.value.code == "unsupported_schema"
    with pytest.raises(JobError) as e:
        parse_sketch(b'{"width": 10, "height": 10, "strokes": [[[0,0],[1,1]]], "t_ms": [[0]]}')
    assert e.value.field == "sketch.t_ms[0]"


def test_a_job_may_tighten_the_safety_settings_never_loosen_them(top_camera):
    from anyuser.errors import ValidationError
    from anyuser.params import ExecutionParams, require_no_looser
    from anyuser.pipeline import run_job
    from anyuser.testing.kinematic import KinematicRobot

    safe = ExecutionParams(d_safety_m=0.30, h_clearance_m=1.0)
    require_no_looser({"d_safety_m": 0.5, "h_clearance_m": 1.2, "perception": True}, safe)  # stricter
    for params, field in [({"perception": False}, "params.perception"),
                          ({"d_safety_m": 0.02}, "params.d_safety_m"),
                          ({"d_safety_m": 0.5, "h_clearance_m": 0.29}, "params.h_clearance_m")]:
        with pytest.raises(ValidationError) as e:
            require_no_looser(params, safe)
        assert e.value.code == "safety_loosened" and e.value.field == field
    # a job from the network (operator=False) is refused before anything moves; the operator's
    # own (a script, the benchmark's ablation) may run with perception off
    from anyuser.sketch import Sketch

    px = top_camera.plane_to_pixel(np.array([[1.0, 1.0], [2.0, 1.0]]))
    job = Job(Sketch(top_camera.width, top_camera.height, (px,)), camera=top_camera,
              params={"perception": False})
    robot = KinematicRobot((1.0, 1.0, 0.0))
    with pytest.raises(ValidationError, match="perception"):
        run_job(job, robot, operator=False)
    assert robot.pose().to_list() == [1.0, 1.0, 0.0]
    assert run_job(job, robot).params.perception is False


@pytest.mark.parametrize(("field", "value"), [("job_id", "abc\n"), ("job_id", "a*"), ("robot", "*"),
                                              ("robot", "aidal\n"), ("robot", "a/b")])
def test_ids_that_would_reach_into_key_expressions_are_refused(field, value):
    # "$" lets a final newline through; "*" or "/" in a robot id would reach other robots' keys
    job = {"schema": "anyuser.job/1", "sketch": {"schema": "anyuser.sketch/1", "width": 640, "height": 480,
                                                 "strokes": [[[10, 10], [200, 10]]]}, field: value}
    with pytest.raises(JobError) as e:
        parse_job(json.dumps(job))
    assert e.value.field == field
