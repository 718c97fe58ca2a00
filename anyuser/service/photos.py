"""The photos a worker served, and the user photos registered to them.

A worker keeps its last :data:`MAX_PHOTOS` photos (PNG, the camera model they were taken
with, and which pixels are the work plane when the robot measures depth), so a job drawn on
one is grounded with the camera of that moment, and a user's own photo can be registered
to it (:mod:`anyuser.registration`). Registrations are cached by (photo digest, snapshot
id): the tablet's preview and the job that follows it pay for one.
"""

from __future__ import annotations

import collections
import hashlib
import threading
import uuid
from typing import Any, NamedTuple

import numpy as np

from anyuser.errors import ValidationError

MAX_PHOTOS = 32  # served photos kept for the snapshot jobs drawn on them (~0.3 MB each + mask)
MAX_REGISTRATIONS = 16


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
        from anyuser.registration import register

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


def registration_message(reg: Any, photo_id: str) -> Any:
    """The ``anyuser.registration/1`` reply for a registration."""
    from anyuser.wire.messages import RegistrationMsg

    g = reg.grounding
    return RegistrationMsg(photo_id, g.width, g.height, "registration", dict(reg.figures),
                           np.round(reg.H_robot_user, 9).tolist(), np.round(g.H_plane_image, 9).tolist(),
                           reg.robot_outline_px)
