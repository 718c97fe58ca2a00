"""A worker's ``control`` and ``operator`` keys: cancel, e-stop, resume.

E-stop acts in memory first (the robot halts at its next control tick, whatever the disk
does), then is journaled so it holds across a restart. Resume is an operator command on a key
of its own, journaled before motion is allowed again.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import msgspec

from anyuser.service import transport as tp
from anyuser.wire.messages import ControlMsg, ControlReplyMsg, ErrorMsg

log = logging.getLogger(__name__)


# a control message is a command and a job id: anything longer is refused from its length, on
# Zenoh's thread, before a byte of it is decoded
MAX_CONTROL_BYTES = 4096


def _decode(query: Any) -> ControlMsg:
    return msgspec.json.decode(bytes(query.payload.to_bytes()) if query.payload else b"", type=ControlMsg)


def _answer(query: Any, key: str, what: str, fn: Any) -> None:
    """Decode, act, and reply exactly once, whatever went wrong."""
    with query:
        size = len(query.payload) if query.payload is not None else 0
        if size > MAX_CONTROL_BYTES:
            tp.reply_json(query, key, ErrorMsg("payload_too_large", f"the {what} is {size} bytes; the limit "
                                               f"is {MAX_CONTROL_BYTES}", "$"), urgent=True)
            return
        try:
            reply = fn(_decode(query))
        except (msgspec.ValidationError, msgspec.DecodeError) as exc:
            reply = ErrorMsg("invalid_control", f"not an anyuser.control/1 message: {exc}", "command")
        except Exception as exc:
            log.exception("%s failed", what)
            reply = ErrorMsg("worker_error", f"{type(exc).__name__}: {exc}", None)
        tp.reply_json(query, key, reply, urgent=True)


class Controls:
    """The control surface of one worker (its queue, flags and journal)."""

    def __init__(self, worker: Any):
        self.w = worker
        # E-stop and resume may arrive at once on two Zenoh threads. The flag moves at once (an
        # e-stop halts at the next tick, whatever the disk does); the journal's writes are taken
        # one at a time, and each decides under the flag lock, so disk and memory end alike:
        # a resume clears only if no e-stop came in since it began, an e-stop is journaled only
        # if it is still in force when its turn comes.
        self._journal_lock = threading.Lock()
        self._flag_lock = threading.Lock()
        self._estops = 0

    def on_control(self, query: Any) -> None:
        _answer(query, tp.control_key(self.w.id), "control", self.control)

    def on_operator(self, query: Any) -> None:
        """The operator key: ``resume`` (access rules may give it to fewer than ``control``)."""
        _answer(query, tp.operator_key(self.w.id), "operator command", self.operator)

    def operator(self, msg: ControlMsg) -> Any:
        if msg.command != "resume":
            return ErrorMsg("invalid_control", f"the operator key takes resume, not {msg.command} "
                            "(send it on control)", "command")
        with self._journal_lock:
            with self._flag_lock:
                seen = self._estops
            self.w.journal.set_state("estop", None)  # first on disk: a crash now must not resume
            self.w.latch.write(None)  # (a failure: refused, still stopped, the journal says resumed
            # but the latch holds the e-stop across a restart)
            with self._flag_lock:
                if self._estops != seen:  # an e-stop came in meanwhile: it stands
                    return ControlReplyMsg("resume", False, True, None, "an e-stop arrived meanwhile")
                self.w.set_estop(False)
        return ControlReplyMsg("resume", True, False, None, "motion allowed")

    def control(self, msg: ControlMsg) -> Any:
        w = self.w
        if msg.command == "estop":
            return self.estop()
        if msg.command == "resume":
            return ErrorMsg("operator_only", "resume is an operator command: send it on the operator "
                            f"key ({tp.operator_key(w.id)}; Client.resume does)", "command")
        return self._cancel(msg)

    def estop(self, reason: str | None = None) -> ControlReplyMsg:
        """E-stop now, and record it where it holds across a restart (a client's, or the worker's
        own: ``reason`` says why, a dead-man or a dead robot thread)."""
        w = self.w
        with self._flag_lock:
            self._estops += 1
            rec = w.set_estop(True)
            if reason:
                rec["reason"] = reason
        detail = "halting; motion refused until an operator resumes"
        failed: list[str] = []
        with self._journal_lock:
            with self._flag_lock:
                standing = w.estopped  # a resume taken meanwhile cleared it: nothing to keep
            if standing:
                # the latch first: it is written in place, on a full disk too
                for what, write in (("e-stop record", lambda: w.latch.write(rec)),
                                    ("journal", lambda: w.journal.set_state("estop", rec))):
                    try:
                        write()
                    except Exception as exc:  # still stopped, whatever the disk does
                        log.error("e-stop not written to the %s: %s", what, exc)
                        failed.append(f"{what}: {exc}")
        if len(failed) == 2:  # on no disk: the robot is stopped now, but not across a restart
            return ControlReplyMsg("estop", False, True, w.current_job,
                                   f"{detail}; but it could not be recorded ({'; '.join(failed)}): "
                                   "it would not hold across a restart")
        if failed:
            detail += f" (recorded in one place only: {failed[0]})"
        return ControlReplyMsg("estop", True, True, w.current_job, detail)

    def _cancel(self, msg: ControlMsg) -> Any:
        w = self.w
        target, what, at = w.cancel(msg.job_id)
        if what == "queued":
            try:
                w.journal.transition(target, "cancelled", "cancelled before it started")
            except Exception as exc:  # not on disk: it would come back queued after a restart
                w.requeue(target, at)  # where it was: it does not jump the queue
                log.error("cancel of %s not journaled: %s", target, exc)
                return ErrorMsg("journal_error", f"the cancel of {target} could not be journaled ({exc}); "
                                "the job still waits", "journal")
            w.emit(target, "cancelled", reason="cancelled before it started")
            return ControlReplyMsg("cancel", True, w.estopped, target, "removed from the queue")
        if what == "running":
            return ControlReplyMsg("cancel", True, w.estopped, target, "stopping at the next step")
        return ControlReplyMsg("cancel", False, w.estopped, target,
                               "no such job waiting or running" if target else "no job is running")
