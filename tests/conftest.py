from __future__ import annotations

import itertools

import numpy as np
import pytest

from anyuser.grounding.camera import CameraModel


def densify(points, spacing=4.0):
    """A polyline through ``points`` resampled every ``spacing`` units (corners kept)."""
    pts = np.asarray(points, float)
    out = [pts[0]]
    for a, b in itertools.pairwise(pts):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.extend(a + (b - a) * t for t in np.linspace(0, 1, n + 1)[1:])
    return np.asarray(out)


@pytest.fixture
def top_camera() -> CameraModel:
    """A camera 3 m above the floor looking straight down at (2, 2): ~1 px = 6.6 mm."""
    return CameraModel.look_at((2.0, 2.0, 3.0), (2.0, 2.0, 0.0), width=640, height=480,
                               hfov_deg=70.0, name="top")


@pytest.fixture
def room_camera() -> CameraModel:
    """An oblique camera, as a person photographing a room."""
    return CameraModel.look_at((2.5, -1.6, 2.3), (2.5, 2.0, 0.0), width=640, height=480,
                               hfov_deg=80.0, name="room")
