"""The ros2 robot against a simulated ROS 2 base on loopback (``SimRos2`` serving the kinematic
robot over rmw_zenoh, in this process): steps closed on odometry under the caps, the scan's
refusal, the watchdog, silent odometry, missing and mistyped topics, the latched e-stop."""

from __future__ import annotations

import json
import math
import threading
import time

import pytest
import zenoh
from anyuser_robot_ros2.base import Latest
from anyuser_robot_ros2.config import Ros2Config
from anyuser_robot_ros2.errors import SensorStale, TopicError
from anyuser_robot_ros2.node import Ros2Node, zenoh_config
from anyuser_robot_ros2.robot import Ros2Robot
from anyuser_robot_ros2.simserve import SimRos2, SimRos2Config

from anyuser.errors import ValidationError
from anyuser.robot import MotionResult
from anyuser.testing.kinematic import KinematicRobot
from anyuser.testing.workers import free_port

WALL_X = 1.5  # a wall across the robot's way, its near face at 1.4 m


class Sim:
    """A simulated base served on a loopback port, restartable per test."""

    def __init__(self, port: int):
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.session = zenoh.open(zenoh_config(mode="peer", listen=[self.endpoint]))
        self.start()

    def start(self, wire: str = "rmw_zenoh", **kw) -> None:
        wall = {"name": "wall", "center_xy": [WALL_X, 0.0], "size_xy": [0.2, 3.0]}
        self.base = KinematicRobot(boxes=[wall], **kw)
        self.sim = SimRos2(SimRos2Config("kinematic", scan_hz=20.0, wire=wire), robot=self.base,
                           session=self.session)
        self.thread = threading.Thread(target=self.sim.run, daemon=True)
        self.thread.start()

    def stop(self) -> None:
        self.sim.stop()
        self.thread.join(5)
        self.sim.close()

    def robot(self, **options) -> Ros2Robot:
        # sensors stale after 2 s here, not the default 0.5 s: the sim runs in this process beside
        # the suite's other worker, and a scan 0.51 s old stopped a test of something else
        # (twice); the test of staleness itself sets its own limit
        return Ros2Robot(Ros2Config.from_options({"connect": self.endpoint, "start_timeout_s": 5,
                                                  "stale_s": 2.0, **options}))


@pytest.fixture
def sim():
    s = Sim(free_port())
    yield s
    s.stop()
    s.session.close()


def test_steps_and_turns_close_on_odometry_under_the_caps(sim):
    r = sim.robot()
    try:
        res = r.move_step(0.2)
        assert not res.refused and abs(sim.base.pose().x_m - 0.2) <= 0.003, (res, sim.base.pose())
        res = r.rotate(math.pi / 2)
        assert not res.refused and abs(sim.base.pose().yaw_rad - math.pi / 2) <= math.radians(0.5)
        assert abs(r.pose().yaw_rad - sim.base.pose().yaw_rad) <= math.radians(0.5)  # odometry is the sim's
        assert r.max_v_cmd <= 0.30 + 1e-9 and r.max_w_cmd <= 1.0 + 1e-9
        assert sim.sim.last_cmd == (0.0, 0.0)  # stopped at the end of each primitive
    finally:
        r.close()


def test_a_step_or_turn_within_the_tolerance_is_done_where_the_base_stands(sim):
    # (the paper's macros ask for the rest of a segment: often a millimetre)
    r = sim.robot()
    try:
        assert r.move_step(0.001) == MotionResult(0.001, 0.001) and sim.base.pose().x_m == 0.0
        assert r.rotate(0.001).done == 0.001 and sim.base.pose().yaw_rad == 0.0
    finally:
        r.close()


def test_the_scan_refuses_a_step_toward_a_wall_it_sees(sim):
    r = sim.robot(front_m=0.25, half_width_m=0.25)
    try:
        for _ in range(20):
            res = r.move_step(0.1)
            if res.refused:
                break
        assert res.refused and res.reason.startswith("obstacle"), res
        front = sim.base.pose().x_m + 0.25
        assert WALL_X - 0.1 - front >= 0.05 - 0.005  # the stop distance kept to the wall's face
        assert r.obstacle_ahead(0.2) and not r.obstacle_ahead(0.01)
    finally:
        r.close()


def test_the_watchdog_zeroes_the_base_when_commands_stop(sim):
    r = sim.robot(watchdog_s=0.2)
    try:
        r.line.send(0.1, 0.0)  # a command, then nothing (a stalled planner)
        t0 = time.monotonic()
        assert sim.sim.cmd.wait(1.0) and sim.sim.cmd.get()[0].linear.x == 0.1
        while sim.sim.cmd.get()[0].linear.x != 0.0 and time.monotonic() - t0 < 2:
            time.sleep(0.005)
        stopped_after = time.monotonic() - t0
        assert 0.15 <= stopped_after <= 0.2 + 0.08, stopped_after
        assert r.line.trips == 1
    finally:
        r.close()


def test_silent_odometry_stops_the_robot_with_a_named_error(sim):
    r = sim.robot(stale_s=0.3)
    try:
        threading.Timer(0.3, sim.sim.stop).start()  # the base's driver dies mid-step
        t0 = time.monotonic()
        with pytest.raises(SensorStale) as e:
            r.move_step(1.0)
        # the driver's death silences odometry and scan alike: whichever is checked first is named
        assert e.value.code == "sensor_stale" and e.value.field in ("/odom", "/scan")
        assert time.monotonic() - t0 <= 0.3 + 0.3 + 0.1
        assert not r.line._moving  # the last command sent was a zero twist
    finally:
        r.close()
        sim.thread.join(5)
        sim.sim.close()
        sim.start()


def test_a_missing_topic_is_named_at_start_not_waited_for(sim):
    t0 = time.monotonic()
    with pytest.raises(TopicError) as e:
        sim.robot(odom="wheel_odom", start_timeout_s=0.5)
    assert e.value.code == "topic_missing" and e.value.field == "options.odom"
    assert "/wheel_odom" in e.value.message and "nav_msgs/msg/Odometry" in e.value.message
    assert time.monotonic() - t0 < 3.0


def test_a_topic_of_another_type_is_named_with_the_type_it_has(sim):
    other = Ros2Node(sim.session, "impostor")
    pub = other.publisher("/pose_odom", "std_msgs/msg/String")
    pub.publish(other.msgs.new("std_msgs/msg/String", data="not odometry"))
    try:
        with pytest.raises(TopicError) as e:
            sim.robot(odom="pose_odom", start_timeout_s=0.5)
        assert e.value.code == "topic_type" and "std_msgs/msg/String" in e.value.message
    finally:
        other.close()


def test_the_estop_is_published_latched_and_holds_the_base(sim):
    r = sim.robot(estop="estop")
    try:
        r.estop(True)
        assert sim.sim.estop.wait(1.0) and sim.sim.estop.get()[0].data is True
        n = sim.sim.estop.count
        time.sleep(0.5)
        assert sim.sim.estop.count > n  # repeated while it holds (a late driver learns it)
        res = r.move_step(0.1)
        assert res.refused and "e-stop" in res.reason and abs(sim.base.pose().x_m) < 1e-6
        r.estop(False)
        time.sleep(0.1)
        assert sim.sim.estop.get()[0].data is False
        assert not r.move_step(0.05).refused
    finally:
        r.close()


def test_the_node_and_its_topics_are_on_the_ros_graph(sim):
    r = sim.robot(node_name="anyuser_base", namespace="robot1", cmd_vel="/cmd_vel", odom="/odom",
                  scan="/scan")
    viewer = Ros2Node(sim.session, "viewer")
    try:
        graph = viewer.graph()
        mine = [t for t in graph if t.zid == r.node.zid]
        nodes = {(t.kind, t.node, t.namespace) for t in mine if t.kind == "NN"}
        assert nodes == {("NN", "anyuser_base", "/robot1")}
        assert {(t.kind, t.topic, t.ros_type) for t in mine if t.kind != "NN"} >= {
            ("MP", "/cmd_vel", "geometry_msgs/msg/Twist"), ("MS", "/odom", "nav_msgs/msg/Odometry"),
            ("MS", "/scan", "sensor_msgs/msg/LaserScan")}
    finally:
        viewer.close()
        r.close()
    deadline = time.monotonic() + 3.0  # closing withdraws it (tokens take a moment to go)
    later = Ros2Node(sim.session, "viewer2")
    try:
        while r.node.zid in {t.zid for t in later.graph()}:
            assert time.monotonic() < deadline, "the node stayed on the graph after close"
            time.sleep(0.05)
    finally:
        later.close()


def test_the_simulated_base_stops_on_its_own_when_cmd_vel_goes_quiet(sim):
    raw = Ros2Node(sim.session, "once")
    pub = raw.publisher("/cmd_vel", "geometry_msgs/msg/Twist")
    try:
        pub.publish(raw.msgs.twist(0.3, 0.0))  # one command, never repeated
        time.sleep(0.6)
        moved = sim.base.pose().x_m
        assert 0.3 * 0.1 <= moved <= 0.3 * (0.2 + 0.05), moved  # driven for the 0.2 s timeout only
    finally:
        raw.close()


def test_latest_reports_age():
    latest = Latest()
    assert latest.get()[0] is None and latest.get()[1] > 1e9
    latest.put("m")
    assert latest.get()[0] == "m" and latest.get()[1] < 0.1


def test_a_long_step_toward_a_wall_stops_short_of_it_at_speed(sim):
    r = sim.robot(front_m=0.25, half_width_m=0.25)
    try:
        res = r.move_step(1.5)  # the wall's face is 1.4 m ahead: full speed, then the wall
        assert res.refused and res.reason.startswith("obstacle"), res
        time.sleep(0.3)
        gap = (WALL_X - 0.1) - (sim.base.pose().x_m + 0.25)
        assert 0.05 - 0.005 <= gap <= 0.20, gap  # braked in time, not stopped far off
    finally:
        r.close()


def test_a_step_backwards_into_what_the_scan_sees_behind_is_refused(sim):
    sim.stop()
    sim.start(start=(WALL_X + 0.45, 0.0, 0.0))  # the wall's back face 0.35 m behind the base
    r = sim.robot(rear_m=0.25, half_width_m=0.25)
    try:
        res = r.move_step(-0.3)  # 0.10 m of room behind, less the 5 cm it keeps
        assert res.refused and "behind" in res.reason and -0.06 <= res.done <= -0.01, res
        assert r.move_step(0.1).done > 0.09  # forward, away from it: free
    finally:
        r.close()


def test_after_close_only_zeros_leave_and_a_stop_is_repeated(sim):
    r = sim.robot()
    zeros = []
    sim.sim.node.subscribe("/cmd_vel", "geometry_msgs/msg/Twist",
                           lambda m: zeros.append(m.linear.x == 0.0 and m.angular.z == 0.0))
    r.line.send(0.1, 0.0)
    r.line.stop()
    time.sleep(0.45)
    assert sum(zeros) >= 3  # the stop, and repeats of it (one sample may be lost)
    r.close()
    r.line.send(0.3, 0.0)  # a primitive still running after close
    time.sleep(0.1)
    assert sim.sim.cmd.get()[0].linear.x == 0.0


def test_a_watchdog_shorter_than_two_control_periods_is_refused():
    with pytest.raises(ValidationError) as e:
        Ros2Config.from_options({"rate_hz": 5, "watchdog_s": 0.2})
    assert e.value.field == "options.watchdog_s"


def test_on_the_bridge_wire_the_same_base_drives_on_plain_keys(sim):
    sim.stop()
    sim.start(wire="bridge")  # a robot behind zenoh-bridge-ros2dds: keys are the topic names
    r = sim.robot(wire="bridge")
    try:
        assert r.node.token_key == "" and r._cmd.key == "cmd_vel"  # no graph, no domain or type in keys
        assert not r.move_step(0.1).refused and abs(sim.base.pose().x_m - 0.1) <= 0.003
        with pytest.raises(TopicError) as e:
            sim.robot(wire="bridge", odom="wheel_odom", start_timeout_s=0.3)
        assert "bridge wire shows no ROS graph" in e.value.message
    finally:
        r.close()


def test_the_sim_ros2_command_serves_what_its_options_say(capsys):
    from anyuser.cli import main

    listen = f"tcp/127.0.0.1:{free_port()}"
    assert main(["sim-ros2", "--robot", "kinematic", "--wire", "bridge", "--rate-hz", "40",
                 "--duration-s", "0.5", "--namespace", "bot1", "--listen", listen]) == 0
    out, err = capsys.readouterr()
    said = json.loads(out.splitlines()[0])
    assert said["node"] == "" and "/bot1/cmd_vel" in said["topics"]  # the bridge wire: no graph token
    assert 15 <= json.loads(err.strip().splitlines()[-1])["ticks"] <= 21  # 40 Hz for 0.5 s
    assert main(["sim-ros2", "--robot", "kinematic", "--namespace", "9bad", "--duration-s", "0.1"]) == 2
