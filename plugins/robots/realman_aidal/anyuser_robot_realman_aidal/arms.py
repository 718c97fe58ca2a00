"""The two arms' per-tick placo streams at a table: the right arm's pad follows its target; the
left arm yields to it (:class:`LeftArmYield`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from anyuser_robot_realman_aidal.urdf_gen import URDF_PATH
from anyuser_robot_realman_aidal.wholebody import ARM_JOINTS, ARM_LIMITS_RAD, head_pose

YIELD_CLEARANCE_M = 0.40  # the left pad is pulled away while the arms are closer than this...
YIELD_MAX_M = 0.15  # ...by as much as they are inside it, at most this (horizontal, base frame)


def one_arm_solver(q0: dict[str, float], dt_s: float, side: str) -> tuple[Any, Any]:
    """A placo robot at ``q0`` and a solver moving only one arm (the other joints masked), with
    joint and velocity limits and one solve per control period of ``dt_s``."""
    import placo

    robot = placo.RobotWrapper(str(URDF_PATH), placo.Flags.ignore_collisions)
    set_joints(robot, q0)
    solver = placo.KinematicsSolver(robot)
    solver.mask_fbase(True)
    solver.dt = dt_s
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(True)
    for n in robot.joint_names():
        if n not in ARM_JOINTS[side]:
            solver.mask_dof(n)
    return robot, solver


def set_joints(robot: Any, q: dict[str, float]) -> None:
    for n, v in q.items():
        robot.set_joint(n, v)
    robot.update_kinematics()


class RightArmStream:
    """placo over the right arm only: frame task ``r_mop_head`` (flat, yaw 0), ``posture``,
    joint and velocity limits; one solve per control period."""

    def __init__(self, q0: dict[str, float], dt_s: float):
        self.robot, self.solver = one_arm_solver(q0, dt_s, "r")
        self.task = self.solver.add_frame_task("r_mop_head", np.eye(4))
        self.task.configure("r_mop_head", "soft", 1.0)
        posture = self.solver.add_joints_task()
        posture.set_joints({n: q0[n] for n in ARM_JOINTS["r"]})
        posture.configure("posture", "soft", 1e-6)

    def q(self) -> dict[str, float]:
        return {n: float(self.robot.get_joint(n)) for n in ARM_JOINTS["r"]}

    def set_q(self, q: dict[str, float]) -> None:
        set_joints(self.robot, q)

    def step(self, xyz_base: np.ndarray, iterations: int = 2) -> dict[str, float]:
        self.task.T_world_frame = head_pose(*xyz_base)
        for _ in range(iterations):
            self.solver.solve(True)
            self.robot.update_kinematics()
        return self.q()


class LeftArmYield:
    """placo over the left arm only, one solve per control period: joint-space task
    ``left_posture`` toward the tuck (soft), frame task ``l_mop_head_yield`` toward the tuck's
    pad position pushed away from the right pad (:func:`yield_target`), joint and velocity
    limits."""

    def __init__(self, q0: dict[str, float], tuck_q: dict[str, float], dt_s: float):
        self.robot, self.solver = one_arm_solver(q0, dt_s, "l")
        set_joints(self.robot, tuck_q)  # the tuck's own pad position, at the tuck configuration
        self.tuck_head = np.asarray(self.robot.get_T_world_frame("l_mop_head"), float)
        set_joints(self.robot, q0)
        self.task = self.solver.add_position_task("l_mop_head", self.tuck_head[:3, 3])
        self.task.configure("l_mop_head_yield", "soft", 1.0)
        posture = self.solver.add_joints_task()
        posture.set_joints({n: tuck_q[n] for n in ARM_JOINTS["l"]})
        posture.configure("left_posture", "soft", 1e-2)

    def q(self) -> dict[str, float]:
        return {n: float(self.robot.get_joint(n)) for n in ARM_JOINTS["l"]}

    def set_q(self, q: dict[str, float]) -> None:
        set_joints(self.robot, q)

    def step(self, right_pad_base: np.ndarray, clearance_m: float) -> dict[str, float]:
        self.task.target_world = yield_target(self.tuck_head[:3, 3], right_pad_base, clearance_m)
        self.solver.solve(True)
        self.robot.update_kinematics()
        return self.q()


def yield_target(tuck_xyz: np.ndarray, right_xyz: np.ndarray, clearance_m: float) -> np.ndarray:
    """Where the left pad goes: its tuck position, pushed horizontally away from the right pad
    by as much as the arms' clearance is inside :data:`YIELD_CLEARANCE_M` (at most
    :data:`YIELD_MAX_M`)."""
    out = np.asarray(tuck_xyz, float).copy()
    push = min(YIELD_MAX_M, max(0.0, YIELD_CLEARANCE_M - clearance_m))
    if push > 0:
        v = out[:2] - np.asarray(right_xyz[:2], float)
        d = float(np.hypot(*v))
        out[:2] += push * (v / d if d > 1e-9 else np.array([0.0, 1.0]))
    return out


class PadStream:
    """placo over one arm, the lift set from outside each tick: frame task ``{side}_mop_head``
    toward a base-frame point (flat), ``posture``, joint and velocity limits. Used to move a pad
    along a straight line while the lift travels (between the floor and a table)."""

    def __init__(self, q0: dict[str, float], dt_s: float, side: str, toward: dict[str, float]):
        self.side = side
        # the measured joints may sit a hair past a limit: start inside them (a hard constraint)
        lim = ARM_LIMITS_RAD - 1e-4
        q0 = {**q0, **{n: float(np.clip(q0[n], -c, c)) for arm in ARM_JOINTS.values()
                       for n, c in zip(arm, lim, strict=True)}}
        self.robot, self.solver = one_arm_solver(q0, dt_s, side)
        self.solver.enable_velocity_limits(False)  # the caller caps each tick's step itself
        self.task = self.solver.add_frame_task(f"{side}_mop_head", np.eye(4))
        self.task.configure(f"{side}_mop_head", "soft", 1.0)
        posture = self.solver.add_joints_task()  # the goal posture's branch, weakly
        posture.set_joints({n: toward[n] for n in ARM_JOINTS[side]})
        posture.configure("posture", "soft", 1e-5)

    def set_q(self, q: dict[str, float]) -> None:
        set_joints(self.robot, q)

    def step(self, xyz_base: np.ndarray, lift_m: float, iterations: int = 2) -> dict[str, float]:
        self.robot.set_joint("lift", float(lift_m))
        self.task.T_world_frame = head_pose(*xyz_base)
        for _ in range(iterations):
            self.solver.solve(True)
            self.robot.update_kinematics()
        return {n: float(self.robot.get_joint(n)) for n in ARM_JOINTS[self.side]}
