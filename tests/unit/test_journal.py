"""The SQLite job journal: idempotent accept, conflicts, transitions, recovery after a crash."""

from __future__ import annotations

import pytest

from anyuser.errors import ValidationError
from anyuser.service.journal import Journal


def test_accept_is_idempotent_and_conflicts_are_refused(tmp_path):
    j = Journal(tmp_path / "j.sqlite", "r1")
    rec, created = j.accept("a", b"payload", 0)
    assert created and rec.state == "queued"
    again, created2 = j.accept("a", b"payload", 5)
    assert not created2 and again.accepted_ms == rec.accepted_ms and again.queue_position == 0
    with pytest.raises(ValidationError) as e:
        j.accept("a", b"other payload", 0)
    assert (e.value.code, e.value.field) == ("job_id_conflict", "job_id")
    assert j.payload("a") == b"payload"


def test_transitions_results_and_recovery_after_a_crash(tmp_path):
    path = tmp_path / "j.sqlite"
    j = Journal(path, "r1")
    for jid in ("done", "running", "waiting"):
        j.accept(jid, jid.encode(), 0)
    j.transition("done", "running")
    j.transition("done", "completed", result={"state": "completed"})
    j.transition("running", "running")
    # no close(): the process dies here; WAL keeps every committed transaction
    j2 = Journal(path, "r1")
    interrupted, queued = j2.recover()
    assert [r.job_id for r in interrupted] == ["running"] and [r.job_id for r in queued] == ["waiting"]
    assert j2.get("running").state == "interrupted"
    assert [s for s, *_ in j2.transitions("running")] == ["queued", "running", "interrupted"]
    assert j2.get("done").result == {"state": "completed"}
    assert [r.job_id for r in j2.list()] == ["done", "running", "waiting"]
    assert Journal(path, "other").list() == []  # one journal file may hold several robots
    with pytest.raises(ValueError):
        j2.transition("done", "exploded")


def test_a_failed_write_rolls_back_and_the_journal_keeps_working(tmp_path):
    j = Journal(tmp_path / "j.sqlite", "r1")
    j.accept("a", b"x", 0)
    with pytest.raises(RuntimeError), j._lock, j._tx() as db:
        db.execute("UPDATE jobs SET state='running' WHERE job_id='a'")
        raise RuntimeError("disk on fire")
    assert j.get("a").state == "queued"  # rolled back
    j.transition("a", "running")  # and the connection is not stuck inside a transaction
    assert j.get("a").state == "running"
