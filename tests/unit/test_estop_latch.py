"""The e-stop's record: written where a full disk cannot refuse it, read back after a crash, and
a reply that says so when it could not be written at all."""

from __future__ import annotations

import threading

import pytest

from anyuser.service.control import Controls
from anyuser.service.latch import BLOCK, EstopLatch
from anyuser.wire.messages import ControlMsg


def test_the_latch_holds_an_estop_and_writes_in_place(tmp_path):
    latch = EstopLatch(tmp_path / "r.sqlite.estop")
    assert latch.read() is None and (tmp_path / "r.sqlite.estop").stat().st_size == BLOCK
    latch.write({"t_ms": 5})
    assert latch.read() == {"estop": True, "t_ms": 5}
    assert (tmp_path / "r.sqlite.estop").stat().st_size == BLOCK  # in place: never allocates
    latch.write(None)
    assert latch.read() is None
    assert EstopLatch(tmp_path / "r.sqlite.estop").read() is None  # a restart keeps what it says


def test_a_torn_latch_is_an_estop_in_force(tmp_path):
    f = tmp_path / "r.estop"
    EstopLatch(f)
    f.write_bytes(b'{"estop": tr' + b"\0" * (BLOCK - 12))  # a crash mid-write
    assert "could not be read back" in EstopLatch(f).read()["reason"]


class _Journal:
    def __init__(self, fail: bool):
        self.fail, self.state = fail, {}

    def set_state(self, key, value):
        if self.fail:
            raise OSError(28, "No space left on device")
        self.state[key] = value


class _Latch:
    def __init__(self, fail: bool):
        self.fail, self.rec = fail, None

    def write(self, rec):
        if self.fail:
            raise OSError(5, "Input/output error")
        self.rec = rec


class _Worker:
    def __init__(self, journal_fails: bool, latch_fails: bool):
        self.journal, self.latch = _Journal(journal_fails), _Latch(latch_fails)
        self._estop = threading.Event()
        self.current_job = None

    @property
    def estopped(self):
        return self._estop.is_set()

    def set_estop(self, on):
        (self._estop.set if on else self._estop.clear)()
        return {"t_ms": 1} if on else None


@pytest.mark.parametrize(("journal_fails", "latch_fails", "ok"), [
    (False, False, True), (True, False, True), (False, True, True), (True, True, False)])
def test_an_estop_not_recorded_says_so_and_the_robot_stays_stopped(journal_fails, latch_fails, ok):
    w = _Worker(journal_fails, latch_fails)
    reply = Controls(w).control(ControlMsg("anyuser.control/1", "estop"))
    assert reply.ok is ok and reply.estopped and w.estopped
    if not ok:
        assert "could not be recorded" in reply.detail and "restart" in reply.detail
    elif journal_fails:
        assert w.latch.rec == {"t_ms": 1}  # on a full disk the latch still holds it


def test_a_resume_that_cannot_clear_the_latch_leaves_the_robot_stopped():
    w = _Worker(False, False)
    c = Controls(w)
    c.control(ControlMsg("anyuser.control/1", "estop"))
    w.latch.fail = True
    with pytest.raises(OSError):
        c.operator(ControlMsg("anyuser.control/1", "resume"))
    assert w.estopped


def test_a_worker_whose_journal_missed_the_estop_restarts_stopped_from_the_latch(tmp_path):
    from anyuser.service.worker import Worker, WorkerConfig

    journal = tmp_path / "k.sqlite"
    EstopLatch(f"{journal}.estop").write({"t_ms": 7})  # the journal's write failed (a full disk)
    w = Worker(WorkerConfig("kinematic", "k", {}, str(journal)))
    try:
        assert w.estopped and w.journal.get_state("estop") is None
    finally:
        w.journal.close()
