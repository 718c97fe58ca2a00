"""Robot workers over Zenoh on loopback: jobs, events, control, journal, concurrency."""

from __future__ import annotations

import dataclasses
import json
import math
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from anyuser.demo import draw_on_camera
from anyuser.service.client import Client, RemoteError
from anyuser.testing.workers import restart, start_worker

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "anyuser" / "demos"
LINE = {"schema": "anyuser.sketch/1", "width": 640, "height": 480,
        "strokes": [[[100, 400], [300, 400], [500, 400]]]}


def _kinematic_job(job_id: str | None = None, **extra) -> dict:
    cam = json.loads((EX / "living_room" / "camera.json").read_text())
    job = {"schema": "anyuser.job/1", "sketch": json.loads((EX / "living_room" / "sketch.json").read_text()),
           "camera": cam, **extra}
    if job_id:
        job["job_id"] = job_id
    return job


@pytest.fixture(scope="module")
def aidal_worker(tmp_path_factory):
    wp = start_worker("realman_aidal", "aidal", tmp_path_factory.mktemp("aidal"),
                      extra=["--scene", "living_room", "--seed", "4", "--option", "start=[1.2, 2.0, 0.0]",
                             "--option", "time_scale=0.25"])  # 4× real time
    yield wp
    wp.stop()


@pytest.fixture
def slow_worker(tmp_path):
    """A kinematic robot moving at a tenth of real time: jobs last a few seconds."""
    wp = start_worker("kinematic", "slow", tmp_path, extra=["--option", "time_scale=0.1",
                                                            "--option", "start=[0, 0, 0]"])
    yield wp
    wp.stop()


def test_submit_ack_events_result_on_the_sapien_aidal(aidal_worker):
    scene = json.loads((EX / "aidal_living_room" / "scene.json").read_text())
    with Client(aidal_worker.endpoint) as c:
        assert c.robots() == ["aidal"]
        photo = c.photo("aidal")
        assert photo.png[:4] == b"\x89PNG" and photo.camera.name == "room"
        sketch = draw_on_camera(scene["sketch_world"], photo.camera).to_dict()
        # (its latency is a figure of bench/transport.py, not a check on a loaded machine)
        # a photo the worker never served (or no longer keeps) is refused, and nothing is journaled
        stale = dataclasses.replace(photo, id="0123456789ab")
        with pytest.raises(RemoteError) as e:
            c.submit("aidal", sketch=sketch, snapshot=stale)
        assert (e.value.code, e.value.field) == ("unknown_snapshot", "snapshot.id")
        assert c.jobs("aidal") == []
        ack = c.submit("aidal", sketch=sketch, snapshot=photo, text=scene["text"])
        assert ack["schema"] == "anyuser.ack/1" and ack["queue_position"] == 0
        events = list(c.events("aidal", ack["job_id"], timeout_s=300, after_seq=-1))
        rec = c.wait("aidal", ack["job_id"])
    kinds = [e["type"] for e in events]
    assert kinds[-1] == "finished" and "started" in kinds and "progress" in kinds
    assert [e["seq"] for e in events] == sorted({e["seq"] for e in events})  # in order, none twice
    started = next(e for e in events if e["type"] == "segment_started")
    assert {"macro", "confidence", "index"} <= set(started["data"])
    check = [e for e in events if e["type"] == "check_under"]
    outcome = [(s["index"], s["macro"], s["status"], s["detail"][:80]) for s in rec["result"]["segments"]]
    assert check and check[0]["data"]["clearance_m"] == pytest.approx(0.35, abs=0.03), outcome
    assert check[0]["data"]["traversable"] is False
    # the stroke runs on under the table the base cannot enter: that part is `unreachable`, neither
    # a success nor adherent, so the job is partial; everything the robot drove adhered
    assert rec["state"] == "partial" and rec["result"]["schema"] == "anyuser.result/1"
    segs = rec["result"]["segments"]
    beyond = [s for s in segs if s["macro"] == "none"]
    assert beyond and all(s["status"] == "unreachable" for s in beyond), outcome
    assert not any(s["success"] or s["adherent"] for s in beyond)
    assert all(s["adherent"] and s["success"] for s in segs if s["macro"] != "none"), outcome


def test_estop_halts_the_base_within_5_cm_and_refuses_motion_until_resume(aidal_worker):
    with Client(aidal_worker.endpoint) as c:
        photo = c.photo("aidal")
        # a long straight mop path across the open floor, from where the robot stands
        x, y, _ = c.state("aidal")["pose"]
        sketch = draw_on_camera({"strokes": [{"points": [[x, y], [x, y - 1.0]]}]}, photo.camera).to_dict()
        ack = c.submit("aidal", sketch=sketch, snapshot=photo)
        for ev in c.events("aidal", ack["job_id"], timeout_s=120):
            if ev["type"] == "segment_started":  # driving now, at 0.30 m/s (simulated)
                reply = c.estop("aidal")
                assert reply["ok"] and reply["estopped"]
            if ev["type"] in ("cancelled", "finished", "failed"):
                final = ev
                break
        assert final["type"] == "cancelled" and final["data"]["reason"] == "e-stop"
        stop = final["data"]["estop"]
        moved = math.dist(stop["pose_at_request"][:2], stop["pose_halted"][:2])
        assert moved <= 0.05
        assert c.state("aidal")["estopped"] is True
        # while e-stopped a job is accepted but does not start
        ack2 = c.submit("aidal", sketch=sketch, snapshot=photo)
        time.sleep(1.0)
        assert c.jobs("aidal", ack2["job_id"])[0]["state"] == "queued"
        assert c.resume("aidal")["estopped"] is False
        assert c.wait("aidal", ack2["job_id"], timeout_s=300)["state"] in ("completed", "partial")


def test_malformed_payloads_get_structured_errors_and_the_worker_keeps_serving(slow_worker):
    bad = [b"", b"not json", b"[1, 2]", b'{"schema": "anyuser.job/9"}',
           json.dumps({"schema": "anyuser.job/1"}),
           json.dumps({"schema": "anyuser.job/1", "sketch": {**LINE, "strokes": [[[1, 2]]]}}),
           json.dumps({"schema": "anyuser.job/1", "sketch": LINE, "params": {"d_step_m": -1}}),
           json.dumps({"schema": "anyuser.job/1", "sketch": LINE, "robot": "someone_else"}),
           json.dumps({"schema": "anyuser.job/1", "sketch": LINE, "snapshot": {"camera": "nope"}}),
           json.dumps(_kinematic_job("dup")), json.dumps({**_kinematic_job("dup"), "text": "other"})]
    with Client(slow_worker.endpoint) as c:
        codes = []
        for payload in bad:
            try:
                ack = c.submit("slow", payload.encode() if isinstance(payload, str) else payload)
                codes.append(("ack", ack["job_id"]))
            except RemoteError as exc:
                assert exc.code and exc.message
                codes.append((exc.code, exc.field))
        assert codes == [("invalid_json", "$"), ("invalid_json", "$"), ("invalid_type", "$"),
                         ("unsupported_schema", "schema"), ("missing_field", "sketch"),
                         ("stroke_too_short", "sketch.strokes[0]"), ("param_out_of_range", "params.d_step_m"),
                         ("unknown_robot", "robot"), ("unknown_camera", "snapshot.camera"), ("ack", "dup"),
                         ("job_id_conflict", "job_id")]
        # the same job again is idempotent: the original ack
        again = c.submit("slow", _kinematic_job("dup"))
        assert again["job_id"] == "dup" and again["queue_position"] == 0
        assert c.wait("slow", "dup", timeout_s=120)["state"] == "completed"


def test_cancel_a_running_and_a_queued_job(slow_worker):
    with Client(slow_worker.endpoint) as c:
        a = c.submit("slow", _kinematic_job("a"))
        b = c.submit("slow", _kinematic_job("b"))
        assert b["queue_position"] == 1
        watch = c.events("slow", "b", idle_s=0.2)  # b waits behind a: its latest event, then heartbeats
        assert next(watch)["type"] == "accepted" and next(watch) is None
        watch.close()
        assert c.cancel("slow", "b")["ok"]
        for ev in c.events("slow", "a", timeout_s=60):
            if ev["type"] == "segment_finished":
                # once: a second segment_finished already on its way when the first cancel ended
                # the job would find nothing running (a make test run under load saw None)
                assert c.cancel("slow")["job_id"] == "a"
                break
        assert c.wait("slow", "a")["state"] == "cancelled"
        # a watcher who comes late asks for the whole story: from the first event, none missing
        story = list(c.events("slow", "a", timeout_s=30, after_seq=-1))
        assert story[0]["type"] == "accepted" and "started" in [e["type"] for e in story]
        assert story[-1]["type"] == "cancelled"
        assert [e["seq"] for e in story] == list(range(story[0]["seq"], story[0]["seq"] + len(story)))
        assert c.jobs("slow", "b")[0]["state"] == "cancelled"
        assert not c.cancel("slow")["ok"]  # nothing running now
        assert a["job_id"] == "a"


def test_sigkill_mid_job_then_restart_reports_interrupted(tmp_path):
    wp = start_worker("kinematic", "crashy", tmp_path, extra=["--option", "time_scale=0.2"])
    try:
        with Client(wp.endpoint) as c:
            c.submit("crashy", {**_kinematic_job("early"), "robot": "crashy"})  # the worker's id names it
            assert c.wait("crashy", "early", timeout_s=120)["state"] == "completed"
            c.submit("crashy", _kinematic_job("victim"))
            c.submit("crashy", _kinematic_job("next"))
            for ev in c.events("crashy", "victim", timeout_s=60):
                if ev["type"] == "segment_finished":
                    break
            wp.kill()
        wp = restart(wp)
        with Client(wp.endpoint) as c:
            (rec,) = c.jobs("crashy", "victim")
            assert rec["state"] == "interrupted"
            assert [s for s, *_ in rec["transitions"]] == ["queued", "running", "interrupted"]
            (last,) = list(c.events("crashy", "victim", timeout_s=10))
            assert last["type"] == "interrupted"
            # the job still queued at the crash was not lost: it runs after the restart
            assert c.wait("crashy", "next", timeout_s=120)["state"] == "completed"
            # a job that ended before the crash still answers a late watcher, from the journal
            # (how fast: bench/transport.py)
            (final,) = list(c.events("crashy", "early", timeout_s=30))
            assert final["type"] == "finished" and final["data"]["from_journal"]
            assert final["data"]["state"] == "completed"
    finally:
        wp.stop()


def test_two_robots_served_at_once(tmp_path):
    a = start_worker("kinematic", "k1", tmp_path)
    b = start_worker("kinematic", "k2", tmp_path, connect=a.endpoint)
    try:
        with Client(a.endpoint) as c:
            deadline = time.monotonic() + 30  # discovery on a loaded machine
            while c.robots() != ["k1", "k2"] and time.monotonic() < deadline:
                time.sleep(0.1)
            assert c.robots() == ["k1", "k2"]
            acks = {rid: c.submit(rid, _kinematic_job(f"on-{rid}")) for rid in ("k1", "k2")}
            for rid, ack in acks.items():
                assert c.wait(rid, ack["job_id"])["state"] == "completed"
                assert [j["job_id"] for j in c.jobs(rid)] == [f"on-{rid}"]
    finally:
        b.stop()
        a.stop()
        assert b.proc.returncode == 0 and a.proc.returncode == 0


def test_200_rapid_submissions_from_4_clients_each_get_exactly_one_answer(tmp_path):
    # A queue of 2 and jobs of ~2.6 s each (53 s of motion at time_scale 0.05): the queue
    # fills within the first few submissions whatever the machine's load, so most of the
    # 200 are answered busy. No timing is asserted; the journal's clock orders acks and starts.
    queue_max = 2
    wp = start_worker("kinematic", "rush", tmp_path, extra=["--queue", str(queue_max),
                                                            "--option", "time_scale=0.05"])
    answers: list[tuple[str, str]] = []
    acks: dict[str, dict] = {}
    lock = threading.Lock()

    def client(k: int) -> None:
        with Client(wp.endpoint) as c:
            for i in range(50):
                jid = f"c{k}-{i}"
                try:
                    ack = c.submit("rush", _kinematic_job(jid))
                    got = (jid, "ack" if ack["job_id"] == jid else "wrong")
                except RemoteError as exc:
                    ack, got = None, (jid, exc.code)
                with lock:
                    answers.append(got)
                    if ack is not None:
                        acks[jid] = ack

    try:
        threads = [threading.Thread(target=client, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(300)
        assert len(answers) == 200 and len({j for j, _ in answers}) == 200  # one answer each
        kinds = Counter(kind for _, kind in answers)
        assert set(kinds) <= {"ack", "busy"}
        assert kinds["busy"] > 0, "the queue limit never answered busy"
        assert kinds["ack"] >= queue_max  # the first submissions always fit
        acked = {j for j, kind in answers if kind == "ack"}
        busy = {j for j, kind in answers if kind == "busy"}
        # an ack's queue position counts the jobs waiting and running before it: at most
        # queue_max - 1 waiting (else it would have been busy) and one running
        positions = [a["queue_position"] for a in acks.values()]
        assert min(positions) >= 0 and max(positions) <= queue_max
        with Client(wp.endpoint) as c:
            journaled = {j["job_id"] for j in c.jobs("rush")}
            assert journaled == acked and not busy & journaled  # busy ones were never journaled
            records = {}
            for jid in acked:  # every acknowledged job runs to its end: none is lost
                assert c.wait("rush", jid, timeout_s=300)["state"] == "completed"
                (records[jid],) = c.jobs("rush", jid)
        # No more acks than the queue allowed: when the last one was accepted at most
        # queue_max were waiting, and every other ack had left the queue by then, i.e. had
        # started (+1: the job the robot thread took but had not yet journaled running).
        last_ack_ms = max(r["accepted_at_ms"] for r in records.values())
        started = sum(1 for r in records.values()
                      if any(st == "running" and t_ms <= last_ack_ms for st, t_ms, _ in r["transitions"]))
        assert len(acked) <= queue_max + started + 1
    finally:
        wp.stop()


def test_a_submission_whose_reply_is_lost_is_retried_into_one_job(slow_worker):
    # The journal is held locked for 3 s (another process writing it): the first submission's
    # reply misses the client's 2 s timeout, the client sends it again with the same job id it
    # made, and the robot accepts the job once.
    import sqlite3

    lock = sqlite3.connect(slow_worker.journal, timeout=10, check_same_thread=False)
    lock.execute("BEGIN EXCLUSIVE")
    released = threading.Timer(3.0, lock.rollback)
    released.start()
    try:
        with Client(slow_worker.endpoint, timeout_s=2.0) as c:
            ack = c.submit("slow", _kinematic_job(), retries=3)
            assert len(ack["job_id"]) == 16  # made by the client
            jobs = c.jobs("slow")
    finally:
        released.join()
        lock.close()
    assert [j["job_id"] for j in jobs] == [ack["job_id"]], jobs


def _events_until_idle(c, robot, job_id) -> list[int]:
    seqs = []
    for ev in c.events(robot, job_id, timeout_s=30, idle_s=1.0):
        if ev is None:
            break
        seqs.append(ev["seq"])
    return seqs


def test_an_estop_holds_across_a_kill_and_only_the_operator_key_resumes(tmp_path):
    wp = start_worker("kinematic", "held", tmp_path, extra=["--option", "start=[0, 0, 0]"])
    try:
        with Client(wp.endpoint) as c:
            assert c.estop("held")["estopped"] is True
            c.submit("held", _kinematic_job("waits"))
            seen = _events_until_idle(c, "held", "waits")
            wp.kill()
        wp = restart(wp)
        assert "e-stopped" in wp.log()
        with Client(wp.endpoint) as c:
            st = c.state("held")
            assert st["estopped"] is True and st["queue"] == ["waits"], st
            time.sleep(1.0)
            assert c.jobs("held", "waits")[0]["state"] == "queued"  # not run while e-stopped
            # resume on the control key is refused: it is an operator command on its own key
            with pytest.raises(RemoteError) as e:
                c._get("anyuser/@v1/robot/held/control", json.dumps(
                    {"schema": "anyuser.control/1", "command": "resume"}).encode(), what="resume",
                    robot_id="held")
            assert e.value.code == "operator_only"
            assert c.state("held")["estopped"] is True
            assert c.resume("held")["estopped"] is False
            assert c.wait("held", "waits", timeout_s=120)["state"] == "completed"
            # event numbers of this boot start above the last boot's (not read off the clock)
            after = [e["seq"] for e in c.events("held", "waits", timeout_s=30)]
            assert seen and after and min(after) > max(seen)
    finally:
        wp.stop()


def test_a_second_worker_with_a_serving_id_refuses_to_start(tmp_path):
    first = start_worker("kinematic", "twin", tmp_path / "a")
    try:
        with pytest.raises(RuntimeError) as e:
            start_worker("kinematic", "twin", tmp_path / "b", connect=first.endpoint, ready_timeout_s=60)
        assert "duplicate_robot_id" in str(e.value)
        with Client(first.endpoint) as c:
            assert c.robots() == ["twin"]
    finally:
        first.stop()


def test_a_corrupt_journal_is_refused_by_name_or_moved_aside(tmp_path):
    journal = tmp_path / "bad.sqlite"
    journal.write_bytes(b"this is not a database" * 100)
    with pytest.raises(RuntimeError) as e:
        start_worker("kinematic", "bad", tmp_path, journal=journal, ready_timeout_s=60)
    assert "journal_corrupt" in str(e.value) and str(journal) in str(e.value)
    wp = start_worker("kinematic", "bad", tmp_path, journal=journal, extra=["--journal-recover"])
    try:
        aside = list(tmp_path.glob("bad.sqlite.corrupt-*"))
        assert len(aside) == 1 and aside[0].read_bytes().startswith(b"this is not")
        with Client(wp.endpoint) as c:
            assert c.jobs("bad") == []
    finally:
        wp.stop()


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def test_register_and_control_payloads_are_bounded_before_decoding(slow_worker):
    # issue 23, finding 6: the register key took any size (16 at once could take gigabytes) and a
    # control message was decoded whole on Zenoh's thread; each is refused from its length
    from anyuser.service import transport as tp

    with Client(slow_worker.endpoint, timeout_s=10) as c:
        before = _rss_mb(slow_worker.proc.pid)
        for key, size in ((tp.register_key("slow"), 15 * 2**20), (tp.control_key("slow"), 8192),
                          (tp.operator_key("slow"), 8192)):
            with pytest.raises(RemoteError) as e:
                c._get(key, b'{"schema": "x", "junk": "' + b"x" * size + b'"}', what="probe", robot_id="slow")
            assert e.value.code == "payload_too_large", key
        # past the largest message any key takes the worker's link drops it as it arrives (a
        # client of ours refuses it before sending: test_oversized_payloads_...)
        with pytest.raises(tp.TransportError) as e:
            c._get(tp.register_key("slow"), b"x" * (25 * 2**20), what="probe", robot_id="slow",
                   timeout_s=3)
        assert e.value.code == "no_reply"
        assert _rss_mb(slow_worker.proc.pid) - before < 80
        assert c.estop("slow")["ok"] and c.resume("slow")["ok"]  # the keys still work
        assert c.state("slow")["robot_id"] == "slow"


def test_oversized_payloads_are_refused_before_decoding_and_a_locked_journal_blocks_nothing_else(
        slow_worker):
    import sqlite3

    from anyuser.service import transport as tp

    with Client(slow_worker.endpoint, timeout_s=10) as c:
        before = _rss_mb(slow_worker.proc.pid)
        for size in (25 * 2**20, 16 * 2**20 + 100):  # refused by the client; by the worker
            big = b'{"schema": "anyuser.job/1", "junk": "' + b"x" * size + b'"}'
            with pytest.raises(RemoteError) as e:
                c.submit("slow", big) if size > 17 * 2**20 else c._get(
                    tp.job_key("slow"), big, what="probe", robot_id="slow")
            assert e.value.code == "payload_too_large"
        assert _rss_mb(slow_worker.proc.pid) - before < 80  # the big jobs were not decoded into objects
        # another process holds the journal: the submission waits for it, state and e-stop do not
        lock = sqlite3.connect(slow_worker.journal, timeout=10, check_same_thread=False)
        lock.execute("BEGIN EXCLUSIVE")
        acks: list = []
        t = threading.Thread(target=lambda: acks.append(c.submit("slow", _kinematic_job("late"))))
        t.start()
        time.sleep(0.3)
        t0 = time.monotonic()
        assert c.state("slow")["robot_id"] == "slow"
        assert time.monotonic() - t0 < 1.5
        lock.rollback()
        lock.close()
        t.join(30)
        assert acks and acks[0]["job_id"] == "late"


def test_a_job_may_not_switch_the_robots_safety_off(slow_worker):
    # safety settings are the operator's: refused before the ack, with the field; stricter is fine
    with Client(slow_worker.endpoint) as c:
        for params, field in [({"perception": False}, "params.perception"),
                              ({"d_safety_m": 0.02}, "params.d_safety_m"),
                              ({"h_clearance_m": 0.5}, "params.h_clearance_m")]:
            with pytest.raises(RemoteError) as e:
                c.submit("slow", _kinematic_job(params=params))
            assert (e.value.code, e.value.field) == ("safety_loosened", field)
        assert c.jobs("slow") == []  # nothing journaled
        ack = c.submit("slow", _kinematic_job("stricter", params={"d_safety_m": 0.45}))
        assert ack["job_id"] == "stricter"
        assert c.wait("slow", "stricter", timeout_s=120)["state"] == "completed"


def test_a_photo_from_elsewhere_without_grounding_is_refused_before_the_ack(slow_worker):
    # a phone's photo is not the robot's: its camera cannot ground it (issue: it used to be accepted
    # and run through the robot's camera); the robot's own photo can
    import base64
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (640, 480), (90, 90, 90)).save(buf, format="PNG")
    phone = {"data_b64": base64.b64encode(buf.getvalue()).decode(), "media_type": "image/png"}
    with Client(slow_worker.endpoint) as c:
        for job in ({"schema": "anyuser.job/1", "sketch": LINE, "image": phone},
                    {"schema": "anyuser.job/1", "sketch": LINE}):
            with pytest.raises(RemoteError) as e:
                c.submit("slow", job)
            assert (e.value.code, e.value.field) == ("not_grounded", "camera")
            assert "plane_points" in e.value.message and "snapshot" in e.value.message
        assert c.jobs("slow") == []
        # the same photo with its camera model is grounded (the robot's own snapshot: tests with
        # the AIDAL, which has cameras; this robot has none, so it refuses a snapshot at submit)
        with pytest.raises(RemoteError) as e:
            c.submit("slow", {"schema": "anyuser.job/1", "sketch": LINE, "snapshot": {"camera": "room"}})
        assert e.value.code == "unknown_camera"
        ack = c.submit("slow", {**_kinematic_job(), "image": phone})
        assert c.wait("slow", ack["job_id"], timeout_s=120)["state"] == "completed"
