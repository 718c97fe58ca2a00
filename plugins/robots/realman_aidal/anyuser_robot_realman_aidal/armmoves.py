"""The AIDAL's arms and lift moving between the floor and a table (:mod:`.planes` uses them):
both pads along straight lines while the lift travels, solved with placo every control tick,
capped, paced, stopped by a contact or a halt; and the room they need checked first.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from anyuser.errors import JobCancelled, WorkPlaneError
from anyuser_robot_realman_aidal import parking as pk
from anyuser_robot_realman_aidal.bodies import ArmBody
from anyuser_robot_realman_aidal.urdf_gen import LIFT_TRAVEL_M, LIFT_VEL_MPS
from anyuser_robot_realman_aidal.wholebody import ARM_JOINTS, ARM_VEL_RAD_S, WholeBody, head_pose

log = logging.getLogger(__name__)

CAP_SHARE = 0.8  # arm and lift moves here run at this share of the joints' velocity limits
LOW_M = 0.25  # furniture lower than this is below the arms but for the pads at the floor
MAX_RESIDUAL_RAD = 0.10  # after a pad move, the goal posture's joints are taken if this close
SETTLE_TICKS = 120  # at most 2 s more on a pad move's end, for joints the caps held back
ARRIVE_TOL_M = 0.08  # a pad move ending farther than this from its goal is stopped there (IK lost)
PAD_SPEED_MPS = 0.25  # the pads' speed while the arms move between the floor and a table
JOINTS = (*ARM_JOINTS["r"], *ARM_JOINTS["l"], "lift")
RAISE_ORIENTATION_WEIGHT = 0.01  # a carried pad may tilt: its height is what keeps it off the clutter


class ArmMoves:
    """The arm and lift moves of one AIDAL (:class:`~anyuser_robot_realman_aidal.robot.AidalRobot`:
    its joints, world, contacts, halt hook and pacing)."""

    def __init__(self, robot: ArmBody):
        self.r = robot

    def arms_now(self) -> dict[str, float]:
        q = self.r.joint_positions()
        return {n: q[n] for n in JOINTS}

    def arms_room(self, what: str, but: str | None = None, table: Any = None,
                  clutter: tuple[Any, ...] = ()) -> None:
        """Refuse (WorkPlaneError) to move the arms between the floor and a table where their
        reach (:data:`.parking.ARMS_BOX` at every height) leaves the room or meets furniture
        (``but`` the table they go over: the floor pads must not be under its top, though, nor
        anything standing on it, ``clutter``, within their reach)."""
        r = self.r
        arms = pk.arms_box(*r.base_pose())
        if table is not None and pk.pads_box(*r.base_pose()).intersects(table.footprint):
            raise WorkPlaneError(f"too close to {table.name} to raise the arms: the pads are under its top")
        for c in clutter:
            if arms.intersects(c.footprint):
                raise WorkPlaneError(f"no room to {what} here: {c.name} is within the arms' reach")
        if not r.room.contains(arms):
            raise WorkPlaneError(f"no room to {what} here: a wall is within the arms' reach")
        # near the floor the arms are only the pads and their sticks, inside the floor footprint
        # (free already): what is lower than LOW_M is not in their way
        low = {f.name for f in r.scene.obstacles() if f.height_m < LOW_M}
        for fname, fp in r.blocking:
            if fname != but and fname not in low and arms.intersects(fp):
                raise WorkPlaneError(f"no room to {what} here: {fname} is within the arms' reach")

    def move_pads_to(self, target: dict[str, float], allow: set[str] | None = None) -> None:
        """Both pads along straight lines (base frame) to where ``target`` has them while the lift
        travels to its value, solved with placo each tick
        (:class:`~anyuser_robot_realman_aidal.arms.PadStream`), at :data:`PAD_SPEED_MPS` and
        within the joints' caps; then the last few millimetres and the branch in joint space.
        Halted or stopped by a contact as :meth:`move_joints`."""
        from anyuser_robot_realman_aidal.arms import PadStream

        r = self.r
        q0 = {**self.arms_now(), "base_x": 0.0, "base_y": 0.0, "base_yaw": 0.0}
        wb = WholeBody()
        ends = {s: wb.fk(target, f"{s}_mop_head")[:3, 3] for s in ("l", "r")}
        starts = {s: wb.fk(q0, f"{s}_mop_head")[:3, 3] for s in ("l", "r")}
        streams = {s: PadStream(q0, r.control_dt_s, s, target) for s in ("l", "r")}
        lift0, lift1 = q0["lift"], target["lift"]
        dist = max(float(np.linalg.norm(ends[s] - starts[s])) for s in ends)
        dt = r.control_dt_s
        n = max(1, math.ceil(max(dist / PAD_SPEED_MPS, abs(lift1 - lift0) / (LIFT_VEL_MPS * CAP_SHARE)) / dt))
        caps = ARM_VEL_RAD_S * CAP_SHARE * dt
        expected = {"ground", *(allow or set())}
        q_prev = {k: q0[k] for k in JOINTS}
        t0 = time.monotonic()
        # the line's n periods, then up to SETTLE_TICKS more on its end while a capped joint
        # still lags behind (near a wrist singularity the IK asks for more than the caps give)
        for k in range(1, n + SETTLE_TICKS + 1):
            _pace(r, t0, k - 1)
            if r.halt_requested is not None and r.halt_requested():
                r.set_joint_targets(self.arms_now())
                raise JobCancelled("halted while moving the arms")
            f = min(1.0, k / n)
            lift = lift0 + (lift1 - lift0) * f
            q = {"lift": lift}
            lag = 0.0
            for s, st in streams.items():
                want = st.step(starts[s] + (ends[s] - starts[s]) * f, lift)
                q.update({j: q_prev[j] + float(np.clip(want[j] - q_prev[j], -c, c))
                          for j, c in zip(ARM_JOINTS[s], caps, strict=True)})
                st.set_q({j: q[j] for j in ARM_JOINTS[s]})  # on from what is commanded, capped
                head = np.asarray(st.robot.get_T_world_frame(f"{s}_mop_head"), float)[:3, 3]
                lag = max(lag, float(np.linalg.norm(head - ends[s])))
            for name in JOINTS:
                r.joints[name].set_drive_target(q[name])
                r.joints[name].set_drive_velocity_target((q[name] - q_prev[name]) / dt)
            q_prev = q
            r.world.step(r.substeps)
            if hit := r.contacts_now(expected):
                r.set_joint_targets(self.arms_now())
                raise WorkPlaneError(f"the arms touched {hit[0]} while moving")
            if k >= n and lag <= 0.01:
                break
        reached = {s: wb.fk({**q_prev, "base_x": 0.0, "base_y": 0.0, "base_yaw": 0.0}, f"{s}_mop_head")[:3, 3]
                   for s in ends}
        off = max(float(np.linalg.norm(reached[s] - ends[s])) for s in ends)
        residual = max(abs(target[j] - q_prev[j]) for j in JOINTS)
        if off > ARRIVE_TOL_M and residual > MAX_RESIDUAL_RAD:  # not there, and not close in joints
            r.set_joint_targets(self.arms_now())
            raise WorkPlaneError(f"the arms did not reach their posture ({off * 100:.0f} cm off): stopped")
        log.debug("pads moved in %d ticks (%s → %s); joint residual to the goal posture %.3f rad", n,
                  {s: np.round(v, 3).tolist() for s, v in starts.items()},
                  {s: np.round(v, 3).tolist() for s, v in ends.items()}, residual)
        if residual <= MAX_RESIDUAL_RAD:
            self.move_joints(target, allow)
        else:  # the pads are there on another IK branch: a joint-space swing to it would sweep wide
            for name in JOINTS:
                r.joints[name].set_drive_velocity_target(0.0)
            r.world.step(r.substeps * 6)

    def move_joints(self, target: dict[str, float], allow: set[str] | None = None) -> None:
        """Arms and lift to ``target`` in joint space at :data:`CAP_SHARE` of their caps; halted
        (JobCancelled) or stopped by a contact (WorkPlaneError) on the tick it happens."""
        r = self.r
        q0 = self.arms_now()
        dq = np.array([target[n] - q0[n] for n in JOINTS])
        caps = np.array([*ARM_VEL_RAD_S, *ARM_VEL_RAD_S, LIFT_VEL_MPS]) * CAP_SHARE
        dt = r.control_dt_s
        n = max(1, math.ceil(float(np.max(np.abs(dq) / caps)) / dt))
        vel = dq / (n * dt)
        expected = {"ground", *(allow or set())}
        t0 = time.monotonic()
        for k in range(1, n + 1):
            _pace(r, t0, k - 1)
            if r.halt_requested is not None and r.halt_requested():
                r.set_joint_targets(self.arms_now())
                raise JobCancelled("halted while moving the arms")
            for i, name in enumerate(JOINTS):
                r.joints[name].set_drive_target(q0[name] + dq[i] * k / n)
                r.joints[name].set_drive_velocity_target(float(vel[i]))
            r.world.step(r.substeps)
            hit = r.contacts_now(expected)
            if hit:
                r.set_joint_targets(self.arms_now())
                raise WorkPlaneError(f"the arms touched {hit[0]} while moving")
        for name in JOINTS:
            r.joints[name].set_drive_velocity_target(0.0)
        r.world.step(r.substeps * 6)


def _pace(r: Any, t0: float, k: int) -> None:
    """Wall ≥ ``time_scale`` × the k control periods simulated so far (a served robot's pace)."""
    if r.time_scale > 0:
        time.sleep(max(0.0, t0 + k * r.control_dt_s * r.time_scale - time.monotonic()))


def carry_above_m(clutter: tuple[Any, ...]) -> float:
    """How far above the top the pad is carried: :data:`.parking.CARRY_ABOVE_TOP_M`, or higher than
    the tallest thing on the table by 6 cm."""
    return max([pk.CARRY_ABOVE_TOP_M, *(c.height_m + 0.06 for c in clutter)])


def raised(q: dict[str, float], work: Any, xy: Any, above: float) -> dict[str, float]:
    """``q`` with the right pad ``above`` the table at ``xy``. The lift rises as far as its travel
    allows: the arms keep their posture, so no IK branch is lost (solving the arm upward fails
    for about one reach cell in eight, near its wrist's limits). The arm solves the rest upward
    in small steps, each from the last, so the move between is short."""
    out = {n: q[n] for n in JOINTS}
    by_lift = min(above, max(0.0, LIFT_TRAVEL_M - q["lift"]))
    out["lift"] = q["lift"] + by_lift
    if above - by_lift <= 1e-4:
        return out
    bx, by = work.table.to_base(np.asarray(xy, float))
    wb = WholeBody()
    qk = {**q, "lift": out["lift"]}
    for z in np.linspace(by_lift, above, 12)[1:]:
        qk, _ = wb._solve_arm("r", head_pose(bx, by, work.pad_z_m + z), qk, 60, RAISE_ORIENTATION_WEIGHT)
    return {n: qk[n] if n in ARM_JOINTS["r"] else out[n] for n in JOINTS}
