"""Work done on a worker's robot thread: one journaled job (plan, execute, publish, journal),
and the state and photo messages, which need the robot.

The executor's events become ``anyuser.event/1`` messages: ``started``, ``segment_started``
(macro, confidence), ``obstacle``, ``check_under`` (measured clearance, traversable),
``safety``, ``segment_finished`` (outcome), ``progress`` (percent), and one final
``finished`` (result summary), ``cancelled`` or ``failed`` (reason).
"""

from __future__ import annotations

import base64
import logging
import uuid
from typing import TYPE_CHECKING, Any

import msgspec

from anyuser.errors import AnyuserError, ValidationError
from anyuser.job import parse_job
from anyuser.journal import now_ms
from anyuser.messages import CameraMsg, ImageMsg, PhotoMsg, StateMsg
from anyuser.pipeline import result_message, run_job

if TYPE_CHECKING:
    from anyuser.worker import Worker

log = logging.getLogger(__name__)
_PASS = ("segment_started", "segment_finished", "progress", "obstacle", "safety", "under_obstacle")


def execute(worker: Worker, job_id: str) -> None:
    """Run a queued job to its end state; never raises."""
    journal = worker.journal
    payload = journal.payload(job_id)
    if payload is None:
        return
    journal.transition(job_id, "running")
    worker._emit(job_id, "started", pose=worker._pose_now())
    try:
        job = parse_job(payload, catalog=worker.catalog, robot_names=(worker.id, worker.config.robot))
        defaults = dict(worker.spec.default_params)
        h_clear = job.execution_params(defaults).h_clearance_m
        camera = None if job.camera is not None else _snapshot_camera(worker)

        def on_event(ev: dict[str, Any]) -> None:
            kind = ev.get("type")
            data = {k: v for k, v in ev.items() if k != "type"}
            if kind == "clearance":
                c = ev.get("clearance_m")
                worker._emit(job_id, "check_under", clearance_m=c,
                             traversable=None if c is None else bool(c >= h_clear), pose=ev.get("pose"))
            elif kind in _PASS:
                worker._emit(job_id, kind, **data)

        run = run_job(job, worker.robot, camera=camera, catalog=worker.catalog, robot_defaults=defaults,
                      should_stop=worker._should_stop, on_event=on_event)
    except AnyuserError as exc:
        journal.transition(job_id, "failed", exc.message)
        worker._emit(job_id, "failed", reason=exc.message, code=exc.code, field=exc.field)
        return
    except Exception as exc:  # a broken plugin must not take the worker down
        log.exception("job %s failed", job_id)
        journal.transition(job_id, "failed", f"{type(exc).__name__}: {exc}")
        worker._emit(job_id, "failed", reason=f"{type(exc).__name__}: {exc}", code="execution_error")
        return
    result = msgspec.to_builtins(result_message(job_id, run))
    if worker.config.record_dir:
        _record(worker, job_id, job, run, camera)
    state = run.result.status
    if state == "cancelled" and worker._stopping.is_set():  # shut down mid-job: not the user's cancel
        journal.transition(job_id, "interrupted", "the worker stopped while the job ran", result=result)
        worker._emit(job_id, "interrupted", reason="the worker stopped while the job ran")
        return
    if state == "cancelled":
        estop = worker._estop.is_set()
        reason = "e-stop" if estop else "cancelled by a client"
        if estop and worker.estop_log:
            worker.estop_log[-1]["pose_halted"] = worker._pose_now()
        journal.transition(job_id, "cancelled", reason, result=result)
        worker._emit(job_id, "cancelled", reason=reason, pose=worker._pose_now(),
                     estop=worker.estop_log[-1] if estop and worker.estop_log else None)
        return
    journal.transition(job_id, state, None, result=result)
    worker._emit(job_id, "finished", state=state, corners=result["corners"],
                 length_category=result["length_category"], n_segments=len(result["segments"]),
                 metrics=result["metrics"],
                 macros=[s["macro"] for s in result["segments"]])


def _record(worker: Worker, job_id: str, job: Any, run: Any, camera: Any) -> None:
    """The job's rerun recording (the photo it was drawn on, when it came with the job)."""
    from pathlib import Path

    from anyuser.recording import write_recording

    try:
        path = Path(worker.config.record_dir) / f"{job_id}.rrd"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_recording(run, path, photo_png=job.image_png, camera=job.camera or camera, name=job_id)
    except Exception:  # a recording must never fail the job
        log.exception("recording of %s failed", job_id)


def _snapshot_camera(worker: Worker) -> Any:
    if not hasattr(worker.robot, "camera_model"):
        raise AnyuserError(f"robot {worker.id!r} has no camera: send the image and its camera model",
                           code="no_camera", field="snapshot")
    return worker.robot.camera_model()


def state_message(worker: Worker) -> StateMsg:
    p = worker.robot.pose()
    s = worker.spec
    with worker._lock:
        queue, current = list(worker._queue), worker._current
    return StateMsg(worker.id, s.name, s.platform, s.work_plane, worker._estop.is_set(), current, queue,
                    worker.config.queue_max, [p.x_m, p.y_m, p.yaw_rad], list(s.cameras[:1]),
                    dict(s.default_params))


def photo_message(worker: Worker, name: str) -> PhotoMsg:
    """A fresh photo from the robot's user camera (its first camera), with the camera model."""
    if name not in worker.spec.cameras[:1] or not hasattr(worker.robot, "photo_png"):
        raise ValidationError(f"robot {worker.id!r} serves no camera {name!r}", code="unknown_camera",
                              field="camera")
    png = worker.robot.photo_png()
    d = worker.robot.camera_model().to_dict()
    d.pop("schema", None)
    return PhotoMsg(uuid.uuid4().hex[:12], msgspec.convert(d, CameraMsg),
                    ImageMsg(base64.b64encode(png).decode(), "image/png"), now_ms())
