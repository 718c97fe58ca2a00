"""An arm's kinematics from its URDF (placo): the tool on the table, its normal down.

The ``ros2_arm`` robot solves a step's trajectory points here before it sends any of them: each
point of the tool's path becomes joint positions (the previous point's as the seed), and a point
IK cannot reach closer than the tolerance ends the step there.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np


def urdf_joints(path: str) -> tuple[str, dict[str, float], dict[str, tuple[float, float]]]:
    """(root link, velocity limit per moving joint, position limits per moving joint) of a URDF."""
    urdf = ET.parse(path).getroot()
    children = {c.get("link") for j in urdf.iter("joint") if (c := j.find("child")) is not None}
    roots = sorted({str(e.get("name")) for e in urdf.iter("link")} - children)
    vel: dict[str, float] = {}
    pos: dict[str, tuple[float, float]] = {}
    for j in urdf.iter("joint"):
        if j.get("type") in ("revolute", "prismatic", "continuous"):
            lim = j.find("limit")
            name = str(j.get("name"))
            vel[name] = float(lim.get("velocity", "inf")) if lim is not None else math.inf
            if j.get("type") == "continuous" or lim is None:
                pos[name] = (-math.inf, math.inf)
            else:
                pos[name] = (float(lim.get("lower", "-inf")), float(lim.get("upper", "inf")))
    return roots[0], vel, pos


class ArmIK:
    """placo's kinematics solver for the ``tool`` frame of a URDF, in the world.

    Tasks (each named): ``tool`` (the tool frame's position, weight 1), ``tool_normal`` (its z axis
    along world −z, weight 1), ``posture`` (toward the configuration at start, 1e-6: only what the
    tool leaves free). Joint limits are constraints.

    Args:
        urdf: Path of the arm's URDF.
        tool_frame: The frame of the tool's contact point.
        joint_names: The joints it solves for (the arm's, in the controller's order).
        T_world_base: Where the URDF's root is in the world.
    """

    def __init__(self, urdf: str, tool_frame: str, joint_names: tuple[str, ...], T_world_base: np.ndarray):
        import placo

        self.robot = placo.RobotWrapper(urdf, placo.Flags.ignore_collisions)
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        self.solver.enable_velocity_limits(False)  # offline points: the trajectory's timing caps speed
        self.names = tuple(joint_names)
        self.tool_frame = tool_frame
        self.T_world_base = np.asarray(T_world_base, float)
        self.T_base_world = np.linalg.inv(self.T_world_base)
        self.tool = self.solver.add_position_task(tool_frame, np.zeros(3))
        self.tool.configure("tool", "soft", 1.0)
        self.normal = self.solver.add_axisalign_task(tool_frame, np.array([0.0, 0.0, 1.0]),
                                                     np.array([0.0, 0.0, -1.0]))
        self.normal.configure("tool_normal", "soft", 1.0)
        self.posture = self.solver.add_joints_task()
        self.posture.configure("posture", "soft", 1e-6)

    def set_q(self, q: np.ndarray) -> None:
        for name, v in zip(self.names, q, strict=True):
            self.robot.set_joint(name, float(v))
        self.robot.update_kinematics()

    def q(self) -> np.ndarray:
        return np.array([self.robot.get_joint(n) for n in self.names])

    def set_posture(self, q: np.ndarray) -> None:
        self.posture.set_joints(dict(zip(self.names, np.asarray(q, float).tolist(), strict=True)))

    def tool_xyz(self, q: np.ndarray) -> np.ndarray:
        """The tool's world position at ``q``."""
        self.set_q(q)
        return (self.T_world_base @ self.robot.get_T_world_frame(self.tool_frame))[:3, 3]

    def solve(self, xyz_world: np.ndarray, q_seed: np.ndarray, *, iterations: int = 60,
              tol_m: float = 2e-4) -> tuple[np.ndarray, float]:
        """Joint positions that put the tool at ``xyz_world`` (from ``q_seed``); (q, error in metres)."""
        self.set_q(q_seed)
        self.tool.target_world = (self.T_base_world @ np.append(xyz_world, 1.0))[:3]
        err = math.inf
        for _ in range(iterations):
            self.solver.solve(True)
            self.robot.update_kinematics()
            p = (self.T_world_base @ self.robot.get_T_world_frame(self.tool_frame))[:3, 3]
            err = float(np.linalg.norm(p - xyz_world))
            if err < tol_m:
                break
        return self.q(), err

    def path(self, xyz: np.ndarray, q0: np.ndarray, tol_m: float) -> tuple[np.ndarray, int]:
        """Joint positions along tool points ``xyz`` (N × 3) from ``q0``; (N' × J, N') where N' < N when
        point N' is out of reach (the path ends before it)."""
        out = []
        q = np.asarray(q0, float)
        for p in xyz:
            q, err = self.solve(p, q)
            if err > tol_m:
                break
            out.append(q)
        return (np.array(out) if out else np.zeros((0, len(self.names)))), len(out)
