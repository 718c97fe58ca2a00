"""Grounding a photo without a camera model: four (or more) points of the photo with their
plane coordinates give the plane homography; the sketch segments metrically and executes
through it; degenerate points are a structured error; without any grounding a job is
refused with a message that names the ways to ground it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anyuser.errors import AnyuserError, CameraError
from anyuser.grounding.camera import CameraModel
from anyuser.grounding.homography import PlaneHomography, fit_homography
from anyuser.pipeline import plan, run_job
from anyuser.sketch import Sketch, segment_sketch
from anyuser.testing.kinematic import KinematicRobot
from anyuser.wire import JobError, parse_job, parse_plane_points
from tests.conftest import densify

CAM = CameraModel.look_at((2.6, -1.6, 1.5), (2.6, 2.0, 0.0), width=640, height=480, hfov_deg=70)
RUG = np.array([[2.0, 1.0], [3.5, 1.0], [3.5, 2.5], [2.0, 2.5]])  # four corners of a known rug


def pairs(noise_px=0.0, seed=0):
    px = CAM.plane_to_pixel(RUG) + np.random.default_rng(seed).normal(0, noise_px, (4, 2))
    return [{"px": p.tolist(), "plane": q.tolist()} for p, q in zip(px, RUG, strict=True)]


def test_four_exact_points_give_the_cameras_own_mapping():
    h = parse_plane_points(json.dumps(pairs()), 640, 480)
    test = np.random.default_rng(1).uniform([0.5, 0.3], [4.5, 4.0], (200, 2))
    assert np.abs(h.pixel_to_plane(CAM.plane_to_pixel(test)) - test).max() < 1e-9
    uv = CAM.plane_to_pixel(test[:5])
    assert np.allclose(h.local_scale_m_per_px(uv), CAM.local_scale_m_per_px(uv))
    assert h.rms_px < 1e-9


def test_one_pixel_of_noise_keeps_floor_points_within_centimetres():
    errs = []
    for seed in range(20):
        h = parse_plane_points(json.dumps(pairs(1.0, seed)), 640, 480)
        test = np.random.default_rng(seed).uniform([1.5, 0.5], [4.0, 3.0], (100, 2))
        errs.append(np.hypot(*(h.pixel_to_plane(CAM.plane_to_pixel(test)) - test).T))
    e = np.concatenate(errs)
    assert np.median(e) < 0.03 and np.percentile(e, 95) < 0.10


@pytest.mark.parametrize("points, why", [
    (RUG[:3], "pairs"),
    (np.array([[2.0, 1.0], [2.5, 1.0], [3.0, 1.0], [3.0, 2.0]]), "line"),
    (np.array([[2.0, 1.0]] * 4), "coincide"),
])
def test_degenerate_points_are_refused(points, why):
    px = CAM.plane_to_pixel(points)
    with pytest.raises(CameraError, match=why) as e:
        fit_homography(px, points)
    assert e.value.code == "degenerate_plane_points"


def test_a_job_with_plane_points_executes_metrically():
    path = CAM.plane_to_pixel(densify([(1.0, 1.0), (2.0, 1.0), (2.0, 2.0)], 0.02))
    sk = Sketch(640, 480, (path,))
    job = {"schema": "anyuser.job/1", "sketch": sk.to_dict(), "plane_points": pairs()}
    j = parse_job(json.dumps(job))
    assert isinstance(j.plane, PlaneHomography) and j.camera is None
    run = run_job(j, KinematicRobot((1.0, 1.0, 0.0)))
    assert run.plan.grounding["method"] == "plane_points"
    assert run.plan.segmentation.metric and run.result.status == "completed"
    assert np.hypot(*(run.result.trajectory[-1, :2] - (2.0, 2.0))) < 0.1
    bad = {**job, "plane_points": [*pairs()[:2], {"px": [700, 10], "plane": [0, 0]}, *pairs()[3:]]}
    with pytest.raises(JobError) as e:
        parse_job(json.dumps(bad))
    assert (e.value.code, e.value.field) == ("point_outside_image", "plane_points[2].px")


def test_without_grounding_a_plan_is_pixel_proxy_and_execution_is_refused():
    path = CAM.plane_to_pixel(densify([(1.0, 1.0), (2.0, 1.0)], 0.02))
    sk = Sketch(640, 480, (path,))
    p = plan(sk)
    assert p.grounding == {"method": "pixel_proxy", "quality": None} and not p.segmentation.metric
    job = parse_job(json.dumps({"schema": "anyuser.job/1", "sketch": sk.to_dict()}))
    with pytest.raises(AnyuserError) as e:
        run_job(job, KinematicRobot((1.0, 1.0, 0.0)))
    assert e.value.code == "not_grounded"
    for way in ("snapshot", "camera", "plane_points"):
        assert way in e.value.message
    assert segment_sketch(sk, grounding=parse_plane_points(json.dumps(pairs()), 640, 480)).metric
