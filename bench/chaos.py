"""Chaos trials against real workers (``anyuser serve`` subprocesses on loopback, Zenoh, the
SQLite journal): each line prints its trials, its failures and its figure; the exit status is
non-zero when a figure misses its bound (issue 23).

    .venv/bin/python bench/chaos.py            # the full trials (make chaos)
    .venv/bin/python bench/chaos.py --small    # a few of each (the test suite runs this)
    .venv/bin/python bench/chaos.py --only kill9,fuzz

The ``ack`` and ``motion`` lines time what bench/transport.py times (its functions), with
their bounds: ack p50 ≤ 1.5 ms and p99 ≤ 5 ms beside raw Zenoh, every acked job in the journal
after a kill -9 that follows the last ack; submit → first motion ≤ 150 ms on the SAPIEN AIDAL.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from anyuser.service import transport as tp
from anyuser.service.client import Client, RemoteError
from anyuser.service.journal import FINAL, Journal
from anyuser.testing.workers import WorkerProcess, free_port, restart, start_worker

DEMO = Path(__file__).resolve().parents[1] / "anyuser" / "demos" / "living_room"
JOB = {"schema": "anyuser.job/1", "sketch": json.loads((DEMO / "sketch.json").read_text()),
       "camera": json.loads((DEMO / "camera.json").read_text())}
SLOW = ["--option", "time_scale=0.02", "--option", "start=[0, 0, 0]", "--queue", "64"]


class Line:
    """One line of the report: trials, failures, a figure and its bound."""

    def __init__(self, name: str):
        self.name, self.trials, self.failures, self.notes = name, 0, 0, []
        self.figure = ""
        self.ok = True

    def fail(self, why: str) -> None:
        self.failures += 1
        if len(self.notes) < 3:
            self.notes.append(why)

    def show(self) -> None:
        verdict = "ok" if self.ok and self.failures == 0 else "MISSED"
        print(f"{self.name:<14} trials {self.trials:>6}  failures {self.failures:>4}  {self.figure}"
              f"  [{verdict}]", flush=True)
        for n in self.notes:
            print(f"{'':<16}{n}", flush=True)


def _job(job_id: str) -> dict[str, Any]:
    return {**JOB, "job_id": job_id}


def _final_records(journal_path: Path, robot_id: str) -> dict[str, Any]:
    j = Journal(journal_path, robot_id)
    try:
        return {r.job_id: (j.get(r.job_id), j.transitions(r.job_id)) for r in j.list(limit=100_000)}
    finally:
        j.close()


def kill9(n: int, work: Path) -> Line:
    """kill -9 at random moments of jobs' lives (accepting, running, journaling): after the
    restart every acked job is in the journal and ends, none runs twice."""
    line = Line("kill -9")
    rng = random.Random(7)
    acked_all = 0
    for t in range(n):
        wd = work / f"kill{t}"
        wp = start_worker("kinematic", "k9", wd, extra=[*SLOW, "--option", "time_scale=0.005"])
        acked: list[str] = []
        stop = threading.Event()

        def submit(wp: WorkerProcess = wp, acked: list[str] = acked, stop: threading.Event = stop,
                   t: int = t) -> None:
            with Client(wp.endpoint, timeout_s=2) as c:
                k = 0
                while not stop.is_set():
                    try:
                        c.submit("k9", _job(f"t{t}-{k}"), retries=0)
                        acked.append(f"t{t}-{k}")
                    except Exception:  # the worker died under it: not acked
                        pass
                    k += 1
                    time.sleep(0.15)

        th = threading.Thread(target=submit, daemon=True)
        th.start()
        time.sleep(rng.uniform(0.3, 2.5))
        wp.kill()
        stop.set()
        th.join(10)
        # the same worker, its jobs run flat out after the restart: what is checked from here
        # (each acked job ends once, none lost) does not depend on how fast they move
        wp = start_worker("kinematic", "k9", wd, endpoint=wp.endpoint, journal=wp.journal,
                          extra=[*SLOW, "--option", "time_scale=0"])
        try:
            with Client(wp.endpoint, timeout_s=5) as c:
                for jid in acked:
                    rec = c.wait("k9", jid, timeout_s=120)
                    if rec is None:
                        line.fail(f"trial {t}: acked job {jid} lost")
                    elif rec["state"] not in FINAL:
                        line.fail(f"trial {t}: {jid} ended {rec['state']}")
        finally:
            wp.stop()
        for jid, (rec, trans) in _final_records(wp.journal, "k9").items():
            if sum(s == "running" for s, *_ in trans) > 1:
                line.fail(f"trial {t}: {jid} ran twice")
            if rec.state in ("completed", "partial") and not rec.result:
                line.fail(f"trial {t}: {jid} {rec.state} without its result")
        line.trials += 1
        acked_all += len(acked)
    line.figure = f"{acked_all} acked jobs: 0 lost, 0 run twice wanted"
    return line


def estop_restart(n: int, work: Path) -> Line:
    """e-stop → submit → kill -9 → restart: stopped after, nothing started; resume refused on
    the control key (a non-operator), then the operator's resume runs the job."""
    line = Line("e-stop+kill")
    held = refused = 0
    for t in range(n):
        wp = start_worker("kinematic", "held", work / f"held{t}", extra=SLOW)
        try:
            with Client(wp.endpoint) as c:
                c.estop("held")
                c.submit("held", _job(f"h{t}"))
            wp.kill()
            wp = restart(wp)
            with Client(wp.endpoint) as c:
                time.sleep(0.5)
                st = c.state("held")
                rec = c.jobs("held", f"h{t}")[0]
                if st["estopped"] and rec["state"] == "queued":
                    held += 1
                else:
                    line.fail(f"trial {t}: estopped {st['estopped']}, job {rec['state']}")
                try:
                    c._get(tp.control_key("held"), json.dumps({"schema": "anyuser.control/1",
                                                               "command": "resume"}).encode(),
                           what="resume", robot_id="held")
                    line.fail(f"trial {t}: resume on the control key was taken")
                except RemoteError as exc:
                    refused += exc.code == "operator_only"
                c.resume("held")
                if c.wait("held", f"h{t}", timeout_s=120)["state"] != "completed":
                    line.fail(f"trial {t}: the job did not run after the operator's resume")
        finally:
            wp.stop()
        line.trials += 1
    line.figure = f"{held}/{n} e-stopped after, 0 started; non-operator resume refused {refused}/{n}"
    return line


def duplicates(n: int, work: Path) -> Line:
    """Every submission sent twice (the retry after a delayed ack), the second formatted another
    way: one job each, the same ack."""
    line = Line("duplicates")
    wp = start_worker("kinematic", "dup", work / "dup", extra=[*SLOW, "--queue", str(n + 10)])
    dup = 0
    try:
        with Client(wp.endpoint) as c:
            for k in range(n):
                job = _job(f"d{k}")
                a = c.submit("dup", json.dumps(job, separators=(",", ":")).encode(), retries=0)
                b = c.submit("dup", json.dumps(job, indent=1, sort_keys=True).encode(), retries=0)
                line.trials += 1
                if (a["job_id"], a["accepted_at_ms"]) != (b["job_id"], b["accepted_at_ms"]):
                    dup += 1
                    line.fail(f"d{k}: two acks {a} {b}")
            jobs = c.jobs("dup")
        if len(jobs) != n:
            line.fail(f"{len(jobs)} jobs journaled for {n}")
    finally:
        wp.stop()
    line.figure = f"{dup} duplicates"
    return line


def _fuzz_payloads(n: int, seed: int) -> list[bytes]:
    """Hypothesis's structure-aware payloads (messages shaped like ours with wrong values, any
    JSON, byte flips and cuts of valid messages, raw bytes): anyuser.testing.fuzz."""
    from anyuser.testing.fuzz import draw_many, payloads

    valid = [json.dumps(_job("f")).encode(), b'{"schema": "anyuser.control/1", "command": "cancel"}',
             b'{"schema": "anyuser.register/1", "image": {"data_b64": "QUJD", "media_type": "image/png"}, '
             b'"snapshot": {"camera": "room", "id": "x"}}']
    return draw_many(payloads(valid), n, seed=seed)


def fuzz(n: int, work: Path) -> Line:
    """Fuzzed payloads to every key and to the validator: every reply structured JSON, no
    traceback, the worker alive."""
    from anyuser.errors import AnyuserError
    from anyuser.wire import parse_job

    line = Line("fuzz")
    payloads = _fuzz_payloads(n, seed=11)
    keys = [tp.job_key("fz"), tp.control_key("fz"), tp.operator_key("fz"), tp.register_key("fz"),
            tp.state_key("fz"), tp.jobs_key("fz")]
    wp = start_worker("kinematic", "fz", work / "fuzz", extra=SLOW)
    bad = 0
    try:
        with Client(wp.endpoint, timeout_s=5) as c:
            zid = c.robot_session("fz")
            for k, p in enumerate(payloads):
                key = keys[k % len(keys)]
                replies = [r for r in c.session.get(key, payload=p, timeout=5)
                           if r.replier_id is not None and str(r.replier_id.zid) == zid]
                line.trials += 1
                try:
                    msg = json.loads(bytes(replies[0].ok.payload.to_bytes()))
                    assert str(msg["schema"]).startswith("anyuser.")
                except Exception:
                    bad += 1
                    line.fail(f"{key}: unstructured reply to {p[:60]!r}")
            alive = c.state("fz")["robot_id"] == "fz"
        for p in payloads:  # the validator (anyuser validate) in process: only its own errors
            try:
                parse_job(p)
            except AnyuserError:
                pass
            except Exception as exc:
                bad += 1
                line.fail(f"validate: {type(exc).__name__} on {p[:60]!r}")
        if "Traceback" in wp.log():
            line.fail("a traceback in the worker's log")
        if not alive:
            line.fail("the worker died")
    finally:
        wp.stop()
    line.figure = f"{bad} unstructured replies or tracebacks; worker alive"
    return line


def _rss_mb(pid: int) -> float:
    for row in Path(f"/proc/{pid}/status").read_text().splitlines():
        if row.startswith("VmRSS:"):
            return int(row.split()[1]) / 1024
    return float("nan")


def _flood(endpoint: str, key: str, copies: int, nbytes: int, out: Any) -> None:
    """In a process of its own (as an attacker's would be): ``copies`` concurrent payloads of
    ``nbytes`` to ``key``; each answer's code onto ``out``."""
    blob = b'{"schema": "anyuser.job/1", "x": "' + b"x" * nbytes + b'"}'

    def one() -> None:
        with Client(endpoint, timeout_s=5) as c:
            try:
                c._get(key, blob, what="flood", robot_id="big")
                out.put("accepted")
            except RemoteError as exc:
                out.put(exc.code)
            except tp.TransportError as exc:
                out.put(exc.code)
            except Exception as exc:
                out.put(type(exc).__name__)

    ths = [threading.Thread(target=one) for _ in range(copies)]
    for th in ths:
        th.start()
    for th in ths:
        th.join()


def big_payloads(n: int, work: Path) -> Line:
    """8 concurrent 25 MB payloads on ``job`` and on ``register`` (from two other processes):
    refused, the worker's memory barely moves, and STOP (from this one) answered fast meanwhile."""
    import multiprocessing

    line = Line("big payloads")
    wp = start_worker("kinematic", "big", work / "big", extra=SLOW)
    stops: list[float] = []
    ctx = multiprocessing.get_context("spawn")
    codes_q = ctx.Queue()
    codes: list[str] = []
    try:
        with Client(wp.endpoint) as c:
            c.estop("big")
            c.resume("big")  # (the session and the robot's id looked up before the floods)
            before = _rss_mb(wp.proc.pid)
            peak = before
            for _round in range(max(1, n)):
                procs = [ctx.Process(target=_flood, args=(wp.endpoint, k, 8, 25 * 2**20, codes_q))
                         for k in (tp.job_key("big"), tp.register_key("big"))]
                for p in procs:
                    p.start()
                while any(p.is_alive() for p in procs):
                    t0 = time.perf_counter()
                    c.estop("big")
                    stops.append((time.perf_counter() - t0) * 1e3)
                    c.resume("big")
                    peak = max(peak, _rss_mb(wp.proc.pid))
                    time.sleep(0.05)
                for p in procs:
                    p.join()
            while not codes_q.empty():
                codes.append(codes_q.get())
            time.sleep(1.0)
            rise = _rss_mb(wp.proc.pid) - before
        line.trials = len(codes)
        for code in codes:  # refused by the worker, or dropped by its link unread (no reply)
            if code not in ("payload_too_large", "no_reply", "TransportError"):
                line.fail(f"answered {code}")
        worst = max(stops) if stops else float("nan")
        line.figure = (f"RSS rise {rise:.0f} MB after (< 50; peak +{peak - before:.0f} MB), STOP p50 "
                       f"{statistics.median(stops):.1f} ms, max {worst:.1f} ms (< 100) over "
                       f"{len(stops)} stops")
        line.ok = rise < 50 and worst < 100 and len(codes) == 16 * max(1, n)
    finally:
        wp.stop()
    return line


def load(n: int, work: Path) -> Line:
    """8 clients × n submissions, 2 subscribers, an e-stop in the middle: exactly one answer
    to each (an ack or a structured refusal)."""
    line = Line("load")
    wp = start_worker("kinematic", "load", work / "load", extra=[*SLOW, "--queue", str(8 * n + 10)])
    answers: dict[str, int] = {}
    lock = threading.Lock()
    try:
        subs = [Client(wp.endpoint) for _ in range(2)]
        got = [0, 0]
        def counter(i: int) -> Callable[[Any], None]:
            return lambda _s: got.__setitem__(i, got[i] + 1)

        decl = [s.session.declare_subscriber(tp.event_key("load"), counter(i)) for i, s in enumerate(subs)]

        def client(i: int) -> None:
            with Client(wp.endpoint, timeout_s=10) as c:
                for k in range(n):
                    jid = f"c{i}-{k}"
                    try:
                        c.submit("load", _job(jid), retries=0)
                        out = "ack"
                    except RemoteError as exc:
                        out = exc.code
                    except Exception as exc:
                        out = type(exc).__name__
                    with lock:
                        answers[jid] = answers.get(jid, 0) + 1
                        if out not in ("ack", "busy") and len(line.notes) < 3:
                            line.notes.append(f"{jid}: {out}")

        ths = [threading.Thread(target=client, args=(i,)) for i in range(8)]
        for th in ths:
            th.start()
        time.sleep(0.5)
        with Client(wp.endpoint) as c:
            c.estop("load")
            time.sleep(0.3)
            c.resume("load")
        for th in ths:
            th.join()
        for d in decl:
            d.undeclare()
        for s in subs:
            s.close()
        line.trials = 8 * n
        for jid in (f"c{i}-{k}" for i in range(8) for k in range(n)):
            if answers.get(jid) != 1:
                line.fail(f"{jid}: {answers.get(jid, 0)} answers")
        line.figure = f"{sum(answers.values())} answers to {8 * n} submissions; events seen {got}"
    finally:
        wp.stop()
    return line


def disk_full(n: int, work: Path) -> Line:
    """n submissions to a worker whose journal is on a small real disk (a tmpfs) that something
    else fills a third of the way through: every acked job ends and the journal says how, as
    the robot's final event did; the jobs after are refused ``disk_full`` (with why); once the
    room is back a new job is accepted."""
    from anyuser.testing.disks import NoSmallDisk, fill, small_disk

    line = Line("disk full")
    try:
        with small_disk(work / "disk", 32) as disk:
            wp = start_worker("kinematic", "df", work / "df", journal=disk / "df.sqlite",
                              extra=[*SLOW, "--queue", str(n + 10)])
            finals: dict[str, str] = {}
            acked, refused = [], {}
            try:
                with Client(wp.endpoint, timeout_s=10) as c:
                    def on_event(s: Any) -> None:
                        ev = json.loads(bytes(s.payload.to_bytes()))
                        if ev["type"] in ("finished", "failed", "cancelled", "interrupted"):
                            finals[ev["job_id"]] = ev["data"].get("state", ev["type"])

                    sub = c.session.declare_subscriber(tp.event_key("df"), on_event)
                    for k in range(n):
                        if k == n // 3:
                            used = sum(f.stat().st_size for f in disk.iterdir())
                            filled = fill(disk / "filler")
                        try:
                            c.submit("df", _job(f"f{k}"), retries=0)
                            acked.append(f"f{k}")
                        except RemoteError as exc:
                            refused[f"f{k}"] = exc.code
                        line.trials += 1
                    for jid in acked:
                        c.wait("df", jid, timeout_s=120)
                    time.sleep(0.5)
                    records = {r["job_id"]: r for r in c.jobs("df")}
                    (disk / "filler").unlink()
                    try:
                        c.submit("df", _job("after"), retries=0)
                        back = True
                    except RemoteError as exc:
                        back = False
                        line.fail(f"room back, a new job still refused: {exc.code}")
                    sub.undeclare()
            finally:
                wp.stop()
    except NoSmallDisk as exc:
        line.figure = f"not run: {exc}"
        line.ok = False
        return line
    for jid in acked:
        rec = records.get(jid)
        if rec is None or rec["state"] not in FINAL:
            line.fail(f"acked {jid}: the journal says {rec and rec['state']}")
        elif finals.get(jid) != rec["state"]:
            line.fail(f"acked {jid}: the robot said {finals.get(jid)}, the journal {rec['state']}")
    codes = sorted(set(refused.values()))
    if any(code not in ("disk_full", "busy") for code in codes):
        line.fail(f"refused with {codes}")
    line.figure = (f"{len(acked)} acked, each journaled as the robot ended it (the disk filled at job "
                   f"{n // 3}: {used >> 20} MB in use, {filled >> 20} MB more written); "
                   f"{len(refused)} refused "
                   f"({', '.join(codes) or 'none'}); a job accepted once there was room: {back}")
    line.ok = bool(refused) and back
    return line


def _again(fn: Callable[[], Any], within_s: float = 10.0) -> Any:
    """``fn()``, tried again while the link is not back (TransportError)."""
    give_up = time.monotonic() + within_s
    while True:
        try:
            return fn()
        except tp.TransportError:
            if time.monotonic() > give_up:
                raise
            time.sleep(0.1)


def link_loss(n: int, work: Path) -> Line:
    """The robot's own link, in a network namespace (anyuser.testing.lossylink): per trial a job
    runs, 30 % of packets are lost for 3 s, then none get through for 3 s; a STOP sent 1 s into
    the blackout must reach the robot within 1 s of the link coming back. Then a robot with a
    dead-man time (1 s) that loses its link mid-job must stop by itself."""
    from anyuser.testing.lossylink import LossyLink, NoLossyLink

    line = Line("link loss")
    late, answered, asked = [], 0, 0
    deadman_ok = deadman_trials = 0
    try:
        with LossyLink(seed=3) as link:
            ep = f"tcp/{link.robot_ip}:{free_port()}"
            paced = ["--option", "time_scale=1", "--option", "start=[0, 0, 0]"]
            wp = start_worker("kinematic", "ln", work / "link", endpoint=ep, wrap=link.wrap([]),
                              extra=paced)
            try:
                with Client(ep, timeout_s=1) as c:
                    for t in range(n):
                        c.submit("ln", _job(f"l{t}"))
                        link.loss, t0 = 0.3, time.monotonic()
                        while time.monotonic() - t0 < 3.0:  # normal requests under loss
                            asked += 1
                            try:
                                c.jobs("ln", f"l{t}")
                                answered += 1
                            except Exception:  # (no link at the moment: asked again soon)
                                time.sleep(0.05)
                        link.loss = 1.0
                        back: list[float] = []
                        threading.Timer(3.0, lambda b=back: (setattr(link, "loss", 0.0),
                                                             b.append(time.monotonic()))).start()
                        time.sleep(1.0)
                        try:
                            c.estop("ln", keep_trying_s=10)
                            late.append(time.monotonic() - back[0])
                            if late[-1] >= 1.0:
                                line.notes.append(f"trial {t}: STOP {late[-1]:.2f} s after the link was back")
                        except Exception as exc:
                            line.fail(f"trial {t}: no STOP answer: {exc}")
                        line.trials += 1
                        # (the STOP may have gone on a fresh session: this one's link comes back
                        # within a second)
                        _again(lambda c=c: c.resume("ln"))
                        _again(lambda c=c, t=t: c.cancel("ln", f"l{t}"))
            finally:
                wp.stop()
            wd = start_worker("kinematic", "dm", work / "deadman",
                              endpoint=f"tcp/{link.robot_ip}:{free_port()}", wrap=link.wrap([]),
                              extra=[*paced, "--deadman-s", "1.0"])
            try:
                for t in range(max(1, n // 3)):
                    with Client(wd.endpoint, timeout_s=2) as c:
                        c.submit("dm", _job(f"d{t}"))
                        for ev in c.events("dm", f"d{t}", timeout_s=30):
                            if ev is not None and ev["type"] == "segment_started":
                                break
                        link.loss = 1.0
                        time.sleep(4.0)
                        link.loss = 0.0
                        time.sleep(1.0)
                        rec = c.wait("dm", f"d{t}", timeout_s=30)
                        st = c.state("dm")
                        deadman_trials += 1
                        line.trials += 1
                        if rec and rec["state"] == "cancelled" and st["estopped"]:
                            deadman_ok += 1
                        else:
                            line.fail(f"dead-man trial {t}: job {rec and rec['state']}, "
                                      f"e-stopped {st['estopped']}")
                        c.resume("dm")
            finally:
                wd.stop()
    except NoLossyLink as exc:
        line.figure, line.ok = f"not run: {exc}", False
        return line
    worst = max(late, default=float("nan"))
    median = statistics.median(late) if late else float("nan")
    line.figure = (f"STOP after the link came back: median {median:.2f} s, "
                   f"max {worst:.2f} s (< 1) over {len(late)}; {answered}/{asked} requests answered "
                   f"under 30 % loss; stopped by the dead-man {deadman_ok}/{deadman_trials}")
    line.ok = bool(late) and worst < 1.0 and deadman_ok == deadman_trials
    return line


def _http(port: int, method: str, path: str, body: bytes = b"") -> tuple[int, bytes, float]:
    import http.client

    t0 = time.monotonic()
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request(method, path, body=body, headers={"Host": f"127.0.0.1:{port}",
                                                  "Content-Type": "application/json"})
    r = conn.getresponse()
    data = r.read()
    conn.close()
    return r.status, data, time.monotonic() - t0


def stalled_tablet(n: int, work: Path) -> Line:
    """n rounds of 500 stalled connections to the tablet bridge (half of them requests sent
    half-way, half idle, from 16 addresses): STOP and a normal request from a page answered in
    under 1 s each time."""
    import socket

    from anyuser.testing.workers import tablet_page

    line = Line("stalled tablet")
    wp = start_worker("kinematic", "tab", work / "tab", extra=SLOW)
    took: list[float] = []
    try:
        with tablet_page(wp.endpoint, work / "tab") as url:
            port = int(url.rsplit(":", 1)[1].strip("/"))
            for t in range(n):
                socks = []
                for k in range(500):
                    s = socket.socket()
                    s.bind((f"127.0.0.{2 + k % 16}", 0))
                    s.settimeout(10)
                    try:
                        s.connect(("127.0.0.1", port))
                        if k % 2:
                            s.sendall(b"POST /api/plan HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-")
                    except OSError:  # refused or reset: the server protecting itself
                        pass
                    socks.append(s)
                try:
                    st, data, dt = _http(port, "POST", "/api/robots/tab/control", b'{"command": "estop"}')
                    took.append(dt)
                    if st != 200 or not json.loads(data).get("estopped"):
                        line.fail(f"round {t}: STOP answered {st} {data[:80]!r}")
                    st, data, dt = _http(port, "GET", "/api/robots")
                    took.append(dt)
                    if st != 200:
                        line.fail(f"round {t}: a normal request answered {st}")
                except OSError as exc:  # refused, reset or timed out: a failure, not a crash
                    line.fail(f"round {t}: not answered: {exc}")
                finally:
                    for s in socks:
                        s.close()
                with Client(wp.endpoint) as c:
                    c.resume("tab")
                line.trials += 1
    finally:
        wp.stop()
    worst = max(took, default=float("nan"))
    line.figure = (f"STOP and a normal request among 500 stalled connections: max {worst * 1e3:.0f} ms "
                   "(< 1000)")
    line.ok = bool(took) and worst < 1.0
    return line


def router_death(n: int, work: Path) -> Line:
    """The router killed -9 mid-job and restarted after 0.5–5 s, n times under one worker and
    one client: each job runs on, both reconnect by themselves, the client's stream has every
    event of the job in order (those sent while the router was down asked of the robot), and
    ``wait`` returns the state the journal holds."""
    from anyuser.testing.workers import start_router

    line = Line("router death")
    rng = random.Random(13)
    hub = f"tcp/127.0.0.1:{free_port()}"
    router = start_router(hub, work / "router")
    wp = start_worker("kinematic", "rd", work / "router", connect=hub,
                      extra=["--option", "time_scale=0.05", "--option", "start=[0, 0, 0]"])
    missed_all, outages = 0, []
    try:
        with Client(hub, timeout_s=2) as c:
            for t in range(n):
                jid = f"r{t}"
                c.submit("rd", _job(jid), retries=5)
                kill_at, down_s = time.monotonic() + rng.uniform(0.2, 2.0), rng.uniform(0.5, 5.0)
                events, down = [], None
                try:
                    for ev in c.events("rd", jid, timeout_s=120, idle_s=0.1):
                        if ev is not None:
                            events.append(ev)
                        now = time.monotonic()
                        if down is None and now >= kill_at:
                            router.kill()
                            down = [time.time() * 1e3, float("inf")]
                            back_at = now + down_s
                        elif down is not None and router.proc.poll() is not None and now >= back_at:
                            router = start_router(hub, work / "router")
                            down[1] = time.time() * 1e3
                            outages.append(down_s)
                    if router.proc.poll() is not None:  # the job ended first: the router comes back
                        time.sleep(max(0.0, back_at - time.monotonic()))
                        router = start_router(hub, work / "router")
                        outages.append(down_s)
                    rec = c.wait("rd", jid, timeout_s=60)
                except Exception as exc:
                    line.fail(f"trial {t}: {type(exc).__name__}: {exc}")
                    line.trials += 1
                    if router.proc.poll() is not None:
                        router = start_router(hub, work / "router")
                    continue
                line.trials += 1
                seqs = [e["seq"] for e in events]
                if seqs != list(range(seqs[0], seqs[0] + len(seqs))):
                    line.fail(f"trial {t}: events with gaps or twice: {seqs[:3]}…")
                last = events[-1]
                if last["type"] != "finished" or rec is None or rec["state"] != last["data"].get("state"):
                    line.fail(f"trial {t}: stream ended {last['type']}, journal {rec and rec['state']}")
                if down is not None:
                    missed_all += sum(down[0] < e["t_ms"] < down[1] for e in events)
    finally:
        wp.stop()
        router.stop()
    line.figure = (f"{missed_all} events sent while the router was down, all replayed in order; outages "
                   f"{min(outages, default=0):.1f}–{max(outages, default=0):.1f} s")
    line.ok = missed_all > 0
    return line


ACK_P50_MS, ACK_P99_MS, FIRST_MOTION_MS = 1.5, 5.0, 150.0


def ack_latency(n: int, work: Path) -> Line:
    """Submit → ack, ``n`` jobs to a kinematic worker whose robot computes flat out and ``n`` to
    one that moves in real time, raw Zenoh get/reply in the same run; then kill -9 after the
    last ack: every acked job must be in the journal (acked only once journaled and synced)."""
    from transport import WARM_UP, bench_job, raw_zenoh, submit_latencies  # (bench/, beside this file)

    line = Line("ack")
    job = bench_job()
    raw = raw_zenoh(n, json.dumps({**job, "job_id": "raw"}).encode())
    figs = [f"raw Zenoh p50 {_pct(raw, 50):.2f} / p99 {_pct(raw, 99):.2f} ms"]
    for how, opts in (("robot computing", []), ("robot in real time", ["--option", "time_scale=1"])):
        wp = start_worker("kinematic", "ack", work / f"ack-{len(figs)}",
                          extra=["--queue", str(n + WARM_UP + 10), *opts])
        try:
            with Client(wp.endpoint) as c:
                c.state("ack")
                submit_latencies(c, "ack", WARM_UP, job, prefix="warm")
                lat = submit_latencies(c, "ack", n, job, prefix="a")
            wp.kill()  # at once after the last ack: what was acked must be on disk
        finally:
            wp.stop()
        kept = _final_records(wp.journal, "ack")
        lost = [f"a{i}" for i in range(n) if f"a{i}" not in kept]
        for jid in lost[:3]:
            line.fail(f"{how}: acked job {jid} not in the journal after kill -9")
        line.failures += max(0, len(lost) - 3)
        p50, p99 = _pct(lat, 50), _pct(lat, 99)
        line.ok = line.ok and p50 <= ACK_P50_MS and p99 <= ACK_P99_MS
        figs.append(f"{how} p50 {p50:.2f} / p99 {p99:.2f} ms")
        line.trials += n
    line.figure = "; ".join(figs) + f" (bound {ACK_P50_MS} / {ACK_P99_MS} ms)"
    return line


def first_motion(n: int, work: Path) -> Line:
    """Submit → the AIDAL's first motion command (SAPIEN, CPU), ``n`` tries."""
    import contextlib
    import io

    from transport import first_motion as timed_first_motion

    line = Line("first motion")
    with contextlib.redirect_stdout(io.StringIO()):  # (its own lines: bench/transport.py prints them)
        ms = timed_first_motion(work / "motion", "chaos", trials=n)
    line.trials = len(ms)
    worst = max(ms, default=float("inf"))
    line.ok = len(ms) == n and worst <= FIRST_MOTION_MS
    line.figure = (f"submit → first motion on the AIDAL {', '.join(f'{m:.0f}' for m in ms)} ms "
                   f"(bound {FIRST_MOTION_MS:.0f} ms)")
    return line


def _pct(xs: list[float], q: int) -> float:
    return float(statistics.quantiles(xs, n=100)[q - 1]) if len(xs) > 1 else float(xs[0])


TRIALS: dict[str, tuple[Callable[[int, Path], Line], int, int]] = {
    "kill9": (kill9, 50, 3),
    "estop": (estop_restart, 20, 2),
    "duplicates": (duplicates, 200, 20),
    "fuzz": (fuzz, 10_000, 300),
    "big": (big_payloads, 2, 1),
    "load": (load, 100, 10),
    "router": (router_death, 20, 2),
    "disk": (disk_full, 100, 12),
    "link": (link_loss, 10, 2),
    "stalled": (stalled_tablet, 5, 1),
    "ack": (ack_latency, 300, 20),
    "motion": (first_motion, 3, 1),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", action="store_true", help="a few trials of each (the test suite's)")
    ap.add_argument("--only", help="comma-separated: " + ", ".join(TRIALS))
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else list(TRIALS)
    ok = True
    with tempfile.TemporaryDirectory(prefix="anyuser-chaos-") as d:
        for name in names:
            fn, full, small = TRIALS[name]
            t0 = time.monotonic()
            line = fn(small if args.small else full, Path(d))
            line.figure += f" ({time.monotonic() - t0:.0f} s)"
            line.show()
            ok = ok and line.ok and line.failures == 0
    return 0 if ok else 1


if __name__ == "__main__":
    os.environ.setdefault("RUST_LOG", "error")
    sys.exit(main())
