"""docs/protocol.md is enough: a worker driven with raw zenoh-python calls only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import zenoh

from anyuser.testing.workers import start_worker

pytestmark = pytest.mark.e2e
EX = Path(__file__).resolve().parents[2] / "anyuser" / "demos" / "living_room"


def test_raw_zenoh_client_follows_the_protocol_document(tmp_path):
    wp = start_worker("kinematic", "raw", tmp_path, extra=["--record", str(tmp_path / "rec")])
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([wp.endpoint]))
    try:
        with zenoh.open(conf) as s:
            tokens = [str(r.ok.key_expr).rsplit("/", 2)[-2:]
                      for r in s.liveliness().get("anyuser/@v1/presence/robot/*/*") if r.ok]
            assert [rid for rid, _ in tokens] == ["raw"]  # and the worker session's Zenoh id
            assert len(tokens[0][1]) >= 16
            (st,) = s.get("anyuser/@v1/robot/raw/state")
            state = json.loads(st.ok.payload.to_bytes())
            assert state["schema"] == "anyuser.state/1" and state["robot"] == "kinematic"
            job = {"schema": "anyuser.job/1", "job_id": "raw-1",
                   "sketch": json.loads((EX / "sketch.json").read_text()),
                   "camera": json.loads((EX / "camera.json").read_text())}
            events = s.declare_subscriber("anyuser/@v1/robot/raw/job/raw-1/event")
            (reply,) = s.get("anyuser/@v1/robot/raw/job", payload=json.dumps(job))
            ack = json.loads(reply.ok.payload.to_bytes())
            assert ack == {**ack, "schema": "anyuser.ack/1", "job_id": "raw-1"}
            seen = []
            for sample in events:
                ev = json.loads(sample.payload.to_bytes())
                assert ev["schema"] == "anyuser.event/1"
                seen.append(ev["type"])
                if ev["type"] in ("finished", "failed", "cancelled", "interrupted"):
                    break
            assert seen[0] in ("accepted", "started") and seen[-1] == "finished"
            # a late joiner's first: the latest event, by get
            (latest,) = s.get("anyuser/@v1/robot/raw/job/raw-1/event")
            assert json.loads(latest.ok.payload.to_bytes())["type"] == "finished"
            (jr,) = s.get("anyuser/@v1/robot/raw/jobs?job_id=raw-1")
            (rec,) = json.loads(jr.ok.payload.to_bytes())["jobs"]
            assert rec["state"] == "completed" and rec["result"]["schema"] == "anyuser.result/1"
            assert (tmp_path / "rec" / "raw-1.rrd").stat().st_size > 1000  # the worker's rerun recording
            (cr,) = s.get("anyuser/@v1/robot/raw/control",
                          payload=json.dumps({"schema": "anyuser.control/1", "command": "estop"}))
            assert json.loads(cr.ok.payload.to_bytes())["estopped"] is True
            (bad,) = s.get("anyuser/@v1/robot/raw/control", payload='{"command": "dance"}')
            err = json.loads(bad.ok.payload.to_bytes())
            assert err["schema"] == "anyuser.error/1" and err["code"] == "invalid_control"
            # an absent robot: no reply at all, at once
            assert list(s.get("anyuser/@v1/robot/nobody/state", timeout=2.0)) == []
    finally:
        wp.stop()


def _doc_example() -> str:
    """The client code of docs/protocol.md's "Example: raw zenoh-python", as written there."""
    doc = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    section = doc.split("## Example: raw zenoh-python", 1)[1]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


def test_the_documents_client_runs_20_jobs_without_a_hang(tmp_path):
    import threading

    wp = start_worker("kinematic", "doc", tmp_path)
    ns: dict = {}
    exec(compile(_doc_example(), "docs/protocol.md", "exec"), ns)  # verbatim
    job = {"schema": "anyuser.job/1", "sketch": json.loads((EX / "sketch.json").read_text()),
           "camera": json.loads((EX / "camera.json").read_text())}
    finals: list = []

    def twenty() -> None:
        for _ in range(20):
            finals.append(ns["run_job"](job, connect=wp.endpoint, timeout_s=60.0))

    try:
        t = threading.Thread(target=twenty, daemon=True)
        t.start()
        t.join(timeout=400)
        assert not t.is_alive(), f"hung after {len(finals)} jobs"
        assert len(finals) == 20 and {f["type"] for f in finals} == {"finished"}
        assert len({f["job_id"] for f in finals}) == 20  # each with the id the client made
    finally:
        wp.stop()
