"""Each kind of request has its own limit (issue 23, finding 6): registrations shared the 16
places of state and photo queries, so a flood of them left a page unable to load."""

from __future__ import annotations

import threading
import time

import msgspec

from anyuser.service.calls import MAX_PENDING_CALLS
from anyuser.service.photos import REGISTERS_AT_ONCE
from anyuser.service.worker import Worker, WorkerConfig


class Query:
    """What a worker's handler sees of a Zenoh query: a payload, replies, a context."""

    def __init__(self, key: str, payload: bytes = b"{}"):
        self.key_expr, self.parameters, self.replies = key, None, []
        self.payload = _Payload(payload)

    def reply(self, key, data, **_):
        self.replies.append(msgspec.json.decode(data))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


class _Payload:
    def __init__(self, b: bytes):
        self.b = b

    def __len__(self):
        return len(self.b)

    def to_bytes(self):
        return self.b


def test_a_flood_of_registrations_leaves_state_and_photo_queries_their_places(tmp_path, monkeypatch):
    w = Worker(WorkerConfig("kinematic", "r1", journal_path=tmp_path / "j.sqlite"))
    matching = threading.Event()
    try:
        monkeypatch.setattr("anyuser.wire.parse_register", lambda payload: (b"png", ("cam", "p1")))
        monkeypatch.setattr(w.photos, "require", lambda photo_id, cam: None)
        monkeypatch.setattr(w.photos, "register", lambda *a: matching.wait(10))  # a slow match
        regs = [Query("anyuser/@v1/robot/r1/register") for _ in range(REGISTERS_AT_ONCE + 8)]
        for q in regs:
            w._on_register(q)
        busy = [q for q in regs if q.replies and q.replies[0].get("code") == "busy"]
        assert len(busy) == 8  # past its own limit a registration is refused at once ...
        # ... and every place of the state and photo queries is still free
        states = [Query("anyuser/@v1/robot/r1/state") for _ in range(MAX_PENDING_CALLS)]
        for q in states:
            w._on_state(q)
        assert not any(q.replies for q in states)  # waiting for the robot's next tick, none busy
        one_more = Query("anyuser/@v1/robot/r1/state")
        w._on_state(one_more)
        assert one_more.replies[0]["code"] == "busy"  # (and state queries have a limit of their own)
    finally:
        matching.set()
        time.sleep(0.1)
        w.calls.fail_all()
        w.events.close()
        w.journal.close()


def test_the_robot_thread_waits_for_acks_being_answered_but_never_long(tmp_path):
    # between primitives and at control ticks the robot thread gives way to submissions being
    # answered (a computing thread holds the GIL an ack needs at each statement and reply),
    # at most ACK_YIELD_S at a time and ACK_YIELD_SHARE of its time: a flood of them never
    # starves the robot
    from anyuser.service.submissions import ACK_YIELD_S, ACK_YIELD_SHARE

    w = Worker(WorkerConfig("kinematic", "r1", journal_path=tmp_path / "j.sqlite"))
    subs = w.submissions
    waits: list[float] = []
    real_wait_for = subs._answered.wait_for

    def wait_for(predicate, timeout=None):
        waits.append(timeout)
        return real_wait_for(predicate, timeout)

    subs._answered.wait_for = wait_for
    try:
        subs.yield_to_acks()  # nothing being answered: no wait
        assert waits == []
        subs._taken(1)  # one being answered: the robot waits, its budget at most
        t0 = time.monotonic()
        subs.yield_to_acks()
        assert len(waits) == 1 and 0 < waits[0] <= ACK_YIELD_S and time.monotonic() - t0 >= 0.9 * waits[0]
        subs._taken(-1)
        subs._budget_s, subs._budget_at = ACK_YIELD_S, time.monotonic()
        subs._taken(1)

        def answer_once_waited() -> None:  # answered while the robot waits: the wait ends with it
            while len(waits) < 2:
                time.sleep(0.0005)
            subs._taken(-1)

        answered = threading.Thread(target=answer_once_waited)
        answered.start()
        subs.yield_to_acks()
        answered.join(5)
        assert len(waits) == 2 and subs._answering == 0
        subs._taken(1)  # one that is never answered: the budget runs out ...
        t0 = time.monotonic()
        for _ in range(200):
            subs.yield_to_acks()
            time.sleep(0.001)
        spent = sum(waits[2:])
        assert all(t <= ACK_YIELD_S for t in waits)
        # ... after at most its share of the time (and what was left of it at the start)
        assert spent <= ACK_YIELD_SHARE * (time.monotonic() - t0) + ACK_YIELD_S
        subs._taken(-1)
    finally:
        w.events.close()
        w.journal.close()


def test_freed_memory_is_given_back_at_most_every_two_seconds(monkeypatch):
    # after a flood of large messages (gathered and dropped by Zenoh) glibc kept the freed
    # megabytes: the worker's RSS stayed ~45 MB up (chaos 'big payloads' bound: 50); the watchdog
    # gives them back now and then
    from anyuser.service import memory

    t = memory.Trimmer()
    assert t._trim is not None  # (glibc here)
    calls: list[int] = []
    t._trim = lambda pad: calls.append(pad) or 1
    now = [1000.0]
    monkeypatch.setattr(memory.time, "monotonic", lambda: now[0])
    t._last = now[0]
    t.maybe_trim()
    assert calls == []  # not yet
    now[0] += memory.TRIM_EVERY_S
    t.maybe_trim()
    t.maybe_trim()
    assert calls == [0]  # once, then not before the next period
    now[0] += memory.TRIM_EVERY_S
    t.maybe_trim()
    assert calls == [0, 0]


def test_the_worker_makes_the_policy_and_every_macro_before_serving_and_a_broken_macro_is_no_stop(
        tmp_path, monkeypatch, caplog):
    # the first jobs' acks paid for these imports on the robot thread (17-25 ms); a plugin's macro
    # that cannot be made fails its own jobs, not the worker's start
    from anyuser.specs import MacroSpec

    w = Worker(WorkerConfig("kinematic", "r1", journal_path=tmp_path / "j.sqlite"))
    made: list[str] = []
    real = w.catalog.macro

    def macro(name: str) -> MacroSpec:
        spec = real(name)

        def factory(spec: MacroSpec = spec) -> object:
            made.append(spec.name)
            if spec.name == "forward":
                raise RuntimeError("a broken plugin")
            return spec.factory()

        return MacroSpec(spec.name, spec.description, factory, spec.category, spec.turn_deg)

    monkeypatch.setattr(w.catalog, "macro", macro)
    try:
        w._warm_up()
    finally:
        w.events.close()
        w.journal.close()
    assert sorted(made) == sorted(w.catalog.macros.names())
    assert "macro forward could not be made at start" in caplog.text
