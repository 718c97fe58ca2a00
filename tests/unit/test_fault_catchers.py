"""Tests written to fail on faults a fault-injection review found the suite let through (issue 28):
each names the fault it catches."""

from __future__ import annotations

import pytest

from anyuser.benchmark import metrics as M
from anyuser.service.journal import Journal
from anyuser.service.tablet.guard import Guard
from anyuser.wire import MAX_JOB_BYTES, JobError, parse_job


def test_ftcr_and_ftspar_are_not_interchangeable():
    # fault: TaskScore.ftc reading adherence and ftspa reading success (a fixture with equal values
    # hid it). Here: one task done but off the band, one done on it, one not done but on the band
    def task(i, success, adherent):
        t = M.TaskScore(str(i), "kitchen", "short", "completed", 1)
        t.segments = [M.SegmentScore(0, "forward", "forward", True, success, adherent,
                                     "" if success else "end_off", objective=success, end_ok=success)]
        return t

    tasks = [task(0, True, False), task(1, True, True), task(2, False, True)]
    assert [t.ftc for t in tasks] == [True, True, False]
    assert [t.ftspa for t in tasks] == [False, True, False]
    assert M.rate(tasks, "ftcr") == pytest.approx(2 / 3, abs=1e-4)
    assert M.rate(tasks, "ftspar") == pytest.approx(1 / 3, abs=1e-4)


def test_the_journal_syncs_every_commit(tmp_path):
    # fault: PRAGMA synchronous removed or OFF (the WAL default, NORMAL, can lose the last commits
    # on a power cut: an acked job gone)
    j = Journal(tmp_path / "j.sqlite", "r")
    try:
        assert j._db.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
        assert j._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    finally:
        j.close()


def _scope(origin=None, token=None, path="/api/state"):
    headers = [(b"host", b"127.0.0.1:8080")]
    if origin is not None:
        headers.append((b"origin", origin.encode()))
    if token is not None:
        headers.append((b"x-anyuser-token", token.encode()))
    return {"type": "http", "path": path, "method": "GET", "headers": headers, "query_string": b""}


def test_an_origin_is_judged_by_its_host_and_its_port_apart():
    # fault: the Origin hostname check removed (a foreign origin refused by its port alone passed
    # the old test; http://evil.example:<the tablet's port> would not be refused)
    g = Guard(None, {"127.0.0.1", "localhost"}, None, port=8080)
    assert g.check(_scope("http://127.0.0.1:8080")) is None
    assert g.check(_scope("http://evil.example:8080"))[1] == "origin_not_allowed"  # right port, foreign host
    assert g.check(_scope("http://127.0.0.1:9999"))[1] == "origin_not_allowed"  # right host, other port


def test_the_token_must_match_whole():
    # fault: the token compared by prefix (given.startswith(token)) or the other way round
    g = Guard(None, {"127.0.0.1"}, "s3cret-token", port=8080)
    assert g.check(_scope(token="s3cret-token")) is None
    for wrong in ("s3cret-token-and-more", "s3cret", "", "S3CRET-TOKEN"):
        assert g.check(_scope(token=wrong))[1] == "token_required", wrong


def test_parse_job_refuses_an_oversized_payload_before_decoding_it():
    # fault: parse_job's own size limit checked after decoding, or removed (only the worker's copy
    # was tested; anyuser validate and the tablet rely on parse_job's)
    too_big = b"[" * (MAX_JOB_BYTES + 1)  # not even JSON: a decoder would say invalid_json
    with pytest.raises(JobError) as e:
        parse_job(too_big)
    assert e.value.code == "payload_too_large" and e.value.field == "$"
    with pytest.raises(JobError) as e:
        parse_job(b"[" * 100)
    assert e.value.code == "invalid_json"


def test_the_executor_halts_the_robot_when_a_macro_raises_the_cancel_itself(top_camera):
    # fault: the executor no longer halts on cancel. On the kinematic robot the recording proxy's
    # own check makes it redundant; on the AIDAL a carried drive or arm move raises the cancel
    # itself, and the executor's halt is what ends it. This robot raises it from inside a motion.
    from anyuser.errors import JobCancelled
    from anyuser.pipeline import run_job
    from anyuser.testing.kinematic import KinematicRobot
    from anyuser.wire import Job
    from tests.unit.test_executor import sketch_of

    class Carried(KinematicRobot):
        steps = halts = 0

        def move_step(self, d_m):
            self.steps += 1
            if self.steps == 5:  # the robot's own motion sees the cancel and stops mid-way
                raise JobCancelled("halted while carrying the tool")
            return super().move_step(d_m)

        def halt(self):
            self.halts += 1
            super().halt()

    robot = Carried((1.0, 1.0, 0.0))
    run = run_job(Job(sketch_of(top_camera, [(1.0, 1.0), (2.5, 1.0)]), camera=top_camera), robot)
    assert run.result.status == "cancelled"
    assert robot.halts >= 1
