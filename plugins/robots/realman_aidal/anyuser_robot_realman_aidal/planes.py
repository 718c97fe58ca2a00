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
(``carrying``): a floor job then lowers them first. The arm moves are
:class:`~anyuser_robot_realman_aidal.armmoves.ArmMoves`', the carried base's
:class:`~anyuser_robot_realman_aidal.carrydrive.CarriedDrive`'s.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from anyuser.errors import WorkPlaneError
from anyuser.robot import WorkPlane
from anyuser_robot_realman_aidal import parking as pk
from anyuser_robot_realman_aidal.armmoves import ArmMoves, carry_above_m, raised
from anyuser_robot_realman_aidal.bodies import PlanesBody
from anyuser_robot_realman_aidal.carrydrive import CarriedDrive
from anyuser_robot_realman_aidal.urdf_gen import LIFT_TRAVEL_M
from anyuser_robot_realman_aidal.wholebody import (
    MOP_X_M,
    MOP_Z_M,
)

log = logging.getLogger(__name__)

HEAD_FLOOR_TILT_RAD = math.radians(35)  # the head camera's tilt over the floor ahead
STAGING_ALT_M = (0.30, 0.60)  # other lengths of the straight approach, where 0.45 m has no way
EDGE_CLEAR_M = 0.05  # raising the arms: their reach ends this far before the table
WHERE_TOL_M = 0.15  # a table job's sketch centre within this of the table in front: its job
LEAVE_CLEAR_M = 0.18  # leaving a table: the raised pad's way down stays this far off its edge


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

    def __init__(self, robot: PlanesBody, table_params: dict[str, Any]):
        import sapien

        self.r = robot
        self.moves = ArmMoves(robot)
        self.drive = CarriedDrive(robot)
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
        x, y, yaw = self.r.base_pose()
        at = (round(x, 3), round(y, 3), round(yaw, 3))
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
                    self.moves.arms_room("raise the arms", but=v.table.name, table=v.table,
                                         clutter=self._clutter_of(v.table))
                except WorkPlaneError as exc:
                    log.info("photo from where the head is: %s", exc)
                else:
                    try:
                        self.moves.move_pads_to(q)
                    except WorkPlaneError as exc:  # stopped on the way: the photo from there
                        log.warning("raising the arms for the photo stopped: %s", exc)
                    finally:  # an e-stop too: the arms are up (part way), not on the floor
                        self.carrying = self.moves.arms_now()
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
        from anyuser_robot_realman_aidal.reachmap import lift_for_top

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
        prep = Prepared(plan, work, raised(q_table, work, start, above), above)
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
                    self.drive.route(v.at, staged.staging, top, v.table.name)
                    self.drive.route(staged.staging, staged.pose, top, v.table.name, straight=True)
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
                         halt_requested=lambda: r.halt_requested is not None and r.halt_requested())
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
        if self.carrying is None:
            self._clear_the_edge(v)  # pads down: back off until the arms' way up misses the top
        self.moves.arms_room("raise the arms", but=v.table.name, table=v.table,
                             clutter=self._clutter_of(v.table))
        try:
            # this table's carry posture, whatever the arms hold now (the floor's, a photo's raise)
            self.moves.move_pads_to(p.q_carry)
            self.carrying = self.moves.arms_now()
            self.drive.drive(p.plan.staging, v, p.above)
            self.drive.drive(p.plan.pose, v, p.above, straight=True)
            # the arm work where the base did stop (within the drive's tracking of the plan)
            work = self._work_at(v, r.base_pose())
            start = work.start_point()
            log.debug("the pad goes down at %s (%d reach cells too near the clutter for the right arm)",
                      np.round(start, 3), work.cells_near_clutter)
            q_table = work.arm_q(start)
            self.moves.move_pads_to(raised(q_table, work, start, p.above))
            self.moves.move_pads_to(q_table, allow={*work.table.top_names})
        finally:
            self.carrying = self.moves.arms_now()  # stopped on the way: where the arms are is known
        work.begin(start, {**q_table, **self.moves.arms_now()})  # from where the arms are
        self.work, self.plan, self.carrying = work, p.plan, None
        self._prepared = None

    def _leave(self) -> None:
        r = self.r
        if self.work is not None:
            work, v = self.work, self._view
            q = work.q()
            pad = np.asarray(work.planar.cmd_xy, float)
            above = carry_above_m(work.table.clutter)
            q_up = raised(q, work, pad, above)
            try:
                self.moves.move_pads_to(q_up, allow={*work.table.top_names})
            except BaseException:  # still parked: the table work goes on from where the arms are
                work.begin(pad, {**work.q(), **self.moves.arms_now()})
                raise
            self.carrying = self.moves.arms_now()
            self.work = None
            # back away until the raised pad is clear of the edge by more than its way down to the
            # floor reaches ahead (the pads go down to MOP_X_M): it must not pass through the table
            pad_x = float(work.table.to_base(pad)[0])
            edge_x = pk.BASE_SIZE[0] / 2 + pk.TABLE_GAP_M
            b = max(pk.STAGING_M, max(pad_x, MOP_X_M) + LEAVE_CLEAR_M - edge_x)
            x, y, yaw = r.base_pose()
            back = (x - b * math.cos(yaw), y - b * math.sin(yaw), yaw)
            self.drive.drive(back, v, above, straight=True)
            self.plan = None
        if self.carrying is not None:
            self._back_off_table()  # arms up at a table it did not park at (a photo's, a failed park)
            x, y, yaw = r.base_pose()
            # (checked as it will stand: in the mop posture, arms and all, whatever it was before)
            if (why := r.refusal_at(x, y, yaw, stowed=False)) is not None:
                raise WorkPlaneError(f"cannot put the pads on the floor here: {why}")
            self.moves.arms_room("lower the arms")
            try:
                self.moves.move_pads_to(dict(r.posture.q))
            finally:
                self.carrying = None if self._pads_down() else self.moves.arms_now()
                if self.carrying is None:  # mopping now: the floor checks are the mop posture's
                    r.travel.stowed = False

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
            self.drive.drive((x - b * h[0], y - b * h[1], yaw), None, top, straight=True, table=table)

    def _clear_the_edge(self, v: TableView) -> None:
        """With the pads on the floor, back straight off (the floor translator's checked steps)
        until the arms' reach ends :data:`EDGE_CLEAR_M` before the table, so raising them passes
        nothing on its top."""
        r = self.r
        x, y, yaw = r.base_pose()
        ahead = pk.arms_box(x, y, yaw).intersection(v.table.footprint.buffer(EDGE_CLEAR_M))
        if ahead.is_empty:
            return
        h = np.array([math.cos(yaw), math.sin(yaw)])
        coords = np.asarray(getattr(ahead, "exterior", ahead).coords)
        near = min(float((p - [x, y]) @ h) for p in coords)
        back = pk.ARMS_BOX[1] - near
        if back > 0:
            out = r.move_step(-back)
            if out.refused:
                raise WorkPlaneError(f"too close to {v.table.name} to raise the arms, and cannot back off: "
                                     f"{out.reason}")

    def _pad_heights(self) -> np.ndarray:
        return np.array([p[2] for p in self.r.mop_heads_world().values()])

    def _pads_down(self) -> bool:
        return bool(np.all(np.abs(self._pad_heights() - MOP_Z_M) < 0.02))

    # -- motions ---------------------------------------------------------------------
    def _clutter_of(self, table: Any) -> tuple[Any, ...]:
        return tuple(c for c in self.r.table_clutter if table.footprint.contains(c.footprint.centroid))
