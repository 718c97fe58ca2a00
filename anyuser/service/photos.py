"""The photos a worker served, and the user photos registered to them.

A worker keeps its last :data:`MAX_PHOTOS` photos (PNG, the camera model they were taken
with, and which pixels are the work plane when the robot measures depth), so a job drawn on
one is grounded with the camera of that moment, and a user's own photo can be registered
to it (:mod:`anyuser.grounding.registration`). Registrations are cached by (photo digest, snapshot
id): the tablet's preview and the job that follows it pay for one.
"""

from __future__ import annotations

import base64
import collections
import hashlib
import logging
import threading
import uuid
from typing import Any, NamedTuple

import numpy as np

from anyuser.errors import ValidationError
from anyuser.robot import HasCamera, HasPhotoDepth, HasWorkPlanes

log = logging.getLogger(__name__)

MAX_PHOTOS = 32  # served photos kept for the snapshot jobs drawn on them (~0.3 MB each + mask)
MAX_REGISTRATIONS = 16
# a register request: the user's photo (≤ 10 MiB, as base64) and a snapshot reference
MAX_REGISTER_BYTES = 4 * 10 * 1024 * 1024 // 3 + 64 * 1024
REGISTERS_AT_ONCE = 2  # registrations matched at once (a second or two of CPU each): their own limit


class Snapshot(NamedTuple):
    """A photo the worker served: PNG, camera model, plane pixels (H×W bool, or None)."""

    png: bytes
    camera: Any
    plane_mask: np.ndarray | None = None


class PhotoStore:
    """Thread-safe, bounded store of served photos and of registrations to them."""

    def __init__(self, robot_id: str, max_photos: int = MAX_PHOTOS):
        self.robot_id = robot_id
        self.max_photos = max_photos
        self._lock = threading.Lock()
        self._photos: collections.OrderedDict[str, Snapshot] = collections.OrderedDict()
        self._regs: collections.OrderedDict[tuple[str, str], Any] = collections.OrderedDict()

    def add(self, png: bytes, camera: Any, plane_mask: np.ndarray | None = None) -> str:
        """Keep a served photo; returns its snapshot id."""
        photo_id = uuid.uuid4().hex[:12]
        with self._lock:
            self._photos[photo_id] = Snapshot(png, camera, plane_mask)
            while len(self._photos) > self.max_photos:
                self._photos.popitem(last=False)
        return photo_id

    def get(self, photo_id: str) -> Snapshot | None:
        with self._lock:
            return self._photos.get(photo_id)

    def require(self, photo_id: str | None, camera_name: str) -> Snapshot:
        """The kept photo, or ``unknown_snapshot``."""
        snap = self.get(photo_id) if photo_id else None
        if snap is None:
            raise ValidationError(f"robot {self.robot_id!r} has no photo {photo_id!r} (it keeps its last "
                                  f"{self.max_photos}): fetch a fresh one from camera/{camera_name}",
                                  code="unknown_snapshot", field="snapshot.id")
        return snap

    def register(self, image: bytes, photo_id: str, snap: Snapshot) -> Any:
        """The user photo registered to a kept photo (cached).

        Raises:
            RegistrationError: ``registration_failed`` with the figures.
        """
        from anyuser.grounding.registration import register

        key = (hashlib.sha256(image).hexdigest(), photo_id)
        with self._lock:
            hit = self._regs.get(key)
        if hit is not None:
            return hit
        reg = register(image, snap.png, snap.camera, robot_mask=snap.plane_mask)
        with self._lock:
            self._regs[key] = reg
            while len(self._regs) > MAX_REGISTRATIONS:
                self._regs.popitem(last=False)
        return reg


    # -- what the worker serves with them ------------------------------------------------
    def take(self, robot: Any, name: str | None = None, *, may_move: bool = False) -> tuple[str, Snapshot]:
        """On the robot thread: a fresh photo, kept with its camera (and plane pixels, when the
        robot measures depth), so a job on it is grounded as the photo was taken. ``name``: the
        camera, for a robot with several (:class:`~anyuser.robot.HasWorkPlanes`)."""
        from anyuser.grounding.registration import plane_mask

        if name is not None and isinstance(robot, HasWorkPlanes):
            png, camera, depth = robot.photo(name, may_move=may_move)
        else:
            png = robot.photo_png()
            camera = robot.camera_model()
            depth = robot.photo_depth_m() if isinstance(robot, HasPhotoDepth) else None
        mask = None if depth is None else plane_mask(camera, depth)
        return self.add(png, camera, mask), Snapshot(png, camera, mask)

    def photo_message(self, robot: Any, served: tuple[str, ...], name: str, *, may_move: bool = False) -> Any:
        """The ``anyuser.photo/1`` reply of ``camera/<name>`` (a fresh photo, kept)."""
        import msgspec

        from anyuser.service.journal import now_ms
        from anyuser.wire.messages import CameraMsg, ImageMsg, PhotoMsg

        if name not in served or not isinstance(robot, HasCamera | HasWorkPlanes):
            raise ValidationError(f"robot {self.robot_id!r} serves no camera {name!r}", code="unknown_camera",
                                  field="camera")
        photo_id, snap = self.take(robot, name, may_move=may_move)
        d = snap.camera.to_dict()
        d.pop("schema", None)
        return PhotoMsg(photo_id, msgspec.convert(d, CameraMsg),
                        ImageMsg(base64.b64encode(snap.png).decode(), "image/png"), now_ms())

    def register_for_job(self, robot: Any, image: bytes, photo_id: str | None,
                         camera: str | None = None, snap: Snapshot | None = None) -> Any:
        """On the robot thread (a job): the user's photo registered to the snapshot it names
        (``snap``: that snapshot as kept with the job; else the one this store keeps).

        A job that names none, or one whose snapshot is gone (journaled before snapshots were
        kept with jobs), is registered to a fresh photo from the same camera (``camera``, the
        job's), logged: the robot's view as it is now (matched by what both show, so a view that
        moved does not match).
        """
        if snap is None:
            snap = self.get(photo_id) if photo_id else None
        if snap is None:
            if not isinstance(robot, HasCamera):
                raise ValidationError(f"robot {self.robot_id!r} has no camera to register the photo to",
                                      code="no_camera", field="snapshot")
            log.warning("photo %s no longer kept: registering to a fresh photo from %s", photo_id,
                        camera or "its camera")
            photo_id, snap = self.take(robot, camera, may_move=True)
        assert photo_id is not None
        return self.register(image, photo_id, snap)

    def answer_register(self, query: Any, pending: threading.BoundedSemaphore) -> None:
        """``register``: a preview of a user photo's registration, on a helper thread (it
        needs no robot, only the kept photo; matching takes a second or two)."""
        from anyuser.service import transport as tp
        from anyuser.wire import error_message, parse_register
        from anyuser.wire.messages import ErrorMsg

        key = tp.register_key(self.robot_id)
        size = len(query.payload) if query.payload is not None else 0
        if size > MAX_REGISTER_BYTES:  # from its length alone, before it is copied or decoded
            with query:
                tp.reply_json(query, key, ErrorMsg("payload_too_large", f"the registration is {size} bytes; "
                                                   f"the limit is {MAX_REGISTER_BYTES}", "$"))
            return
        if not pending.acquire(blocking=False):
            with query:
                tp.reply_json(query, key, ErrorMsg("busy", "too many registrations waiting", None))
            return
        payload = bytes(query.payload.to_bytes()) if query.payload is not None else b""

        def answer() -> None:
            try:
                with query:
                    try:
                        image, (cam, photo_id) = parse_register(payload)
                        snap = self.require(photo_id, cam)
                        reply: Any = registration_message(self.register(image, str(photo_id), snap),
                                                          str(photo_id))
                    except ValidationError as exc:
                        reply = error_message(exc)
                    except Exception as exc:
                        log.exception("registration failed")
                        reply = ErrorMsg("worker_error", f"{type(exc).__name__}: {exc}", None)
                    tp.reply_json(query, key, reply)
            except Exception as exc:  # the session closed meanwhile
                log.debug("late reply dropped: %s", exc)
            finally:
                pending.release()

        threading.Thread(target=answer, daemon=True, name="register").start()


def registration_message(reg: Any, photo_id: str) -> Any:
    """The ``anyuser.registration/1`` reply for a registration."""
    from anyuser.wire.messages import RegistrationMsg

    g = reg.grounding
    return RegistrationMsg(photo_id, g.width, g.height, "registration", dict(reg.figures),
                           np.round(reg.H_robot_user, 9).tolist(), np.round(g.H_plane_image, 9).tolist(),
                           reg.robot_outline_px)
