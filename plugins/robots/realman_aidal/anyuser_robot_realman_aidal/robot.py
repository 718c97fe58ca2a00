"""The AIDAL translator: primitives → (v, ω) → dummy planar joints in SAPIEN, mops on the floor.

Each control period integrates (v, ω), clamped to the caps, into position targets with
velocity feed-forward on the dummy joints ``base_x``, ``base_y``, ``base_yaw``. The lift
and arms hold the placo mop posture (both pads flat on the floor ahead of the base), so
the pads stay on the floor while the base drives. A command whose swept footprint (base
and pads) leaves the room or overlaps furniture the robot cannot pass under, or whose arms'
elbows (wider than the footprint, 0.6-1.0 m up) meet a wall or what stands that high, is
refused before anything moves; a contact with the scene during motion stops the base at once.
Sensing is the rendered depth cameras (:mod:`.sensors`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely import affinity

from anyuser.polyline import wrap_rad
from anyuser.robot import Pose2D
from anyuser.sim.planar import PlanarToolRobot, Translator
from anyuser_robot_realman_aidal.bodies import WorkMode
from anyuser_robot_realman_aidal.body import EXPECTED_CONTACT, FRONT_X_M, ROBOT_HEIGHT_M, TABLE_PARAMS
from anyuser_robot_realman_aidal.floor import FloorDrive
from anyuser_robot_realman_aidal.travel import mop_elbows
from anyuser_robot_realman_aidal.urdf_gen import BASE_SIZE, MOP_PAD_SIZE, URDF_PATH
from anyuser_robot_realman_aidal.wholebody import MOP_X_M, MOP_Y_M, MOP_Z_M, mop_posture

FLOOR_Z_M = 0.025  # points below this are floor (rugs are 6 mm)
BASE_JOINTS = ("base_x", "base_y", "base_yaw")
# a drive that starts against something and backs off it may touch it this far on
CONTACT_OFF_M = 0.04
_EXPECTED_CONTACT = EXPECTED_CONTACT


@dataclass(frozen=True)
class BaseLimits:
    """Translator limits: the paper's 0.30 m/s, a yaw-rate cap, footprint margin."""

    v_max_mps: float = 0.30
    w_max_rps: float = 0.8
    footprint_margin_m: float = 0.02
    sensor_range_m: float = 3.0


class AidalRobot(PlanarToolRobot):
    """The Realman AIDAL dual-arm lifting mobile manipulator in a SAPIEN household scene.

    Args:
        world: A :class:`anyuser.sim.SimWorld` (made if omitted).
        scene: A :class:`anyuser.sim.household.HouseholdScene` (planned from
            ``category``/``seed`` and built if omitted).
        category: Scene category when planning one.
        seed: Scene seed.
        start: Start pose (x, y, yaw); default the scene's.
        limits: Translator limits.
        control_dt_s: Control period (4 physics substeps each).
        time_scale: Wall-clock seconds per simulated second while driving (0: as fast as the
            machine goes; 1: real time, as a served robot's users would see it).
        table_clutter: Seeded objects (cups, books, …) to stand on each table of the scene.
        start_free: Where the mop's footprint does not fit at ``start``, start at the nearest pose
            where the stowed robot does (:mod:`.travel`), pads up, facing ``start``: where a
            robot in a home would stand (the benchmark's start).
        start_at_mop: ``start`` is where the mop starts (the base a mop's distance behind it), as a
            task's start pose is the first point of its path (the benchmark's); where the base does
            not fit there, the base starts on ``start``.

    It works on two planes (:class:`anyuser.robot.HasWorkPlanes`, :mod:`.planes`): the floor,
    and a table in front of it, where it parks and wipes with the right arm while the left
    yields. What depends on the plane (the primitives, the tool, the free space) is the
    mode's (:attr:`mode`): :class:`~anyuser_robot_realman_aidal.floor.FloorDrive` on the floor,
    the parked :class:`~anyuser_robot_realman_aidal.tablework.TableWork` at a table.
    """

    name = "realman_aidal"

    def __init__(self, world: Any = None, scene: Any = None, *, category: str = "living_room",
                 seed: int = 0, start: tuple[float, float, float] | None = None,
                 limits: BaseLimits | None = None, control_dt_s: float = 1 / 60, time_scale: float = 0.0,
                 table_clutter: int = 0, start_free: bool = False, start_at_mop: bool = False):
        from anyuser.sim.household import plan_household
        from anyuser.sim.world import SimWorld
        from anyuser_robot_realman_aidal.sensors import DepthRig

        self.limits = limits or BaseLimits()
        self.world = world or SimWorld(timestep_s=control_dt_s / 4)
        if scene is None:
            scene = plan_household(category, seed)
            scene.build(self.world)
        self.scene = scene
        self.table_clutter = _clutter_tables(self.world, scene, table_clutter)
        self.art = self.world.load_urdf(str(URDF_PATH), stiffness=2e5, damping=2e4, force_limit=1e6)
        self.joints = {j.name: j for j in self.art.get_active_joints()}
        self._names = list(self.joints)
        self.links = {link.name: link for link in self.art.get_links()}
        self._robot_entities = {link.entity for link in self.art.get_links()}
        self.control_dt_s = control_dt_s
        self.time_scale = float(time_scale)
        self.substeps = max(1, round(control_dt_s / self.world.timestep_s))
        W, D = scene.room_xy
        self.room = shapely.box(0, 0, W, D)
        self.blocking = [(f.name, f.footprint) for f in scene.obstacles() if f.clearance_m < ROBOT_HEIGHT_M]
        # what stands as high as the mop posture's elbows beside the base (a desk's top, a cabinet;
        # a top on legs higher than them still stands on legs through their height)
        x0, x1, h, z0, _ = mop_elbows(self.limits.footprint_margin_m)
        self.tall = [(f.name, f.footprint) for f in scene.obstacles() if f.height_m > z0]
        self._elbows_local = shapely.box(x0, -h, x1, h)  # (base frame: placed per pose by elbows())
        self.posture = mop_posture()
        self.sensors = DepthRig(self.world, self.art, base_joints=BASE_JOINTS)
        self.max_v_cmd = 0.0
        self._drive_carry_s = 0.0  # (drive(): control time asked for and not yet a whole tick)
        self.max_w_cmd = 0.0
        self.contacts: list[str] = []
        self.mop_height_err_m = 0.0  # worst |pad height − commanded| seen while driving
        self.last_maneuver: Any = None  # the log of the last maneuver under an obstacle
        # Polled every control tick; a worker sets it (e-stop, cancel) to halt within one tick.
        self.halt_requested: Callable[[], bool] = lambda: False
        # The user's photo: a person at the room's south wall photographing the floor.
        self.camera = self.world.add_camera("room", width=640, height=480, fovy_deg=62.0,
                                            eye=scene.camera_eye, target=scene.camera_target)
        from anyuser_robot_realman_aidal.planes import AidalPlanes

        # on a table the robot parks at, a straight arrow means a sweep (docs/formats.md)
        from anyuser_robot_realman_aidal.travel import Travel

        self.planes = AidalPlanes(self, dict(TABLE_PARAMS))
        self.travel = Travel(self)
        self.floor = FloorDrive(self)
        x, y, yaw = start or scene.robot_start
        if start_at_mop:  # (where the base does not fit behind it: on it, the mop further on)
            bx, by = x - MOP_X_M * math.cos(yaw), y - MOP_X_M * math.sin(yaw)
            if self.fits_at(Pose2D(bx, by, yaw)):
                x, y = bx, by
        self.reset((x, y, yaw))
        if start_free:
            self.travel.start_free()

    photo_plane_z_m = 0.0  # the room camera's photo is grounded on the floor (CameraPhotos)

    def scenery_footprints(self) -> list[Any]:
        """The furniture's footprints on the floor and what stands on the tables (for plots and
        recordings)."""
        return [f.footprint for f in self.scene.obstacles()] + [c.footprint for c in self.table_clutter]

    def reset(self, pose: tuple[float, float, float], *, stowed: bool = False) -> None:
        """Teleport the base to a pose, at rest, holding the mop posture (or, ``stowed``, the
        pads up over the base)."""
        from anyuser_robot_realman_aidal.travel import stow_posture

        self._x, self._y, self._yaw = (float(v) for v in pose)
        self.planes.work = self.planes.plan = self.planes.carrying = None
        self.travel.stowed = stowed
        arms = stow_posture().q if stowed else self.posture.q
        q = {**arms, "base_x": self._x, "base_y": self._y, "base_yaw": self._yaw}
        self.set_joint_targets(q, teleport=True)
        self.world.step(self.substeps * 2)
        self.contacts.clear()
        self.sensors.forget()  # a teleport: what was seen from before is not where it was

    def set_joint_targets(self, q: dict[str, float], *, teleport: bool = False) -> None:
        """Drive targets (and with ``teleport`` the state) for the named joints."""
        if teleport:
            qpos = np.asarray(self.art.get_qpos()).copy()
            for name, v in q.items():
                qpos[self._names.index(name)] = v
            self.art.set_qpos(qpos)
            self.art.set_qvel(np.zeros(len(qpos)))
        for name, v in q.items():
            self.joints[name].set_drive_target(float(v))
            self.joints[name].set_drive_velocity_target(0.0)

    def joint_positions(self) -> dict[str, float]:
        return dict(zip(self._names, np.asarray(self.art.get_qpos()).tolist(), strict=True))

    # -- geometry --------------------------------------------------------------------
    def T_world_base(self) -> np.ndarray:
        return np.asarray(self.links["base_link"].entity.pose.to_transformation_matrix(), float)

    def mop_heads_world(self) -> dict[str, np.ndarray]:
        """World position of each pad's bottom-face centre."""
        return {s: np.asarray(self.links[f"{s}_mop_head"].entity.pose.p, float) for s in ("l", "r")}

    def footprint_half_width_m(self) -> float:
        """Half the mop footprint's width across the pads, with the margin."""
        return MOP_Y_M + MOP_PAD_SIZE[1] / 2 + self.limits.footprint_margin_m

    def footprint(self, x: float, y: float, yaw: float, *, stowed: bool | None = None) -> Any:
        """Base box and the pads ahead of it (plus margin) at a pose; stowed (now, or as
        ``stowed`` says), the disc everything of the robot stays in."""
        if self.travel.stowed if stowed is None else stowed:
            return self.travel.stowed_box(x, y, yaw)
        lx, ly, _ = BASE_SIZE
        m = self.limits.footprint_margin_m
        body = shapely.box(-lx / 2 - m, -ly / 2 - m, lx / 2 + m, ly / 2 + m)
        pads = shapely.box(lx / 2, -MOP_Y_M - MOP_PAD_SIZE[1] / 2 - m, FRONT_X_M + m,
                           MOP_Y_M + MOP_PAD_SIZE[1] / 2 + m)
        shape = body.union(pads)
        return affinity.translate(affinity.rotate(shape, yaw, origin=(0, 0), use_radians=True), x, y)

    def elbows(self, x: float, y: float, yaw: float) -> Any:
        """The mop posture's shoulders and elbows where they pass wider than :meth:`footprint`
        (:func:`~anyuser_robot_realman_aidal.travel.mop_elbows`: 0.6-1.0 m up), over the floor."""
        return affinity.translate(affinity.rotate(self._elbows_local, yaw, origin=(0, 0), use_radians=True),
                                  x, y)

    def refusal(self, shape: Any, *, arms: Any = None) -> str | None:
        """Why a footprint (shapely, on the floor) would be refused: it leaves the room or meets
        furniture the robot cannot pass under; ``arms`` (where the mop posture's elbows pass, as
        :meth:`elbows`), they leave the room or meet what stands as high as them; None: it fits
        (what every motion checks first)."""
        if not self.room.contains(shape):
            return "workspace: outside the room"
        for name, b in self.blocking:
            if shape.intersects(b):
                return f"collision: would hit {name}"
        if arms is not None:
            if not self.room.contains(arms):
                return "workspace: outside the room (the arms would meet the wall)"
            for name, b in self.tall:
                if arms.intersects(b):
                    return f"collision: the arms would hit {name}"
        return None

    def refusal_at(self, x: float, y: float, yaw: float, *, stowed: bool | None = None) -> str | None:
        """:meth:`refusal` of the robot standing at a pose, its arms too when they are in the mop
        posture (``stowed`` as :meth:`footprint` takes it)."""
        up = self.travel.stowed if stowed is None else stowed
        return self.refusal(self.footprint(x, y, yaw, stowed=up), arms=None if up else self.elbows(x, y, yaw))

    # -- control ---------------------------------------------------------------------
    def drive_ticks(self, v: float, w: float, ticks: int) -> str | None:
        """Integrate clamped (v, ω) for ``ticks`` periods. Returns why it stopped early (a
        contact, or ``halt_requested``: e-stop or cancel, checked every tick), else None."""
        v = max(-self.limits.v_max_mps, min(self.limits.v_max_mps, v))
        w = max(-self.limits.w_max_rps, min(self.limits.w_max_rps, w))
        self.max_v_cmd, self.max_w_cmd = max(self.max_v_cmd, abs(v)), max(self.max_w_cmd, abs(w))
        dt = self.control_dt_s
        t0 = time.monotonic()
        # a robot stopped against something may back off it: a straight drive away from every
        # point it touched before this motion is not stopped by those for its first centimetres
        before = set(self.contacts_now(_EXPECTED_CONTACT))
        free_ticks = math.ceil(CONTACT_OFF_M / max(abs(v), 1e-6) / dt) \
            if before and w == 0.0 and self._contacts_behind(v) else 0
        for k in range(ticks):
            if self.time_scale > 0:  # pace the simulation against the wall clock
                time.sleep(max(0.0, t0 + k * dt * self.time_scale - time.monotonic()))
            if self.halt_requested is not None and self.halt_requested():
                self.halt()
                return "halted: e-stop or cancel"
            self._yaw += w * dt
            vx, vy = v * math.cos(self._yaw), v * math.sin(self._yaw)
            self._x += vx * dt
            self._y += vy * dt
            for name, p, vel in zip(BASE_JOINTS, (self._x, self._y, self._yaw), (vx, vy, w), strict=True):
                self.joints[name].set_drive_target(p)
                self.joints[name].set_drive_velocity_target(vel)
            self.world.step(self.substeps)
            if self.planes.carrying is None and not self.travel.stowed:  # pads on the floor
                for head in self.mop_heads_world().values():
                    self.mop_height_err_m = max(self.mop_height_err_m, abs(head[2] - MOP_Z_M))
            if (hit := self.contacts_now(_EXPECTED_CONTACT)) and (k >= free_ticks or set(hit) - before):
                self.contacts.extend(hit)
                self.halt()
                return f"collision: contact with {self.contacts[-1]}"
        # Settle on the integrated pose (not the measured one: re-syncing to a lagging
        # measurement every step would accumulate the lag).
        for name in BASE_JOINTS:
            self.joints[name].set_drive_velocity_target(0.0)
        self.world.step(self.substeps)
        return None

    def _touching(self) -> bool:
        """Record and report contacts between the robot and anything but the floor."""
        hit = self.contacts_now(_EXPECTED_CONTACT)
        self.contacts.extend(hit)
        return bool(hit)

    def _contacts_behind(self, v: float) -> bool:
        """Every point the robot touches now lies behind it as it drives at ``v`` (ahead of the
        base's centre when it backs up, behind it when it goes forward)."""
        T = np.linalg.inv(self.T_world_base())
        xs = [float((T @ np.append(np.asarray(p.position, float), 1.0))[0])
              for c in self.world.contacts() if any(b.entity in self._robot_entities for b in c.bodies)
              and not all(b.entity in self._robot_entities or b.entity.name in _EXPECTED_CONTACT
                          for b in c.bodies)
              for p in c.points]
        return bool(xs) and all((x > 0) == (v < 0) for x in xs)

    def contacts_now(self, expected: set[str] | frozenset[str]) -> list[str]:
        """What the robot touches now, but the entities named in ``expected``."""
        return self.world.touching(self._robot_entities, expected)

    def commanded_base(self) -> tuple[float, float, float]:
        """The base pose the drive commands (x, y, yaw), integrated from (v, ω)."""
        return (self._x, self._y, self._yaw)

    def hold_base(self, pose: tuple[float, float, float]) -> None:
        """Command the base to stand at ``pose`` (x, y, yaw) now, at rest."""
        self._x, self._y, self._yaw = (float(v) for v in pose)
        for name, val in zip(BASE_JOINTS, (self._x, self._y, self._yaw), strict=True):
            self.joints[name].set_drive_target(val)
            self.joints[name].set_drive_velocity_target(0.0)
        self.world.step(self.substeps)

    # -- the mode it is in (floor drive, or table work parked at a table) ---------------
    @property
    def mode(self) -> WorkMode:
        """The parked table work at a table; else the floor drive."""
        return self.planes.work if self.planes.work is not None else self.floor

    def translator(self) -> Translator:
        """The primitives' translator: the mode's (:class:`anyuser.sim.planar.PlanarToolRobot`)."""
        return self.mode.translator

    # -- the work planes (HasWorkPlanes) ---------------------------------------------
    def work_planes(self) -> list[Any]:
        """The floor, and the table in front of the base when there is one (measured)."""
        return self.planes.planes()

    def enter_plane(self, name: str, *, where: Any = None) -> None:
        """Park at the table in front (``table``: the one ``where``, the job's sketch, is on), or
        leave it for the floor (``floor``)."""
        self.planes.enter(name, where)

    def photo(self, camera: str, *, may_move: bool = False) -> tuple[bytes, Any, Any]:
        """A photo from ``room`` (the floor) or ``head`` (tilted down at the table in front, and
        grounded on its top; the floor ahead when there is none)."""
        return self.planes.photo(camera, may_move)

    def table_workspace(self) -> Any:
        """The free top of the table in front that the right pad reaches once parked (planned;
        None: no table in front). Raises ``plane_unreachable`` when it cannot park there."""
        return self.planes.planned_workspace()

    @property
    def tool_footprint(self) -> Any:
        """The right pad's shape while parked at a table (None on the floor: the mop's width)."""
        return self.mode.tool_footprint

    def workspace(self) -> Any:
        """The table top the right pad reaches while parked (None on the floor)."""
        return self.mode.workspace()

    def start_metrics(self) -> None:
        self.mode.start_metrics()

    def job_metrics(self) -> dict[str, float]:
        """At a table: the arms' smallest clearances and the pad's tracking (:class:`TableWork`)."""
        return self.mode.job_metrics()

    # -- primitives ------------------------------------------------------------------
    def base_pose(self) -> tuple[float, float, float]:
        """The base's measured planar pose (x, y, yaw)."""
        q = np.asarray(self.art.get_qpos())
        x, y, yaw = (float(q[self._names.index(n)]) for n in BASE_JOINTS)
        return (x, y, wrap_rad(yaw))

    @property
    def depth_cameras(self) -> tuple[str, ...]:
        """The depth cameras it senses with (:class:`anyuser.robot.HasDepthCameras`)."""
        return tuple(self.sensors.cameras)

    def depth_image(self, name: str) -> tuple[Any, Any]:
        """A fresh depth picture of one of them, its own pixels blanked, and its model."""
        return self.sensors.depth_image(name)

    def drive(self, v_mps: float, w_rps: float, dt_s: float) -> str | None:
        """One velocity command on the floor (:class:`anyuser.robot.HasVelocityDrive`, what
        ``anyuser sim-ros2`` drives from ``cmd_vel``): (v, ω) clamped to the caps for ``dt_s`` in
        control ticks; refused, nothing moved, where the footprint would leave the room or meet
        furniture; stopped by a contact or a halt request like every motion."""
        if self.planes.work is not None:
            return "parked at a table: the base does not drive"
        self.travel.settle()
        # whole control ticks; the rest is carried to the next call, so the base covers v × the
        # time asked for over any number of calls (at 50 Hz: 0, 1 or 2 ticks of 1/60 s each)
        carry = self._drive_carry_s + max(0.0, float(dt_s))
        ticks = int(carry / self.control_dt_s + 1e-9)
        self._drive_carry_s = carry - ticks * self.control_dt_s
        if ticks == 0:
            return None
        v = max(-self.limits.v_max_mps, min(self.limits.v_max_mps, float(v_mps)))
        w = max(-self.limits.w_max_rps, min(self.limits.w_max_rps, float(w_rps)))
        t = ticks * self.control_dt_s
        yaw1 = self._yaw + w * t
        nx = self._x + v * t * math.cos((self._yaw + yaw1) / 2)
        ny = self._y + v * t * math.sin((self._yaw + yaw1) / 2)
        if v == 0.0 and w == 0.0:
            return None
        if (why := self.refusal_at(nx, ny, yaw1)) is not None:
            return why
        return self.drive_ticks(v, w, ticks)

    @property
    def tool_ahead_m(self) -> float:
        """On the floor the mop's centre is this far ahead of the base's (the executor takes the
        mop, not the base, along the drawing: :class:`anyuser.robot.HasToolAhead`); parked at a
        table the pose is the pad's own (0)."""
        return self.mode.tool_ahead_m

    def fits_at(self, pose: Pose2D) -> bool:
        """The mop's footprint (base and pads down) at ``pose`` inside the room and clear of the
        furniture the robot cannot pass under (what its translator would refuse)."""
        return self.refusal_at(pose.x_m, pose.y_m, pose.yaw_rad, stowed=False) is None

    # -- detours (anyuser.robot.HasFreeSpace, HasCorridorSensing, HasToolStow) --------------
    @property
    def body_radius_m(self) -> float:
        """The stowed robot as a disc (a detour is driven stowed)."""
        return self.travel.radius_m

    def free_space(self) -> Any:
        """On the floor: where the stowed robot fits (the room and its furniture); at a table:
        where the pad may go."""
        return self.mode.free_space()

    def clear_along_m(self, path_xy: Any) -> float | None:
        """On the floor, the corridor the footprint sweeps along ``path_xy`` against what the
        depth cameras see; at a table, the table translator's look ahead."""
        return self.mode.clear_along_m(path_xy)

    def stow_tool(self, stowed: bool) -> str | None:
        """Pads up over the base to travel (``stowed``), or down to mop (at a table: nothing to do)."""
        return self.mode.stow_tool(stowed)

    # -- sensing ---------------------------------------------------------------------
    def corridor_points(self) -> np.ndarray:
        """Base-frame points in the robot's lane ahead, above the floor, below its height."""
        pts = self.sensors.points_base(self.T_world_base())
        half = BASE_SIZE[1] / 2 + self.limits.footprint_margin_m
        keep = ((pts[:, 0] > BASE_SIZE[0] / 2) & (np.abs(pts[:, 1]) <= half)
                & (pts[:, 2] > FLOOR_Z_M) & (pts[:, 2] < ROBOT_HEIGHT_M)
                & (pts[:, 0] < FRONT_X_M + self.limits.sensor_range_m))
        return pts[keep]

    def range_ahead(self) -> float | None:
        """Distance from the pads' leading edge to the nearest thing in the lane (None: clear)."""
        pts = self.corridor_points()
        return None if len(pts) == 0 else float(pts[:, 0].min() - FRONT_X_M)

    def face_angle(self) -> float | None:
        """Yaw that squares the base to the nearest face ahead (a line fitted to it), or None."""
        pts = self.corridor_points()
        if len(pts) < 10:
            return None
        face = pts[pts[:, 0] <= pts[:, 0].min() + 0.06]
        if np.ptp(face[:, 1]) < 0.15:
            return None
        slope = np.polyfit(face[:, 1], face[:, 0], 1)[0]  # dx/dy along the face
        return float(-math.atan(slope))


def _clutter_tables(world: Any, scene: Any, n: int) -> tuple[Any, ...]:
    """``n`` seeded objects on each table of the scene (a top on legs at table height)."""
    from anyuser.sim.tabletop import clutter_on

    if n <= 0:
        return ()
    out: list[Any] = []
    for i, f in enumerate(scene.furniture):
        if f.kind in ("table", "desk") and f.clearance_m > 0:
            out += clutter_on(world, f.footprint, f.height_m, scene.seed * 1000 + i, n, prefix=f"{f.name}_")
    return tuple(out)
