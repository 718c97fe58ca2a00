"""Grounding: where a pixel of the user's photo lies on the robot's work plane.

* :mod:`anyuser.grounding.base`: :class:`Grounding`, the protocol both below meet;
* :mod:`anyuser.grounding.camera`: :class:`CameraModel` (a pinhole camera over a plane);
* :mod:`anyuser.grounding.homography`: :class:`PlaneHomography` (a photo matched to the robot's
  view by point pairs or a registration);
* :mod:`anyuser.grounding.registration`: matching a user's photo to the robot's camera
  (OpenCV, imported when used).
"""

from __future__ import annotations

from anyuser.grounding.base import Grounding
from anyuser.grounding.camera import CameraModel
from anyuser.grounding.homography import PlaneHomography, fit_homography

__all__ = ["CameraModel", "Grounding", "PlaneHomography", "fit_homography"]
