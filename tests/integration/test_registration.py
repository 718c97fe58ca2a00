"""Registering a user's photo to a robot photo, on synthetic views of a textured floor.

Each photo is rendered exactly (per-pixel ray → floor → texture), so the true mapping is
known; no simulator needed (OpenCV matching takes a few seconds a case: not a unit test).
"""

from __future__ import annotations

import io

import numpy as np
import pytest

from anyuser.errors import RegistrationError
from anyuser.grounding.camera import CameraModel
from anyuser.grounding.homography import PlaneHomography
from anyuser.grounding.registration import plane_mask, register
from anyuser.pipeline import grounding_report
from anyuser.sim.textures import make

pytest.importorskip("cv2")
FLOOR_M = (6.0, 5.0)


def _render(cam: CameraModel, tex: np.ndarray) -> np.ndarray:
    """What ``cam`` sees of a floor textured with ``tex`` (covering FLOOR_M from the origin)."""
    import cv2

    v, u = np.mgrid[0:cam.height, 0:cam.width].astype(float) + 0.5
    h = np.column_stack([u.ravel(), v.ravel(), np.ones(u.size)]) @ cam.H_plane_image.T
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = h[:, :2] / h[:, 2:3]
    mx = (xy[:, 0] / FLOOR_M[0] * tex.shape[1]).reshape(cam.height, cam.width).astype(np.float32)
    my = (xy[:, 1] / FLOOR_M[1] * tex.shape[0]).reshape(cam.height, cam.width).astype(np.float32)
    above = (h[:, 2] <= 0).reshape(cam.height, cam.width)
    mx[above] = my[above] = -1
    return cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderValue=(200, 200, 200))


@pytest.fixture(scope="module")
def floor():
    return np.ascontiguousarray(make("tiles", 5, FLOOR_M, (0.8, 0.75, 0.7), m_per_px=3e-3).rgb)


@pytest.fixture(scope="module")
def robot_cam():
    return CameraModel.look_at((3.0, 0.2, 1.6), (3.0, 2.6, 0.0), width=640, height=480, hfov_deg=75,
                               name="room")


def _person(eye, target, w=800, h=600, hfov=60.0) -> CameraModel:
    return CameraModel.look_at(eye, target, width=w, height=h, hfov_deg=hfov, name="phone")


def _png(img: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, "PNG")
    return buf.getvalue()


def test_a_photo_from_another_viewpoint_grounds_within_a_centimetre(floor, robot_cam):
    person = _person((4.6, 1.2, 1.5), (2.8, 3.0, 0.0))
    reg = register(_png(_render(person, floor)), _render(robot_cam, floor), robot_cam)
    assert reg.figures["inliers"] >= 20 and reg.figures["rms_px"] <= 2.0
    uv = np.column_stack([np.linspace(100, 700, 25), np.linspace(380, 560, 25)])
    err = np.hypot(*(reg.grounding.pixel_to_plane(uv) - person.pixel_to_plane(uv)).T)
    assert np.median(err) < 0.01 and err.max() < 0.03, err
    assert grounding_report(reg.grounding) == {"method": "registration", "quality": reg.figures}
    assert isinstance(reg.grounding, PlaneHomography) and reg.grounding.source == "registration"
    assert len(reg.robot_outline_px) > 8  # the robot's view, drawn into the person's photo


def test_the_same_photos_give_the_same_mapping(floor, robot_cam):
    person = _person((2.0, 1.0, 1.3), (3.2, 2.8, 0.0), 1024, 768, 55.0)
    a, b = _render(person, floor), _render(robot_cam, floor)
    H1 = register(a, b, robot_cam).grounding.H_plane_image
    H2 = register(a, b, robot_cam).grounding.H_plane_image
    np.testing.assert_allclose(H1, H2)


def test_only_the_plane_pixels_of_the_robot_photo_are_used(floor, robot_cam):
    robot = _render(robot_cam, floor)
    depth = np.where(np.arange(640)[None, :] < 320, 1.0, 0.0) * np.ones((480, 1))  # nothing at plane depth
    mask = plane_mask(robot_cam, depth)
    assert not mask.any()
    person = _person((4.6, 1.2, 1.5), (2.8, 3.0, 0.0))
    with pytest.raises(RegistrationError) as e:
        register(_render(person, floor), robot, robot_cam, robot_mask=mask)
    assert e.value.code == "registration_failed" and e.value.figures["keypoints_robot"] == 0


@pytest.mark.parametrize("what", ["blank", "another floor", "mirrored"])
def test_a_photo_that_does_not_match_is_refused_never_guessed(floor, robot_cam, what):
    person = _person((4.6, 1.2, 1.5), (2.8, 3.0, 0.0))
    if what == "blank":
        photo = np.full((600, 800, 3), 128, np.uint8)
    elif what == "another floor":
        other = np.ascontiguousarray(make("wood", 9, FLOOR_M, (0.6, 0.45, 0.3), m_per_px=3e-3).rgb)
        photo = _render(person, other)
    else:
        photo = _render(person, floor)[:, ::-1].copy()
    with pytest.raises(RegistrationError) as e:
        register(photo, _render(robot_cam, floor), robot_cam)
    err = e.value
    assert err.code == "registration_failed" and err.field == "image"
    assert set(err.figures) >= {"keypoints_user", "keypoints_robot", "matches", "inliers"}
    assert err.to_dict()["details"] == err.figures


def test_plane_mask_marks_the_pixels_at_the_planes_depth(robot_cam):
    v, u = np.mgrid[0:480, 0:640].astype(float)
    h = np.column_stack([u.ravel(), v.ravel(), np.ones(u.size)]) @ robot_cam.H_plane_image.T
    depth = np.where(h[:, 2] > 0, 1.0 / h[:, 2], 0.0).reshape(480, 640)  # the floor's own depth
    depth[300:340, 200:260] *= 0.8  # a box standing on it
    depth[:20] = 0.0  # no return (beyond the sensor's range)
    m = plane_mask(robot_cam, depth)
    assert m[400, 100] and not m[320, 230] and not m[10, 320]  # floor; the box; no return
