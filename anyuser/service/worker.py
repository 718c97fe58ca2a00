"""The robot worker: one robot instance served on the AnyUser key space (DESIGN §6).

Zenoh callbacks validate, journal and answer at once; one robot thread owns the robot (and
its simulator) and runs jobs one at a time from a bounded queue. Anything else that needs
the robot (a photo, the pose) is handed to that thread and served between motion
primitives. Cancel and e-stop set flags the robot checks every control tick.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from anyuser.errors import AnyuserError
from anyuser.grounding.camera import CameraModel
from anyuser.plugins import Catalog, get_catalog
from anyuser.policy.base import policy_names
from anyuser.robot import HasCamera, HasClose, HasEstopSignal, HasHaltHook, HasWorkPlanes
from anyuser.service import transport as tp
from anyuser.service.calls import RobotCalls
from anyuser.service.control import Controls
from anyuser.service.events import EventLog
from anyuser.service.journal import Journal, KeptPhoto, now_ms
from anyuser.service.latch import EstopLatch
from anyuser.service.photos import MAX_PHOTOS, REGISTERS_AT_ONCE, PhotoStore, Snapshot
from anyuser.service.submissions import MAX_SUBMITS_IN_FLIGHT, Submissions
from anyuser.service.watchdog import Watchdog
from anyuser.wire.messages import (
    AckMsg,
    ErrorMsg,
    JobsMsg,
    PhotoMsg,
    StateMsg,
)

log = logging.getLogger(__name__)
__all__ = ["MAX_PHOTOS", "Worker", "WorkerConfig", "wait_forever"]


@dataclass(frozen=True)
class WorkerConfig:
    """How to serve one robot.

    Attributes:
        robot: Registered robot name (plugin).
        robot_id: Id on the network (default: the robot name).
        options: Keyword options for the robot's factory (scene, seed, ...).
        journal_path: SQLite journal file.
        queue_max: Jobs waiting at most; one more is answered ``busy``.
        listen: Zenoh listen endpoints (default: the loopback hub, see :mod:`anyuser.service.transport`).
        connect: Zenoh connect endpoints.
        zenoh_config: A Zenoh JSON5 config file instead of the defaults.
        record_dir: Write a rerun recording of every job here (``<job_id>.rrd``).
        policy_options: Options of the jobs' policies (``checkpoint``, ``device``): a job may
            repeat them but not change them (the worker loads only what its operator chose).
        journal_recover: A journal file that is not sound is moved aside and a new one started
            (otherwise the worker refuses to start: ``journal_corrupt``).
        journal_keep: Ended jobs the journal keeps (the newest; None: all), pruned at start and
            after every job.
        journal_keep_days: Ended jobs older than this many days are pruned (None: never).
        journal_max_bytes: The journal's size cap: a new job that would pass it makes room by
            forgetting the oldest ended jobs, else is refused ``journal_full`` (None: no cap).
        deadman_s: While a job runs, a worker with no link to any router or peer for this long
            e-stops itself (:mod:`anyuser.service.watchdog`; None: off).
    """

    robot: str
    robot_id: str | None = None
    options: dict[str, Any] = field(default_factory=dict)
    journal_path: str | Path = "anyuser-journal.sqlite"
    queue_max: int = 8
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    zenoh_config: str | None = None
    record_dir: str | None = None
    policy_options: dict[str, Any] = field(default_factory=dict)
    journal_recover: bool = False
    journal_keep: int | None = 1000
    journal_keep_days: float | None = 30.0
    journal_max_bytes: int | None = 1 << 30
    deadman_s: float | None = None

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
        self.id = tp.require_id(config.id)  # (a wildcard in it would serve every robot's keys)
        self.catalog = catalog or get_catalog()
        self.spec = self.catalog.robot(config.robot)  # unknown robots fail here, before any I/O
        self.journal = Journal(config.journal_path, self.id, recover_corrupt=config.journal_recover,
                               max_bytes=config.journal_max_bytes)
        self._lock = threading.Lock()
        self._queue: collections.deque[str] = collections.deque()
        self._wake = threading.Condition(self._lock)
        self.calls = RobotCalls(self._wake)
        self._current: str | None = None
        self._cancel = threading.Event()
        self._estop = threading.Event()
        self._stopping = threading.Event()
        self._ready = threading.Event()
        self.events = EventLog(self.id, self.journal, lambda: self.session)
        self.photos = PhotoStore(self.id)
        self._registering = threading.BoundedSemaphore(REGISTERS_AT_ONCE)
        self.submissions = Submissions(self)
        self.controls = Controls(self)
        self._accepting = 0  # submissions being journaled (they count against the queue)
        self._parsed: collections.OrderedDict[str, Any] = collections.OrderedDict()
        self._startup_error: BaseException | None = None
        self._pose_cache: list[float] = [0.0, 0.0, 0.0]
        self.estop_log: list[dict[str, Any]] = []
        self.robot: Any = None
        self.record_dir = config.record_dir
        self.policy_options = dict(config.policy_options)
        self.session: Any = None
        self._decls: list[Any] = []
        self._thread = threading.Thread(target=self._robot_loop, name=f"robot-{self.id}", daemon=True)
        self.watchdog = Watchdog(self, deadman_s=config.deadman_s)
        path = str(config.journal_path)
        self.latch = EstopLatch(None if path == ":memory:" else path + ".estop")
        held = self.journal.get_state("estop") or self.latch.read()
        if held is not None:  # an e-stop holds across restarts until an operator resumes
            self._estop.set()
            self.estop_log.append(held)
            log.warning("robot %s starts e-stopped (since %s): resume on the operator key to move",
                        self.id, held.get("t_ms"))

    # -- life cycle ------------------------------------------------------------------
    def start(self, timeout_s: float = 300.0) -> None:
        """Open the session, build the robot, declare the keys; returns when serving."""
        c = self.config
        self.session = tp.open_worker(list(c.listen) or None, list(c.connect) or None, c.zenoh_config)
        try:
            self._refuse_duplicate()
        except AnyuserError:
            self.stop()
            raise
        self._thread.start()
        if not self._ready.wait(timeout_s) or self._startup_error is not None:
            self.stop()
            raise AnyuserError(f"robot {c.robot!r} did not start: {self._startup_error}",
                               code="robot_start_failed", field="robot")
        self.watchdog.start()
        s, rid = self.session, self.id
        # complete: this session answers for the whole key (clients still take replies only from
        # the session its presence token names: an impostor's "complete" queryable is ignored)
        self._decls += [
            s.declare_queryable(key, handler, complete=True) for key, handler in (
                (tp.job_key(rid), self.submissions.on_job),
                (tp.control_key(rid), self.controls.on_control),
                (tp.operator_key(rid), self.controls.on_operator),
                (tp.state_key(rid), self._on_state),
                (tp.camera_key(rid), self._on_camera),
                (tp.jobs_key(rid), self._on_jobs),
                (tp.register_key(rid), self._on_register),
                (tp.event_key(rid), self.events.on_query),
            )
        ]
        self._decls.append(s.liveliness().declare_token(tp.presence_key(rid, str(s.info.zid()))))
        log.info("serving %s (%s)", rid, c.robot)

    def _refuse_duplicate(self, timeout_s: float = 1.5) -> None:
        """Another worker serving this id, or starting with it before this one: two would both
        answer and run every job. A claim token (start time, then session id) goes out before
        the robot is built, so two workers starting at once see each other: the earlier keeps it."""
        live = self.session.liveliness()
        mine = f"{now_ms():013d}-{self.session.info.zid()}"
        self._decls.append(live.declare_token(tp.claim_key(self.id, mine)))
        time.sleep(0.3)  # let the claim reach the peers before asking theirs
        serving = any(r.ok is not None for r in live.get(tp.presence_key(self.id), timeout=timeout_s))
        claims = sorted(str(r.ok.key_expr).rsplit("/", 1)[-1]
                        for r in live.get(tp.claim_key(self.id), timeout=timeout_s) if r.ok is not None)
        if serving or (claims and claims[0] != mine):
            raise AnyuserError(f"a robot with id {self.id!r} is already serving (or starting) on this "
                               "network: give this one another --id", code="duplicate_robot_id",
                               field="robot_id")

    def request_stop(self) -> None:
        """Ask the worker to stop (safe from a signal handler): the running job is
        interrupted at its next control tick; :meth:`stop` then closes everything."""
        self._stopping.set()

    @property
    def stopping(self) -> bool:
        """A stop was requested."""
        return self._stopping.is_set()

    @property
    def alive(self) -> bool:
        """Serving: started, no stop requested, and the robot thread is running."""
        return not self._stopping.is_set() and self._thread.is_alive()

    @property
    def robot_thread_alive(self) -> bool:
        """The robot thread runs (it drives the robot and serves its jobs)."""
        return self._thread.is_alive()

    @property
    def estopped(self) -> bool:
        """An e-stop is in force (until ``resume``)."""
        return self._estop.is_set()

    def stop(self) -> None:
        """Stop serving: interrupt the running job, close the keys, the session and the journal."""
        self._stopping.set()
        self.watchdog.stop()
        with self._wake:
            self._wake.notify_all()
        for d in self._decls:
            try:
                d.undeclare()
            except Exception:  # already gone with the session
                pass
        self._decls = []
        self.submissions.close()
        if self._thread.is_alive():
            self._thread.join(timeout=10)
        self.calls.fail_all()
        if self.session is not None:
            self.session.close()
            self.session = None
        self.events.close()
        self.journal.close()

    # -- events ----------------------------------------------------------------------
    def emit(self, job_id: str, kind: str, **data: Any) -> None:
        """Publish an ``anyuser.event/1`` of ``job_id`` (numbered, cached for late joiners)."""
        self.events.emit(job_id, kind, **data)

    # -- queryables (zenoh threads: never touch the robot here) ------------------------
    def accept(self, job: Any, payload: bytes) -> AckMsg | ErrorMsg:
        """Journal a checked job and queue it (:class:`anyuser.service.submissions.Submissions`
        checked it); an id the journal has already returns its ack."""
        job_id = job.job_id or uuid.uuid4().hex[:16]
        # the journal is read and written outside the worker lock: a slow disk never blocks
        # cancel, e-stop or state
        with self._lock:
            ahead = len(self._queue) + (self._current is not None) + self._accepting
            full = len(self._queue) + self._accepting >= self.config.queue_max
            if not full:
                self._accepting += 1
        if full:  # a retry of a job journaled before is answered its ack, a new one busy
            existing = self.journal.get(job_id)
            if existing is None:
                return ErrorMsg("busy", f"robot {self.id!r} has {len(self._queue)} jobs waiting "
                                f"(at most {self.config.queue_max}); try again later", None, job_id)
            return AckMsg(job_id, existing.queue_position, existing.accepted_ms)
        try:
            rec, created = self.journal.accept(job_id, payload, ahead, self._kept_photo(job), job.owner)
        finally:
            with self._lock:
                self._accepting -= 1
        if created:
            with self._wake:  # "accepted" goes out before the robot thread can see the job
                self._parsed[job_id] = job  # run as parsed here: not decoded again
                while len(self._parsed) > self.config.queue_max + MAX_SUBMITS_IN_FLIGHT:
                    self._parsed.popitem(last=False)
                self.emit(job_id, "accepted", queue_position=rec.queue_position)
                self._queue.append(job_id)
                self._wake.notify_all()
        return AckMsg(job_id, rec.queue_position, rec.accepted_ms)

    def _kept_photo(self, job: Any) -> tuple[str, KeptPhoto] | None:
        """The robot photo a job was drawn on, to keep with it in the journal (what grounds it
        when it runs, however many photos were taken since and across a restart)."""
        if job.snapshot is None or job.snapshot[1] is None:
            return None
        snap = self.photos.require(job.snapshot[1], job.snapshot[0])
        return job.snapshot[1], KeptPhoto(snap.png, snap.camera.to_dict(), snap.plane_mask)

    def job_photo(self, job_id: str, photo_id: str) -> Snapshot | None:
        """The photo a job was drawn on: the one kept with it at accept (else, for a job from a
        journal older than that, the worker's own if it still keeps it)."""
        kept = self.journal.photo(job_id)
        if kept is None:
            return self.photos.get(photo_id)
        return Snapshot(kept.png, CameraModel.from_dict(kept.camera), kept.plane_mask)

    # -- what the control keys act on (anyuser.service.control) ----------------------
    @property
    def current_job(self) -> str | None:
        """The job running now, if any."""
        return self._current

    def set_estop(self, on: bool) -> dict[str, Any] | None:
        """E-stop on (the robot halts at its next control tick; returns the record) or off."""
        if not on:
            self._estop.clear()
            self._signal_estop(False)
            with self._wake:
                self._wake.notify_all()
            return None
        self._estop.set()
        self._signal_estop(True)
        rec = {"t_ms": now_ms(), "pose_at_request": list(self._pose_cache)}
        self.estop_log.append(rec)
        del self.estop_log[:-100]
        return rec

    def _signal_estop(self, on: bool) -> None:
        """Tell a platform with an e-stop line of its own (:class:`HasEstopSignal`), now, from
        this thread: the robot thread may be inside a primitive."""
        robot = self.robot  # None until the robot thread built it (which then signals a held e-stop)
        if isinstance(robot, HasEstopSignal):
            try:
                robot.estop(on)
            except Exception:  # the latch and the halt hook stop it regardless
                log.exception("robot %s: its e-stop line failed", self.id)

    def cancel(self, job_id: str | None) -> tuple[str | None, str | None, int]:
        """Cancel a job (the running one if None): (its id, ``queued`` — removed from the queue,
        from position ``at`` —, ``running`` — stopping at its next step — or None: no such job)."""
        with self._lock:  # the check and the flag together: the running job cannot change between
            target = job_id or self._current
            if target is not None and target in self._queue:
                at = self._queue.index(target)
                del self._queue[at]
                return target, "queued", at
            if target is not None and target == self._current:
                self._cancel.set()
                return target, "running", -1
        return target, None, -1

    def requeue(self, job_id: str, at: int = 0) -> None:
        """Put a job back where it was in the queue (its cancel could not be journaled)."""
        with self._wake:
            self._queue.insert(min(at, len(self._queue)), job_id)
            self._wake.notify_all()

    def parsed_job(self, job_id: str) -> Any:
        """The job as it was checked when accepted in this boot (None: parse the journal's)."""
        with self._lock:
            return self._parsed.pop(job_id, None)

    def _on_state(self, query: Any) -> None:
        self.calls.later(query, tp.state_key(self.id), self._state_message, per_tick=True)

    def _on_camera(self, query: Any) -> None:
        name = str(query.key_expr).rsplit("/", 1)[-1]
        self.calls.later(query, tp.camera_key(self.id, name), lambda: self._photo_message(name))

    def _state_message(self) -> StateMsg:
        p = self.robot.pose()
        s = self.spec
        with self._lock:
            queue, current = list(self._queue), self._current
        planes = self.robot.work_planes() if isinstance(self.robot, HasWorkPlanes) else []
        active = next((w.name for w in planes if w.active), s.work_plane)
        return StateMsg(self.id, s.name, s.platform, active, self._estop.is_set(), current, queue,
                        self.config.queue_max, [p.x_m, p.y_m, p.yaw_rad], list(self._served_cameras(planes)),
                        s.execution_defaults, policy_names(), [w.to_dict() for w in planes])

    def _served_cameras(self, planes: list[Any] | None = None) -> tuple[str, ...]:
        """The cameras ``camera/<name>`` serves now: the user camera (the spec's first), and for
        a robot with several work planes every camera they list."""
        if planes is None:
            planes = self.robot.work_planes() if isinstance(self.robot, HasWorkPlanes) else []
        names = dict.fromkeys([*self.spec.cameras[:1], *(c for w in planes for c in w.cameras)])
        return tuple(names)

    def _photo_message(self, name: str) -> PhotoMsg:
        """A fresh photo from one of the served cameras, with its model. An idle robot may move
        its head and lift for it (look down at the table it stands at), never its base."""
        with self._lock:
            idle = self._current is None and not self._queue
        return self.photos.photo_message(self.robot, self._served_cameras(), name,
                                         may_move=idle and not self._estop.is_set())

    def register_photo(self, image: bytes, photo_id: str | None, camera: str | None = None,
                       snap: Snapshot | None = None) -> Any:
        """On the robot thread (a job): the user's photo registered to the snapshot it names
        (``snap``: as kept with the job)."""
        return self.photos.register_for_job(self.robot, image, photo_id, camera, snap)

    def _on_register(self, query: Any) -> None:
        # their own limit: a flood of registrations must not leave state and photo queries (a
        # page loading) busy
        self.photos.answer_register(query, self._registering)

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

    # -- the robot thread ------------------------------------------------------------
    def _robot_loop(self) -> None:
        try:
            self.robot = self.spec.create(**self.config.options)
            if isinstance(self.robot, HasHaltHook):
                self.robot.halt_requested = self._halt_check  # checked every control tick
            if self._estop.is_set():  # an e-stop held across a restart: the platform's line too
                self._signal_estop(True)
            if isinstance(self.robot, HasCamera):
                # the first render of a textured scene costs seconds (the renderer uploads
                # everything): paid before serving, not by the first client's photo request
                self.robot.photo_png()
            interrupted, queued = self.journal.recover()
            self._prune()
            self._warm_up()
        except BaseException as exc:
            self._startup_error = exc
            self._close_robot()
            self._ready.set()
            return
        try:
            self._serve_jobs(interrupted, queued)
        finally:
            self._close_robot()

    def _warm_up(self) -> None:
        """Before serving, what the first job would import (the rules policy, every macro's
        module): paid here, not by the first jobs' acks (an import holds the GIL for tens of
        milliseconds) nor by the first job's start."""
        from anyuser.policy.base import get_policy

        get_policy("rules")
        for name in self.catalog.macros.names():
            try:
                self.catalog.macro(name).factory()
            except Exception:  # a plugin's macro that cannot be made fails its jobs, not the start
                log.warning("macro %s could not be made at start", name, exc_info=True)

    def _close_robot(self) -> None:
        """Let go of a robot that holds connections of its own (:class:`HasClose`: a ROS 2 base's
        session and its node on the ROS graph) when the robot thread ends."""
        if isinstance(self.robot, HasClose):
            try:
                self.robot.close()
            except Exception:
                log.exception("robot %s: closing it failed", self.id)

    def _serve_jobs(self, interrupted: list, queued: list) -> None:
        with self._lock:
            self._queue.extend(r.job_id for r in queued)
        self._ready.set()
        for rec in interrupted:
            self.emit(rec.job_id, "interrupted", reason=rec.reason or "worker restarted")
        while not self._stopping.is_set():
            with self._wake:
                while not self._stopping.is_set() and not self.calls and (
                        not self._queue or self._estop.is_set()):
                    self._wake.wait(0.5)
                job_id = self._queue.popleft() if self._queue and not self._estop.is_set() else None
                self._current = job_id
                self._cancel.clear()  # with the job switch: a cancel is for the job it named
            try:
                self.calls.serve()
                if job_id is not None:
                    self._run(job_id)
            except Exception as exc:  # the robot thread must outlive any job
                log.exception("robot thread: job %s", job_id)
                if job_id is not None:
                    try:
                        self.journal.transition(job_id, "failed", f"worker error: {exc}")
                        self.emit(job_id, "failed", reason=f"worker error: {exc}", code="worker_error")
                    except Exception:
                        log.exception("could not record the failure of %s", job_id)
            with self._lock:
                self._current = None

    def _halt_check(self) -> bool:
        """Per control tick, on the robot thread: cache the pose, answer state requests, and say
        whether to halt."""
        if self._estop.is_set() or self._cancel.is_set() or self._stopping.is_set():
            return True
        p = self.robot.pose()
        self._pose_cache = [p.x_m, p.y_m, p.yaw_rad]
        self.calls.serve_tick()  # a state request waits a tick, not the rest of the primitive
        self.submissions.yield_to_acks()  # (bounded: a few ms at most, once in 20 ms)
        return False

    # -- what the running job may use (anyuser.service.jobrun.JobHost) -----------------
    def should_stop(self) -> bool:
        """Between primitives, on the robot thread: serve waiting photo and state requests,
        then say whether the job must stop (cancel, e-stop, shutdown)."""
        self.submissions.yield_to_acks()
        self.calls.serve()
        return self._cancel.is_set() or self._estop.is_set() or self._stopping.is_set()

    def pose_now(self) -> list[float]:
        """The robot's pose [x, y, yaw] (robot thread only)."""
        p = self.robot.pose()
        return [p.x_m, p.y_m, p.yaw_rad]

    def estop_halted(self) -> dict[str, Any] | None:
        """Note where the robot stopped after the latest e-stop; that e-stop's record."""
        if not self.estop_log:
            return None
        self.estop_log[-1]["pose_halted"] = self.pose_now()
        return self.estop_log[-1]

    def _run(self, job_id: str) -> None:
        from anyuser.service.jobrun import execute

        execute(self, job_id)
        self._prune()

    def _prune(self) -> None:
        try:
            n = self.journal.prune(keep=self.config.journal_keep, keep_days=self.config.journal_keep_days)
        except Exception as exc:  # retention must never stop the robot
            log.warning("journal not pruned: %s", exc)
            return
        if n:
            log.info("journal: %d ended jobs pruned", n)


def wait_forever(worker: Worker, poll_s: float = 0.5) -> None:
    """Block until the worker is stopped (the CLI installs signal handlers around this).

    Raises:
        AnyuserError: The robot thread died: the worker must not go on acking jobs.
    """
    while not worker.stopping:
        if not worker.alive:
            raise AnyuserError("the robot thread stopped unexpectedly (see the log)",
                               code="robot_thread_died")
        time.sleep(poll_s)
