"""End to end, three processes on loopback: ``anyuser sim-ros2`` serves the SAPIEN AIDAL as a ROS 2
robot over rmw_zenoh; ``anyuser serve --robot ros2`` drives it as a ROS 2 base; a job drawn on the
ROS camera's photo goes in with ``anyuser submit``; the base senses with the scan and the AIDAL's
front depth camera, both published by the simulator. The base's path in SAPIEN (its odometry, as the
job reports it) must keep to the drawing within the adherence band, as the direct plugin's does."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import shapely
import zenoh
from anyuser_robot_ros2.base import Latest
from anyuser_robot_ros2.node import Ros2Node, zenoh_config

from anyuser.demo import draw_on_camera
from anyuser.service.client import Client
from anyuser.testing.workers import free_port, start_worker

pytestmark = [pytest.mark.e2e, pytest.mark.sim]
ANYUSER = str(Path(sys.executable).with_name("anyuser"))
ROUTE = [[1.2, 2.0], [1.9, 2.0], [1.9, 2.5]]  # an L in front of the robot, in the living room of seed 4
AIDAL = ["--option", "seed=4", "--option", "start=[1.2, 2.0, 0.0]", "--depth-camera", "front"]
BASE = ["--option", "estop=estop", "--option", "camera_image=camera/image_raw",
        "--option", "camera_info=camera/camera_info", "--option", "front_m=0.8",
        "--option", "half_width_m=0.45", "--option", "start_timeout_s=60",
        "--option", "depth_image=front/depth/image_raw", "--option", "depth_info=front/depth/camera_info",
        "--option", "depth_frame=front_depth_optical", "--option", "height_m=1.72",
        # three processes on the suite's loaded cores: a scan 0.52 s old (the default limit 0.5 s)
        # stopped this job once; staleness has its own test (test_ros2_base)
        "--option", "stale_s=2.0"]


def start_sim(workdir: Path, port: int, extra: list[str]) -> subprocess.Popen:
    """``anyuser sim-ros2`` on ``port``, once it says what it serves."""
    log = (workdir / "sim.log").open("wb")
    proc = subprocess.Popen([ANYUSER, "sim-ros2", "--robot", "realman_aidal", "--scene", "living_room",
                             *extra, "--listen", f"tcp/127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=log)
    if not proc.stdout.readline():  # type: ignore[union-attr]
        raise RuntimeError(f"sim-ros2 did not start:\n{(workdir / 'sim.log').read_text()}")
    return proc


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim_ros2")
    port = free_port()
    sim = start_sim(d, port, AIDAL)
    try:
        wp = start_worker("ros2", "rosbase", d, extra=["--option", f"connect=tcp/127.0.0.1:{port}", *BASE])
        yield d, wp, f"tcp/127.0.0.1:{port}"
        wp.stop()
    finally:
        sim.terminate()
        sim.wait(20)


class Observer:
    """A ROS 2 node of the test's own on the sim's endpoint: what ``ros2 topic echo`` would see."""

    def __init__(self, endpoint: str):
        self.session = zenoh.open(zenoh_config(mode="peer", connect=[endpoint]))
        self.node = Ros2Node(self.session, "observer")
        self.odom, self.estop = Latest(), Latest()
        self.node.subscribe("/odom", "nav_msgs/msg/Odometry", self.odom.put)
        self.node.subscribe("/estop", "std_msgs/msg/Bool", self.estop.put)
        assert self.odom.wait(5.0)

    def xy(self) -> np.ndarray:
        p = self.odom.get()[0].pose.pose.position
        return np.array([p.x, p.y])

    def speed(self) -> float:
        return abs(float(self.odom.get()[0].twist.twist.linear.x))

    def close(self) -> None:
        self.node.close()
        self.session.close()


def test_a_job_drawn_on_the_ros_camera_is_driven_by_the_ros_base_within_the_band(stack):
    d, wp, _ = stack
    with Client(wp.endpoint) as c:
        state = c.state("rosbase")
        assert state["robot"] == "ros2" and state["cameras"] == ["camera"]
        photo = c.photo("rosbase", "camera")
        assert photo.camera.width == 640 and abs(photo.camera.plane_z_m) < 1e-9
    sketch = draw_on_camera({"strokes": [{"points": ROUTE, "closed": False}], "jitter_px": 0.5, "seed": 1},
                            photo.camera)
    (d / "sketch.json").write_text(json.dumps(sketch.to_dict()))
    out = subprocess.run([ANYUSER, "submit", "--connect", wp.endpoint, "--robot", "rosbase",
                          "--snapshot", "camera", "--sketch", str(d / "sketch.json"), "--wait", "--json",
                          "--wait-timeout", "240"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr + out.stdout
    rec = json.loads(out.stdout)
    result = rec["result"]
    assert rec["state"] == "completed", result
    path = np.asarray(result["trajectory"], float)[:, :2]
    deviation = shapely.distance(shapely.LineString(ROUTE), shapely.points(path))
    assert deviation.max() <= 0.25, deviation.max()  # the paper's adherence band (ExecutionParams)
    assert np.linalg.norm(path[-1] - ROUTE[-1]) <= 0.25
    assert result["metrics"]["robot"]["max_v_cmd_mps"] <= 0.30 + 1e-9
    assert result["metrics"]["robot"]["watchdog_trips"] == 0


def test_an_estop_taken_by_the_worker_reaches_the_robot_s_estop_topic(stack):
    _, wp, endpoint = stack
    obs = Observer(endpoint)
    try:
        with Client(wp.endpoint) as c:
            t0 = time.monotonic()
            c.control("rosbase", "estop")
            assert obs.estop.wait(2.0) and obs.estop.get()[0].data is True
            assert time.monotonic() - t0 < 1.0
            c.control("rosbase", "resume")
        deadline = time.monotonic() + 3
        while obs.estop.get()[0].data and time.monotonic() < deadline:
            time.sleep(0.02)
        assert obs.estop.get()[0].data is False
    finally:
        obs.close()


def test_a_killed_worker_leaves_a_base_that_stops_within_its_command_timeout(stack):
    d, wp, endpoint = stack
    obs = Observer(endpoint)
    try:
        with Client(wp.endpoint) as c:
            photo = c.photo("rosbase", "camera")
            x, y = obs.xy()
            far = [[x, y], [x, y + 1.2]]  # on from the L's end, along the way it faces
            sketch = draw_on_camera({"strokes": [{"points": far, "closed": False}]}, photo.camera)
            c.submit("rosbase", sketch=sketch.to_dict(), snapshot=photo)
        deadline = time.monotonic() + 60
        while obs.speed() < 0.15 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert obs.speed() >= 0.15, "the base never drove"
        at_kill = obs.xy()
        wp.kill()
        time.sleep(1.0)
        coasted = float(np.linalg.norm(obs.xy() - at_kill))
        assert obs.speed() < 1e-3
        # v_max for the 0.2 s cmd_vel timeout, and up to 0.1 s of the simulator's tick and odometry lag
        assert coasted <= 0.30 * (0.2 + 0.1), coasted
        (d / "coast.json").write_text(json.dumps({"coasted_m": coasted}))
    finally:
        obs.close()
