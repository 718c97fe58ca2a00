"""Where a submission's ack spends its time, stage by stage, on a kinematic worker over loopback:
the client's send to the worker's Zenoh callback, the hand-off to the check's pool thread, the
check, the journal (synced) and queue, the reply leaving, and the reply reaching the client.
Prints p50 / p90 / p99 (ms) per stage for a robot that computes flat out, one that moves in real
time, one e-stopped (the robot thread idle: the ack path alone), and the e-stopped one beside a
process that keeps one of the machine's cores busy (what another process costs, the GIL not
shared). Asserts nothing; bench/transport.py and `make chaos` time the ack whole.

    .venv/bin/python bench/ack_stages.py [--jobs 150]

The worker is ``anyuser serve`` run under this file (``--serve``, as
:func:`anyuser.testing.workers.start_worker` wraps it): it wraps the stages' functions with
timestamps (CLOCK_MONOTONIC, the same clock in every process on Linux) and writes them when it
stops.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STAGES = ("callback", "pool", "checked", "journaled", "reply_sent", "client")
_BURNER = "while True: pass"


def serve(argv: list[str]) -> int:
    """``anyuser serve`` with the ack's stages timestamped (written to $ACK_STAGES at exit)."""
    import atexit

    from anyuser.cli import main as cli_main
    from anyuser.service import submissions as subs
    from anyuser.service import transport as tp
    from anyuser.service import worker as wk

    marks: list[tuple[str, float]] = []
    now = time.monotonic
    on_job, answer, check = subs.Submissions.on_job, subs.Submissions._answer, subs.Submissions.check
    accept, reply = wk.Worker.accept, tp.reply_json

    def timed_on_job(self, query):
        marks.append(("callback", now()))
        return on_job(self, query)

    def timed_answer(self, query):
        marks.append(("pool", now()))
        return answer(self, query)

    def timed_check(self, payload):
        out = check(self, payload)
        marks.append(("checked", now()))
        return out

    def timed_accept(self, job, payload):
        out = accept(self, job, payload)
        marks.append(("journaled", now()))
        return out

    def timed_reply(*a, **k):
        out = reply(*a, **k)
        marks.append(("reply_sent", now()))
        return out

    subs.Submissions.on_job, subs.Submissions._answer = timed_on_job, timed_answer
    subs.Submissions.check, wk.Worker.accept, tp.reply_json = timed_check, timed_accept, timed_reply
    atexit.register(lambda: Path(os.environ["ACK_STAGES"]).write_text(json.dumps(marks)))
    return cli_main(["serve", *argv])


def _quantiles(xs: list[float]) -> str:
    q = statistics.quantiles(xs, n=100) if len(xs) > 1 else [xs[0]] * 99
    return f"{q[49]:6.2f} {q[89]:6.2f} {q[98]:6.2f}"


def run(label: str, n: int, opts: list[str], *, estop: bool = False, burner: bool = False) -> None:
    sys.path.insert(0, str(Path(__file__).parent))
    from transport import WARM_UP, bench_job

    from anyuser.service.client import Client
    from anyuser.testing.workers import start_worker

    with tempfile.TemporaryDirectory(prefix="anyuser-ack-") as d:
        work = Path(d)
        # the worker as start_worker runs it, under this file (which wraps the stages' functions)
        wp = start_worker("kinematic", "ack", work, extra=["--queue", str(n + WARM_UP + 10), *opts],
                          env={"ACK_STAGES": str(work / "stages.json"), "RUST_LOG": "error"},
                          wrap=[sys.executable, __file__, "--serve"])
        hog = subprocess.Popen([sys.executable, "-c", _BURNER]) if burner else None
        try:
            job = bench_job()
            sent: list[tuple[float, float]] = []
            with Client(wp.endpoint) as c:
                c.state("ack")
                if estop:
                    c.estop("ack")
                for i in range(WARM_UP):
                    c.submit("ack", {**job, "job_id": f"warm{i}"})
                for i in range(n):
                    t0 = time.monotonic()
                    c.submit("ack", {**job, "job_id": f"a{i}"})
                    sent.append((t0, time.monotonic()))
        finally:
            if hog is not None:
                hog.kill()
            wp.stop()  # SIGTERM: the worker writes its stamps as it exits
        marks = json.loads((work / "stages.json").read_text())
    per: dict[str, list[float]] = {s: [] for s in (*STAGES, "total")}
    for t0, t1 in sent:
        first: dict[str, float] = {}
        for name, t in marks:
            if t0 <= t <= t1:
                first.setdefault(name, t)
        prev = t0
        for name in STAGES[:-1]:
            if name in first:
                per[name].append((first[name] - prev) * 1e3)
                prev = first[name]
        per["client"].append((t1 - prev) * 1e3)
        per["total"].append((t1 - t0) * 1e3)
    print(f"\n{label} ({n} submissions; ms: p50 p90 p99)")
    for name, xs in per.items():
        if xs:
            print(f"  {name:<11} {_quantiles(xs)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=150)
    args = ap.parse_args(argv)
    print("stages: callback = send -> the worker's Zenoh callback; pool = -> the check's thread; checked; "
          "journaled = journal synced and queued; reply_sent; client = -> the client has the ack")
    run("robot computing (time_scale 0)", args.jobs, [])
    run("robot in real time (time_scale 1)", args.jobs, ["--option", "time_scale=1"])
    run("robot e-stopped (its thread idle)", args.jobs, [], estop=True)
    run("robot e-stopped, another process keeping a core busy", args.jobs, [], estop=True, burner=True)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("RUST_LOG", "error")
    if len(sys.argv) > 1 and sys.argv[1] == "--serve":  # --serve <anyuser> serve <args>
        sys.exit(serve(sys.argv[4:]))
    sys.exit(main())
