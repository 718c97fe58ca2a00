from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anyuser.errors import CameraError
from anyuser.grounding.camera import CameraModel


@settings(max_examples=100, deadline=None)
@given(st.floats(0.5, 4.5), st.floats(0.5, 3.5))
def test_grounding_round_trips(room_camera_module, x, y):
    cam = room_camera_module
    uv = cam.plane_to_pixel([[x, y]])
    back = cam.pixel_to_plane(uv)
    assert np.allclose(back, [[x, y]], atol=1e-9)


@pytest.fixture(scope="module")
def room_camera_module():
    return CameraModel.look_at((2.5, -1.6, 2.3), (2.5, 2.0, 0.0), width=640, height=480,
                               hfov_deg=80.0)


def test_homography_matches_projection(room_camera):
    P = np.array([[1.0, 1.0, 0.0], [3.0, 2.5, 0.0]])
    uv, depth = room_camera.project(P)
    assert np.all(depth > 0)
    assert np.allclose(room_camera.plane_to_pixel(P[:, :2]), uv)


def test_table_plane(room_camera):
    cam = CameraModel(640, 480, 500, 500, 319.5, 239.5, room_camera.T_world_camera, plane_z_m=0.75)
    uv, _ = cam.project([[2.0, 1.5, 0.75]])
    assert np.allclose(cam.pixel_to_plane(uv), [[2.0, 1.5]], atol=1e-9)


def test_jacobian_matches_finite_differences(room_camera):
    uv = np.array([[320.0, 300.0], [100.0, 400.0]])
    J = room_camera.jacobian_plane_from_pixel(uv)
    h = 1e-3
    J_fd = np.zeros_like(J)
    for i, p in enumerate(uv):
        for c in range(2):
            d = np.zeros(2)
            d[c] = h
            fd = (room_camera.pixel_to_plane([p + d]) - room_camera.pixel_to_plane([p - d]))[0] / (2 * h)
            assert np.allclose(J[i, :, c], fd, rtol=1e-5, atol=1e-9)
            J_fd[i, :, c] = fd
    s = room_camera.local_scale_m_per_px(uv)
    assert s.shape == (2,) and np.all(np.isfinite(s)) and np.all(s > 0)
    # metres per pixel: the side of the floor square one pixel covers, from the
    # finite-difference Jacobian (a few mm per pixel for this camera)
    assert s == pytest.approx(np.sqrt(np.abs(np.linalg.det(J_fd))), rel=1e-5)
    assert np.all((1e-3 < s) & (s < 5e-2))
    # farther pixels (higher in the image) cover more floor
    far, near = room_camera.local_scale_m_per_px([[320, 150], [320, 450]])
    assert far > near


def test_above_horizon_is_a_structured_error():
    cam = CameraModel.look_at((0, 0, 1.5), (5, 0, 1.0), width=640, height=480)
    with pytest.raises(CameraError) as e:
        cam.pixel_to_plane([[320, 400], [320, 0]])
    assert e.value.code == "point_above_horizon"


def test_json_round_trip(room_camera):
    d = json.loads(json.dumps(room_camera.to_dict()))
    cam = CameraModel.from_dict(d)
    assert np.allclose(cam.T_world_camera, room_camera.T_world_camera)
    assert cam.fx == room_camera.fx and cam.name == room_camera.name


def test_invalid_camera_rejected(room_camera):
    d = room_camera.to_dict()
    d["T_world_camera"] = [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    with pytest.raises(CameraError):
        CameraModel.from_dict(d)
    d = room_camera.to_dict()
    del d["fx"]
    with pytest.raises(CameraError) as e:
        CameraModel.from_dict(d)
    assert e.value.field == "fx"


def test_a_camera_sent_again_is_checked_once_and_a_bad_one_is_never_cached(room_camera):
    d = room_camera.to_dict()
    a = CameraModel.from_dict(d)
    assert CameraModel.from_dict(json.loads(json.dumps(d, indent=2))) is a  # job after job
    assert CameraModel.from_dict({**d, "fx": d["fx"] + 1}) is not a
    bad = {**d, "fx": -1.0}
    for _ in range(2):
        with pytest.raises(CameraError) as e:
            CameraModel.from_dict(bad)
        assert e.value.field == "fx"
    with pytest.raises(CameraError) as e:
        CameraModel.from_dict({**d, "cx": float("nan")})
    assert e.value.code == "non_finite"
