"""The networked CLI, as a user types it: ``anyuser serve`` in one process, then ``robots``,
``submit``, ``jobs``, ``cancel``, ``estop``, ``resume`` and ``router`` from others; and
``dataset generate --shard`` on two "machines" (two processes) into one folder."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from anyuser.testing.workers import free_port, start_worker

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "anyuser" / "demos" / "living_room"
ANYUSER = str(Path(sys.executable).with_name("anyuser"))


def cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([ANYUSER, *args], capture_output=True, text=True, timeout=timeout)


def cli_json(*args: str, rc: int = 0, timeout: float = 120) -> object:
    r = cli(*args, "--json", timeout=timeout)
    assert r.returncode == rc, r.stdout + r.stderr
    return json.loads(r.stdout)


@pytest.fixture
def worker(tmp_path):
    wp = start_worker("kinematic", "kin", tmp_path, extra=["--option", "time_scale=0.2",
                                                           "--option", "start=[0.6, 0.6, 0.0]"])
    yield wp
    wp.stop()


def _submit(endpoint: str, *extra: str, rc: int = 0) -> dict:
    return cli_json("submit", "--connect", endpoint, "--robot", "kin", "--image", str(EX / "photo.png"),
                    "--camera", str(EX / "camera.json"), "--sketch", str(EX / "sketch.json"), *extra, rc=rc,
                    timeout=300)  # type: ignore[return-value]


def test_robots_submit_wait_and_jobs(worker):
    rows = cli_json("robots", "--connect", worker.endpoint)
    assert [(r["robot_id"], r["robot"], r["estopped"]) for r in rows] == [("kin", "kinematic", False)]
    human = cli("robots", "--connect", worker.endpoint)
    assert human.returncode == 0 and "kin: kinematic (mobile, floor), idle" in human.stdout
    rec = _submit(worker.endpoint, "--job-id", "cli-1", "--text", "mop along here", "--wait")
    assert rec["job_id"] == "cli-1" and rec["state"] == "completed"
    assert {s["macro"] for s in rec["result"]["segments"]} >= {"forward", "cover_area"}  # no boxes here
    jobs = cli_json("jobs", "--connect", worker.endpoint, "--robot", "kin")
    assert [(j["job_id"], j["state"]) for j in jobs] == [("cli-1", "completed")]
    one = cli_json("jobs", "--connect", worker.endpoint, "--robot", "kin", "--job", "cli-1")
    assert [t[0] for t in one[0]["transitions"]] == ["queued", "running", "completed"]
    # an invalid parameter is a structured error with exit code 2, and nothing is journaled
    bad = cli("submit", "--connect", worker.endpoint, "--robot", "kin", "--image", str(EX / "photo.png"),
              "--camera", str(EX / "camera.json"), "--sketch", str(EX / "sketch.json"),
              "--param", "d_step_m=9", "--json")
    assert bad.returncode == 2, bad.stdout + bad.stderr
    err = json.loads(bad.stdout)
    assert (err["code"], err["field"]) == ("param_out_of_range", "params.d_step_m")
    assert len(cli_json("jobs", "--connect", worker.endpoint, "--robot", "kin")) == 1


def test_estop_queue_resume_and_cancel(worker):
    ep = worker.endpoint
    reply = cli_json("estop", "--connect", ep, "--robot", "kin")
    assert reply["ok"] and reply["estopped"]
    ack = _submit(ep, "--job-id", "held")
    assert ack["job_id"] == "held"
    time.sleep(1.0)  # e-stopped: the job waits, it does not start
    assert cli_json("jobs", "--connect", ep, "--robot", "kin", "--job", "held")[0]["state"] == "queued"
    assert cli_json("robots", "--connect", ep)[0]["estopped"] is True
    _submit(ep, "--job-id", "second")
    cancelled = cli_json("cancel", "--connect", ep, "--robot", "kin", "--job", "second")
    assert cancelled["ok"] and cancelled["job_id"] == "second"
    assert cli_json("resume", "--connect", ep, "--robot", "kin")["ok"]
    deadline = time.monotonic() + 120
    while cli_json("jobs", "--connect", ep, "--robot", "kin", "--job", "held")[0]["state"] != "completed":
        assert time.monotonic() < deadline, "the held job did not run after resume"
        time.sleep(0.5)
    states = {j["job_id"]: j["state"] for j in cli_json("jobs", "--connect", ep, "--robot", "kin")}
    assert states == {"held": "completed", "second": "cancelled"}
    nothing = cli("cancel", "--connect", ep, "--robot", "kin")  # nothing running: exit 1, says so
    assert nothing.returncode == 1 and "no job is running" in nothing.stdout


def test_router_relays_between_a_worker_and_a_client(tmp_path):
    port = free_port()
    router = subprocess.Popen([ANYUSER, "router", "--listen", f"tcp/127.0.0.1:{port}"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert "zenoh router" in router.stdout.readline()
        wp = start_worker("kinematic", "via-router", tmp_path, connect=f"tcp/127.0.0.1:{port}")
        try:
            # the client only knows the router; the worker listens on its own port
            rows = cli_json("robots", "--connect", f"tcp/127.0.0.1:{port}")
            assert [r["robot_id"] for r in rows] == ["via-router"]
        finally:
            wp.stop()
    finally:
        router.terminate()
        router.wait(20)
    assert router.returncode == 0


@pytest.mark.sim
def test_dataset_generate_in_shards_from_two_processes(tmp_path):
    out = tmp_path / "hs"
    args = ["dataset", "generate", "--out", str(out), "--n", "6", "--seed", "11", "--image-size", "32",
            "--workers", "1"]
    first = cli(*args, "--shard", "0/2", timeout=600)
    assert first.returncode == 0, first.stderr
    assert "shard written" in first.stdout and not (out / "meta.json").exists()
    second = cli(*args, "--shard", "1/2", timeout=600)
    assert second.returncode == 0, second.stderr
    meta = json.loads((out / "meta.json").read_text())
    assert (out / "DATASET.md").is_file()
    from anyuser.dataset import load

    ds = load(out)
    assert len(ds) == 6 and meta["n"] == 6
    bad = cli(*args, "--shard", "2/2")
    assert bad.returncode == 2 and "shard" in bad.stderr
