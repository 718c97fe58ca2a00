from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from anyuser.cli import main

ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "anyuser" / "demos" / "living_room"


def test_version(capsys):
    assert main(["version"]) == 0
    assert capsys.readouterr().out.startswith("anyuser ")


def test_segment_json_matches_the_documented_format(capsys):
    assert main(["segment", str(ROOT / "examples/sketches/right_angle.json"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["corners"] == 1 and out["length_category"] == "short"
    assert [s["cut"] for s in out["segments"]].count("corner") == 1
    s = out["segments"][0]
    assert s["length_m"] is None and isinstance(s["keypoints"][0]["xy"], list)


def test_segment_metric_with_camera(capsys):
    assert main(["segment", str(EX / "sketch.json"), "--camera", str(EX / "camera.json"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metric"] is True
    assert all(s["length_m"] <= 0.5 + 1e-6 for s in out["segments"] if not s["is_area"])
    assert out["segments"][-1]["is_area"] is True


def test_segment_bad_file_is_a_structured_error(tmp_path, capsys):
    f = tmp_path / "s.json"
    f.write_text('{"width": 10, "height": 10, "strokes": []}')
    assert main(["segment", str(f), "--json"]) == 2
    assert json.loads(capsys.readouterr().out)["code"] == "empty_sketch"
    assert main(["segment", str(tmp_path / "nope.json")]) == 2
    assert "file_not_found" in capsys.readouterr().err


def test_plan_prints_macros_and_writes_the_overlay(tmp_path, capsys):
    out = tmp_path / "plan.png"
    rc = main(["plan", "--image", str(EX / "photo.png"), "--sketch", str(EX / "sketch.json"),
               "--camera", str(EX / "camera.json"), "--text", "mop", "--out", str(out), "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["macros"][-1] == "cover_area" and "turn_p90" in d["macros"] and "turn_n90" in d["macros"]
    assert all("decision" in s for s in d["segments"])
    with Image.open(out) as im:
        assert im.size == (640, 480)
    assert main(["plan", "--sketch", str(ROOT / "examples/sketches/square.json"), "--out",
                 str(tmp_path / "p2.png")]) == 0
    assert capsys.readouterr().out.split("\n")[0] == "cover_area"


def test_prompt(capsys):
    assert main(["prompt", "--one-shot"]) == 0
    assert "R4." in capsys.readouterr().out


def test_demo_writes_its_files(tmp_path, capsys):
    assert main(["demo", "--example", "living_room", "--out", str(tmp_path)]) == 0
    out = tmp_path / "living_room"
    res = json.loads((out / "result.json").read_text())
    # the stroke turns in front of the coffee table (driven to its corner, then turned: the
    # corridor of the segment is clear) and ends under it, where the tool checks and works
    assert res["schema"] == "anyuser.result/1" and res["state"] == "completed"
    assert all(s["success"] for s in res["segments"]) and res["detours"] == []
    macros = [s["macro"] for s in res["segments"]]
    assert "check_under" in macros and macros[-1] == "cover_area"
    assert res["segments"][-1]["covered_fraction"] >= 0.95
    for name in ("overlay.png", "topdown.png"):
        assert (out / name).stat().st_size > 1000
    assert not (tmp_path / "learned").exists()  # the learned plan belongs to the default run only
    printed = capsys.readouterr().out
    # the detail column is wrapped, never cut (the words of every detail are in the table)
    words = {w for s in res["segments"] for w in s["detail"].split() if len(w) > 3}
    assert all(w in printed for w in words)
    # the rerun recording reads back with rerun's own tool and holds every logged entity
    rerun = Path(sys.executable).with_name("rerun")
    p = subprocess.run([str(rerun), "rrd", "print", str(out / "recording.rrd")], capture_output=True,
                       text=True, timeout=120, env={**os.environ, "RERUN_ANALYTICS": "0"})
    assert p.returncode == 0, p.stderr
    for entity in ("/photo", "/world/camera", "/world/executed", "/world/robot", "/outcomes"):
        assert entity in p.stdout
    assert p.stdout.count("/world/sketch/") == len(res["segments"])


def test_console_script_never_prints_a_traceback(tmp_path):
    f = tmp_path / "job.json"
    f.write_text("{not json")
    exe = Path(sys.executable).with_name("anyuser")
    p = subprocess.run([str(exe), "validate", str(f)], capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr + p.stdout
    assert json.loads(p.stdout)["code"] == "invalid_json"


def test_a_reader_that_goes_away_ends_the_command_quietly(monkeypatch, capsys):
    # `anyuser segment … | head`: a broken pipe is not an internal error
    import io
    import sys

    from anyuser.cli import main

    class Gone(io.StringIO):
        def write(self, s):
            raise BrokenPipeError(32, "Broken pipe")

    sketch = Path(__file__).resolve().parents[2] / "anyuser" / "demos" / "living_room" / "sketch.json"
    monkeypatch.setattr(sys, "stdout", Gone())
    assert main(["segment", "--json", str(sketch)]) == 141
    assert "internal error" not in capsys.readouterr().err


def test_serve_refuses_a_checkpoint_that_cannot_load_at_start(tmp_path, capsys):
    from anyuser.cli import main

    rc = main(["serve", "--robot", "kinematic", "--journal", str(tmp_path / "j.sqlite"),
               "--policy-option", f"checkpoint={tmp_path / 'missing.pt'}"])
    assert rc == 2 and "checkpoint_invalid" in capsys.readouterr().err
    assert not (tmp_path / "j.sqlite").exists()  # nothing started


def test_one_shard_of_a_dataset_says_how_it_becomes_one(tmp_path, capsys):
    from anyuser.cli import main
    from anyuser.dataset import load
    from anyuser.errors import ValidationError

    out = tmp_path / "ds"
    assert main(["dataset", "generate", "--out", str(out), "--n", "4", "--seed", "5", "--shard", "0/2"]) == 0
    assert "same folder" in capsys.readouterr().out
    with pytest.raises(ValidationError) as e:
        load(out)
    assert e.value.code == "dataset_incomplete" and "1 of the 2 shards" in e.value.message
    assert main(["dataset", "generate", "--out", str(out), "--n", "4", "--seed", "5", "--shard", "1/2"]) == 0
    assert len(load(out).samples) == 4
