"""placo whole-body kinematics for the AIDAL: lift and both arms holding the mop tools.

The base's planar joints are masked here (the translator drives them from (v, ω)); the
solver moves the lift and the twelve arm joints so that each ``{side}_mop_head`` frame
reaches a pose given in the base frame. Postures are solved once and cached: a posture
for the mop heads relative to the base does not change while the base drives, so
nothing is solved per control step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from anyuser_robot_realman_aidal.urdf_gen import LIFT_TRAVEL_M, MOP_PAD_SIZE, RM65B, URDF_PATH

SIDES = ("l", "r")
ARM_JOINTS = {s: [f"{s}_{j[0]}" for j in RM65B] for s in SIDES}
ARM_LIMITS_RAD = np.array([math.radians(j[3]) for j in RM65B])
ARM_VEL_RAD_S = np.array([math.radians(j[4]) for j in RM65B])
MASKED = ("base_x", "base_y", "base_yaw", "head_pan")
# Where the pads rest while mopping, base frame: side by side ahead of the front face
# (0.32 m), their 2 × 0.22 m covering the tool width; a few mm above the floor.
MOP_X_M = 0.53  # as near the base as every posture built on it solves: the pads' sweep of a turn
# is smallest there (at 0.60 turns beside furniture were refused that fit at 0.53)
# Where the body works from, base frame, whatever the pads' resting place: the tucked pad (the
# under-obstacle maneuver's other arm) and the table reach map's seed cell
TUCK_X_M = 0.35
TABLE_SEED_X_M = 0.60
MOP_Y_M = MOP_PAD_SIZE[1] / 2 + 0.005
MOP_Z_M = 0.003
MOP_LIFT_M = 0.06  # a little above the bottom: the under-obstacle maneuver lowers it


def head_pose(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    """A flat pad pose (normal up, x along the stroke) in the base frame."""
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = (x, y, z)
    return T


@dataclass(frozen=True)
class Posture:
    """A solved configuration: joint values by name and the residual per mop head
    (metres of position error + 0.1 × the rotation matrices' Frobenius distance)."""

    q: dict[str, float]
    error_m: dict[str, float]

    @property
    def ok(self) -> bool:
        return all(e < 2e-3 for e in self.error_m.values())


class WholeBody:
    """A placo solver over the lift and both arms; tasks ``{side}_mop_head`` and ``posture``."""

    def __init__(self) -> None:
        import placo

        self._placo = placo
        self.robot = placo.RobotWrapper(str(URDF_PATH), placo.Flags.ignore_collisions)
        self._joints = list(self.robot.joint_names())

    def fk(self, q: dict[str, float], frame: str) -> np.ndarray:
        """Base-frame pose of a frame at configuration q (base joints at zero)."""
        return self.frames(q, (frame,))[0]

    def frames(self, q: dict[str, float], names: Sequence[str]) -> list[np.ndarray]:
        """Base-frame poses of several frames at configuration q: the kinematics updated once
        for all of them (per tick this is the arm-clearance check's whole cost)."""
        robot = self.robot
        for name in self._joints:
            robot.set_joint(name, q.get(name, 0.0))
        robot.update_kinematics()
        return [robot.get_T_world_frame(f) for f in names]

    def solve(self, targets: dict[str, np.ndarray], *, lift_m: float,
              seed_q: dict[str, float] | None = None, restarts: int = 12, iterations: int = 300,
              seed: int = 0) -> Posture:
        """Reach each ``targets[side]`` (base-frame pad pose) with the lift held at ``lift_m``.

        The arms are independent once the lift is fixed, so each is solved on its own.
        Deterministic: restarts come from a seeded generator; the first restart starts at
        ``seed_q`` when given (and wins if it converges). The best restart wins (residual,
        then joint travel from its start).
        """
        rng = np.random.default_rng(seed)
        q = dict(seed_q or {})
        q["lift"] = float(np.clip(lift_m, 0.0, LIFT_TRAVEL_M))
        errors: dict[str, float] = {}
        for side, T in targets.items():
            best: tuple[float, dict[str, float], float] | None = None
            for k in range(restarts):
                q0 = dict(q)
                if k > 0 or seed_q is None:
                    q0.update(zip(ARM_JOINTS[side], rng.uniform(-1.5, 1.5, 6).tolist(), strict=True))
                qk, err = self._solve_arm(side, T, q0, iterations)
                score = err + 1e-3 * sum(abs(qk[n] - q.get(n, 0.0)) for n in ARM_JOINTS[side])
                if best is None or score < best[0]:
                    best = (score, qk, err)
                if k == 0 and seed_q is not None and err < 2e-3:
                    break
            assert best is not None
            q.update({n: best[1][n] for n in ARM_JOINTS[side]})
            errors[side] = best[2]
        return Posture({n: q.get(n, 0.0) for n in self.robot.joint_names()}, errors)

    def _solve_arm(self, side: str, T: np.ndarray, q0: dict[str, float], iterations: int,
                   orientation_weight: float = 1.0) -> tuple[dict[str, float], float]:
        robot = self.robot
        for name in robot.joint_names():
            robot.set_joint(name, q0.get(name, 0.0))
        robot.update_kinematics()
        solver = self._placo.KinematicsSolver(robot)
        solver.mask_fbase(True)
        solver.enable_joint_limits(True)
        for name in robot.joint_names():
            if name not in ARM_JOINTS[side]:
                solver.mask_dof(name)
        task = solver.add_frame_task(f"{side}_mop_head", np.asarray(T, float))
        task.configure(f"{side}_mop_head", "soft", 1.0, orientation_weight)
        posture = solver.add_joints_task()
        posture.set_joints({n: q0.get(n, 0.0) for n in ARM_JOINTS[side]})
        posture.configure("posture", "soft", 1e-6)
        for _ in range(iterations):
            solver.solve(True)
            robot.update_kinematics()
        F = robot.get_T_world_frame(f"{side}_mop_head")
        err = float(np.linalg.norm(F[:3, 3] - T[:3, 3]) + 0.1 * np.linalg.norm(F[:3, :3] - T[:3, :3]))
        return {n: float(robot.get_joint(n)) for n in robot.joint_names()}, err


@lru_cache(maxsize=1)
def mop_posture() -> Posture:
    """Both pads flat on the floor side by side ahead of the base (solved once per process)."""
    targets = {"l": head_pose(MOP_X_M, MOP_Y_M, MOP_Z_M), "r": head_pose(MOP_X_M, -MOP_Y_M, MOP_Z_M)}
    return WholeBody().solve(targets, lift_m=MOP_LIFT_M, restarts=16)


@lru_cache(maxsize=2)
def maneuver_postures(side: str = "r") -> tuple[Posture, Posture]:
    """The maneuver's fixed postures for the mop on ``side`` (``r`` or ``l``), solved once per
    process: both pads on the floor with the lift at the bottom, and the same with the other
    pad tucked 0.30 m up and back to ``TUCK_X_M``."""
    wb = WholeBody()
    targets = {"l": head_pose(MOP_X_M, MOP_Y_M, MOP_Z_M), "r": head_pose(MOP_X_M, -MOP_Y_M, MOP_Z_M)}
    low = wb.solve(targets, lift_m=0.0, seed_q=mop_posture().q)
    other, sign = ("l", 1.0) if side == "r" else ("r", -1.0)
    # straight back and up from where it mops, over the base's side, not out past it
    tucked = wb.solve({other: head_pose(TUCK_X_M, sign * MOP_Y_M, 0.30)}, lift_m=0.0, seed_q=low.q)
    return low, tucked


def _arm_frames(side: str) -> list[str]:
    return [*(f"{side}_link_{i}" for i in range(1, 7)), f"{side}_flange", f"{side}_mop_head"]


def _sampled(T: list[np.ndarray], per_link: int) -> np.ndarray:
    """Points along the chain of frames ``T`` (the last: the mop head, its pad's far face)."""
    pts = np.array([t[:3, 3] for t in T[:-1]] + [T[-1][:3, 3] + MOP_PAD_SIZE[2] * T[-1][:3, 2]])
    t = np.arange(per_link) / per_link  # (linspace without its end point)
    along = pts[:-1, None, :] + t[None, :, None] * (pts[1:] - pts[:-1])[:, None, :]
    return np.vstack([along.reshape(-1, 3), pts[-1:]])


def arm_points(wb: WholeBody, q: dict[str, float], side: str, per_link: int = 5) -> np.ndarray:
    """Points along one arm and its mop, shoulder to pad (each link sampled ``per_link`` times)."""
    return _sampled(wb.frames(q, _arm_frames(side)), per_link)


def both_arm_points(wb: WholeBody, q: dict[str, float], per_link: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """:func:`arm_points` of the left and the right arm, from one kinematics update."""
    T = wb.frames(q, [*_arm_frames("l"), *_arm_frames("r")])
    n = len(T) // 2
    return _sampled(T[:n], per_link), _sampled(T[n:], per_link)


def arm_clearance_m(wb: WholeBody, q: dict[str, float]) -> float:
    """Smallest 3-D distance between the two arms (with their mops), minus the link radii
    (0.045 m each side): the gap between their surfaces."""
    return points_gap_m(*both_arm_points(wb, q))


def points_gap_m(left: np.ndarray, right: np.ndarray) -> float:
    """:func:`arm_clearance_m` from the two arms' points (:func:`arm_points`), when they are at hand."""
    d = np.linalg.norm(left[:, None, :] - right[None, :, :], axis=-1)
    return float(d.min() - 2 * 0.045)
