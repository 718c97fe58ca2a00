"""The ros2_arm robot against the SAPIEN iiwa served as a ros2_control arm on loopback (``SimRos2``
in this process): steps solved by IK and sent as FollowJointTrajectory goals, measured by the joint
states; the workspace clamp; the sim controller's refusals (too fast, other joints, e-stop); a halt
cancels the goal; silent joint states stop it; the start errors name what is missing."""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest
import shapely
import zenoh
from anyuser_robot_ros2 import actions, keys
from anyuser_robot_ros2.arm import Ros2ArmRobot
from anyuser_robot_ros2.armconfig import ArmConfig, workspace_rings
from anyuser_robot_ros2.errors import SensorStale, TopicError
from anyuser_robot_ros2.messages import MsgType, zero
from anyuser_robot_ros2.node import Ros2Node, zenoh_config
from anyuser_robot_ros2.simserve import SimRos2, SimRos2Config

from anyuser import get_robots
from anyuser.errors import ValidationError
from anyuser.testing.workers import free_port

pytestmark = pytest.mark.sim
FJT = "control_msgs/action/FollowJointTrajectory"


class Cell:
    """The iiwa (SAPIEN) served as a ROS 2 arm on a loopback port, restartable."""

    def __init__(self) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.session = zenoh.open(zenoh_config(mode="peer", listen=[self.endpoint]))
        self.iiwa = get_robots().get("kuka_iiwa").spec.create(seed=1, clutter=0)
        self.workspace = workspace_rings(self.iiwa.workspace())
        self.start()

    def start(self) -> None:
        self.sim = SimRos2(SimRos2Config("kuka_iiwa", camera_hz=0), robot=self.iiwa, session=self.session)
        self.thread = threading.Thread(target=self.sim.run, daemon=True)
        self.thread.start()

    def stop(self) -> None:
        self.sim.stop()
        self.thread.join(5)
        self.sim.close()

    def options(self, **kw) -> dict:
        return {"connect": self.endpoint, "urdf": self.iiwa.urdf_path,
                "workspace": json.dumps(self.workspace), "start_timeout_s": 5, **kw}

    def arm(self, **kw) -> Ros2ArmRobot:
        return Ros2ArmRobot(ArmConfig.from_options(self.options(**kw)))


@pytest.fixture(scope="module")
def cell():
    c = Cell()
    yield c
    c.stop()
    c.session.close()


@pytest.fixture
def arm(cell):
    a = cell.arm(estop="/estop")
    yield a
    a.estop(False)
    a.close()


def test_a_step_is_a_trajectory_goal_measured_by_the_joint_states(cell, arm):
    p0 = arm.pose()
    assert np.hypot(p0.x_m - cell.iiwa.tip_xyz()[0], p0.y_m - cell.iiwa.tip_xyz()[1]) < 0.002
    r = arm.move_step(0.04)
    assert not r.refused and abs(r.done - 0.04) < 0.002, r
    arm.rotate(math.pi / 2)
    r = arm.move_step(0.03)
    assert abs(r.done - 0.03) < 0.002, r
    p = arm.pose()
    tip = cell.iiwa.tip_xyz()
    # FK of the joint states is where SAPIEN has the pad
    assert np.hypot(p.x_m - tip[0], p.y_m - tip[1]) < 0.002
    assert abs(p.x_m - (p0.x_m + 0.04)) < 0.003 and abs(p.y_m - (p0.y_m + 0.03)) < 0.003
    m = arm.job_metrics()
    assert m["trajectory_goals"] == 2 and m["max_tool_speed_cmd_mps"] <= arm.config.tool_speed_mps + 1e-9
    assert m["max_joint_speed_cap_ratio"] <= 1.0 + 1e-9
    assert cell.sim.arm.max_joint_speed_ratio <= 1.0  # what the simulated joints did, against the URDF caps
    assert abs(cell.iiwa.tip_xyz()[2] - arm.table_z_m) < 0.005  # the pad stayed on the table


def test_a_step_out_of_the_workspace_stops_at_its_edge(cell, arm):
    arm.rotate(-arm.yaw_rad + math.pi / 2)
    r = arm.move_step(3.0)
    assert r.clamped and "workspace" in r.reason and 0.0 < r.done < 3.0, r
    ws = shapely.Polygon(cell.workspace[0], cell.workspace[1:])
    p = arm.pose()
    assert ws.buffer(0.002).contains(shapely.Point(p.x_m, p.y_m))
    assert ws.exterior.distance(shapely.Point(p.x_m, p.y_m)) < 0.006
    r = arm.move_step(0.05)  # at the edge, facing out: nothing left to do
    assert r.refused and r.done == 0.0
    arm.rotate(math.pi)
    assert abs(arm.move_step(0.05).done - 0.05) < 0.002  # back in


def test_a_halt_cancels_the_running_goal(cell, arm):
    arm.rotate(-arm.yaw_rad + math.pi)  # toward the base: a long way on the table
    t0 = time.monotonic()
    arm.halt_requested = lambda: time.monotonic() - t0 > 0.3
    r = arm.move_step(0.20)
    arm.halt_requested = None
    assert r.reason == "halted" and 0.0 < r.done < 0.15, r
    time.sleep(0.3)
    statuses = [g.status for g in cell.sim.arm.server.goals.values()]
    assert actions.CANCELED in statuses
    q = cell.iiwa.joint_positions()
    time.sleep(0.3)
    assert np.abs(cell.iiwa.joint_positions() - q).max() < 1e-3  # it holds where it was cancelled


def test_the_estop_topic_stops_the_arm_and_refuses_new_goals(cell, arm):
    seen: list[bool] = []
    node = Ros2Node(arm.node.session, "estop_watch")
    node.subscribe("/estop", "std_msgs/msg/Bool", lambda m: seen.append(bool(m.data)))
    time.sleep(0.2)
    arm.estop(True)
    time.sleep(0.7)
    assert seen.count(True) >= 3  # latched: repeated while it holds
    r = arm.move_step(0.02)
    assert r.refused and r.reason == "e-stop" and r.done == 0.0
    arm.estopped = False  # as if AnyUser had not heard: the controller itself refuses while the topic holds
    with pytest.raises(actions.GoalRejected):
        arm.move_step(0.02)
    assert "e-stop" in cell.sim.arm.server.rejections[-1]
    arm.estop(False)
    time.sleep(0.3)
    assert seen[-1] is False
    node.close()
    time.sleep(0.2)
    arm.rotate(-arm.yaw_rad)
    assert abs(arm.move_step(0.02).done - 0.02) < 0.002


def test_the_controller_refuses_goals_too_fast_or_for_other_joints(cell, arm):
    m = arm.node.msgs
    q0 = cell.iiwa.joint_positions()
    too_fast = q0.copy()
    too_fast[0] += 0.5

    def goal(names, q, t_s):
        pt = zero(m, "trajectory_msgs/msg/JointTrajectoryPoint", positions=np.asarray(q, float),
                  time_from_start=m.new("builtin_interfaces/msg/Duration", sec=0, nanosec=int(t_s * 1e9)))
        traj = zero(m, "trajectory_msgs/msg/JointTrajectory", joint_names=list(names), points=[pt])
        return zero(m, f"{FJT}_Goal", trajectory=traj)

    with pytest.raises(actions.GoalRejected):
        arm.fjt.send(goal(arm.names, too_fast, 0.1))
    assert "velocity cap" in cell.sim.arm.server.rejections[-1]
    with pytest.raises(actions.GoalRejected):
        arm.fjt.send(goal(["a", "b"], [0.0, 0.0], 1.0))
    assert cell.sim.arm.server.rejections[-1].startswith("INVALID_JOINTS")


def test_silent_joint_states_stop_the_arm(cell):
    arm = cell.arm(stale_s=0.3)
    try:
        cell.stop()
        time.sleep(0.5)
        with pytest.raises(SensorStale) as e:
            arm.move_step(0.02)
        assert e.value.field == "options.joint_states"
    finally:
        arm.close()
        cell.start()


def test_start_errors_name_the_missing_interface(cell):
    with pytest.raises(TopicError) as e:
        cell.arm(action="/arm_controller/follow_joint_trajectory", start_timeout_s=1)
    assert e.value.field == "options.action" and "no FollowJointTrajectory action server" in str(e.value)
    with pytest.raises(TopicError) as e:
        cell.arm(joint_states="/arm/joint_states", start_timeout_s=1)
    assert e.value.field == "options.joint_states"
    with pytest.raises(TopicError) as e:
        cell.arm(world_frame="map", start_timeout_s=1)
    assert e.value.code == "tf_missing"


def test_a_controller_of_another_control_msgs_is_named_by_its_type_hash(cell):
    """A server whose send_goal token announces another hash (control_msgs 6.1 adds feedback fields)."""
    s = zenoh.open(zenoh_config(mode="peer", connect=[cell.endpoint]))
    node = Ros2Node(s, "other_controller")
    other = MsgType(f"{FJT}_SendGoal", "control_msgs::action::dds_::FollowJointTrajectory_SendGoal_",
                    "RIHS01_" + "ab" * 32)
    token = node.session.liveliness().declare_token(
        node.entity_token("SS", "/other/follow_joint_trajectory/_action/send_goal", other, keys.Qos()))
    try:
        with pytest.raises(TopicError) as e:
            cell.arm(action="/other/follow_joint_trajectory", start_timeout_s=2)
        assert e.value.code == "topic_type" and "RIHS01_abab" in str(e.value)
    finally:
        token.undeclare()
        node.close()
        s.close()


@pytest.mark.parametrize(("options", "field"), [
    ({"workspace": "[[0, 0], [1, 0]]"}, "options.workspace"),
    ({"workspace": "nonsense"}, "options.workspace"),
    ({"urdf": "/no/such.urdf"}, "options.urdf"),
    ({"tool_speed_mps": 2.0}, "options.tool_speed_mps"),
    ({"joint_speed_scale": 0}, "options.joint_speed_scale"),
    ({"time_scale": 0}, "options.time_scale"),
    ({"wheels": 4}, "options.wheels"),
    ({"camera_image": "camera/image_raw"}, "options.camera_info"),
])
def test_bad_options_are_refused_by_name(cell, options, field):
    with pytest.raises(ValidationError) as e:
        ArmConfig.from_options(cell.options(**options))
    assert e.value.field == field and e.value.code == "invalid_option"


def test_a_workspace_with_holes_keeps_the_tool_out_of_them(cell):
    probe = cell.arm()
    p = probe.pose()
    probe.close()
    heading = math.atan2(0.0 - p.y_m, 0.45 - p.x_m)  # toward the table's middle
    u = np.array([math.cos(heading), math.sin(heading)])
    centre = np.array([p.x_m, p.y_m]) + 0.08 * u
    hole = shapely.Point(*centre).buffer(0.02, quad_segs=4)
    rings = [cell.workspace[0], [list(xy) for xy in list(hole.exterior.coords)[:-1]]]
    c = ArmConfig.from_options(cell.options(workspace=json.dumps(rings)))
    assert len(c.workspace) == 2
    arm = Ros2ArmRobot(c)
    try:
        arm.rotate(heading)
        r = arm.move_step(0.2)
        assert r.clamped and "workspace" in r.reason, r
        q = arm.pose()
        at = shapely.Point(q.x_m, q.y_m)
        # at the hole's edge, not inside it (but for the millimetre a measured pose may be off)
        assert hole.distance(at) < 0.004 and not hole.buffer(-0.002).contains(at)
        assert 0.05 < r.done < 0.065, r
    finally:
        arm.close()
