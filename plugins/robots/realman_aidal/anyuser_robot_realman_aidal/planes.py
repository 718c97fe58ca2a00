"""The AIDAL's two work planes: the floor it mops and the table it parks at
(:class:`anyuser.robot.HasWorkPlanes`).

On the floor the base drives (:class:`~anyuser_robot_realman_aidal.robot.AidalRobot`). A table
whose edge is in front of the base (:func:`.parking.find_table`) is a second plane: its height
is measured from the head depth camera, and the head camera (``head``), tilted down at it,
serves photos grounded on its top. A job on that plane parks the robot first
(:meth:`AidalPlanes.enter`): the lift rises for the measured height and the arms are carried
above the top, the base drives to the park pose at the table's nearest edge (squared to it,
straight in for the last :data:`.parking.STAGING_M`), and the right pad goes down; then the arm
work is :class:`~anyuser_robot_realman_aidal.tablework.TableWork`'s. A floor job after it backs
away and puts both pads back on the floor. Every motion here is capped (arm joints and lift at
80 % of their limits, the base at the floor translator's caps) and stopped by a contact or a
halt request; every base motion's swept shape is checked before it starts, and the arms' room
(walls and furniture within their reach) before they move between the floor and a table. A
refusal or a stop on the way leaves the robot where it stopped, with the arms' posture known
(``carrying``): a floor job then lowers them first.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from anyuser.errors import JobCancelled, WorkPlaneError
from anyuser.robot import WorkPlane
from anyuser_robot_realman_aidal import parking as pk
from anyuser_robot_realman_aidal.urdf_gen import LIFT_TRAVEL_M, LIFT_VEL_MPS
from anyuser_robot_realman_aidal.wholebody import (
    ARM_JOINTS,
    ARM_VEL_RAD_S,
    MOP_X_M,
    MOP_Z_M,
    WholeBody,
    head_pose,
)

log = logging.getLogger(__name__)

HEAD_FLOOR_TILT_RAD = math.radians(35)  # the head camera's tilt over the floor ahead
BACK_OFF_M = (0.25, 0.5, -0.15)  # where no turn is free, back off (or on) this far first, and retry
STAGING_ALT_M = (0.30, 0.60)  # other lengths of the straight approach, where 0.45 m has no way
WHERE_TOL_M = 0.15  # a table job's sketch centre within this of the table in front: its job
SHORT_M = 0.20  # a way this short may be driven along the heading, without turning to it
CAP_SHARE = 0.8  # arm and lift moves here run at this share of the joints' velocity limits
LEAVE_CLEAR_M = 0.18  # leaving a table: the raised pad's way down stays this far off its edge
LOW_M = 0.25  # furniture lower than this is below the arms but for the pads at the floor
MAX_RESIDUAL_RAD = 0.10  # after a pad move, the goal posture's joints are taken if this close
SETTLE_TICKS = 120  # at most 2 s more on a pad move's end, for joints the caps held back
ARRIVE_TOL_M = 0.08  # a pad move ending farther than this from its goal is stopped there (IK lost)
PAD_SPEED_MPS = 0.25  # the pads' speed while the arms move between the floor and a table
_JOINTS = (*ARM_JOINTS["r"], *ARM_JOINTS["l"], "lift")


@dataclass(frozen=True)
class TableView:
    """A table in front of the base, measured from where the base stood."""

    table: Any
    top_z_m: float
    at: tuple[float, float, float]


class Prepared(NamedTuple):
    """How the robot will work at a table it sees: park plan, arm work, start point, postures."""

    plan: pk.ParkPlan
    work: Any
    q_carry: dict[str, float]
    above: float


class AidalPlanes:
    """The floor and the table in front of the AIDAL, and moving between them.

    Args:
        robot: The :class:`~anyuser_robot_realman_aidal.robot.AidalRobot` (its world, joints,
            drive and refusals).
        table_params: Execution defaults of jobs on a table (``TABLE_PARAMS``).
    """

    def __init__(self, robot: Any, table_params: dict[str, Any]):
        import sapien

        self.r = robot
        self.table_params = dict(table_params)
        self.work: Any = None  # the TableWork while parked
        self.plan: pk.ParkPlan | None = None
        self.carrying: dict[str, float] | None = None  # the carry posture the arms hold
        self._view: TableView | None = None
        self._prepared: tuple[TableView, Prepared] | None = None
        head = robot.links["head_camera"].entity
        self._head = robot.world.scene.add_mounted_camera("head_photo", head, sapien.Pose(), 640, 480,
                                                          math.radians(58.0), 0.03, 12.0)
        from anyuser.sim.world import SimCamera

        self.head = SimCamera("head", self._head, robot.world)
        self._tilt(HEAD_FLOOR_TILT_RAD)

    # -- what there is ---------------------------------------------------------------
    def view(self) -> TableView | None:
        """The table in front of the base now, measured (cached while the base stays put)."""
        at = tuple(round(v, 3) for v in self.r.base_pose())
        if self._view is not None and self._view.at == at:
            return self._view
        if self.work is not None:  # parked: the table it works at
            return self._view
        table = pk.find_table(self.r.scene, at)
        if table is None:
            self._view = None
            return None
        top = pk.measured_top_m(self.r.sensors.points_world(), table.footprint)
        self._view = None if top is None else TableView(table, top, at)
        return self._view

    def planes(self) -> list[WorkPlane]:
        v = self.view()
        parked = self.work is not None
        on_floor = not parked and self.carrying is None  # pads down: a floor job needs no move first
        floor = WorkPlane("floor", 0.0, ("room",) if v is not None else ("room", "head"), active=on_floor)
        if v is None:
            return [floor]
        what = f"{v.table.name}, top measured at {v.top_z_m:.3f} m" + (" (parked)" if parked else "")
        return [floor, WorkPlane("table", v.top_z_m, ("head",), active=parked, params=self.table_params,
                                 detail=what)]

    def planned_workspace(self) -> Any:
        """The free top the right pad will reach at the table in front, once parked as planned
        (parked: the one it reaches); None: no table there.

        Raises:
            WorkPlaneError: The table cannot be worked at from here, and why.
        """
        if self.work is not None:
            return self.work.workspace()
        v = self.view()
        return None if v is None else self._prepare(v).work.workspace()

    # -- photos ----------------------------------------------------------------------
    def photo(self, camera: str, may_move: bool) -> tuple[bytes, Any, Any]:
        if camera == "room":
            return self.r.photo_png(), self.r.camera_model(), self.r.photo_depth_m()
        if camera != "head":
            raise WorkPlaneError(f"no camera {camera!r}: room, head", code="unknown_camera", field="camera")
        v = self.view()
        z = 0.0
        if v is not None:
            z = v.top_z_m
            if self.work is None and self.carrying is None and may_move:
                # look down at the table from the height the arms will work at (when they can)
                try:
                    q = self._prepare(v).q_carry
                    self._arms_room("raise the arms", but=v.table.name, table=v.table)
                except WorkPlaneError as exc:
                    log.info("photo from where the head is: %s", exc)
                else:
                    try:
                        self._move_pads_to(q)
                    except WorkPlaneError as exc:  # stopped on the way: the photo from there
                        log.warning("raising the arms for the photo stopped: %s", exc)
                    finally:  # an e-stop too: the arms are up (part way), not on the floor
                        self.carrying = self._arms_now()
            self._tilt(self._tilt_at(v))
        else:
            self._tilt(HEAD_FLOOR_TILT_RAD)
        self.head.capture()
        return self.head.png(), self.head.model(plane_z_m=z), self.head.depth_m()

    def _tilt(self, pitch_rad: float) -> None:
        import sapien

        p = float(np.clip(pitch_rad, math.radians(15), math.radians(80)))
        self._head.set_local_pose(sapien.Pose([0, 0, 0], [math.cos(p / 2), 0, math.sin(p / 2), 0]))

    def _tilt_at(self, v: TableView) -> float:
        """The tilt that looks at the middle of the table's near half (where the pad works)."""
        cam = np.asarray(self.r.links["head_camera"].entity.pose.p, float)
        if self.work is not None:
            c = self.work.allowed.centroid
            target = np.array([c.x, c.y])
        else:
            x, y, yaw = self.r.base_pose()
            ahead = pk.BASE_SIZE[0] / 2 + 0.45
            target = np.array([x, y]) + ahead * np.array([math.cos(yaw), math.sin(yaw)])
        d = float(np.hypot(*(target - cam[:2])))
        return math.atan2(cam[2] - v.top_z_m, max(d, 0.05))

    # -- moving between the planes ----------------------------------------------------
    def enter(self, name: str, where: Any = None) -> None:
        if name == "table":
            self._park(where)
        elif name == "floor":
            self._leave()
        else:
            raise WorkPlaneError(f"no work plane {name!r}: floor, table", field="plane")

    def _prepare(self, v: TableView) -> Prepared:
        """The park plan at this table, its arm work and postures (made once per view).

        Raises:
            WorkPlaneError: The table cannot be worked at from here, and why.
        """
        from anyuser_robot_realman_aidal.table import lift_for_top

        if self._prepared is not None and self._prepared[0] is v:
            return self._prepared[1]
        r = self.r
        plans = pk.park_plans(v.table, v.at, r.room, r.blocking)
        if isinstance(plans, str):
            raise WorkPlaneError(f"cannot park at {v.table.name}: {plans}")
        plan = self._drivable(plans, v)
        if not 0.0 <= lift_for_top(v.top_z_m) <= LIFT_TRAVEL_M:
            raise WorkPlaneError(f"{v.table.name}'s top at {v.top_z_m:.3f} m is beyond the lift's range")
        work = self._work_at(v, plan.pose)
        start = work.start_point()
        q_table = work.arm_q(start)
        above = carry_above_m(work.table.clutter)
        prep = Prepared(plan, work, _raised(q_table, work, start, above), above)
        self._prepared = (v, prep)
        return prep

    def _drivable(self, plans: list[pk.ParkPlan], v: TableView) -> pk.ParkPlan:
        """The first park plan the base can drive to from where it stands, arms carried (above
        the top by the most they may need: the tallest object + 6 cm)."""
        top = v.top_z_m + carry_above_m(self._clutter_of(v.table))
        first: WorkPlaneError | None = None
        for plan in plans:
            for back in (pk.STAGING_M, *STAGING_ALT_M):  # the straight approach, other lengths if need be
                x, y, yaw = plan.pose
                st = (x - back * math.cos(yaw), y - back * math.sin(yaw), yaw)
                staged = dataclasses.replace(plan, staging=st)
                try:
                    self._route(v.at, staged.staging, top, v.table.name)
                    self._route(staged.staging, staged.pose, top, v.table.name, straight=True)
                except WorkPlaneError as exc:
                    first = first or exc
                    continue
                return staged
        assert first is not None
        raise first

    def _work_at(self, v: TableView, pose: tuple[float, float, float]) -> Any:
        """The arm work at this table with the base at ``pose``."""
        from anyuser_robot_realman_aidal.tablework import ParkedTable, TableWork

        r = self.r
        top_names = frozenset({v.table.name, f"{v.table.name}_upper"})
        parked = ParkedTable(v.table.footprint, v.top_z_m, self._clutter_of(v.table), top_names,
                             (float(pose[0]), float(pose[1])), float(pose[2]), v.table.name)
        work = TableWork(r.world, r.art, parked, control_dt_s=r.control_dt_s, time_scale=r.time_scale,
                         halt_requested=lambda: bool(r.halt_requested and r.halt_requested()))
        if work.allowed.area < 0.01:
            raise WorkPlaneError(f"the right arm reaches no free part of {v.table.name}'s top from its edge")
        return work

    def _park(self, where: Any = None) -> None:
        r = self.r
        v = self.view()
        if v is not None and where is not None and not where.is_empty:
            # a sketch at this height, but on another table (a photo taken at it, the base since
            # moved): not this one's to wipe
            c = where.centroid
            if v.table.footprint.distance(c) > WHERE_TOL_M:
                raise WorkPlaneError(f"the sketch is on a table-height plane around ({c.x:.2f}, "
                                     f"{c.y:.2f}) m, not on {v.table.name} in front of the robot")
        if self.work is not None:
            return
        if v is None:
            table = pk.find_table(r.scene, r.base_pose())
            why = (f"no table within {pk.TABLE_RANGE_M:.1f} m in front of the base" if table is None
                   else f"the head camera does not see the top of {table.name}")
            raise WorkPlaneError(f"cannot work on a table: {why}")
        p = self._prepare(v)
        log.info("parking at %s (top %.3f m): pose %s", v.table.name, v.top_z_m, np.round(p.plan.pose, 3))
        self._arms_room("raise the arms", but=v.table.name, table=v.table)
        try:
            # this table's carry posture, whatever the arms hold now (the floor's, a photo's raise)
            self._move_pads_to(p.q_carry)
            self.carrying = self._arms_now()
            self._drive_carrying(p.plan.staging, v, p.above)
            self._drive_carrying(p.plan.pose, v, p.above, straight=True)
            # the arm work where the base did stop (within the drive's tracking of the plan)
            work = self._work_at(v, r.base_pose())
            start = work.start_point()
            q_table = work.arm_q(start)
            self._move_pads_to(_raised(q_table, work, start, p.above))
            self._move_pads_to(q_table, allow={*work.table.top_names})
        finally:
            self.carrying = self._arms_now()  # stopped on the way: where the arms are is known
        work.begin(start, {**q_table, **self._arms_now()})  # from where the arms are
        self.work, self.plan, self.carrying = work, p.plan, None
        self._prepared = None

    def _leave(self) -> None:
        r = self.r
        if self.work is not None:
            work, v = self.work, self._view
            q = work.q()
            pad = np.asarray(work.planar.cmd_xy, float)
            above = carry_above_m(work.table.clutter)
            q_up = _raised(q, work, pad, above)
            try:
                self._move_pads_to(q_up, allow={*work.table.top_names})
            except BaseException:  # still parked: the table work goes on from where the arms are
                work.begin(pad, {**work.q(), **self._arms_now()})
                raise
            self.carrying = self._arms_now()
            self.work = None
            # back away until the raised pad is clear of the edge by more than its way down to the
            # floor reaches ahead (the pads go down to MOP_X_M): it must not pass through the table
            pad_x = float(work.table.to_base(pad)[0])
            edge_x = pk.BASE_SIZE[0] / 2 + pk.TABLE_GAP_M
            b = max(pk.STAGING_M, max(pad_x, MOP_X_M) + LEAVE_CLEAR_M - edge_x)
            x, y, yaw = r.base_pose()
            back = (x - b * math.cos(yaw), y - b * math.sin(yaw), yaw)
            self._drive_carrying(back, v, above, straight=True)
            self.plan = None
        if self.carrying is not None:
            self._back_off_table()  # arms up at a table it did not park at (a photo's, a failed park)
            x, y, yaw = r.base_pose()
            if (why := r._refusal(r.footprint(x, y, yaw))) is not None:
                raise WorkPlaneError(f"cannot put the pads on the floor here: {why}")
            self._arms_room("lower the arms")
            try:
                self._move_pads_to(dict(r.posture.q))
            finally:
                self.carrying = None if self._pads_down() else self._arms_now()

    def _back_off_table(self) -> None:
        """With the arms up but not parked: back away from the table in front until the pads'
        way down to the floor clears its edge by :data:`LEAVE_CLEAR_M`."""
        r = self.r
        x, y, yaw = r.base_pose()
        table = pk.find_table(r.scene, (x, y, yaw))
        if table is None:
            return
        h = np.array([math.cos(yaw), math.sin(yaw)])
        ahead = pk.arms_box(x, y, yaw).intersection(table.footprint)
        if ahead.is_empty:
            return
        near = min(float((np.asarray(p) - [x, y]) @ h) for p in np.asarray(ahead.exterior.coords))
        b = MOP_X_M + pk.MOP_HALF_M + LEAVE_CLEAR_M - near
        if b > 0:
            top = float(self._pad_heights().min())
            self._drive_carrying((x - b * h[0], y - b * h[1], yaw), None, top, straight=True, table=table)

    def _pad_heights(self) -> np.ndarray:
        return np.array([p[2] for p in self.r.mop_heads_world().values()])

    def _pads_down(self) -> bool:
        return bool(np.all(np.abs(self._pad_heights() - MOP_Z_M) < 0.02))

    # -- motions ---------------------------------------------------------------------
    def _clutter_of(self, table: Any) -> tuple[Any, ...]:
        return tuple(c for c in self.r.table_clutter if table.footprint.contains(c.footprint.centroid))

    def _arms_now(self) -> dict[str, float]:
        q = self.r.joint_positions()
        return {n: q[n] for n in _JOINTS}

    def _arms_room(self, what: str, but: str | None = None, table: Any = None) -> None:
        """Refuse (WorkPlaneError) to move the arms between the floor and a table where their
        reach (:data:`.parking.ARMS_BOX` at every height) leaves the room or meets furniture
        (``but`` the table they go over; the floor pads must not be under its top, though)."""
        r = self.r
        arms = pk.arms_box(*r.base_pose())
        if table is not None and pk.pads_box(*r.base_pose()).intersects(table.footprint):
            raise WorkPlaneError(f"too close to {table.name} to raise the arms: the pads are under its top")
        if not r.room.contains(arms):
            raise WorkPlaneError(f"no room to {what} here: a wall is within the arms' reach")
        # near the floor the arms are only the pads and their sticks, inside the floor footprint
        # (free already): what is lower than LOW_M is not in their way
        low = {f.name for f in r.scene.obstacles() if f.height_m < LOW_M}
        for fname, fp in r.blocking:
            if fname != but and fname not in low and arms.intersects(fp):
                raise WorkPlaneError(f"no room to {what} here: {fname} is within the arms' reach")

    def _move_pads_to(self, target: dict[str, float], allow: set[str] | None = None) -> None:
        """Both pads along straight lines (base frame) to where ``target`` has them while the lift
        travels to its value, solved with placo each tick (:class:`PadStream`), at
        :data:`PAD_SPEED_MPS` and within the joints' caps; then the last few millimetres and the
        branch in joint space. Halted or stopped by a contact as :meth:`_move_joints`."""
        from anyuser_robot_realman_aidal.arms import PadStream

        r = self.r
        q0 = {**self._arms_now(), "base_x": 0.0, "base_y": 0.0, "base_yaw": 0.0}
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
        q_prev = {k: q0[k] for k in _JOINTS}
        t0 = time.monotonic()
        # the line's n periods, then up to SETTLE_TICKS more on its end while a capped joint
        # still lags behind (near a wrist singularity the IK asks for more than the caps give)
        for k in range(1, n + SETTLE_TICKS + 1):
            _pace(r, t0, k - 1)
            if r.halt_requested is not None and r.halt_requested():
                r.set_joint_targets(self._arms_now())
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
            for name in _JOINTS:
                r.joints[name].set_drive_target(q[name])
                r.joints[name].set_drive_velocity_target((q[name] - q_prev[name]) / dt)
            q_prev = q
            r.world.step(r.substeps)
            if hit := r.contacts_now(expected):
                r.set_joint_targets(self._arms_now())
                raise WorkPlaneError(f"the arms touched {hit[0]} while moving")
            if k >= n and lag <= 0.01:
                break
        reached = {s: wb.fk({**q_prev, "base_x": 0.0, "base_y": 0.0, "base_yaw": 0.0}, f"{s}_mop_head")[:3, 3]
                   for s in ends}
        off = max(float(np.linalg.norm(reached[s] - ends[s])) for s in ends)
        residual = max(abs(target[j] - q_prev[j]) for j in _JOINTS)
        if off > ARRIVE_TOL_M and residual > MAX_RESIDUAL_RAD:  # not there, and not close in joints
            r.set_joint_targets(self._arms_now())
            raise WorkPlaneError(f"the arms did not reach their posture ({off * 100:.0f} cm off): stopped")
        log.debug("pads moved in %d ticks (%s → %s); joint residual to the goal posture %.3f rad", n,
                  {s: np.round(v, 3).tolist() for s, v in starts.items()},
                  {s: np.round(v, 3).tolist() for s, v in ends.items()}, residual)
        if residual <= MAX_RESIDUAL_RAD:
            self._move_joints(target, allow)
        else:  # the pads are there on another IK branch: a joint-space swing to it would sweep wide
            for name in _JOINTS:
                r.joints[name].set_drive_velocity_target(0.0)
            r.world.step(r.substeps * 6)

    def _move_joints(self, target: dict[str, float], allow: set[str] | None = None) -> None:
        """Arms and lift to ``target`` in joint space at :data:`CAP_SHARE` of their caps; halted
        (JobCancelled) or stopped by a contact (WorkPlaneError) on the tick it happens."""
        r = self.r
        q0 = self._arms_now()
        dq = np.array([target[n] - q0[n] for n in _JOINTS])
        caps = np.array([*ARM_VEL_RAD_S, *ARM_VEL_RAD_S, LIFT_VEL_MPS]) * CAP_SHARE
        dt = r.control_dt_s
        n = max(1, math.ceil(float(np.max(np.abs(dq) / caps)) / dt))
        vel = dq / (n * dt)
        expected = {"ground", *(allow or set())}
        t0 = time.monotonic()
        for k in range(1, n + 1):
            _pace(r, t0, k - 1)
            if r.halt_requested is not None and r.halt_requested():
                r.set_joint_targets(self._arms_now())
                raise JobCancelled("halted while moving the arms")
            for i, name in enumerate(_JOINTS):
                r.joints[name].set_drive_target(q0[name] + dq[i] * k / n)
                r.joints[name].set_drive_velocity_target(float(vel[i]))
            r.world.step(r.substeps)
            hit = r.contacts_now(expected)
            if hit:
                r.set_joint_targets(self._arms_now())
                raise WorkPlaneError(f"the arms touched {hit[0]} while moving")
        for name in _JOINTS:
            r.joints[name].set_drive_velocity_target(0.0)
        r.world.step(r.substeps * 6)

    def _drive_carrying(self, goal: tuple[float, float, float], v: TableView | None, above: float,
                        straight: bool = False, table: Any = None) -> None:
        """The base to ``goal`` with the arms carried (the pads ``above`` the table's top; with no
        view, ``above`` is their height), along :meth:`_route` from where it is (each motion
        checked again before it starts)."""
        table = v.table if v is not None else table
        name = table.name if table is not None else "the table"
        top = (v.top_z_m if v is not None else 0.0) + above  # the carried pads' height
        for kind, val in self._route(self.r.base_pose(), goal, top, name, straight):
            if kind == "turn":
                self._turn(val, top, name)
            else:
                self._go(val, top, name, under=name if kind == "go_under" else None)

    def _route(self, start: tuple[float, float, float], goal: tuple[float, float, float], top: float,
               name: str, straight: bool = False) -> list[tuple[str, float]]:
        """The motions from ``start`` to ``goal`` with the arms carried (pads at ``top``): turn
        toward it (or away, backing to it: whichever needs the smaller turn, the other if that
        one is refused; a way under :data:`SHORT_M` may be driven along the heading), drive, turn
        to its heading; where no turn there is free, first back straight off (or drive on) by
        :data:`BACK_OFF_M` (a turn near furniture sweeps the carried arms' 0.8 m). ``straight``:
        along the heading only (in or out of the park pose, the base under the top's edge).
        Every motion's swept base and arms checked.

        Raises:
            WorkPlaneError: No way there, and what is in it (the first refusal met).
        """
        x, y, yaw = start
        if straight:
            gx, gy, _ = goal
            # the base is low enough to pass under the top: only the legs, at its corners, are
            # in the way, and a squared approach stays TABLE_GAP_M off the edge
            along = (gx - x) * math.cos(yaw) + (gy - y) * math.sin(yaw)
            steps: list[tuple[str, float]] = []
            if abs(along) > 0.01:
                self._check_go((x, y, yaw), along, top, name, under=name)
                steps.append(("go_under", along))
                x, y = x + along * math.cos(yaw), y + along * math.sin(yaw)
            self._check_turn((x, y, yaw), goal[2], top, name)
            return [*steps, ("turn", goal[2])]
        first: WorkPlaneError | None = None
        for back in (0.0, *BACK_OFF_M):  # negative: forward
            try:
                pre: list[tuple[str, float]] = []
                px, py = x, y
                if back:
                    self._check_go((x, y, yaw), -back, top, name)
                    pre = [("go", -back)]
                    px, py = x - back * math.cos(yaw), y - back * math.sin(yaw)
                return pre + self._ways((px, py, yaw), goal, top, name)
            except WorkPlaneError as exc:
                first = first or exc
        assert first is not None
        raise first

    def _ways(self, start: tuple[float, float, float], goal: tuple[float, float, float], top: float,
              name: str) -> list[tuple[str, float]]:
        """:meth:`_route`'s turn, drive and turn from ``start`` (no backing off first)."""
        x, y, yaw = start
        gx, gy, gyaw = goal
        d = math.hypot(gx - x, gy - y)
        steps: list[tuple[str, float]] = []
        if d > 0.01:
            bearing = math.atan2(gy - y, gx - x)
            ways = sorted(((bearing, d), (bearing + math.pi, -d)),
                          key=lambda w: abs(math.remainder(w[0] - yaw, math.tau)))
            if d < SHORT_M:  # last: no turn, the goal's share along the heading (off by the rest)
                ways.append((yaw, d * math.cos(bearing - yaw)))
            for i, (face, dist) in enumerate(ways):
                try:
                    self._check_turn((x, y, yaw), face, top, name)
                    self._check_go((x, y, face), dist, top, name)
                except WorkPlaneError:
                    if i == len(ways) - 1:
                        raise
                    continue
                steps += [("turn", face), ("go", dist)]
                yaw = face
                x, y = x + dist * math.cos(face), y + dist * math.sin(face)
                break
        self._check_turn((x, y, yaw), gyaw, top, name)
        steps.append(("turn", gyaw))
        return steps

    def _check_turn(self, pose: tuple[float, float, float], yaw_goal: float, top: float, name: str) -> float:
        x, y, yaw = pose
        dth = math.remainder(yaw_goal - yaw, math.tau)
        k = max(1, math.ceil(abs(dth) / math.radians(10)))
        self._check([self._carry_shape(x, y, yaw + dth * i / k) for i in range(k + 1)], top, name)
        return dth

    def _check_go(self, pose: tuple[float, float, float], d: float, top: float, name: str,
                  under: str | None = None) -> None:
        x, y, yaw = pose
        nx, ny = x + d * math.cos(yaw), y + d * math.sin(yaw)
        self._check([self._carry_shape(x, y, yaw), self._carry_shape(nx, ny, yaw)], top, name, hull=True,
                    under=under)

    def _turn(self, yaw_goal: float, top: float, name: str) -> None:
        r = self.r
        dth = self._check_turn(r.base_pose(), yaw_goal, top, name)
        if abs(dth) < 1e-3:
            return
        ticks = max(1, math.ceil(abs(dth) / (r.limits.w_max_rps * r.control_dt_s) - 1e-9))
        self._result(r._drive(0.0, dth / (ticks * r.control_dt_s), ticks), name)

    def _go(self, d: float, top: float, name: str, under: str | None = None) -> None:
        r = self.r
        self._check_go(r.base_pose(), d, top, name, under)
        ticks = max(1, math.ceil(abs(d) / (r.limits.v_max_mps * r.control_dt_s) - 1e-9))
        self._result(r._drive(d / (ticks * r.control_dt_s), 0.0, ticks), name)

    def _carry_shape(self, x: float, y: float, yaw: float) -> tuple[Any, Any]:
        return pk.base_box(x, y, yaw), pk.arms_box(x, y, yaw)

    def _check(self, shapes: list[tuple[Any, Any]], top: float, name: str, hull: bool = False,
               under: str | None = None) -> None:
        """Refuse (WorkPlaneError) a carried motion whose base leaves the room or meets anything
        but floor items, or whose arms (pads at ``top``) meet anything taller than they are."""
        import shapely

        r = self.r
        base = shapely.union_all([b for b, _ in shapes])
        arms = shapely.union_all([a for _, a in shapes])
        if hull:
            base, arms = base.convex_hull, arms.convex_hull
        if not (r.room.contains(base) and r.room.contains(arms)):
            raise WorkPlaneError(f"cannot reach {name}: the way leaves the room")
        tall = {f.name for f in r.scene.obstacles() if f.height_m > top - 0.04}
        for fname, fp in r.blocking:
            if (base.intersects(fp) and fname != under) or (fname in tall and arms.intersects(fp)):
                raise WorkPlaneError(f"cannot reach {name}: {fname} is in the way")
        t = next((f for f in r.scene.furniture if f.name == under), None)
        if t is not None:  # under the top's edge: only its legs are in the base's way
            if any(base.intersects(leg) for leg in pk.table_legs(t)):
                raise WorkPlaneError(f"cannot reach {name}: a leg of {under} is in the way")

    def _result(self, why: str | None, name: str) -> None:
        if why is None:
            return
        if why.startswith("halted"):
            raise JobCancelled(why)
        raise WorkPlaneError(f"stopped on the way to {name}: {why}")


def _pace(r: Any, t0: float, k: int) -> None:
    """Wall ≥ ``time_scale`` × the k control periods simulated so far (a served robot's pace)."""
    if r.time_scale > 0:
        time.sleep(max(0.0, t0 + k * r.control_dt_s * r.time_scale - time.monotonic()))


def carry_above_m(clutter: tuple[Any, ...]) -> float:
    """How far above the top the pad is carried: :data:`.parking.CARRY_ABOVE_TOP_M`, or higher than
    the tallest thing on the table by 6 cm."""
    return max([pk.CARRY_ABOVE_TOP_M, *(c.height_m + 0.06 for c in clutter)])


def _raised(q: dict[str, float], work: Any, xy: Any, above: float) -> dict[str, float]:
    """``q`` with the right pad ``above`` the table at ``xy``: solved upward in small steps,
    each from the last, so the arm stays on its IK branch and the move between is short."""
    bx, by = work.table.to_base(np.asarray(xy, float))
    wb = WholeBody()
    qk = dict(q)
    for z in np.linspace(0.0, above, 8)[1:]:
        qk, _ = wb._solve_arm("r", head_pose(bx, by, work.pad_z_m + z), qk, 60)
    return {n: qk[n] if n in ARM_JOINTS["r"] else q[n] for n in _JOINTS}

