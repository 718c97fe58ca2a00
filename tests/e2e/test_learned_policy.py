"""The learned policy end to end: anyuser serve with a checkpoint, anyuser submit naming it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from anyuser.service.client import Client, RemoteError
from anyuser.testing.workers import start_worker
from anyuser.wire import parse_camera

pytestmark = pytest.mark.e2e
pytest.importorskip("torch")
pytest.importorskip("anyuser_encoders_standard")
ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "anyuser" / "demos" / "living_room"
SHIPPED = ROOT / "anyuser" / "model" / "checkpoints" / "default.pt"


@pytest.fixture(scope="module")
def checkpoint():
    if not SHIPPED.is_file():
        pytest.skip("no shipped checkpoint (make model INSTALL=1)")
    return SHIPPED


@pytest.fixture(scope="module")
def worker(tmp_path_factory, checkpoint):
    wp = start_worker("kinematic", "kin", tmp_path_factory.mktemp("learned"),
                      extra=["--option", "start=[0, 0, 0]", "--policy-option", f"checkpoint={checkpoint}"])
    yield wp
    wp.stop()


def test_serve_with_a_checkpoint_and_submit_a_learned_job(worker, checkpoint, tmp_path):
    sketch = tmp_path / "sketch.json"
    sketch.write_text((EX / "sketch.json").read_text())
    cmd = [str(Path(sys.executable).with_name("anyuser")), "submit", "--connect", worker.endpoint,
           "--robot", "kin", "--image", str(EX / "photo.png"), "--camera", str(EX / "camera.json"),
           "--sketch", str(sketch), "--text", "mop along here", "--policy", "learned",
           "--policy-option", f"checkpoint={checkpoint}", "--wait", "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    rec = json.loads(r.stdout)
    assert rec["state"] in ("completed", "partial"), r.stdout[-2000:] + r.stderr[-2000:]
    decided = [s for s in rec["result"]["segments"] if s["macro"] != "none"]  # not driven: no decision
    assert decided and all(s["rule"] in ("learned", "keepout") for s in decided), rec["result"]["segments"]
    with Client(worker.endpoint) as c:
        assert "learned" in c.state("kin")["policies"]
        job = json.loads((EX / "sketch.json").read_text())
        with pytest.raises(RemoteError) as e:  # a job may not point the worker at another file
            c.submit("kin", sketch=job, image_png=(EX / "photo.png").read_bytes(), policy="learned",
                     camera=parse_camera((EX / "camera.json").read_bytes()),
                     policy_options={"checkpoint": "/etc/passwd"})
        assert e.value.code == "policy_option_not_allowed" and e.value.field == "policy_options.checkpoint"
        # the refusal names the option, never the operator's file (issue 23, finding 10)
        assert str(checkpoint) not in str(e.value) and "default.pt" not in str(e.value)
