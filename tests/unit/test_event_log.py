"""The robot's event log: what a replay (``?after=<seq>``) of a job gives back."""

from __future__ import annotations

import json

from anyuser.service import events
from anyuser.service.events import EventLog
from anyuser.service.journal import Journal


def test_a_replay_of_a_job_longer_than_what_is_kept_still_ends_with_its_final_event(tmp_path, monkeypatch):
    monkeypatch.setattr(events, "MAX_KEPT_EVENTS", 5)
    j = Journal(tmp_path / "j.sqlite", "r1")
    log = EventLog("r1", j, lambda: None)
    try:
        j.accept("a", b"{}", 0)
        for k in range(7):
            log.emit("a", "progress", percent=k)
        log.emit("a", "finished", state="completed")
        log.flush()
        got = [json.loads(p) for p in log.since("a", -1)]
        # the first five kept, then (past them, published only) the final one: a watcher asking
        # for the whole story gets its end instead of waiting for it
        assert [e["type"] for e in got] == ["progress"] * 5 + ["finished"]
        assert [e["seq"] - log.seq_base for e in got] == [0, 1, 2, 3, 4, 7]
        assert [json.loads(p)["type"] for p in log.since("a", log.seq_base + 4)] == ["finished"]
        assert log.since("a", log.seq_base + 7) == []  # nothing after the end
    finally:
        log.close()
        j.close()
