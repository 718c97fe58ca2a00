"""``Client.events``' ordering, on a stand-in session (the Zenoh parts: tests/e2e/test_worker.py)."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

from anyuser.service.client import Client


class _Session:
    """Only what ``events`` touches: one subscriber, handed live samples by the test."""

    def __init__(self) -> None:
        self.deliver = None

    def declare_subscriber(self, key, callback):
        self.deliver = callback
        return SimpleNamespace(undeclare=lambda: None)


def _ev(seq: int, kind: str) -> dict:
    return {"schema": "anyuser.event/1", "job_id": "j", "seq": seq, "type": kind, "t_ms": 0, "data": {}}


def _sample(ev: dict) -> SimpleNamespace:
    return SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: json.dumps(ev).encode()))


def _reply(ev: dict) -> SimpleNamespace:
    return SimpleNamespace(ok=_sample(ev))


def test_the_whole_story_comes_first_even_when_live_events_arrive_while_it_is_asked_for():
    story = [_ev(0, "accepted"), _ev(1, "started"), _ev(2, "segment_started"), _ev(3, "progress")]
    session = _Session()
    c = Client.__new__(Client)
    c.session = session

    def replies(robot_id, selector, *a, **k):
        assert selector.endswith("?after=-1")
        # while the question is out, the robot publishes event 3 and the job's end: both reach
        # the subscriber before the replay does
        session.deliver(_sample(story[3]))
        session.deliver(_sample(_ev(4, "finished")))
        return [_reply(e) for e in story]

    c._replies = replies
    got = [e["type"] for e in c.events("r", "j", timeout_s=5, after_seq=-1)]
    assert got == ["accepted", "started", "segment_started", "progress", "finished"]


def test_a_replay_that_found_nothing_is_asked_again_when_nothing_else_comes():
    # the robot answered nothing at first (not answering yet); no live event follows (the job
    # had ended): the quiet poll asks for the story again instead of waiting out the timeout
    story = [_ev(0, "accepted"), _ev(1, "started"), _ev(2, "finished")]
    c = Client.__new__(Client)
    c.session = _Session()
    asked: list[str] = []

    def replies(robot_id, selector, *a, **k):
        asked.append(selector)
        return [] if len(asked) == 1 else [_reply(e) for e in story]

    c._replies = replies
    got = [e["type"] for e in c.events("r", "j", timeout_s=5, poll_s=0.05, after_seq=-1)]
    assert got == ["accepted", "started", "finished"]
    assert all(s.endswith("?after=-1") for s in asked)


def test_a_watcher_who_had_the_final_event_already_is_told_at_once_not_after_the_timeout():
    # resumed after the last event it had (a script's reconnect) on a job that has ended since:
    # nothing comes after it, the latest is that final event: over, nothing to yield
    story = [_ev(0, "accepted"), _ev(1, "started"), _ev(2, "finished")]
    c = Client.__new__(Client)
    c.session = _Session()

    def replies(robot_id, selector, *a, **k):
        if "?after=" in selector:
            after = int(selector.rsplit("=", 1)[1])
            return [_reply(e) for e in story if e["seq"] > after]
        return [_reply(story[-1])]

    c._replies = replies
    t0 = time.monotonic()
    assert list(c.events("r", "j", timeout_s=5, poll_s=0.05, after_seq=2)) == []
    assert time.monotonic() - t0 < 1.0
    # one before the end: the final event, then done
    assert [e["type"] for e in c.events("r", "j", timeout_s=5, after_seq=1)] == ["finished"]


def test_a_final_rebuilt_from_the_journal_does_not_end_a_resumed_watch():
    # a job fallen out of the robot's cache: its final event is rebuilt from the journal with the
    # boot's first number, not its own; it says nothing of what the caller had (waited for)
    c = Client.__new__(Client)
    c.session = _Session()
    rebuilt = {**_ev(0, "finished"), "data": {"state": "completed", "from_journal": True}}

    def replies(robot_id, selector, *a, **k):
        return [] if "?after=" in selector else [_reply(rebuilt)]

    c._replies = replies
    t0 = time.monotonic()
    try:
        list(c.events("r", "j", timeout_s=0.3, poll_s=0.05, after_seq=6000))
    except Exception as exc:  # the timeout: visible, not an empty story
        assert getattr(exc, "code", None) == "timeout"
    else:
        raise AssertionError("returned as if the caller had had the final event")
    assert time.monotonic() - t0 >= 0.3


def test_a_resumed_watch_of_a_job_still_running_waits_for_what_comes_next():
    # nothing after the last event it had, the latest not a final one: the job runs on, the watch
    # waits for its next events (here its end, published live a moment later)
    import threading

    session = _Session()
    c = Client.__new__(Client)
    c.session = session

    def replies(robot_id, selector, *a, **k):
        return [] if "?after=" in selector else [_reply(_ev(3, "progress"))]

    c._replies = replies
    threading.Timer(0.2, lambda: session.deliver(_sample(_ev(4, "finished")))).start()
    got = [e["type"] for e in c.events("r", "j", timeout_s=5, poll_s=1.0, after_seq=3)]
    assert got == ["finished"]
