"""One journaled job on a worker's robot thread: plan, execute, publish events, journal.

It sees the worker only through :class:`JobHost`, the small interface a worker offers
the job it runs (no private members).

The executor's events become ``anyuser.event/1`` messages: ``started``, ``segment_started``
(macro, confidence), ``obstacle``, ``check_under`` (measured clearance, traversable),
``safety``, ``work_plane`` (the robot moves to the job's plane first: parks at a table, or
leaves it), ``segment_finished`` (outcome), ``progress`` (percent), and one final
``finished`` (result summary), ``cancelled`` or ``failed`` (reason).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any, Protocol

import msgspec

from anyuser.errors import AnyuserError, ValidationError
from anyuser.pipeline import job_setting, result_message, run_job
from anyuser.plugins import Catalog
from anyuser.robot import HasCamera
from anyuser.service.journal import Journal
from anyuser.specs import RobotSpec
from anyuser.wire import Job, parse_job
from anyuser.wire.validate import enc_hook

log = logging.getLogger(__name__)
_PASS = ("approach", "segment_started", "segment_finished", "progress", "obstacle", "safety",
         "under_obstacle", "work_plane", "detour")
MOVED_EVERY_S = 0.2  # the tool's pose goes out at most this often while the robot moves


class JobHost(Protocol):
    """What a worker offers the job running on its robot thread."""

    id: str
    catalog: Catalog
    spec: RobotSpec
    journal: Journal
    robot: Any
    record_dir: str | None
    policy_options: dict[str, Any]

    @property
    def stopping(self) -> bool:
        """The worker is shutting down (a job stopped now is interrupted, not cancelled)."""
        ...

    @property
    def estopped(self) -> bool:
        """An e-stop is in force."""
        ...

    def emit(self, job_id: str, kind: str, **data: Any) -> None:
        """Publish an ``anyuser.event/1`` of the job."""
        ...

    def pose_now(self) -> list[float]:
        """The robot's planar pose [x, y, yaw] (on the robot thread)."""
        ...

    def should_stop(self) -> bool:
        """Between primitives: serve waiting requests, then say whether to stop the job."""
        ...

    def parsed_job(self, job_id: str) -> Any:
        """The job as checked when it was accepted in this boot, or None (parse the journal's)."""
        ...

    def estop_halted(self) -> dict[str, Any] | None:
        """Record where the robot halted after the latest e-stop; that e-stop's record."""
        ...

    def job_photo(self, job_id: str, photo_id: str) -> Any:
        """The robot photo a job was drawn on (:class:`anyuser.service.photos.Snapshot`: PNG,
        camera model, plane mask), as kept with the job when it was accepted; None if none is."""
        ...

    def register_photo(self, image: bytes, photo_id: str | None, camera: str | None = None,
                       snap: Any = None) -> Any:
        """The user's photo registered to a served photo (a
        :class:`anyuser.grounding.registration.Registration`): ``snap``, the one kept with the
        job, else the worker's photo ``photo_id``.

        Raises:
            RegistrationError: The photos do not register.
        """
        ...


def execute(host: JobHost, job_id: str) -> None:
    """Run a queued job to its end state; never raises."""
    journal = host.journal
    payload = journal.payload(job_id)
    if payload is None:
        return
    journal.transition(job_id, "running")
    host.emit(job_id, "started", pose=host.pose_now())
    try:
        job = host.parsed_job(job_id) or parse_job(payload, catalog=host.catalog,
                                                   robot_names=(host.id, host.spec.name))
        photo_id = job.snapshot[1] if job.snapshot is not None else None
        # the photo kept with the job at accept: grounded as it was taken, whatever came since
        kept = host.job_photo(job_id, photo_id) if photo_id else None
        photo = kept if not job.registers else None
        if job.registers:  # the user's own photo, grounded through the robot's
            assert job.image_png is not None
            named = job.snapshot[0] if job.snapshot else None
            grounding = host.register_photo(job.image_png, photo_id, named, kept).grounding
        else:
            if photo_id and photo is None and job.grounding is None:
                # not kept (a job journaled before photos were kept with jobs, its photo gone since):
                # another camera's, or this one's moved since, would ground the sketch somewhere
                # else. Never fall back.
                raise ValidationError(
                    f"the robot photo {photo_id} this sketch was drawn on is no longer kept (the robot "
                    "restarted, or took newer photos): take a new photo and draw on it again",
                    code="photo_expired", field="snapshot.id")
            grounding = None if job.grounding is not None else \
                (photo[1] if photo else _snapshot_camera(host, job))
        # the robot's defaults, then those of the plane the sketch is on (a table's): once per job
        setting = job_setting(job, host.robot, grounding=grounding,
                              robot_defaults=host.spec.execution_defaults, operator=False)
        h_clear = setting.params.h_clearance_m
        last_moved = [0.0]

        def on_event(ev: dict[str, Any]) -> None:
            kind = ev.get("type")
            data = {k: v for k, v in ev.items() if k != "type"}
            if kind == "moved":  # where the tool is, for a page drawing it: a few times a second
                if (now := time.monotonic()) - last_moved[0] >= MOVED_EVERY_S:
                    last_moved[0] = now
                    host.emit(job_id, "moved", pose=[round(float(v), 4) for v in ev["pose"]])
            elif kind == "clearance":  # a measured clearance is the protocol's check_under event
                c = ev.get("clearance_m")
                host.emit(job_id, "check_under", clearance_m=c,
                             traversable=None if c is None else bool(c >= h_clear), pose=ev.get("pose"))
            elif kind in _PASS:
                host.emit(job_id, kind, **data)

        run = run_job(job, host.robot, catalog=host.catalog, setting=setting,
                      should_stop=host.should_stop, on_event=on_event,
                      image_png=photo[0] if photo else None,  # a snapshot job's photo, for the policy
                      policy_options=host.policy_options, operator=False)
    except AnyuserError as exc:
        _halt(host)
        journal.transition(job_id, "failed", exc.message)
        extra = {"details": d} if (d := exc.to_dict().get("details")) else {}
        host.emit(job_id, "failed", reason=exc.message, code=exc.code, field=exc.field, **extra)
        return
    except Exception as exc:  # a broken plugin must not take the worker down
        log.exception("job %s failed", job_id)
        _halt(host)
        journal.transition(job_id, "failed", f"{type(exc).__name__}: {exc}")
        host.emit(job_id, "failed", reason=f"{type(exc).__name__}: {exc}", code="execution_error")
        return
    result = msgspec.to_builtins(result_message(job_id, run), enc_hook=enc_hook)
    if host.record_dir:
        _record(host.record_dir, job_id, job, run, grounding, photo[0] if photo else job.image_png)
    state = run.result.status
    if state == "cancelled" and host.stopping:  # shut down mid-job: not the user's cancel
        _finish(journal, job_id, "interrupted", "the worker stopped while the job ran", result)
        host.emit(job_id, "interrupted", reason="the worker stopped while the job ran")
        return
    if state == "cancelled":
        estop = host.estop_halted() if host.estopped else None
        reason = "e-stop" if host.estopped else "cancelled by a client"
        _finish(journal, job_id, "cancelled", reason, result)
        host.emit(job_id, "cancelled", reason=reason, pose=host.pose_now(), estop=estop)
        return
    note = _finish(journal, job_id, state, None, result)
    host.emit(job_id, "finished", state=state, corners=result["corners"],
                 length_category=result["length_category"], n_segments=len(result["segments"]),
                 metrics=result["metrics"],
                 macros=[s["macro"] for s in result["segments"]], **({"journal": note} if note else {}))


def _halt(host: JobHost) -> None:
    """A failed job leaves the robot stopped, whatever failed (a macro, a plugin's figures that do
    not encode, the plane change); a halt that fails too is logged, never raised."""
    try:
        host.robot.halt()
    except Exception:
        log.exception("halting the robot after a failed job failed")


def _finish(journal: Journal, job_id: str, state: str, detail: str | None, result: dict[str, Any]
            ) -> str | None:
    """The end state journaled (with the result if the disk takes it); the final event goes out
    whatever the journal did: the motion happened."""
    try:
        return journal.finish(job_id, state, detail, result)
    except AnyuserError as exc:
        log.error("%s", exc)
        return exc.message


def _record(record_dir: str, job_id: str, job: Any, run: Any, grounding: Any, png: bytes | None) -> None:
    """The job's rerun recording, with the photo it was drawn on (sent, or the snapshot)."""
    from anyuser.viz.recording import write_recording

    try:
        path = Path(record_dir) / f"{job_id}.rrd"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_recording(run, path, photo_png=png, grounding=job.grounding or grounding, name=job_id)
    except Exception:  # a recording must never fail the job
        log.exception("recording of %s failed", job_id)


def _snapshot_camera(host: JobHost, job: Job) -> Any:
    """The robot's camera as it is now, for a snapshot job that names no photo: only its default
    camera (the one ``camera_model`` is); another one's sketch needs the photo it was drawn on."""
    if not isinstance(host.robot, HasCamera):
        raise AnyuserError(f"robot {host.id!r} has no camera to ground the sketch with: send the photo's "
                           "camera model (camera) or four or more of its points with their plane "
                           "coordinates (plane_points)", code="no_camera", field="snapshot")
    name = job.snapshot[0] if job.snapshot is not None else None
    default = host.spec.cameras[0] if host.spec.cameras else None
    if name is not None and default is not None and name != default:
        raise ValidationError(f"a sketch on the {name!r} camera's view needs the id of the photo it was "
                              f"drawn on (snapshot.id): without one only {default!r} is grounded as it "
                              "is now",
                              code="snapshot_id_required", field="snapshot.id")
    return host.robot.camera_model()
