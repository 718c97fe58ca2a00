"""The workspace a job's macros read is asked of the robot once per job, when first needed; and a
stop asked between segments ends the job cancelled even when the next segment would not move."""

from __future__ import annotations

import re

import shapely

from anyuser.execution.proxy import RecordingRobot
from anyuser.pipeline import run_job
from anyuser.robot import WorkPlane
from anyuser.sketch import Sketch
from anyuser.testing.kinematic import KinematicRobot
from anyuser.wire import Job
from tests.conftest import densify

TABLE = shapely.box(5.0, 5.0, 6.0, 6.0)


class TwoPlanes(KinematicRobot):
    """A kinematic base that says where its tool may go on each of two planes."""

    def __init__(self, *a, workspace_floor=None, **kw):
        super().__init__(*a, **kw)
        self.active, self.asked, self.floor_ws = "floor", 0, workspace_floor

    def work_planes(self):
        return [WorkPlane("floor", 0.0, ("top",), self.active == "floor"),
                WorkPlane("table", 0.7, (), self.active == "table")]

    def enter_plane(self, name, *, where=None):
        self.active = name

    def photo(self, camera, *, may_move=False):
        raise NotImplementedError

    def workspace(self):
        self.asked += 1
        return TABLE if self.active == "table" else self.floor_ws


def test_the_workspace_is_asked_once_per_job_when_first_needed():
    robot = TwoPlanes((0.0, 0.0, 0.0), workspace_floor=TABLE)
    proxy = RecordingRobot(robot)
    assert robot.asked == 0  # a job without an area never asks
    assert proxy.workspace is TABLE and proxy.workspace is TABLE
    assert robot.asked == 1


def test_a_stop_between_segments_cancels_a_job_whose_next_segment_would_not_move(top_camera):
    # an area wholly outside where the tool may go: its coverage plans no lane, moves nothing
    area = [(1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0), (1.0, 1.0)]
    sketch = Sketch(top_camera.width, top_camera.height, (top_camera.plane_to_pixel(densify(area, 0.02)),))
    robot = TwoPlanes((1.5, 0.8, 0.0), workspace_floor=TABLE)
    run = run_job(Job(sketch, camera=top_camera), robot, should_stop=lambda: True)
    assert run.result.status == "cancelled"
    run = run_job(Job(sketch, camera=top_camera), robot)  # not stopped: it ends, nothing swept
    assert run.result.status != "cancelled"


def test_an_area_out_of_the_tools_reach_is_refused_and_one_partly_out_says_how_much(top_camera):
    # wholly outside where the tool may go: refused with why (it used to end "completed, covered 0%")
    far = [(1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0), (1.0, 1.0)]
    robot = TwoPlanes((1.5, 0.8, 0.0), workspace_floor=TABLE)
    sketch = Sketch(top_camera.width, top_camera.height, (top_camera.plane_to_pixel(densify(far, 0.02)),))
    seg = run_job(Job(sketch, camera=top_camera), robot).result.segments[0]
    assert seg.status == "refused" and "out of the robot's reach" in seg.detail
    # half of it beyond the workspace's edge: the share covered is of the part within reach, and
    # the outcome says how much of the drawing lies beyond it
    half = [(4.5, 5.2), (5.5, 5.2), (5.5, 5.8), (4.5, 5.8), (4.5, 5.2)]
    robot = TwoPlanes((5.0, 5.5, 0.0), workspace_floor=TABLE)
    sketch = Sketch(top_camera.width, top_camera.height, (top_camera.plane_to_pixel(densify(half, 0.02)),))
    seg = run_job(Job(sketch, camera=top_camera), robot).result.segments[0]
    assert seg.macro == "cover_area" and "of the part within reach" in seg.detail
    beyond = re.search(r"(\d+)% of the area is beyond the robot's reach", seg.detail)
    assert beyond and 20 <= int(beyond.group(1)) <= 50, seg.detail
