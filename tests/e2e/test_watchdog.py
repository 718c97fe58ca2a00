"""The worker's watchdog (issue 23, finding 7): a robot that loses every link while it moves stops
by its dead-man time, and a robot thread that dies leaves the robot halted and e-stopped."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from anyuser.service import transport as tp
from anyuser.service.client import Client
from anyuser.testing.workers import free_port, start_worker

pytestmark = pytest.mark.e2e
DEMO = Path(__file__).resolve().parents[2] / "anyuser" / "demos" / "living_room"


def _router(endpoint: str):
    import zenoh

    return zenoh.open(tp.make_config(mode="router", listen=[endpoint]))


def test_a_robot_that_loses_every_link_while_moving_stops_by_its_dead_man(tmp_path):
    hub = f"tcp/127.0.0.1:{free_port()}"
    router = _router(hub)
    wp = start_worker("kinematic", "far", tmp_path, connect=hub,
                      extra=["--deadman-s", "1.0", "--option", "time_scale=1.0",
                             "--option", "start=[0, 0, 0]"])
    try:
        with Client(hub) as c:  # through the router: the worker's only link
            job = {"schema": "anyuser.job/1", "job_id": "long",
                   "sketch": json.loads((DEMO / "sketch.json").read_text()),
                   "camera": json.loads((DEMO / "camera.json").read_text())}
            c.submit("far", job)
            for ev in c.events("far", "long", timeout_s=60):
                if ev["type"] == "segment_started":
                    break
        router.close()  # every link gone, the job still running
        time.sleep(3.0)
        router = _router(hub)
        deadline = time.monotonic() + 30
        while True:  # the worker reconnects by itself
            try:
                with Client(hub, timeout_s=2) as c:
                    state = c.state("far")
                    rec = c.jobs("far", "long")[0]
                break
            except Exception:
                assert time.monotonic() < deadline, wp.log()
                time.sleep(0.5)
        assert state["estopped"] is True
        assert rec["state"] == "cancelled" and rec["reason"] == "e-stop", rec
        assert "dead-man" in wp.log()
    finally:
        wp.stop()
        router.close()


def test_a_dead_robot_thread_halts_the_robot_and_estops_it():
    from types import SimpleNamespace

    from anyuser.service.watchdog import Watchdog

    halted, stops = [], []
    w = SimpleNamespace(id="r", stopping=False, robot_thread_alive=False, current_job="j", estopped=False,
                        robot=SimpleNamespace(halt=lambda: halted.append(True)),
                        controls=SimpleNamespace(estop=lambda reason: stops.append(reason)))
    dog = Watchdog(w)
    dog.check()
    dog.check()  # once
    assert halted == [True] and len(stops) == 1 and "robot thread died" in stops[0]
