"""Transport figures over loopback: ack latency (p50, p99) beside raw Zenoh get/reply in the
same run, event throughput, how fast a late watcher of a job that ended before a restart is
answered from the journal, and the time from submit to first motion on the SAPIEN AIDAL.
Prints figures; asserts nothing (the e2e tests check the behaviour).

    .venv/bin/python bench/transport.py [--jobs 300] [--no-sim] [--before REV]

``--before REV`` runs the same measurements first with the code of git revision REV (client
and worker), then with this tree's, on the same machine in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "anyuser" / "demos"
RAW_REPLIER = """
import json, sys, threading, zenoh
c = zenoh.Config()
c.insert_json5("mode", '"peer"'); c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
s = zenoh.open(c)
q = s.declare_queryable("raw/bench", lambda q: q.reply("raw/bench", b'{"ok": true}'), complete=True)
print("ready", flush=True)
threading.Event().wait()
"""


WARM_UP = 5  # submissions before the timed ones: a fresh worker's first (its first routes, decoders)


def _q(xs: list[float]) -> str:
    q = statistics.quantiles(xs, n=100)
    return f"p50 {q[49]:.2f} ms, p99 {q[98]:.2f} ms"


def raw_zenoh(n: int, payload: bytes) -> list[float]:
    """Zenoh get/reply to a queryable in another process that answers at once (the floor)."""
    import zenoh

    from anyuser.service import transport as tp
    from anyuser.testing.workers import free_port

    ep = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen([sys.executable, "-c", RAW_REPLIER, ep], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().startswith("ready")
        with zenoh.open(tp.make_config(mode="client", connect=[ep])) as s:
            lat = []
            for _ in range(n + 20):
                t0 = time.perf_counter()
                list(s.get("raw/bench", payload=payload, target=zenoh.QueryTarget.ALL,
                           consolidation=zenoh.ConsolidationMode.NONE))
                lat.append((time.perf_counter() - t0) * 1e3)
        return lat[20:]
    finally:
        proc.kill()


def bench_job() -> dict:
    """The job every ack is timed with: the living-room demo's sketch and camera (3.6 kB)."""
    demo = EX / "living_room"
    return {"schema": "anyuser.job/1", "sketch": json.loads((demo / "sketch.json").read_text()),
            "camera": json.loads((demo / "camera.json").read_text())}


def submit_latencies(c, robot_id: str, n: int, job: dict, prefix: str = "b") -> list[float]:
    """Submit ``n`` jobs one after another (ids ``<prefix><i>``); each one's submit → ack (ms)."""
    lat = []
    for i in range(n):
        t0 = time.perf_counter()
        c.submit(robot_id, {**job, "job_id": f"{prefix}{i}"})
        lat.append((time.perf_counter() - t0) * 1e3)
    return lat


def acks_and_events(n: int, workdir: Path, label: str) -> None:
    from anyuser.service.client import Client
    from anyuser.testing.workers import restart, start_worker

    job = bench_job()
    raw = raw_zenoh(n, json.dumps({**job, "job_id": "raw"}).encode())
    print(f"[{label}] raw Zenoh get/reply over loopback (same payload, answered at once): {_q(raw)}")
    for how, opts in (("CPU-bound robot (time_scale 0)", []),
                      ("robot moving in real time", ["--option", "time_scale=1"])):
        wp = start_worker("kinematic", "bench", workdir / how[:3],
                          extra=["--queue", str(n + WARM_UP + 10), *opts])
        events: list[float] = []
        lock = threading.Lock()
        try:
            with Client(wp.endpoint) as c:
                def seen(_s: object, lock: threading.Lock = lock, events: list[float] = events) -> None:
                    with lock:
                        events.append(time.perf_counter())

                sub = c.session.declare_subscriber("anyuser/@v1/robot/bench/job/*/event", seen)
                c.state("bench")
                submit_latencies(c, "bench", WARM_UP, job, prefix="warm")  # (not timed, as raw's first 20)
                t_start = time.perf_counter()
                lat = submit_latencies(c, "bench", n, job)
                print(f"[{label}] ack latency, {n} submissions, {how}: {_q(lat)}, max {max(lat):.2f} ms",
                      flush=True)
                if opts:
                    continue
                c.wait("bench", f"b{n - 1}", timeout_s=600)
                t_end = time.perf_counter()
                sub.undeclare()
            with lock:
                k = len(events)
            print(f"[{label}] events: {k} received by one subscriber in {t_end - t_start:.2f} s "
                  f"({k / (t_end - t_start):.0f} events/s; {k / (n + WARM_UP):.0f} per job)")
            wp.stop()
            wp = restart(wp)
            with Client(wp.endpoint) as c:
                late, from_journal = [], 0
                for i in range(min(n, 20)):
                    t0 = time.perf_counter()
                    finals = list(c.events("bench", f"b{i}", timeout_s=30))
                    late.append((time.perf_counter() - t0) * 1e3)
                    from_journal += bool(finals[-1]["data"].get("from_journal"))
            print(f"[{label}] late watcher after a restart (final event of a job done before it, "
                  f"{from_journal} of {len(late)} from the journal): median "
                  f"{statistics.median(late):.1f} ms, max {max(late):.1f} ms")
        finally:
            wp.stop()


def first_motion(workdir: Path, label: str, trials: int = 3) -> list[float]:
    """Submit → first motion command on the SAPIEN AIDAL, ``trials`` times (ms each)."""
    from anyuser.demo import draw_on_camera
    from anyuser.service import transport as tp
    from anyuser.service.client import Client
    from anyuser.testing.workers import start_worker

    wp = start_worker("realman_aidal", "aidal", workdir,
                      extra=["--scene", "living_room", "--seed", "4", "--option", "start=[1.2, 2.0, 0.0]"])
    scene = json.loads((EX / "aidal_living_room" / "scene.json").read_text())
    firsts = []
    try:
        with Client(wp.endpoint) as c:
            c.photo("aidal")  # first render (shader set-up) outside the timing
            for t in range(trials):
                photo = c.photo("aidal")
                sketch = draw_on_camera(scene["sketch_world"], photo.camera).to_dict()
                job_id = f"motion-{label}-{t}".replace(" ", "-")
                marks: dict[str, float] = {}
                moving = threading.Event()
                # subscribed before the submission: a job that starts at once has its first events
                # out before a watcher asking for the latest one would see them
                def seen(sample: object, marks: dict = marks, moving: threading.Event = moving) -> None:
                    kind = json.loads(bytes(sample.payload.to_bytes()))["type"]  # type: ignore[attr-defined]
                    marks.setdefault(kind, time.perf_counter())
                    if kind in ("approach", "segment_started"):
                        moving.set()

                sub = c.session.declare_subscriber(tp.event_key("aidal", job_id), seen)
                t0 = time.perf_counter()
                ack = c.submit("aidal", sketch=sketch, snapshot=photo, job_id=job_id)
                t_ack = time.perf_counter() - t0
                moving.wait(600)
                c.cancel("aidal", job_id)
                c.wait("aidal", job_id, timeout_s=600)
                sub.undeclare()
                inf = float("inf")
                first = min(marks.get("approach", inf), marks.get("segment_started", inf)) - t0
                firsts.append(first * 1e3)
                started = (marks.get("started", inf) - t0) * 1e3
                print(f"[{label}] AIDAL (SAPIEN, CPU) try {t}: ack {t_ack * 1e3:.1f} ms ({ack['job_id']}); "
                      f"started {started:.0f} ms; first motion command (approach, else the first segment) "
                      f"{first * 1e3:.0f} ms", flush=True)
    finally:
        wp.stop()
    return firsts


if __name__ == "__main__":
    os.environ.setdefault("RUST_LOG", "error")
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=300)
    ap.add_argument("--no-sim", action="store_true")
    ap.add_argument("--before", help="a git revision to measure first, in the same run")
    ap.add_argument("--label", default="this tree")
    a = ap.parse_args()
    rest = ["--jobs", str(a.jobs), *(["--no-sim"] if a.no_sim else [])]
    if a.before:
        from before import run_with_revision

        run_with_revision(a.before, __file__, rest)
    with tempfile.TemporaryDirectory() as d:
        acks_and_events(a.jobs, Path(d), a.label)
        if not a.no_sim:
            first_motion(Path(d) / "aidal", a.label)
