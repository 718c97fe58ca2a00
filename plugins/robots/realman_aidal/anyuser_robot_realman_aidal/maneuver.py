"""The under-obstacle mop maneuver: a placo whole-body sequence run in SAPIEN.

Short advance (the obstacle's edge 0.725 m ahead of the base's centre), lower the lift, tuck the
left arm, extend the right mop under the obstacle as far as the stick stays below the
measured free height, sweep it side to side, retract and back off. Every waypoint is a
placo posture solved once per maneuver; between waypoints the joints move linearly at
half their velocity caps. A contact with the scene aborts the sequence and retracts.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from anyuser.robot import ManeuverResult
from anyuser_robot_realman_aidal.bodies import ManeuverBody
from anyuser_robot_realman_aidal.body import EXPECTED_CONTACT, FRONT_X_M
from anyuser_robot_realman_aidal.urdf_gen import LIFT_VEL_MPS, MOP_PAD_SIZE
from anyuser_robot_realman_aidal.wholebody import (
    ARM_JOINTS,
    ARM_VEL_RAD_S,
    MOP_LIFT_M,
    MOP_X_M,
    MOP_Y_M,
    MOP_Z_M,
    Posture,
    WholeBody,
    head_pose,
    maneuver_postures,
)

log = logging.getLogger(__name__)
FLOOR_Z_M = 0.025
# the obstacle's edge after the advance, base frame: the body (the arm tucking in, the shoulders)
# stays this far from it whatever the pads' resting place; the pads go on from there
EDGE_X_M = 0.725
STICK_MARGIN_M = 0.03  # the stick and arm stay this far below the measured free height
SWEEPS_HALF_M = (0.10, 0.06, 0.03)  # widest lateral sweep (each way) that reaches and fits wins
LATERAL_M = (0.0, 0.04, -0.04, 0.08)  # pad offsets tried to pass between legs
REACHES_M = (0.40, 0.35, 0.30, 0.25, 0.20, 0.15, 0.10, 0.05)


@dataclass
class ManeuverLog:
    """What the last maneuver did (for reports and tests)."""

    clearance_m: float | None = None
    advance_m: float = 0.0
    planned_reach_m: float = 0.0
    measured_reach_m: float = 0.0
    stick_margin_m: float = 0.0
    sweep_m: float = 0.0
    side: str = "r"
    contacts: list[str] = field(default_factory=list)
    steps: list[str] = field(default_factory=list)


def _chain_points(wb: WholeBody, q: dict[str, float], side: str) -> np.ndarray:
    """Base-frame points along the arm from the elbow to the pad's top (the stick sampled)."""
    pts = [wb.fk(q, f"{side}_link_{i}")[:3, 3] for i in (3, 4, 5, 6)]
    flange = wb.fk(q, f"{side}_flange")[:3, 3]
    head = wb.fk(q, f"{side}_mop_head")
    top = head[:3, 3] + MOP_PAD_SIZE[2] * head[:3, 2]
    pts += [flange + t * (top - flange) for t in np.linspace(0, 1, 12)]
    return np.asarray(pts)


def _stick_margin(wb: WholeBody, q: dict[str, float], edge_x_m: float, clearance_m: float,
                  side: str = "r") -> float:
    """Free height minus the highest arm/stick point past the obstacle's edge (∞ if none)."""
    pts = _chain_points(wb, q, side)
    under = pts[pts[:, 0] > edge_x_m - 0.02]
    return math.inf if len(under) == 0 else float(clearance_m - under[:, 2].max())


def _floor_path(wb: WholeBody, start: Posture, a_xy: tuple[float, float], b_xy: tuple[float, float],
                step_m: float = 0.03, side: str = "r") -> list[Posture] | None:
    """One pad's postures from ``a_xy`` to ``b_xy`` on the floor (base frame), seeded in turn."""
    n = max(1, math.ceil(math.dist(a_xy, b_xy) / step_m))
    out, prev = [], start
    for k in range(1, n + 1):
        t = k / n
        xy = (a_xy[0] + t * (b_xy[0] - a_xy[0]), a_xy[1] + t * (b_xy[1] - a_xy[1]))
        # seeded only: a restart could land on another IK branch, and moving between
        # branches would swing the stick through whatever is around it
        p = wb.solve({side: head_pose(*xy, MOP_Z_M)}, lift_m=0.0, seed_q=prev.q, restarts=1, iterations=300)
        if not p.ok or max(abs(p.q[n] - prev.q[n]) for n in ARM_JOINTS[side]) > 0.6:
            return None
        out.append(p)
        prev = p
    return out


def _pad_free(wb: WholeBody, q: dict[str, float], points: np.ndarray, margin_m: float = 0.03,
              side: str = "r") -> bool:
    """No sensed point inside one pad's rectangle (grown by the margin)."""
    if len(points) == 0:
        return True
    T = np.linalg.inv(wb.fk(q, f"{side}_mop_head"))
    local = points @ T[:3, :3].T + T[:3, 3]
    hx, hy = MOP_PAD_SIZE[0] / 2 + margin_m, MOP_PAD_SIZE[1] / 2 + margin_m
    return not bool(np.any((np.abs(local[:, 0]) <= hx) & (np.abs(local[:, 1]) <= hy)))


def _move_to(robot: ManeuverBody, q_to: dict[str, float], log_: ManeuverLog, label: str) -> bool:
    """Joint-space move at half the caps; False if a contact stopped it."""
    q_from = robot.joint_positions()
    names = [n for n in q_to if n in q_from and not n.startswith("base_")]
    caps = {n: ARM_VEL_RAD_S[int(n[-1]) - 1] for s in ("l", "r") for n in ARM_JOINTS[s]}
    caps["lift"] = LIFT_VEL_MPS
    dur = max(abs(q_to[n] - q_from[n]) / (0.5 * caps.get(n, 1.0)) for n in names)
    ticks = max(1, math.ceil(dur / robot.control_dt_s))
    for k in range(1, ticks + 1):
        t = k / ticks
        robot.set_joint_targets({n: q_from[n] + t * (q_to[n] - q_from[n]) for n in names})
        robot.world.step(robot.substeps)
        if hit := robot.contacts_now(EXPECTED_CONTACT):  # any contact: an arm never presses on
            robot.contacts.extend(hit)
            log_.contacts.append(robot.contacts[-1])
            log_.steps.append(f"{label}: stopped by contact with {robot.contacts[-1]}")
            return False
    robot.world.step(robot.substeps * 10)  # settle
    log_.steps.append(label)
    return True


def _plan(wb: WholeBody, side: str, edge_x: float, clearance: float, legs: np.ndarray, lg: ManeuverLog
          ) -> tuple[str, Posture, Posture, float, list[Posture], list[list[Posture]]] | None:
    """The farthest reach (and the widest sweep there) of the mop on ``side`` under the obstacle
    that the IK reaches with the stick below the free height and the pad clear of what stands
    under it; None when none does."""
    low, tucked = maneuver_postures(side)
    sign = -1.0 if side == "r" else 1.0  # the pad's side of the base

    def fits(p: Posture) -> bool:
        return (_stick_margin(wb, p.q, edge_x, clearance, side) >= STICK_MARGIN_M
                and _pad_free(wb, p.q, legs, side=side))

    for reach, dy in itertools.product(REACHES_M, LATERAL_M):
        x, y = edge_x + reach - MOP_PAD_SIZE[0] / 2, sign * (MOP_Y_M - dy)
        # Cartesian path along the floor, one posture every 3 cm, each seeded by the last,
        # so the stick slides forward instead of swinging through joint space.
        path = _floor_path(wb, tucked, (MOP_X_M, sign * MOP_Y_M), (x, y), side=side)
        if path is None or not all(fits(p) for p in path):
            continue
        # Sweep each way as far as the arm reaches and nothing stands (a leg may stop one side).
        sides = []
        for way in (-1.0, 1.0):
            for half in SWEEPS_HALF_M:
                leg = _floor_path(wb, path[-1], (x, y), (x, y + way * half), side=side)
                if leg is not None and all(fits(p) for p in leg):
                    sides.append(leg)
                    lg.sweep_m += half
                    break
        return side, low, tucked, reach, path, sides
    return None


def _run(robot: ManeuverBody, wb: WholeBody, edge_x: float, found: tuple, advance: float,
         home: dict[str, float], lg: ManeuverLog) -> tuple[bool, str, bool]:
    """Carry out one planned maneuver and retract, whatever happened: (done, what stopped it,
    whether the mop had gone under the obstacle)."""
    side, low, tucked, reach, path, sweeps = found
    lg.side = side
    lg.planned_reach_m = reach
    lg.stick_margin_m = min(_stick_margin(wb, p.q, edge_x, lg.clearance_m or 0.0, side) for p in path)
    r = robot.move_step(advance) if advance > 1e-3 else None
    if r is not None and r.refused:
        return False, f"advance refused: {r.reason}", False
    lg.advance_m = advance
    mop, other = ("right", "left") if side == "r" else ("left", "right")
    went_under = False
    ok = (_move_to(robot, low.q, lg, "lower the lift")
          and _move_to(robot, tucked.q, lg, f"tuck the {other} arm"))
    if ok:
        went_under = True
        ok = all(_move_to(robot, p.q, lg, f"extend the {mop} mop") for p in path)
    if ok:
        T_base_world = np.linalg.inv(robot.T_world_base())
        head = T_base_world @ np.append(robot.mop_heads_world()[side], 1.0)
        lg.measured_reach_m = float(head[0] + MOP_PAD_SIZE[0] / 2 - edge_x)
        moves = [p for leg in sweeps for p in (*leg, *leg[::-1][1:], path[-1])]
        ok = all(_move_to(robot, p.q, lg, "sweep") for p in moves)
    failed = "" if ok else lg.steps[-1]  # what stopped it (the retract's steps come after)
    # retract whatever happened, along the same floor path: the mop back, the other arm down,
    # lift up, back off
    for p in path[::-1]:
        _move_to(robot, p.q, lg, f"retract the {mop} mop")
    _move_to(robot, low.q, lg, f"lower the {other} mop")
    _move_to(robot, home, lg, f"raise the lift to {MOP_LIFT_M:.2f} m")
    if advance > 1e-3:
        robot.move_step(-advance)
    return ok, failed, went_under


def under_obstacle(robot: ManeuverBody) -> ManeuverResult:
    """Run the maneuver on an :class:`AidalRobot` facing an obstacle it cannot pass under."""
    lg = ManeuverLog()
    robot.last_maneuver = lg
    gap = robot.range_ahead()
    clearance = robot.clearance_under()
    lg.clearance_m = clearance
    if gap is None or clearance is None:
        return ManeuverResult(False, 0.0, "nothing measured ahead to work under")
    if clearance < MOP_PAD_SIZE[2] + STICK_MARGIN_M:
        return ManeuverResult(False, 0.0, f"free height {clearance:.2f} m is below the mop pad")
    # Square up to the obstacle's face first, so its edge runs across the pads.
    tilt = robot.face_angle()
    if tilt is not None and abs(tilt) > math.radians(3):
        r = robot.rotate(tilt)
        lg.steps.append(f"square up {math.degrees(tilt):+.0f}°" + (" (refused)" if r.refused else ""))
        gap = robot.range_ahead() or gap
    advance = max(0.0, gap - (EDGE_X_M - FRONT_X_M))
    # What stands on the floor under the obstacle (legs, clutter), in the base frame the
    # robot will have after the advance: the pad must not sweep into any of it.
    pts = robot.sensors.points_base(robot.T_world_base())
    legs = pts[(pts[:, 2] > FLOOR_Z_M) & (pts[:, 2] < clearance - 0.01)] - [advance, 0.0, 0.0]
    wb = WholeBody()
    home = robot.posture.q
    edge_x = FRONT_X_M + gap - advance  # after the advance (nearer, where the gap was shorter)
    # the right mop first, else the left (a leg in front of one pad leaves the other's way free);
    # the left too when the right's way was stopped by a contact before the mop went under (the
    # left arm tucking in swung into a wall beside the robot: the right arm tucks away from it)
    failed = f"the mop cannot reach under {clearance:.2f} m of free height"
    for side in ("r", "l"):
        lg.sweep_m = 0.0  # the plan's own (a side given up leaves none of its sweep)
        found = _plan(wb, side, edge_x, clearance, legs, lg)
        if found is None:
            continue
        ok, failed, went_under = _run(robot, wb, edge_x, found, advance, home, lg)
        if ok:
            break
        failed = failed or "maneuver stopped"
        if went_under or "contact" not in failed:
            return ManeuverResult(False, 0.0, failed)
    else:
        return ManeuverResult(False, 0.0, failed)
    log.info("under-obstacle maneuver: reach %.2f m (planned %.2f), stick margin %.3f m",
             lg.measured_reach_m, lg.planned_reach_m, lg.stick_margin_m)
    return ManeuverResult(True, round(lg.measured_reach_m, 3), "")
