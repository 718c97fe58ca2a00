"""Issue 23, finding 7 (in part): a failure other than cancel leaves the robot stopped, and a
plugin's numpy figures do not fail a job when its events are encoded."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anyuser.pipeline import run_job
from anyuser.testing.kinematic import KinematicRobot
from anyuser.wire import Job
from anyuser.wire.messages import EventMsg
from anyuser.wire.validate import encode
from tests.unit.test_executor import PATH, sketch_of


def test_events_with_numpy_figures_encode():
    # a robot plugin that returns numpy floats (a maneuver's reach, a pose) must not crash the job
    # mid-macro when its event goes out (msgspec refuses numpy scalars by itself)
    msg = EventMsg("j1", 3, "under_obstacle", 0, {"reach_m": np.float64(0.1), "ok": np.bool_(True),
                                                  "pose": np.array([1.0, 2.0, 0.5])})
    data = json.loads(encode(msg))["data"]
    assert data == {"reach_m": 0.1, "ok": True, "pose": [1.0, 2.0, 0.5]}


class Breaks(KinematicRobot):
    """A robot plugin whose primitive raises after a few steps (a driver fault)."""

    def __init__(self, *a, after: int = 5, **k):
        super().__init__(*a, **k)
        self.after = after

    def move_step(self, d_m):
        self.after -= 1
        if self.after < 0:
            raise RuntimeError("motor driver fault")
        return super().move_step(d_m)


def test_a_failing_primitive_halts_the_robot_before_the_error_propagates(top_camera):
    robot = Breaks((0.8, 1.0, 0.0))
    with pytest.raises(RuntimeError, match="driver fault"):
        run_job(Job(sketch_of(top_camera, PATH), camera=top_camera, params={"mode": "closed_loop"}), robot)
    assert robot.halts >= 1


def test_an_event_handler_failure_halts_the_robot_too(top_camera):
    robot = KinematicRobot((0.8, 1.0, 0.0))

    def on_event(ev):
        if ev["type"] == "segment_finished" and ev["index"] == 1:
            raise TypeError("cannot encode")

    with pytest.raises(TypeError):
        run_job(Job(sketch_of(top_camera, PATH), camera=top_camera), robot, on_event=on_event)
    assert robot.halts >= 1
