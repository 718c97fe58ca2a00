"""placo inverse kinematics for the iiwa wiping tool: pad position, tool normal down.

The pad is a disc, so the tool's yaw about its normal is left to the posture task:
no wrist joint is driven into its limit to follow a heading that changes nothing.
"""

from __future__ import annotations

import math

import numpy as np

from anyuser_robot_kuka_iiwa.urdf_gen import JOINTS, URDF_PATH

JOINT_NAMES = [j[0] for j in JOINTS]
JOINT_LIMITS_RAD = np.array([math.radians(j[5]) for j in JOINTS])
JOINT_VEL_RAD_S = np.array([math.radians(j[6]) for j in JOINTS])
# Elbow up, wrist bent, tool pointing down in front of the robot.
SEED_Q = np.array([0.0, 0.55, 0.0, -1.45, 0.0, 1.1, 0.0])


class ToolIK:
    """A placo kinematics solver for the tool tip, with joint and velocity limits.

    Tasks: ``tool`` (position of ``tool_tip``, weight 1), ``tool_normal`` (the tool's z
    axis along world −z, weight 1) and ``posture`` (joints toward the seed, weight 1e-6:
    stronger posture weights fight the main tasks).

    Args:
        T_world_base: Where the arm's base sits in the world.
        dt_s: Control period the velocity limits apply to.
    """

    def __init__(self, T_world_base: np.ndarray, dt_s: float):
        import placo

        self.robot = placo.RobotWrapper(str(URDF_PATH), placo.Flags.ignore_collisions)
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.dt = dt_s
        self.solver.enable_joint_limits(True)
        self.solver.enable_velocity_limits(True)
        self.T_world_base = np.asarray(T_world_base, float)
        self.T_base_world = np.linalg.inv(self.T_world_base)
        self.tool = self.solver.add_position_task("tool_tip", np.zeros(3))
        self.tool.configure("tool", "soft", 1.0)
        self.normal = self.solver.add_axisalign_task("tool_tip", np.array([0.0, 0.0, 1.0]),
                                                     np.array([0.0, 0.0, -1.0]))
        self.normal.configure("tool_normal", "soft", 1.0)
        self.posture = self.solver.add_joints_task()
        self.posture.set_joints(dict(zip(JOINT_NAMES, SEED_Q.tolist(), strict=True)))
        self.posture.configure("posture", "soft", 1e-6)
        self.set_q(SEED_Q)

    def set_q(self, q: np.ndarray) -> None:
        for name, v in zip(JOINT_NAMES, q, strict=True):
            self.robot.set_joint(name, float(v))
        self.robot.update_kinematics()

    def q(self) -> np.ndarray:
        return np.array([self.robot.get_joint(n) for n in JOINT_NAMES])

    def fk(self, frame: str = "tool_tip") -> np.ndarray:
        """World pose of a frame at the current configuration."""
        return self.T_world_base @ self.robot.get_T_world_frame(frame)

    def step_toward(self, xyz_world: np.ndarray, iterations: int = 1) -> np.ndarray:
        """Solve toward a world pad position (velocity-limited over dt per iteration); new q."""
        self.tool.target_world = (self.T_base_world @ np.append(xyz_world, 1.0))[:3]
        for _ in range(iterations):
            self.solver.solve(True)
            self.robot.update_kinematics()
        return self.q()

    def solve(self, xyz_world: np.ndarray, *, max_iterations: int = 300,
              tol_m: float = 2e-4) -> tuple[np.ndarray, float]:
        """Iterate to convergence; returns (q, position error in metres)."""
        err = math.inf
        for _ in range(max_iterations):
            self.step_toward(xyz_world)
            err = float(np.linalg.norm(self.fk()[:3, 3] - xyz_world))
            if err < tol_m:
                break
        return self.q(), err
