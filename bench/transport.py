"""Transport figures over loopback: ack latency (p50, p99), event throughput, how fast a late
watcher of a job that ended before a restart is answered from the journal, and the ack
latency and time from submit to first motion on the SAPIEN AIDAL. Prints figures; asserts
nothing (the e2e tests check the behaviour, these figures are what they no longer time).

    .venv/bin/python bench/transport.py [--jobs 300] [--no-sim]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import threading
import time
from pathlib import Path

from anyuser.demo import draw_on_camera
from anyuser.service.client import Client
from anyuser.testing.workers import restart, start_worker

EX = Path(__file__).resolve().parents[1] / "anyuser" / "demos"


def acks_and_events(n: int, workdir: Path) -> None:
    wp = start_worker("kinematic", "bench", workdir, extra=["--queue", str(n + 10)])
    job = {"schema": "anyuser.job/1", "sketch": json.loads((EX / "living_room" / "sketch.json").read_text()),
           "camera": json.loads((EX / "living_room" / "camera.json").read_text())}
    events: list[float] = []
    lock = threading.Lock()
    try:
        with Client(wp.endpoint) as c:
            sub = c.session.declare_subscriber("anyuser/@v1/robot/bench/job/*/event",
                                               lambda s: (lock.acquire(), events.append(time.perf_counter()),
                                                          lock.release()))
            lat = []
            t_start = time.perf_counter()
            for i in range(n):
                t0 = time.perf_counter()
                c.submit("bench", {**job, "job_id": f"b{i}"})
                lat.append((time.perf_counter() - t0) * 1e3)
            c.wait("bench", f"b{n - 1}", timeout_s=600)
            t_end = time.perf_counter()
            sub.undeclare()
        q = statistics.quantiles(lat, n=100)
        print(f"ack latency over loopback ({n} submissions, the robot busy running them): "
              f"p50 {q[49]:.2f} ms, p99 {q[98]:.2f} ms, max {max(lat):.2f} ms")
        with lock:
            k = len(events)
        print(f"events: {k} received by one subscriber in {t_end - t_start:.2f} s "
              f"({k / (t_end - t_start):.0f} events/s; {k / n:.0f} per 12-segment job)")
        wp.stop()
        wp = restart(wp)
        with Client(wp.endpoint) as c:
            late, from_journal = [], 0
            for i in range(min(n, 20)):
                t0 = time.perf_counter()
                finals = list(c.events("bench", f"b{i}", timeout_s=30))
                late.append((time.perf_counter() - t0) * 1e3)
                from_journal += bool(finals[-1]["data"].get("from_journal"))
        print(f"late watcher after a restart (final event of a job done before it, {from_journal} of "
              f"{len(late)} from the journal): median {statistics.median(late):.1f} ms, "
              f"max {max(late):.1f} ms")
    finally:
        wp.stop()


def first_motion(workdir: Path) -> None:
    wp = start_worker("realman_aidal", "aidal", workdir,
                      extra=["--scene", "living_room", "--seed", "4", "--option", "start=[1.2, 2.0, 0.0]"])
    scene = json.loads((EX / "aidal_living_room" / "scene.json").read_text())
    try:
        with Client(wp.endpoint) as c:
            c.photo("aidal")  # first render (shader set-up) outside the timing
            photo = c.photo("aidal")
            sketch = draw_on_camera(scene["sketch_world"], photo.camera).to_dict()
            t0 = time.perf_counter()
            ack = c.submit("aidal", sketch=sketch, snapshot=photo)
            t_ack = time.perf_counter() - t0
            marks: dict[str, float] = {}
            for ev in c.events("aidal", ack["job_id"], timeout_s=600):
                marks.setdefault(ev["type"], time.perf_counter() - t0)
            print(f"AIDAL (SAPIEN, CPU): ack {t_ack * 1e3:.1f} ms; started {marks['started'] * 1e3:.0f} ms; "
                  f"first segment (first motion command) {marks['segment_started'] * 1e3:.0f} ms; "
                  f"job done {marks.get('finished', float('nan')):.1f} s")
    finally:
        wp.stop()


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=300)
    ap.add_argument("--no-sim", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        acks_and_events(a.jobs, Path(d))
        if not a.no_sim:
            first_motion(Path(d))
