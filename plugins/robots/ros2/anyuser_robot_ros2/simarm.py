"""A simulated arm served as a ROS 2 arm (``anyuser sim-ros2 --robot kuka_iiwa``).

As a ros2_control arm shows itself: ``/joint_states`` (sensor_msgs/msg/JointState) at the control
rate, a ``/joint_trajectory_controller/follow_joint_trajectory`` action server
(control_msgs/action/FollowJointTrajectory, positions interpolated linearly between the points in
their time, as the controller does with positions alone), the URDF's root on ``/tf`` in
``world``, ``/estop`` (std_msgs/msg/Bool: the goal is cancelled and the arm holds) and the user
camera's picture. A goal is refused (INVALID_GOAL / INVALID_JOINTS) when it names other joints,
leaves a joint's limits or asks any joint to move faster than its velocity cap; a new goal
preempts the running one. Any robot with :class:`anyuser.robot.HasJointDrive` can be served.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np

from anyuser_robot_ros2 import actions
from anyuser_robot_ros2.base import Latest
from anyuser_robot_ros2.messages import zero
from anyuser_robot_ros2.node import Ros2Node

log = logging.getLogger(__name__)

FJT = "control_msgs/action/FollowJointTrajectory"
ACTION = "/joint_trajectory_controller/follow_joint_trajectory"
GOAL_TOL_RAD = 0.004      # the goal tolerance, per joint (about 3 mm at the iiwa's reach)
GOAL_TIME_TOL_S = 1.0     # how long after the trajectory's end the joints may take to get there
SPEED_SLACK = 1.02        # what a goal may ask over a joint's cap (rounding in its timing)


class SimArmServer:
    """The ROS 2 face of one simulated arm; :meth:`tick` (from the server's loop) drives it.

    Args:
        node: The node to serve on.
        robot: A :class:`HasJointDrive` robot.
        namespace: Prefix of its topics.
    """

    def __init__(self, node: Ros2Node, robot: Any, namespace: str = ""):
        self.node, self.robot = node, robot
        self.names = tuple(robot.joint_names)
        self.vmax = np.asarray(robot.joint_velocity_limits, float)
        ns = namespace.rstrip("/")
        self._states = node.publisher(f"{ns}/joint_states", "sensor_msgs/msg/JointState")
        self.estop = Latest()
        node.subscribe(f"{ns}/estop", "std_msgs/msg/Bool", self.estop.put)
        self.action = f"{ns}{ACTION}"
        self.server = actions.ActionServer(node, self.action, FJT, self._execute, self._accept)
        self._lock = threading.Lock()
        self._active: tuple[actions.Goal, np.ndarray, np.ndarray, float] | None = None
        self._finished: dict[bytes, tuple[int, Any]] = {}
        self._done = threading.Condition(self._lock)
        self._hold = robot.joint_positions()
        self.goals_done = 0
        self.max_joint_speed_ratio = 0.0

    # -- goals (on the action server's threads) ------------------------------------------
    def _accept(self, goal: Any) -> str | None:
        estop, _ = self.estop.get()
        if estop is not None and estop.data:
            return "e-stop: the arm takes no goal while it holds"
        traj = goal.trajectory
        if sorted(traj.joint_names) != sorted(self.names):
            return f"INVALID_JOINTS: the goal names {list(traj.joint_names)}, the arm has {list(self.names)}"
        if not traj.points:
            return "INVALID_GOAL: no points"
        order = [list(traj.joint_names).index(n) for n in self.names]
        t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in traj.points])
        if np.any(np.diff(t) <= 0) or t[0] < 0:
            return "INVALID_GOAL: time_from_start must increase"
        q = np.array([np.asarray(p.positions, float)[order] for p in traj.points])
        if q.shape[1] != len(self.names) or not np.all(np.isfinite(q)):
            return "INVALID_GOAL: each point needs a finite position per joint"
        q0 = self.robot.joint_positions()
        dq = np.diff(np.vstack([q0, q]), axis=0)
        dt = np.diff(np.concatenate([[0.0], t]))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.abs(dq) / np.maximum(dt, 1e-9)[:, None] / self.vmax
        if float(ratio.max()) > SPEED_SLACK:
            j = int(np.argmax(ratio.max(axis=0)))
            return f"INVALID_GOAL: {self.names[j]} would move at {ratio.max():.2f} × its velocity cap"
        return None

    def _execute(self, goal: actions.Goal) -> tuple[int, Any]:
        traj = goal.msg.trajectory
        order = [list(traj.joint_names).index(n) for n in self.names]
        t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in traj.points])
        q = np.array([np.asarray(p.positions, float)[order] for p in traj.points])
        with self._lock:
            if self._active is not None:  # preempted, as the controller does with a new goal
                old = self._active[0]
                self._finish(old, actions.ABORTED, -1, "preempted by a new goal")
            start = self.robot.joint_positions()
            self._active = (goal, np.concatenate([[0.0], t]), np.vstack([start, q]), time.monotonic())
            while goal.goal_id not in self._finished:
                self._done.wait(0.5)
            return self._finished.pop(goal.goal_id)

    def _finish(self, goal: actions.Goal, status: int, code: int, why: str) -> None:
        """(lock held) End ``goal`` with ``status`` and the FollowJointTrajectory error code."""
        self._finished[goal.goal_id] = (status, zero(self.node.msgs, f"{FJT}_Result", error_code=code,
                                                     error_string=why))
        if self._active is not None and self._active[0] is goal:
            self._active = None
            self._hold = self.robot.joint_positions()
        self.goals_done += 1
        self._done.notify_all()

    # -- the loop's side --------------------------------------------------------------------
    def tick(self, dt_s: float, stamp: float) -> None:
        """One control period: the active goal's setpoint driven (or the hold), joint states out."""
        estop, _ = self.estop.get()
        with self._lock:
            active = self._active
            if active is not None:
                goal, t, q, t0 = active
                if estop is not None and estop.data:
                    self._finish(goal, actions.ABORTED, 0, "e-stop")
                elif goal.cancel.is_set():
                    self._finish(goal, actions.CANCELED, 0, "cancelled")
                else:
                    now = time.monotonic() - t0
                    target = np.array([np.interp(now, t, q[:, j]) for j in range(q.shape[1])])
                    self._hold = target
                    if now >= t[-1]:
                        err = float(np.abs(self.robot.joint_positions() - q[-1]).max())
                        if err <= GOAL_TOL_RAD:
                            self._finish(goal, actions.SUCCEEDED, 0, "")
                        elif now > t[-1] + GOAL_TIME_TOL_S:
                            self._finish(goal, actions.ABORTED, -5, f"a joint is {err:.3f} rad from the goal")
            hold = self._hold
        before = self.robot.joint_positions()
        self.robot.drive_joints(hold, dt_s)
        q_now = self.robot.joint_positions()
        self.max_joint_speed_ratio = max(self.max_joint_speed_ratio,
                                         float((np.abs(q_now - before) / dt_s / self.vmax).max()))
        m = self.node.msgs
        self._states.publish(zero(m, "sensor_msgs/msg/JointState", header=m.header(stamp, ""),
                                  name=list(self.names), position=q_now.astype(float)))
