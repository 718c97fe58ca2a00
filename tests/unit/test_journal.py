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


def _job(b64: str) -> bytes:
    import json

    return json.dumps({"schema": "anyuser.job/1", "sketch": {"width": 4, "height": 4, "strokes": []},
                       "image": {"data_b64": b64, "media_type": "image/png"}}).encode()


def test_a_photo_sent_with_many_jobs_is_stored_once_and_given_back_whole(tmp_path):
    import json
    import sqlite3

    j = Journal(tmp_path / "j.sqlite", "r1")
    photo = "QUJD" * 5000  # 20 kB of base64
    for k in range(5):
        j.accept(f"j{k}", _job(photo), 0)
    db = sqlite3.connect(tmp_path / "j.sqlite")
    assert db.execute("SELECT COUNT(*) FROM images").fetchone()[0] == 1
    assert all(len(p) < 1000 for (p,) in db.execute("SELECT payload FROM jobs"))
    back = json.loads(j.payload("j3"))
    assert back["image"] == {"data_b64": photo, "media_type": "image/png"}
    _, created = j.accept("j3", _job(photo), 0)  # the original bytes still match their digest
    assert not created


def test_retention_keeps_the_newest_ended_jobs_and_never_a_waiting_one(tmp_path):
    import sqlite3

    j = Journal(tmp_path / "j.sqlite", "r1")
    for k in range(6):
        j.accept(f"j{k}", _job(f"{k:04d}" * 2000), 0)
    for k in range(5):
        j.transition(f"j{k}", "completed", result={"k": k})
    assert j.prune(keep=2) == 3
    assert {r.job_id for r in j.list()} == {"j3", "j4", "j5"}  # j5 still queued
    db = sqlite3.connect(tmp_path / "j.sqlite")
    assert db.execute("SELECT COUNT(*) FROM images").fetchone()[0] == 3  # the pruned jobs' images went
    assert db.execute("SELECT COUNT(*) FROM transitions WHERE job_id='j0'").fetchone()[0] == 0
    assert j.prune(keep_days=0) == 2 and [r.job_id for r in j.list()] == ["j5"]


def test_an_outcome_is_kept_when_its_result_does_not_fit_on_the_disk(tmp_path):
    j = Journal(tmp_path / "j.sqlite", "r1")
    j.accept("moved", b"{}", 0)
    j.transition("moved", "running")
    # a full disk: the database may not grow any more
    j._db.execute(f"PRAGMA max_page_count={j._db.execute('PRAGMA page_count').fetchone()[0]}")
    note = j.finish("moved", "completed", None, {"trajectory": ["x" * 100] * 2000}, pause_s=0.0)
    rec = j.get("moved")
    assert rec.state == "completed" and rec.result is None
    assert note and "could not be journaled" in note and "could not be journaled" in rec.reason


def test_a_corrupt_file_is_refused_by_name_or_moved_aside(tmp_path):
    from anyuser.errors import JournalCorrupt

    path = tmp_path / "j.sqlite"
    path.write_bytes(b"SQLite format 3\x00" + b"\xff" * 5000)  # a header, then garbage
    with pytest.raises(JournalCorrupt) as e:
        Journal(path, "r1")
    assert e.value.code == "journal_corrupt" and str(path) in e.value.message
    j = Journal(path, "r1", recover_corrupt=True)
    assert j.moved_aside and (tmp_path / j.moved_aside).exists() and j.list() == []
    assert j.get_state("estop")["reason"].startswith("journal recovered")  # starts stopped: unknown past


def test_a_locked_journal_is_not_mistaken_for_a_corrupt_one(tmp_path):
    import sqlite3

    from anyuser.errors import JournalError

    path = tmp_path / "j.sqlite"
    Journal(path, "r1").close()
    other = sqlite3.connect(path)
    other.execute("PRAGMA locking_mode=EXCLUSIVE")
    other.execute("BEGIN EXCLUSIVE")
    with pytest.raises(JournalError) as e:
        Journal(path, "r1", recover_corrupt=True)
    assert e.value.code == "journal_error" and "locked" in e.value.message
    assert not list(tmp_path.glob("*.corrupt-*"))  # the sound file stays where it is
    other.close()


def test_robot_state_and_event_numbers_survive_a_reopen(tmp_path):
    j = Journal(tmp_path / "j.sqlite", "r1")
    j.set_state("estop", {"t_ms": 1})
    first = j.next_seq_base()
    j.close()
    j = Journal(tmp_path / "j.sqlite", "r1")
    assert j.get_state("estop") == {"t_ms": 1}
    assert j.next_seq_base() > first
    j.set_state("estop", None)
    assert j.get_state("estop") is None


def test_one_submitter_cannot_fill_the_disk_with_distinct_images(tmp_path):
    # issue 23, finding 9: distinct large images were kept as base64 for 1 000 jobs or 30 days.
    # Now the journal has a byte cap: ended jobs make room, oldest first; when only jobs that have
    # not ended are left a new one is refused (journal_full) and nothing changes.
    import base64
    import os
    import sqlite3

    cap = 3 * 2**20
    j = Journal(tmp_path / "j.sqlite", "r1", max_bytes=cap)
    for k in range(40):  # 40 distinct 200 kB images: 8 MB sent
        j.accept(f"j{k}", _job(base64.b64encode(os.urandom(200_000)).decode()), 0)
        j.transition(f"j{k}", "completed", result={"k": k})
        assert j.bytes_used() <= cap
    kept = [r.job_id for r in j.list()]
    assert "j39" in kept and "j0" not in kept and len(kept) >= 8  # the newest kept
    for k in range(40, 80):  # queued ones are never forgotten: a job that does not fit is refused
        try:
            j.accept(f"j{k}", _job(base64.b64encode(os.urandom(200_000)).decode()), 0)
        except ValidationError as e:
            assert (e.code, e.field) == ("journal_full", None)
            break
    else:
        raise AssertionError("never refused")
    before = [r.job_id for r in j.list()]
    with pytest.raises(ValidationError):
        j.accept("late", _job(base64.b64encode(os.urandom(200_000)).decode()), 0)
    assert [r.job_id for r in j.list()] == before and j.get("late") is None
    assert all(r.state == "queued" for r in j.list())
    assert j.bytes_used() <= cap and os.path.getsize(tmp_path / "j.sqlite") <= cap + 2**20
    # images are kept as their bytes, not as base64 text
    db = sqlite3.connect(tmp_path / "j.sqlite")
    sizes = {len(d) for (d,) in db.execute("SELECT data FROM images")}
    assert sizes == {200_000}


def test_an_image_in_an_older_journal_kept_as_base64_text_is_given_back(tmp_path):
    import json
    import sqlite3

    j = Journal(tmp_path / "j.sqlite", "r1")
    j.accept("new", _job("QUJD" * 5000), 0)
    j.close()
    db = sqlite3.connect(tmp_path / "j.sqlite")  # as a worker before images were bytes wrote it
    db.execute("INSERT INTO images VALUES (?, ?)", ("d" * 64, "REVG" * 5000))
    stored = b"anyuser-journal-image-ref:" + json.dumps(
        {"schema": "anyuser.job/1", "image": {"stored_sha256": "d" * 64, "media_type": "image/png"}}).encode()
    db.execute("INSERT INTO jobs (job_id, robot_id, digest, payload, state, accepted_ms, updated_ms, "
               "queue_position) VALUES ('old', 'r1', 'x', ?, 'queued', 1, 1, 0)", (stored,))
    db.commit()
    j = Journal(tmp_path / "j.sqlite", "r1")
    assert json.loads(j.payload("old"))["image"]["data_b64"] == "REVG" * 5000
    assert json.loads(j.payload("new"))["image"]["data_b64"] == "QUJD" * 5000


def test_a_job_resent_with_other_json_formatting_is_the_same_job_in_old_journals_too(tmp_path):
    # chaos (issue 23): a retry after a lost ack may be re-serialised; it was a job_id_conflict
    import hashlib
    import json
    import sqlite3

    job = {"schema": "anyuser.job/1", "job_id": "j", "sketch": {"width": 4, "height": 4, "strokes": []}}
    compact = json.dumps(job, separators=(",", ":")).encode()
    pretty = json.dumps(job, indent=2, sort_keys=True).encode()
    j = Journal(tmp_path / "j.sqlite", "r1")
    first, created = j.accept("j", compact, 0)
    again, created2 = j.accept("j", pretty, 3)
    assert created and not created2 and again.accepted_ms == first.accepted_ms
    with pytest.raises(ValidationError):
        j.accept("j", json.dumps({**job, "text": "other"}).encode(), 0)
    j.close()
    # a journal written before: its digest is of the bytes as sent
    db = sqlite3.connect(tmp_path / "j.sqlite")
    db.execute("UPDATE jobs SET digest=?", (hashlib.sha256(compact).hexdigest(),))
    db.execute("DELETE FROM robot_state WHERE key='digest_version'")
    db.commit()
    db.close()
    j = Journal(tmp_path / "j.sqlite", "r1")  # migrated on open
    assert j.accept("j", pretty, 0)[1] is False


def test_an_accept_is_one_synced_statement_that_writes_the_job_and_its_first_transition(tmp_path):
    # the ack's path: the job row and its "queued" transition in one statement (a trigger), and
    # the record it returns is the one the journal gives back
    j = Journal(tmp_path / "j.sqlite", "r1")
    statements: list[str] = []
    j._db.set_trace_callback(statements.append)
    rec, created = j.accept("a", b'{"x": 1}', 3, owner="ana")
    j._db.set_trace_callback(None)
    # (the trace reports the statement again for each trigger program it runs)
    assert created and len(set(statements)) == 1 and statements[0].startswith("INSERT INTO jobs")
    assert rec == j.get("a") and rec.owner == "ana" and rec.queue_position == 3
    assert [s for s, *_ in j.transitions("a")] == ["queued"]
    again, created = j.accept("a", b'{ "x" : 1 }', 0)  # the same job, other formatting
    assert not created and again == rec and [s for s, *_ in j.transitions("a")] == ["queued"]


def test_events_are_kept_byte_for_byte_in_one_statement_per_batch(tmp_path):
    j = Journal(tmp_path / "j.sqlite", "r1")
    j.accept("a", b"{}", 0)
    rows = [("a", k, f'{{"seq": {k}, "text": "caf\\u00e9 \\"q\\" \\\\ {chr(0x1F916)}"}}'.encode())
            for k in range(300)]
    statements: list[str] = []
    j._db.set_trace_callback(statements.append)
    j.add_events(rows)
    j._db.set_trace_callback(None)
    assert len({s for s in statements if s.startswith("INSERT")}) == 1
    assert j.events("a") == [p for _, _, p in rows]
    assert j.events("a", after_seq=297) == [p for _, _, p in rows[298:]]
    j.add_events(rows[:5])  # written twice (a retried flush): kept once
    assert len(j.events("a")) == 300


def test_the_byte_cap_holds_while_its_size_is_measured_only_near_it(tmp_path):
    # far from the cap the journal's size is the last measure plus what was accepted since
    # (measured again when events are written); near it, measured before each job
    import base64
    import os

    cap = 6 * 2**20
    j = Journal(tmp_path / "j.sqlite", "r1", max_bytes=cap)
    for k in range(60):
        j.accept(f"j{k}", _job(base64.b64encode(os.urandom(100_000)).decode()), 0)
        j.add_events([(f"j{k}", s, b'{"pad": "' + b"x" * 2000 + b'"}') for s in range(20)])
        j.transition(f"j{k}", "completed", result={"pad": "y" * 5000})
        assert j.bytes_used() <= cap
    kept = [r.job_id for r in j.list()]
    assert "j59" in kept and "j0" not in kept
