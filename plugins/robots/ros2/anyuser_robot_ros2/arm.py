"""A ROS 2 arm on a table driven over Zenoh: FollowJointTrajectory goals out, joint states in.

The arm's own trajectory controller (ros2_control's joint_trajectory_controller, or any
FollowJointTrajectory server) moves it; AnyUser plans each step of the tool on the table as a
trajectory: the tool's path cut into points (``waypoint_m``), each solved by IK from the arm's
URDF before anything is sent, timed so that neither the tool (``tool_speed_mps``) nor any joint
(``joint_speed_scale`` × its URDF limit) goes faster than its cap. A step that leaves the workspace
polygon or the arm's reach is shortened to where it stays inside (nothing sent when nothing is
left). A halt or an e-stop cancels the running goal; joint states older than ``stale_s`` stop the
arm with :class:`SensorStale`. Where the tool is, is always measured: forward kinematics of the
latest joint states.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from anyuser.polyline import wrap_rad
from anyuser.robot import ManeuverResult, MotionResult, Pose2D
from anyuser_robot_ros2 import actions
from anyuser_robot_ros2.armconfig import ArmConfig
from anyuser_robot_ros2.base import EstopLatch, Latest
from anyuser_robot_ros2.errors import SensorStale, TopicError
from anyuser_robot_ros2.robot import wait_for, wait_for_tf
from anyuser_robot_ros2.tf import TfBuffer

log = logging.getLogger(__name__)

FJT = "control_msgs/action/FollowJointTrajectory"
_RESULT_SLACK_S = 3.0  # how long past a trajectory's end its result may take to come
_EDGE_SLACK_M = 0.002  # the tool measured this close outside the workspace still counts as at its edge
_MIN_STEP_M = 0.001  # less than this left inside the workspace and reach: refused, nothing sent


class Ros2ArmRobot:
    """A ROS 2 arm (a KUKA iiwa, a UR, a Franka under ros2_control) wiping a table, as an AnyUser robot.

    Args:
        config: Interfaces, URDF, workspace and limits (:class:`ArmConfig`).
    """

    name = "ros2_arm"

    def __init__(self, config: ArmConfig):
        from anyuser_robot_ros2.armik import ArmIK, urdf_joints
        from anyuser_robot_ros2.node import open_node

        self.config = c = config
        self.halt_requested: Callable[[], bool] | None = None
        self._goal: bytes | None = None
        self.estopped = False
        self._estop: EstopLatch | None = None
        self.root, vel, pos = urdf_joints(c.urdf)
        self.node = open_node(c)
        try:
            self.joints = Latest()
            self.tf = TfBuffer()
            self.node.subscribe(c.joint_states_topic, "sensor_msgs/msg/JointState", self.joints.put)
            for topic in ("/tf", "/tf_static"):
                self.node.subscribe(topic, "tf2_msgs/msg/TFMessage", self.tf.on_tf)
            self.fjt = actions.ActionClient(self.node, c.action, FJT)
            self._estop = None
            if c.estop_topic:
                pub, m = self.node.publisher(c.estop_topic, "std_msgs/msg/Bool"), self.node.msgs
                self._estop = EstopLatch(lambda on: pub.publish(m.new("std_msgs/msg/Bool", data=on)))
            wait_for(self, self.joints, c.joint_states_topic, "sensor_msgs/msg/JointState",
                     "options.joint_states")
            msg, _ = self.joints.get()
            self.names = tuple(n for n in msg.name if n in vel)
            if not self.names:
                raise TopicError(f"{c.joint_states_topic} names joints {list(msg.name)}, none of them a "
                                 f"moving joint of {c.urdf} ({', '.join(vel)})", code="topic_type",
                                 field="options.joint_states")
            self.vmax = np.array([vel[n] for n in self.names]) * c.joint_speed_scale
            self.qlim = np.array([pos[n] for n in self.names])
            wait_for_tf(self, self.root, "options.world_frame")
            self._wait_for_controller()
            T = self.tf.lookup(c.world_frame, self.root)
            assert T is not None  # waited for above
            self.ik = ArmIK(c.urdf, c.tool_frame, self.names, T)
            q = self._q_fresh()
            self.ik.set_posture(q)
            z0 = float(self.ik.tool_xyz(q)[2])
            self.table_z_m = c.table_z_m if c.table_z_m is not None else z0 + c.press_m
        except BaseException:
            self.close()
            raise
        import shapely

        self._workspace = shapely.Polygon(c.workspace[0], c.workspace[1:])
        shapely.prepare(self._workspace)
        self.yaw_rad = 0.0
        self.goals = self.rejected = 0
        self.max_tool_speed_mps = self.max_joint_speed_ratio = 0.0
        self.end_errors_m: list[float] = []
        self.accept_latency_s: list[float] = []

    # -- start -----------------------------------------------------------------------
    def _wait_for_controller(self) -> None:
        """The action server on the graph within the start timeout, of our FollowJointTrajectory
        (rmw_zenoh: the hash its send_goal service announces), else a :class:`TopicError`."""
        c = self.config
        if c.wire == "bridge":
            return  # no graph to read: the first goal finds out
        deadline = time.monotonic() + c.start_timeout_s
        while not (theirs := self.fjt.server_hashes()):
            if time.monotonic() > deadline:
                raise TopicError(f"no FollowJointTrajectory action server at {c.action} within "
                                 f"{c.start_timeout_s:g} s (domain {c.domain_id}): is the arm's controller "
                                 "running (ros2 control list_controllers), on this domain?",
                                 field="options.action")
            time.sleep(0.05)
        ours = self.fjt.send_goal.type.hash
        if ours not in theirs:
            raise TopicError(f"{c.action} serves FollowJointTrajectory with type hash "
                             f"{', '.join(sorted(theirs))}, not {ours} (control_msgs 4.x-6.0, {c.distro}): "
                             "another control_msgs release or distribution (option distro)",
                             code="topic_type", field="options.action")

    # -- what it measures ----------------------------------------------------------------
    def _q_fresh(self) -> np.ndarray:
        msg, age = self.joints.get()
        if age > self.config.stale_s:
            self.halt()
            raise SensorStale(f"{self.config.joint_states_topic} was last heard {age:.2f} s ago (limit "
                              f"{self.config.stale_s:g} s): the arm was stopped",
                              field="options.joint_states")
        pos = dict(zip(msg.name, np.asarray(msg.position, float), strict=False))
        return np.array([pos[n] for n in self.names])

    def pose(self) -> Pose2D:
        p = self.ik.tool_xyz(self._q_fresh())
        return Pose2D(float(p[0]), float(p[1]), self.yaw_rad)

    def workspace(self) -> Any:
        """Where the tool may go (:class:`anyuser.robot.HasWorkspace`): the workspace polygon."""
        return self._workspace

    def obstacle_ahead(self, d_m: float) -> bool:
        return False  # no range sensor on a trajectory controller: the workspace is what is refused

    def clearance_under(self, region: Any = None) -> float | None:
        return None

    def under_obstacle_maneuver(self) -> ManeuverResult:
        return ManeuverResult(False, 0.0, "the ROS 2 arm does not reach under table objects")

    # -- primitives ------------------------------------------------------------------------
    def rotate(self, dtheta_rad: float) -> MotionResult:
        """The tool's working heading on the table (a round pad wipes alike at any yaw: no joint moves)."""
        self.yaw_rad = wrap_rad(self.yaw_rad + dtheta_rad)
        return MotionResult(dtheta_rad, dtheta_rad)

    def move_step(self, d_m: float) -> MotionResult:
        import shapely

        c = self.config
        if self.halt_requested is not None and self.halt_requested():
            return MotionResult(0.0, d_m, refused=True, reason="halted")
        if self.estopped:
            return MotionResult(0.0, d_m, refused=True, reason="e-stop")
        q0 = self._q_fresh()
        p0 = self.ik.tool_xyz(q0)
        u = np.array([math.cos(self.yaw_rad), math.sin(self.yaw_rad)])
        reach, why = abs(d_m), ""
        line = shapely.LineString([p0[:2], p0[:2] + np.sign(d_m) * reach * u])
        if not self._workspace.covers(line):
            inside = self._workspace.intersection(line)
            start = shapely.Point(p0[:2])
            # the piece inside from where the tool is (measured: it may sit a hair past the edge)
            parts = [g for g in getattr(inside, "geoms", [inside])
                     if not g.is_empty and g.distance(start) < _EDGE_SLACK_M]
            reach = max((line.project(shapely.Point(g.coords[-1])) for g in parts), default=0.0)
            why = "workspace: the step would leave the table's workspace"
        n = max(1, math.ceil(reach / c.waypoint_m))
        s = np.linspace(reach / n, reach, n) if reach > 1e-6 else np.zeros(0)
        xy = p0[:2] + np.sign(d_m) * s[:, None] * u
        xyz = np.column_stack([xy, np.full(len(s), self.table_z_m - c.press_m)])
        qs, ok = self.ik.path(xyz, q0, c.ik_tol_m)
        if ok < len(s):
            why = why or "reach: the step would leave the arm's reach"
            s = s[:ok]
        if ok == 0 or s[-1] < _MIN_STEP_M:
            return MotionResult(0.0, d_m, refused=True, reason=why or "nothing to do")
        done = self._run(q0, qs, np.concatenate([[0.0], s]), xyz[ok - 1])
        measured = float(np.dot(self.ik.tool_xyz(self._q_fresh())[:2] - p0[:2], u))
        return MotionResult(measured if d_m >= 0 else -measured, d_m, clamped=bool(why) or not done,
                            reason=why if done else "halted")

    def _run(self, q0: np.ndarray, qs: np.ndarray, s: np.ndarray, end_xyz: np.ndarray) -> bool:
        """Send the trajectory through ``qs`` (tool arclength ``s``, 0 first), timed under the caps;
        wait for it, cancelling it on a halt. True when it ran to its end."""
        c = self.config
        m = self.node.msgs
        from anyuser_robot_ros2.messages import zero

        dq = np.abs(np.diff(np.vstack([q0, qs]), axis=0))
        dt = np.maximum(np.diff(s) / c.tool_speed_mps, (dq / self.vmax).max(axis=1))
        # start and end at rest: the first and last pieces at half speed (the controller's linear
        # interpolation of positions would otherwise jump to full speed)
        dt[0] *= 2.0
        dt[-1] *= 2.0 if len(dt) > 1 else 1.0
        t = np.cumsum(dt)
        self.max_tool_speed_mps = max(self.max_tool_speed_mps, float((np.diff(s) / dt).max()))
        self.max_joint_speed_ratio = max(self.max_joint_speed_ratio,
                                         float((dq / dt[:, None] / self.vmax).max()))

        def point(q: np.ndarray, t_s: float) -> Any:
            sec = math.floor(t_s)
            return zero(m, "trajectory_msgs/msg/JointTrajectoryPoint", positions=np.asarray(q, float),
                        time_from_start=m.new("builtin_interfaces/msg/Duration", sec=int(sec),
                                              nanosec=int((t_s - sec) * 1e9)))

        traj = zero(m, "trajectory_msgs/msg/JointTrajectory", joint_names=list(self.names),
                    points=[point(q, ti) for q, ti in zip(qs, t, strict=True)])
        t_send = time.monotonic()
        try:
            goal_id = self.fjt.send(zero(m, f"{FJT}_Goal", trajectory=traj))
        except actions.GoalRejected:
            self.rejected += 1
            raise
        self.goals += 1
        self.accept_latency_s.append(time.monotonic() - t_send)
        self._goal = goal_id
        pending = self.fjt.result_later(goal_id, float(t[-1]) + _RESULT_SLACK_S)
        try:
            while not pending.done.wait(0.02):
                if self.halt_requested is not None and self.halt_requested():
                    self.halt()
                    pending.done.wait(1.0)
                    return False
                self._q_fresh()  # stale joint states stop the arm (SensorStale)
        finally:
            self._goal = None
        if pending.error is not None:
            raise pending.error
        if pending.status != actions.SUCCEEDED:
            why = getattr(pending.result, "error_string", "") or actions.STATUS_NAMES[pending.status]
            log.warning("trajectory goal ended %s: %s", actions.STATUS_NAMES[pending.status], why)
            return False
        self._settle(t_send)
        self.end_errors_m.append(float(np.linalg.norm(self.ik.tool_xyz(self._q_fresh()) - end_xyz)))
        return True

    def _settle(self, since_s: float) -> None:
        """Wait for a joint state newer than the goal's end (what the step is measured on)."""
        n = self.joints.count
        deadline = time.monotonic() + 0.5
        while self.joints.count == n and time.monotonic() < deadline:
            time.sleep(0.005)

    def halt(self) -> None:
        """Cancel the running goal (the controller holds where the arm is)."""
        goal = self._goal
        if goal is not None:
            try:
                self.fjt.cancel(goal, timeout_s=1.0)
            except Exception:
                log.warning("cancelling the trajectory goal failed", exc_info=True)

    def estop(self, on: bool) -> None:
        """:class:`anyuser.robot.HasEstopSignal`: the e-stop topic latched (repeated while it holds), the
        running goal cancelled, no step taken until it is released."""
        self.estopped = bool(on)
        if self._estop is not None:
            self._estop.set(on)
        if on:
            self.halt()

    def start_metrics(self) -> None:
        self.goals = self.rejected = 0
        self.max_tool_speed_mps = self.max_joint_speed_ratio = 0.0
        self.end_errors_m, self.accept_latency_s = [], []

    def job_metrics(self) -> dict[str, float]:
        lat = sorted(self.accept_latency_s)
        return {
            "trajectory_goals": float(self.goals),
            "trajectory_goals_rejected": float(self.rejected),
            "max_tool_speed_cmd_mps": round(self.max_tool_speed_mps, 4),
            "max_joint_speed_cap_ratio": round(self.max_joint_speed_ratio, 3),
            "step_end_error_max_m": round(max(self.end_errors_m, default=0.0), 4),
            "goal_accept_p50_ms": round(1e3 * lat[len(lat) // 2], 2) if lat else 0.0,
        }

    def close(self) -> None:
        if hasattr(self, "fjt"):
            self.halt()
        if self._estop is not None:
            self._estop.close()
        self.node.close()


class Ros2ArmCameraRobot(Ros2ArmRobot):
    """A ROS 2 arm with the user's camera (:class:`anyuser.robot.HasCamera`): the photo is
    grounded on the table top."""

    def __init__(self, config: ArmConfig):
        from anyuser_robot_ros2 import camera

        self.image, self.info = Latest(), Latest()
        super().__init__(config)
        try:
            camera.subscribe(self)
        except BaseException:
            self.close()
            raise

    def photo_png(self) -> bytes:
        from anyuser_robot_ros2 import camera

        return camera.photo_png(self)

    def camera_model(self) -> Any:
        from anyuser_robot_ros2 import camera

        return camera.camera_model(self, self.table_z_m)
