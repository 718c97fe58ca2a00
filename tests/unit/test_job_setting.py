"""A job's grounding, work plane and parameters are resolved once per job (a worker resolves
them for its events and hands them to run_job, which then does not resolve them again)."""

from __future__ import annotations

import pytest

from anyuser import pipeline
from anyuser.errors import AnyuserError, ValidationError
from anyuser.pipeline import job_setting, run_job
from anyuser.testing.kinematic import KinematicRobot
from anyuser.wire import Job
from tests.unit.test_executor import PATH, sketch_of


def test_run_job_uses_the_setting_it_is_given_and_resolves_nothing(top_camera, monkeypatch):
    job = Job(sketch_of(top_camera, PATH), camera=top_camera, params={"d_step_m": 0.04})
    robot = KinematicRobot((PATH[0][0], PATH[0][1], 0.0))
    setting = job_setting(job, robot, robot_defaults={"d_safety_m": 0.4}, operator=False)
    assert setting.grounding is top_camera and setting.plane is None
    assert setting.params.d_step_m == 0.04 and setting.params.d_safety_m == 0.4

    def twice(*_a, **_k):
        raise AssertionError("resolved again")

    monkeypatch.setattr(pipeline, "work_plane_for", twice)
    run = run_job(job, robot, setting=setting)
    assert run.params == setting.params and run.result.status == "completed"


def test_a_job_setting_refuses_what_run_job_refused(top_camera):
    robot = KinematicRobot()
    ungrounded = Job(sketch_of(top_camera, PATH))
    with pytest.raises(AnyuserError, match="not_grounded"):
        job_setting(ungrounded, robot)
    loosened = Job(sketch_of(top_camera, PATH), camera=top_camera, params={"perception": False})
    with pytest.raises(ValidationError) as exc:
        job_setting(loosened, robot, operator=False)
    assert exc.value.code == "safety_loosened"
    assert job_setting(loosened, robot).params.perception is False  # the operator may
