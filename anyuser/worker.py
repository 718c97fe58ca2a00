"""The robot worker: one robot instance served on the AnyUser key space (DESIGN §6).

Zenoh callbacks validate, journal and answer at once; one robot thread owns the robot (and
its simulator) and runs jobs one at a time from a bounded queue. Anything else that needs
the robot (a photo, the pose) is handed to that thread and served between motion
primitives. Cancel and e-stop set flags the robot checks every control tick.
"""

from __future__ import annotations

import base64
import collections
import logging
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec

from anyuser import transport as tp
from anyuser.errors import AnyuserError, ValidationError
from anyuser.job import encode, error_message, parse_job
from anyuser.journal import Journal, now_ms
from anyuser.messages import (
    AckMsg,
    CameraMsg,
    ControlMsg,
    ControlReplyMsg,
    ErrorMsg,
    EventMsg,
    ImageMsg,
    JobsMsg,
    PhotoMsg,
    StateMsg,
)
from anyuser.plugins import Catalog, get_catalog

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WorkerConfig:
    """How to serve one robot.

    Attributes:
        robot: Registered robot name (plugin).
        robot_id: Id on the network (default: the robot name).
        options: Keyword options for the robot's factory (scene, seed, ...).
        journal_path: SQLite journal file.
        queue_max: Jobs waiting at most; one more is answered ``busy``.
        listen: Zenoh listen endpoints (default: the loopback hub, see :mod:`anyuser.transport`).
        connect: Zenoh connect endpoints.
        zenoh_config: A Zenoh JSON5 config file instead of the defaults.
    """

    robot: str
    robot_id: str | None = None
    options: dict[str, Any] = field(default_factory=dict)
    journal_path: str | Path = "anyuser-journal.sqlite"
    queue_max: int = 8
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    zenoh_config: str | None = None

    @property
    def id(self) -> str:
        return self.robot_id or self.robot


class _Halt(Exception):
    """Raised inside a job by the robot thread's stop checks."""


class Worker:
    """Serves one robot until :meth:`stop`.

    Args:
        config: What to serve and where.
        catalog: Plugin catalog (the process catalog if omitted).
    """

    def __init__(self, config: WorkerConfig, catalog: Catalog | None = None):
        self.config = config
        self.id = config.id
        self.catalog = catalog or get_catalog()
        self.spec = self.catalog.robot(config.robot)  # unknown robots fail here, before any I/O
        self.journal = Journal(config.journal_path, self.id)
        self._lock = threading.Lock()
        self._queue: collections.deque[str] = collections.deque()
        self._wake = threading.Condition(self._lock)
        self._calls: collections.deque[tuple[Callable[[], Any], Future]] = collections.deque()
        self._current: str | None = None
        self._cancel = threading.Event()
        self._estop = threading.Event()
        self._stopping = threading.Event()
        self._ready = threading.Event()
        self._seq: dict[str, int] = {}
        self._latest: dict[str, bytes] = {}
        self._startup_error: BaseException | None = None
        self._pose_cache: list[float] = [0.0, 0.0, 0.0]
        self.estop_log: list[dict[str, Any]] = []
        self.robot: Any = None
        self.session: Any = None
        self._decls: list[Any] = []
        self._thread = threading.Thread(target=self._robot_loop, name=f"robot-{self.id}", daemon=True)

    # -- life cycle ------------------------------------------------------------------
    def start(self, timeout_s: float = 300.0) -> None:
        """Open the session, build the robot, declare the keys; returns when serving."""
        c = self.config
        self.session = tp.open_worker(list(c.listen) or None, list(c.connect) or None, c.zenoh_config)
        self._thread.start()
        if not self._ready.wait(timeout_s) or self._startup_error is not None:
            self.stop()
            raise AnyuserError(f"robot {c.robot!r} did not start: {self._startup_error}",
                               code="robot_start_failed", field="robot")
        s, rid = self.session, self.id
        self._decls = [
            s.declare_queryable(tp.job_key(rid), self._on_job),
            s.declare_queryable(tp.control_key(rid), self._on_control),
            s.declare_queryable(tp.state_key(rid), self._on_state),
            s.declare_queryable(tp.camera_key(rid), self._on_camera),
            s.declare_queryable(tp.jobs_key(rid), self._on_jobs),
            s.declare_queryable(tp.event_key(rid), self._on_event_query),
        ]
        self._decls.append(s.liveliness().declare_token(tp.presence_key(rid)))
        log.info("serving %s (%s)", rid, c.robot)

    def stop(self) -> None:
        self._stopping.set()
        with self._wake:
            self._wake.notify_all()
        for d in self._decls:
            try:
                d.undeclare()
            except Exception:  # already gone with the session
                pass
        self._decls = []
        if self._thread.is_alive():
            self._thread.join(timeout=10)
        if self.session is not None:
            self.session.close()
            self.session = None
        self.journal.close()

    # -- events ----------------------------------------------------------------------
    def _emit(self, job_id: str, kind: str, **data: Any) -> None:
        with self._lock:
            seq = self._seq.get(job_id, 0)
            self._seq[job_id] = seq + 1
        payload = encode(EventMsg(job_id, seq, kind, now_ms(), data))
        self._latest[job_id] = payload
        if self.session is not None:
            try:
                self.session.put(tp.event_key(self.id, job_id), payload)
            except Exception as exc:  # a closing session must not kill the job
                log.warning("event %s of %s not published: %s", kind, job_id, exc)

    def _on_event_query(self, query: Any) -> None:
        with query:
            job_id = str(query.key_expr).split("/")[-2]
            ids = list(self._latest) if job_id == "*" else [job_id]
            for j in ids:
                if j in self._latest:
                    query.reply(tp.event_key(self.id, j), self._latest[j])

    # -- queryables (zenoh threads: never touch the robot here) ------------------------
    def _on_job(self, query: Any) -> None:
        with query:
            payload = bytes(query.payload.to_bytes()) if query.payload is not None else b""
            try:
                reply = self._submit(payload)
            except ValidationError as exc:
                reply = error_message(exc)
            tp.reply_json(query, tp.job_key(self.id), reply)

    def _submit(self, payload: bytes) -> AckMsg | ErrorMsg:
        job = parse_job(payload, catalog=self.catalog)
        if job.robot is not None and job.robot not in (self.id, self.config.robot):
            raise ValidationError(f"this is robot {self.id!r}, the job names {job.robot!r}",
                                  code="wrong_robot", field="robot")
        served = self.spec.cameras[:1]
        if job.snapshot is not None and job.snapshot[0] not in served:
            raise ValidationError(f"robot {self.id!r} serves no camera {job.snapshot[0]!r} "
                                  f"(cameras: {', '.join(served) or 'none'})",
                                  code="unknown_camera", field="snapshot.camera")
        job_id = job.job_id or uuid.uuid4().hex[:16]
        with self._lock:
            existing = self.journal.get(job_id)
            if existing is None and len(self._queue) >= self.config.queue_max:
                return ErrorMsg("busy", f"robot {self.id!r} has {len(self._queue)} jobs waiting "
                                f"(at most {self.config.queue_max}); try again later", None, job_id)
            ahead = len(self._queue) + (self._current is not None)  # waiting or running before it
            rec, created = self.journal.accept(job_id, payload, ahead)
            if created:
                self._queue.append(job_id)
                self._wake.notify_all()
        if created:
            self._emit(job_id, "accepted", queue_position=rec.queue_position)
        return AckMsg(job_id, rec.queue_position, rec.accepted_ms)

    def _on_control(self, query: Any) -> None:
        with query:
            try:
                msg = msgspec.json.decode(bytes(query.payload.to_bytes()) if query.payload else b"",
                                          type=ControlMsg)
                reply: Any = self._control(msg)
            except (msgspec.ValidationError, msgspec.DecodeError) as exc:
                reply = ErrorMsg("invalid_control", f"not an anyuser.control/1 message: {exc}", "command")
            tp.reply_json(query, tp.control_key(self.id), reply)

    def _control(self, msg: ControlMsg) -> ControlReplyMsg:
        if msg.command == "estop":
            self._estop.set()
            self.estop_log.append({"t_ms": now_ms(), "pose_at_request": list(self._pose_cache)})
            return ControlReplyMsg("estop", True, True, self._current, "halting; motion refused until resume")
        if msg.command == "resume":
            self._estop.clear()
            with self._wake:
                self._wake.notify_all()
            return ControlReplyMsg("resume", True, False, None, "motion allowed")
        target = msg.job_id or self._current
        with self._lock:
            if target is not None and target in self._queue:
                self._queue.remove(target)
                queued = True
            else:
                queued = False
        if queued:
            self.journal.transition(target, "cancelled", "cancelled before it started")
            self._emit(target, "cancelled", reason="cancelled before it started")
            return ControlReplyMsg("cancel", True, self._estop.is_set(), target, "removed from the queue")
        if target is not None and target == self._current:
            self._cancel.set()
            return ControlReplyMsg("cancel", True, self._estop.is_set(), target, "stopping at the next step")
        return ControlReplyMsg("cancel", False, self._estop.is_set(), target,
                               "no such job waiting or running" if target else "no job is running")

    def _on_state(self, query: Any) -> None:
        threading.Thread(target=self._answer_later, args=(query, tp.state_key(self.id), self._state),
                         daemon=True).start()

    def _on_camera(self, query: Any) -> None:
        name = str(query.key_expr).rsplit("/", 1)[-1]
        threading.Thread(target=self._answer_later,
                         args=(query, tp.camera_key(self.id, name), lambda: self._photo(name)),
                         daemon=True).start()

    def _on_jobs(self, query: Any) -> None:
        with query:
            job_id = query.parameters.get("job_id") if query.parameters is not None else None
            if job_id:
                rec = self.journal.get(job_id)
                jobs = [] if rec is None else [{**rec.to_dict(with_result=True),
                                                "transitions": self.journal.transitions(job_id)}]
            else:
                jobs = [r.to_dict() for r in self.journal.list()]
            tp.reply_json(query, tp.jobs_key(self.id), JobsMsg(self.id, jobs))

    def _answer_later(self, query: Any, key: str, fn: Callable[[], Any]) -> None:
        with query:
            try:
                reply = self._on_robot_thread(fn).result(timeout=30)
            except AnyuserError as exc:
                reply = ErrorMsg(exc.code, exc.message, exc.field)
            except Exception as exc:
                reply = ErrorMsg("worker_error", f"{type(exc).__name__}: {exc}", None)
            tp.reply_json(query, key, reply)

    # -- the robot thread ------------------------------------------------------------
    def _on_robot_thread(self, fn: Callable[[], Any]) -> Future:
        fut: Future = Future()
        with self._wake:
            self._calls.append((fn, fut))
            self._wake.notify_all()
        return fut

    def _service(self) -> None:
        while self._calls:
            fn, fut = self._calls.popleft()
            try:
                fut.set_result(fn())
            except BaseException as exc:
                fut.set_exception(exc)

    def _state(self) -> StateMsg:
        p = self.robot.pose()
        s = self.spec
        with self._lock:
            queue = list(self._queue)
        return StateMsg(self.id, s.name, s.platform, s.work_plane, self._estop.is_set(), self._current,
                        queue, self.config.queue_max, [p.x_m, p.y_m, p.yaw_rad], list(s.cameras[:1]),
                        dict(s.default_params))

    def _photo(self, name: str) -> PhotoMsg:
        if name not in self.spec.cameras[:1] or not hasattr(self.robot, "photo_png"):
            raise ValidationError(f"robot {self.id!r} serves no camera {name!r}", code="unknown_camera",
                                  field="camera")
        png = self.robot.photo_png()
        cam = self.robot.camera_model()
        d = cam.to_dict()
        d.pop("schema", None)
        return PhotoMsg(uuid.uuid4().hex[:12], msgspec.convert(d, CameraMsg),
                        ImageMsg(base64.b64encode(png).decode(), "image/png"), now_ms())

    def _robot_loop(self) -> None:
        try:
            self.robot = self.spec.factory(**self.config.options)
            if hasattr(self.robot, "halt_requested"):
                self.robot.halt_requested = self._halt_check  # checked every control tick
            interrupted, queued = self.journal.recover()
        except BaseException as exc:
            self._startup_error = exc
            self._ready.set()
            return
        with self._lock:
            self._queue.extend(r.job_id for r in queued)
        self._ready.set()
        for rec in interrupted:
            self._emit(rec.job_id, "interrupted", reason=rec.reason or "worker restarted")
        while not self._stopping.is_set():
            with self._wake:
                while not self._stopping.is_set() and not self._calls and (
                        not self._queue or self._estop.is_set()):
                    self._wake.wait(0.5)
                job_id = self._queue.popleft() if self._queue and not self._estop.is_set() else None
                self._current = job_id
            self._service()
            if job_id is not None:
                try:
                    self._run(job_id)
                except Exception as exc:  # the robot thread must outlive any job
                    log.exception("job %s", job_id)
                    self.journal.transition(job_id, "failed", f"worker error: {exc}")
                    self._emit(job_id, "failed", reason=f"worker error: {exc}", code="worker_error")
                self._current = None

    def _halt_check(self) -> bool:
        """Per control tick, on the robot thread: cache the pose, and say whether to halt."""
        if self._estop.is_set() or self._cancel.is_set():
            return True
        p = self.robot.pose()
        self._pose_cache = [p.x_m, p.y_m, p.yaw_rad]
        return False

    def _should_stop(self) -> bool:
        self._service()  # serve photos and state between primitives
        return self._cancel.is_set() or self._estop.is_set() or self._stopping.is_set()

    def _run(self, job_id: str) -> None:
        from anyuser.jobrun import execute

        self._cancel.clear()
        execute(self, job_id)

    def _pose_now(self) -> list[float]:
        p = self.robot.pose()
        return [p.x_m, p.y_m, p.yaw_rad]


def wait_forever(worker: Worker, poll_s: float = 0.5) -> None:
    """Block until the worker is stopped (the CLI installs signal handlers around this)."""
    while not worker._stopping.is_set():
        time.sleep(poll_s)
