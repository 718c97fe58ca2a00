"""The control and operator keys' decisions (anyuser.service.control), on a stand-in worker."""

from __future__ import annotations

import sqlite3

from anyuser.service.control import Controls
from anyuser.service.latch import EstopLatch
from anyuser.wire.messages import ControlMsg, ControlReplyMsg, ErrorMsg


class Journal:
    def __init__(self, fail: bool = False):
        self.fail, self.state, self.transitions = fail, {}, []

    def transition(self, job_id, state, detail=None, result=None):
        if self.fail:
            raise sqlite3.OperationalError("database or disk is full")
        self.transitions.append((job_id, state))

    def set_state(self, key, value):
        self.state[key] = value


class Worker:
    id = "r1"
    current_job = None

    def __init__(self, journal):
        self.journal, self.queue, self.estopped, self.events = journal, ["j0", "j1", "j2"], False, []
        self.latch = EstopLatch(None)  # (an in-memory journal keeps no latch file)

    def cancel(self, job_id):
        if job_id in self.queue:
            at = self.queue.index(job_id)
            self.queue.remove(job_id)
            return job_id, "queued", at
        return job_id, None, -1

    def requeue(self, job_id, at=0):
        self.queue.insert(at, job_id)

    def set_estop(self, on):
        self.estopped = on
        return {"t_ms": 1} if on else None

    def emit(self, job_id, kind, **data):
        self.events.append((job_id, kind))


def msg(command, job_id=None):
    return ControlMsg("anyuser.control/1", command, job_id)


def test_a_cancel_the_journal_cannot_record_leaves_the_job_waiting():
    w = Worker(Journal(fail=True))
    reply = Controls(w).control(msg("cancel", "j1"))
    assert isinstance(reply, ErrorMsg) and reply.code == "journal_error"
    assert w.queue == ["j0", "j1", "j2"] and w.events == []  # not dropped, nor moved ahead: it runs in turn
    w = Worker(Journal())
    reply = Controls(w).control(msg("cancel", "j1"))
    assert isinstance(reply, ControlReplyMsg) and reply.ok and w.queue == ["j0", "j2"]
    assert w.journal.transitions == [("j1", "cancelled")] and w.events == [("j1", "cancelled")]


def test_estop_is_journaled_and_resume_is_the_operators():
    w = Worker(Journal())
    c = Controls(w)
    assert c.control(msg("estop")).estopped is True and w.journal.state["estop"] == {"t_ms": 1}
    refused = c.control(msg("resume"))
    assert isinstance(refused, ErrorMsg) and refused.code == "operator_only" and w.estopped
    assert c.operator(msg("estop")).code == "invalid_control"
    assert c.operator(msg("resume")).estopped is False and w.journal.state["estop"] is None
    # an e-stop the journal cannot keep still stops the robot; the latch keeps it (it says where)
    w = Worker(Journal())
    w.journal.set_state = lambda k, v: (_ for _ in ()).throw(sqlite3.OperationalError("disk full"))
    reply = Controls(w).control(msg("estop"))
    assert reply.ok and reply.estopped is True and w.estopped and "one place only" in reply.detail


def test_an_estop_that_comes_in_while_a_resume_is_journaled_stands():
    import threading
    import time

    w = Worker(Journal())
    c = Controls(w)
    c.control(msg("estop"))
    gate, entered = threading.Event(), threading.Event()
    keep = w.journal.set_state

    def slow(key, value):  # the resume's write reaches a slow disk
        if value is None:
            entered.set()
            gate.wait(5)
        keep(key, value)

    w.journal.set_state = slow
    resumed, stopped = [], []
    t1 = threading.Thread(target=lambda: resumed.append(c.operator(msg("resume"))))
    t1.start()
    assert entered.wait(5)
    t2 = threading.Thread(target=lambda: stopped.append(c.control(msg("estop"))))
    t2.start()
    time.sleep(0.1)
    assert w.estopped  # the e-stop acts at once, before any disk write
    gate.set()
    t1.join(5)
    t2.join(5)
    assert resumed[0].ok is False and stopped[0].estopped
    assert w.estopped and w.journal.state["estop"] == {"t_ms": 1}  # memory and disk agree: stopped
