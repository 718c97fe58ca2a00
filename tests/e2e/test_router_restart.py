"""The router dies mid-job (issue 23): the job runs on, the worker and the client reconnect by
themselves, and the client's event stream has every event, in order, none twice: those sent while
the router was down are asked of the robot by number (the journal keeps them)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from anyuser.service.client import Client
from anyuser.service.journal import Journal
from anyuser.testing.workers import free_port, start_router, start_worker

pytestmark = pytest.mark.e2e
DEMO = Path(__file__).resolve().parents[2] / "anyuser" / "demos" / "living_room"


def test_a_router_killed_mid_job_loses_no_event_and_the_job_runs_on(tmp_path):
    hub = f"tcp/127.0.0.1:{free_port()}"
    router = start_router(hub, tmp_path)
    wp = start_worker("kinematic", "rr", tmp_path, connect=hub,
                      extra=["--option", "time_scale=0.1", "--option", "start=[0, 0, 0]"])
    job = {"schema": "anyuser.job/1", "job_id": "through",
           "sketch": json.loads((DEMO / "sketch.json").read_text()),
           "camera": json.loads((DEMO / "camera.json").read_text())}
    events, outage = [], None
    try:
        with Client(hub, timeout_s=2) as c:
            c.submit("rr", job)
            for ev in c.events("rr", "through", timeout_s=120, idle_s=0.2):
                if ev is not None:
                    events.append(ev)
                if outage is None and len(events) >= 2:  # mid-job: every link goes at once
                    router.kill()
                    outage = time.monotonic()
                    down_ms = [time.time() * 1e3, float("inf")]
                elif outage is not None and router.proc.poll() is not None and time.monotonic() > outage + 1:
                    router = start_router(hub, tmp_path)
                    down_ms[1] = time.time() * 1e3
            rec = c.wait("rr", "through", timeout_s=60)
    finally:
        wp.stop()
        router.stop()
    seqs = [e["seq"] for e in events]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), seqs  # no gap, none twice
    assert events[-1]["type"] == "finished" and rec["state"] == events[-1]["data"]["state"]
    missed = [e for e in events if down_ms[0] < e["t_ms"] < down_ms[1]]
    assert missed, "no event was sent while the router was down: the test proves nothing"
    j = Journal(wp.journal, "rr")
    try:
        assert j.get("through").state == rec["state"]
        kept = [json.loads(p) for p in j.events("through")]
        assert kept[-len(events):] == events and kept[0]["type"] == "accepted"
    finally:
        j.close()
