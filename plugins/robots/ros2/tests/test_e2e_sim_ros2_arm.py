"""End to end, three processes on loopback: ``anyuser sim-ros2 --robot kuka_iiwa`` serves the SAPIEN
iiwa as a ros2_control arm (joint states, FollowJointTrajectory, its overhead camera); ``anyuser
serve --robot ros2_arm`` drives it with the URDF and workspace the simulator printed; a route drawn on
the ROS camera's photo goes in with ``anyuser submit``. The pad's path (FK of the joint states, as the
job reports it) must keep to the drawing within the table's adherence band, as the direct plugin's
does; an e-stop taken by the worker reaches the arm's e-stop topic and stops the running goal."""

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
IIWA = ["--option", "seed=3", "--option", "clutter=0"]
BAND_M = 0.05  # the table's adherence band (the iiwa's and ros2_arm's adherence_band_m)


def route_in(workspace: list, start: list) -> list[list[float]]:
    """An L on the table from the pad's start: 12 cm toward the table's far side, then 10 cm across,
    both kept inside the printed workspace."""
    ws = shapely.Polygon(workspace[0], workspace[1:])
    x, y = start
    pts = [[x, y], [x + 0.12, y], [x + 0.12, y + 0.10]]
    if not ws.buffer(-0.02).covers(shapely.LineString(pts)):
        pts = [[x, y], [x + 0.12, y], [x + 0.12, y - 0.10]]
    assert ws.buffer(-0.02).covers(shapely.LineString(pts)), (pts, ws.bounds)
    return pts


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim_ros2_arm")
    port = free_port()
    log = (d / "sim.log").open("wb")
    sim = subprocess.Popen([ANYUSER, "sim-ros2", "--robot", "kuka_iiwa", *IIWA,
                            "--listen", f"tcp/127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=log)
    try:
        line = sim.stdout.readline()  # type: ignore[union-attr]
        if not line:
            raise RuntimeError(f"sim-ros2 did not start:\n{(d / 'sim.log').read_text()}")
        said = json.loads(line)
        assert said["action"] == "/joint_trajectory_controller/follow_joint_trajectory"
        opts = ["--option", f"connect=tcp/127.0.0.1:{port}", "--option", f"urdf={said['urdf']}",
                "--option", f"workspace={json.dumps(said['workspace'])}", "--option", "estop=estop",
                "--option", "camera_image=camera/image_raw", "--option", "camera_info=camera/camera_info",
                "--option", "start_timeout_s=60"]
        wp = start_worker("ros2_arm", "rosarm", d, extra=opts)
        yield d, wp, f"tcp/127.0.0.1:{port}", said
        wp.stop()
    finally:
        sim.terminate()
        sim.wait(20)


class Observer:
    """A ROS 2 node of the test's own: what ``ros2 topic echo`` would see of the arm."""

    def __init__(self, endpoint: str):
        self.session = zenoh.open(zenoh_config(mode="peer", connect=[endpoint]))
        self.node = Ros2Node(self.session, "observer")
        self.joints, self.estop = Latest(), Latest()
        self.node.subscribe("/joint_states", "sensor_msgs/msg/JointState", self.joints.put)
        self.node.subscribe("/estop", "std_msgs/msg/Bool", self.estop.put)
        assert self.joints.wait(5.0)

    def q(self) -> np.ndarray:
        return np.asarray(self.joints.get()[0].position, float)

    def close(self) -> None:
        self.node.close()
        self.session.close()


def test_a_route_drawn_on_the_ros_camera_is_wiped_by_the_ros_arm_within_the_band(stack):
    d, wp, _, said = stack
    with Client(wp.endpoint) as c:
        state = c.state("rosarm")
        assert state["robot"] == "ros2_arm" and state["cameras"] == ["camera"]
        photo = c.photo("rosarm", "camera")
        start = state["pose"][:2]
        assert abs(photo.camera.plane_z_m - 0.0) > 0.3  # grounded on the table top, not the floor
    route = route_in(said["workspace"], start)
    sketch = draw_on_camera({"strokes": [{"points": route, "closed": False}], "jitter_px": 0.5, "seed": 1},
                            photo.camera)
    (d / "sketch.json").write_text(json.dumps(sketch.to_dict()))
    out = subprocess.run([ANYUSER, "submit", "--connect", wp.endpoint, "--robot", "rosarm",
                          "--snapshot", "camera", "--sketch", str(d / "sketch.json"), "--wait", "--json",
                          "--wait-timeout", "240"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr + out.stdout
    rec = json.loads(out.stdout)
    result = rec["result"]
    assert rec["state"] == "completed", result
    path = np.asarray(result["trajectory"], float)[:, :2]
    deviation = shapely.distance(shapely.LineString(route), shapely.points(path))
    assert deviation.max() <= BAND_M, deviation.max()
    assert np.linalg.norm(path[-1] - route[-1]) <= BAND_M
    robot = result["metrics"]["robot"]
    assert robot["trajectory_goals"] >= 10 and robot["trajectory_goals_rejected"] == 0
    assert robot["max_tool_speed_cmd_mps"] <= 0.08 + 1e-9 and robot["max_joint_speed_cap_ratio"] <= 1.0
    (d / "figures.json").write_text(json.dumps({"max_dev_m": float(deviation.max()),
                                                "end_m": float(np.linalg.norm(path[-1] - route[-1])),
                                                **robot}))


def test_an_estop_taken_by_the_worker_stops_the_arm_and_reaches_its_topic(stack):
    _, wp, endpoint, said = stack
    obs = Observer(endpoint)
    try:
        with Client(wp.endpoint) as c:
            state = c.state("rosarm")
            photo = c.photo("rosarm", "camera")
            x, y = state["pose"][:2]
            ws = shapely.Polygon(said["workspace"][0], said["workspace"][1:])
            far = [[x, y], [x - 0.25, y]] if ws.covers(shapely.Point(x - 0.25, y)) else [[x, y], [x + 0.2, y]]
            sketch = draw_on_camera({"strokes": [{"points": far, "closed": False}]}, photo.camera)
            c.submit("rosarm", sketch=sketch.to_dict(), snapshot=photo)
            q0 = obs.q()
            deadline = time.monotonic() + 60
            while np.abs(obs.q() - q0).max() < 0.02 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert np.abs(obs.q() - q0).max() >= 0.02, "the arm never moved"
            t0 = time.monotonic()
            c.control("rosarm", "estop")
            assert obs.estop.wait(2.0) and obs.estop.get()[0].data is True
            assert time.monotonic() - t0 < 1.0
            time.sleep(0.3)
            q_stop = obs.q()
            time.sleep(0.5)
            assert np.abs(obs.q() - q_stop).max() < 2e-3  # held where it stopped
            c.control("rosarm", "resume")
    finally:
        obs.close()


def test_a_killed_worker_leaves_an_arm_that_stops_within_one_step(stack):
    """Each step is one goal: with AnyUser gone mid-job, the controller ends the running goal (at most
    d_step_m, 1.5 cm) and the arm holds."""
    from anyuser_robot_ros2.armik import ArmIK

    d, wp, endpoint, said = stack
    obs = Observer(endpoint)
    try:
        with Client(wp.endpoint) as c:
            state = c.state("rosarm")
            photo = c.photo("rosarm", "camera")
            x, y = state["pose"][:2]
            ws = shapely.Polygon(said["workspace"][0], said["workspace"][1:])
            dx = 0.15 if ws.covers(shapely.Point(x + 0.15, y)) else -0.15
            far = [[x, y], [x + dx, y]]
            sketch = draw_on_camera({"strokes": [{"points": far, "closed": False}]}, photo.camera)
            c.submit("rosarm", sketch=sketch.to_dict(), snapshot=photo)
        names = tuple(obs.joints.get()[0].name)
        ik = ArmIK(said["urdf"], "tool_tip", names, np.eye(4))  # the base's offset cancels in a distance
        q0 = obs.q()
        deadline = time.monotonic() + 60
        while np.linalg.norm(ik.tool_xyz(obs.q()) - ik.tool_xyz(q0)) < 0.03 and time.monotonic() < deadline:
            time.sleep(0.01)
        at_kill = ik.tool_xyz(obs.q())
        wp.kill()
        time.sleep(1.5)
        q_end = obs.q()
        after = float(np.linalg.norm(ik.tool_xyz(q_end) - at_kill))
        time.sleep(0.5)
        assert np.abs(obs.q() - q_end).max() < 1e-3  # it holds
        assert after <= 0.015 + 0.003, after  # one step (d_step_m) and the pose's millimetres
        (d / "kill.json").write_text(json.dumps({"moved_after_kill_m": after}))
    finally:
        obs.close()
