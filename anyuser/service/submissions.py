"""A worker's ``job`` key: submissions bounded before any work, checked off Zenoh's callback
thread, then journaled and queued by the worker.

A payload over :data:`anyuser.wire.MAX_JOB_BYTES` is refused from its length alone; at most
:data:`MAX_SUBMITS_IN_FLIGHT` are decoded and checked at once (one more is ``busy``), on a small
pool of their own, so a large image never holds up Zenoh's threads, the worker lock or the
robot.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from anyuser.errors import AnyuserError, ValidationError
from anyuser.params import PARAM_RANGES, ExecutionParams, require_no_looser
from anyuser.pipeline import NOT_GROUNDED
from anyuser.robot import HasWorkPlanes
from anyuser.service import transport as tp
from anyuser.wire import MAX_JOB_BYTES, Job, error_message, parse_job
from anyuser.wire.messages import ErrorMsg

log = logging.getLogger(__name__)
MAX_SUBMITS_IN_FLIGHT = 4  # submissions being decoded and checked at once (then: busy)
# Between two primitives and at each control tick the robot thread waits for the submissions
# being answered, at most ACK_YIELD_S at a time and ACK_YIELD_SHARE of its time overall (a flood
# of them never starves it): a robot thread that computes holds the GIL, and every statement and
# reply of an ack gives it away and waits to get it back
ACK_YIELD_S = 0.005
ACK_YIELD_SHARE = 0.5


class Submissions:
    """Checks submissions for one worker and hands accepted ones to :meth:`Worker.accept`."""

    def __init__(self, worker: Any):
        self.w = worker
        self._slots = threading.BoundedSemaphore(MAX_SUBMITS_IN_FLIGHT)
        self._pool = ThreadPoolExecutor(2, thread_name_prefix=f"submit-{worker.id}")
        self._answering = 0  # submissions taken and not answered yet
        self._answered = threading.Condition()
        self._budget_s, self._budget_at = ACK_YIELD_S, time.monotonic()  # robot time acks may take
        # (the robot's type does not change: asked once, not per submission)
        self._planes: bool | None = None
        self._safe: Any = None

    def yield_to_acks(self) -> None:
        """On the robot thread, between primitives and at control ticks: let the submissions
        being answered run (at most :data:`ACK_YIELD_S` at a time, :data:`ACK_YIELD_SHARE` of
        the robot thread's time: a budget refilled as time passes)."""
        if not self._answering:
            return
        now = time.monotonic()
        self._budget_s = min(ACK_YIELD_S, self._budget_s + ACK_YIELD_SHARE * (now - self._budget_at))
        self._budget_at = now
        if self._budget_s <= 0.0:
            return
        with self._answered:
            self._answered.wait_for(lambda: self._answering == 0, timeout=self._budget_s)
        self._budget_at = time.monotonic()
        self._budget_s -= self._budget_at - now

    def _taken(self, n: int) -> None:
        with self._answered:
            self._answering += n
            if not self._answering:
                self._answered.notify_all()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def _reply(self, query: Any, msg: Any) -> None:
        with query:
            tp.reply_json(query, tp.job_key(self.w.id), msg)

    def on_job(self, query: Any) -> None:
        """On Zenoh's thread: only the size and a slot are looked at here."""
        size = len(query.payload) if query.payload is not None else 0
        if size > MAX_JOB_BYTES:
            self._reply(query, ErrorMsg("payload_too_large",
                                        f"the job is {size} bytes; the limit is {MAX_JOB_BYTES}", "$"))
            return
        if not self._slots.acquire(blocking=False):
            self._reply(query, ErrorMsg("busy", f"{MAX_SUBMITS_IN_FLIGHT} submissions are being checked; "
                                        "try again", None))
            return
        self._taken(1)
        try:
            self._pool.submit(self._answer, query)
        except RuntimeError:  # the pool is shut down: the worker is stopping
            self._taken(-1)
            self._slots.release()
            self._reply(query, ErrorMsg("stopping", "the worker is stopping", None))

    def _answer(self, query: Any) -> None:
        try:
            with query:
                payload = bytes(query.payload.to_bytes()) if query.payload is not None else b""
                try:
                    reply: Any = self.w.accept(self.check(payload), payload)
                except ValidationError as exc:
                    reply = error_message(exc)
                except Exception as exc:  # every query gets one reply, whatever went wrong
                    log.exception("submission failed")
                    reply = ErrorMsg("worker_error", f"{type(exc).__name__}: {exc}", None)
                tp.reply_json(query, tp.job_key(self.w.id), reply, express=True)
        except Exception as exc:  # the session closed meanwhile
            log.debug("submission reply dropped: %s", exc)
        finally:
            self._taken(-1)
            self._slots.release()

    def check(self, payload: bytes) -> Job:
        """The job, if this worker can run it (else the first reason it cannot, as an error)."""
        w = self.w
        job = parse_job(payload, catalog=w.catalog, robot_names=(w.id, w.config.robot))
        # a robot with several work planes serves photos from its other cameras too (which ones
        # changes as it moves; checked here without the robot, off its thread): the photo id
        # below must be one it served
        if self._safe is None or w.robot is None:  # (kept once the robot is built)
            self._planes = isinstance(w.robot, HasWorkPlanes)
            safe = ExecutionParams().updated(**w.spec.execution_defaults)
            if self._planes:
                safe = safe.updated(d_safety_m=PARAM_RANGES["d_safety_m"][0],
                                    h_clearance_m=PARAM_RANGES["h_clearance_m"][0])
            self._safe = safe
        served = w.spec.cameras if self._planes else w.spec.cameras[:1]
        if job.snapshot is not None and job.snapshot[0] not in served:
            raise ValidationError(f"robot {w.id!r} serves no camera {job.snapshot[0]!r} "
                                  f"(cameras: {', '.join(served) or 'none'})",
                                  code="unknown_camera", field="snapshot.camera")
        if job.grounding is None and job.snapshot is None:
            # a photo from elsewhere (a phone) is not the robot's: its camera cannot ground it
            raise ValidationError(NOT_GROUNDED, code="not_grounded", field="camera")
        if job.snapshot is not None and job.snapshot[1] is not None:
            w.photos.require(job.snapshot[1], job.snapshot[0])
        # safety settings are the operator's: refused here, before the ack, against the robot's
        # defaults (a robot with work planes: checked again against its plane's when the job runs)
        require_no_looser(job.params, self._safe)
        for k, v in job.policy_options.items():
            if w.policy_options.get(k) != v:
                # the option names only: their values (a checkpoint's path on the robot's disk) are
                # the operator's, not for every client to read
                mine = ", ".join(sorted(w.policy_options)) or "none"
                raise ValidationError(f"this worker's policy options are its operator's (set here: {mine}); "
                                      f"a job may not set {k} (start the worker with "
                                      f"--policy-option {k}=...)", code="policy_option_not_allowed",
                                      field=f"policy_options.{k}")
        if job.policy != "rules":  # load it now (once per process): a broken checkpoint is refused here
            from anyuser.policy.base import get_policy

            try:
                get_policy(job.policy, **w.policy_options)
            except AnyuserError as exc:  # the full reason (with paths) in the worker's log only
                log.warning("policy %s does not load: %s", job.policy, exc)
                raise ValidationError(f"the worker's {job.policy} policy does not load (its operator "
                                      "sees why in the worker's log)", code=exc.code,
                                      field="policy") from None
        return job

