"""The iiwa translator (g_translate): AnyUser primitives → placo tool targets → SAPIEN drives.

The planar pose is the wiping pad's contact point on the table and the tool's heading in
the table plane. Every command is checked against the workspace (table bounds, reach,
keep-outs around clutter) before anything moves, and executed at no more than the
tool speed and yaw-rate caps and the joint velocity limits.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from anyuser.robot import ManeuverResult
from anyuser.sim.planar import PlanarToolLimits, PlanarToolRobot, PlanarToolTranslator, Translator
from anyuser_robot_kuka_iiwa.kinematics import JOINT_LIMITS_RAD, JOINT_NAMES, JOINT_VEL_RAD_S, ToolIK
from anyuser_robot_kuka_iiwa.urdf_gen import PAD_RADIUS_M, PAD_THICK_M, URDF_PATH

log = logging.getLogger(__name__)
_EXPECTED = {"table_top", "pedestal"}
TALL_MARGIN_M = 0.06  # more clearance around a tall object, which the wrist would brush


@dataclass(frozen=True)
class IiwaLimits:
    """Translator limits.

    Attributes:
        tool_speed_mps: Tool linear speed cap.
        yaw_rate_rps: Tool heading rate cap.
        reach_min_m: Closest horizontal distance of the pad to the base axis.
        reach_max_m: Farthest horizontal distance of the pad to the base axis.
        edge_margin_m: The pad centre stays this far inside the table edge.
        keepout_margin_m: Clearance the pad's edge keeps from clutter footprints (the pad's
            centre keeps this plus the pad's radius: a plan around a cup then never meets it
            closer than the robot's sensing stops for, d_safety_m 3 cm).
        press_m: How far below the table surface the pad is commanded (contact force).
        ik_tol_m: A target is unreachable if IK ends farther than this.
    """

    tool_speed_mps: float = 0.12
    yaw_rate_rps: float = 1.0
    reach_min_m: float = 0.20
    reach_max_m: float = 0.69
    edge_margin_m: float = PAD_RADIUS_M
    keepout_margin_m: float = 0.03
    press_m: float = 0.002
    ik_tol_m: float = 0.002


class IiwaRobot(PlanarToolRobot):
    """KUKA LBR iiwa 7 R800 with a wiping pad, beside a table, in SAPIEN.

    Args:
        world: A :class:`anyuser.sim.SimWorld` (one is made if omitted).
        scene: A :class:`anyuser.sim.tabletop.TabletopScene` in that world (one is built
            from ``seed`` if omitted).
        seed: Scene seed.
        start_xy: Where the pad starts on the table (default: table centre, near half).
        start_free: A ``start_xy`` the pad cannot be at (out of reach, off the top) becomes the
            nearest point where it can (the benchmark's start).
        base_xyz: Arm base position (the pedestal top).
        limits: Translator limits.
        control_dt_s: Control period; physics runs 4 substeps per period.
        cup_at: Put a cup here on the table.
        clutter: Number of seeded clutter objects (default: seeded, 1–3).
        table_size_xy: Table size (default: seeded).
        origin_xy: Where the arm's base stands (the table is 0.48 m ahead along +x);
            several robots can share one world this way.
        time_scale: Wall-clock seconds per simulated second of motion (0: as fast as the
            machine goes; 1: real time, as a served robot's users would see it).

    The planar primitives (``move_step``, ``rotate``, sensing, refusals, halting, pacing)
    are :class:`anyuser.sim.planar.PlanarToolTranslator`'s (``self.planar``, the robot's
    :meth:`translator`, :class:`anyuser.sim.planar.PlanarToolRobot`); this class brings placo
    and the SAPIEN drives (``_tick``, ``_stop_joints``).
    """

    name = "kuka_iiwa"

    def __init__(self, world: Any = None, scene: Any = None, *, seed: int = 0,
                 start_xy: tuple[float, float] | None = None,
                 base_xyz: tuple[float, float, float] | None = None,
                 limits: IiwaLimits | None = None, control_dt_s: float = 1 / 60,
                 cup_at: tuple[float, float] | None = None, clutter: int | None = None,
                 table_size_xy: tuple[float, float] | None = None,
                 origin_xy: tuple[float, float] = (0.0, 0.0), time_scale: float = 0.0,
                 start_free: bool = False):
        from anyuser.sim.tabletop import TableSensing, build_tabletop
        from anyuser.sim.world import SimWorld

        self.limits = limits or IiwaLimits()
        self.world = world or SimWorld(timestep_s=control_dt_s / 4)
        self.world.add_ground()
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        ox, oy = self.origin_xy
        self.scene = scene or build_tabletop(self.world, seed, center_xy=(ox + 0.48, oy), cup_at=cup_at,
                                                   clutter=clutter, size_xy=table_size_xy)
        top = self.scene.top_z_m
        # The base stands 25 cm above the table top on a pedestal beside it: reaching down,
        # the 0.8 m arm sweeps a band 0.20–0.69 m from its axis with the tool normal down
        # (the elbow's ±120° limit sets the inner edge, full stretch the outer one).
        self.base_xyz = base_xyz or (ox, oy, top + 0.25)
        self.world.add_box("pedestal", (self.base_xyz[0] - 0.02, self.base_xyz[1], self.base_xyz[2] / 2),
                           (0.09, 0.09, self.base_xyz[2] / 2), (0.25, 0.25, 0.28))
        self.art = self.world.load_urdf(str(URDF_PATH), stiffness=1e5, damping=2e3,
                                        max_velocity=dict(zip(JOINT_NAMES, JOINT_VEL_RAD_S, strict=True)))
        sapien = self.world.sapien
        self.art.set_root_pose(sapien.Pose(list(self.base_xyz)))
        self.joints = {j.name: j for j in self.art.get_active_joints()}
        self._order = [list(self.joints).index(n) for n in JOINT_NAMES]
        self._tip = next(link for link in self.art.get_links() if link.name == "tool_tip")
        self._robot_entities = {link.entity for link in self.art.get_links()}
        self.sensing = TableSensing(self.world, self.scene.top_z_m, self._robot_entities)
        T = np.eye(4)
        T[:3, 3] = self.base_xyz
        self.control_dt_s = control_dt_s
        self.substeps = max(1, round(control_dt_s / self.world.timestep_s))
        self.ik = ToolIK(T, control_dt_s)
        tc = self.scene.table.centroid
        top = self.scene.top_z_m
        self.photo_plane_z_m = float(self.scene.top_z_m)  # the overhead photo: on the table top
        self.camera = self.world.add_camera("overhead", width=640, height=480, fovy_deg=58.0,
                                            eye=(tc.x + 0.35, tc.y, top + 1.05), target=(tc.x, tc.y, top))
        # Polled every control tick; a worker sets it (e-stop, cancel) to halt within one tick.
        self.halt_requested: Callable[[], bool] = lambda: False
        self.tracking_errors_m: list[float] = []
        self.contacts: list[str] = []
        self.max_tool_speed_mps = 0.0
        L = self.limits
        self.planar = PlanarToolTranslator(
            PlanarToolLimits(L.tool_speed_mps, L.yaw_rate_rps, control_dt_s=control_dt_s,
                             tool_half_width_m=PAD_RADIUS_M, time_scale=float(time_scale)),
            allowed=self._workspace(), keepouts=self._keepouts(),
            sensing=self.sensing, tick=lambda xy: self._tick(self._target_xyz(xy)), halt=self._stop_joints,
            # the contact point as simulated; the heading is the tool's working direction (the
            # round pad wipes the same whatever its yaw about the normal)
            measured=lambda: self.tip_xyz()[:2], under_obstacle=self._under_obstacle,
            halt_requested=lambda: self.halt_requested is not None and self.halt_requested(),
            workspace_reason="workspace: outside the table or the arm's reach")
        c = self.allowed.centroid
        start = np.asarray(start_xy or (c.x, c.y), float)
        if start_free and start_xy is not None and not self.allowed.contains(shapely.Point(*start)):
            from shapely.ops import nearest_points

            q = nearest_points(self.allowed.buffer(-0.01), shapely.Point(*start))[0]
            start = np.array([q.x, q.y])
        try:
            self.reset(tuple(start), 0.0)
        except ValueError:
            if not start_free:
                raise
            # just out of the arm's reach: toward the middle of it, a centimetre at a time
            towards = np.array([c.x, c.y]) - start
            step = towards / max(float(np.hypot(*towards)), 1e-9) * 0.01
            for k in range(1, 21):
                try:
                    self.reset(tuple(start + k * step), 0.0)
                    break
                except ValueError:
                    continue
            else:
                raise

    def reset(self, xy: tuple[float, float], yaw_rad: float = 0.0) -> None:
        """Teleport the pad to ``xy`` on the table (IK from the seed posture), at rest."""
        from anyuser_robot_kuka_iiwa.kinematics import SEED_Q

        self.planar.place(xy, yaw_rad)
        self.ik.set_q(SEED_Q)
        q, err = self.ik.solve(self._target_xyz(self.planar.cmd_xy))
        if err > self.limits.ik_tol_m:
            raise ValueError(f"start {xy} is out of the arm's reach ({err * 1e3:.1f} mm)")
        self._set_qpos(q)
        self.world.step(self.substeps * 4)

    def scenery_footprints(self) -> list[Any]:
        """The clutter's footprints on the table (for plots and recordings)."""
        return [c.footprint for c in self.scene.clutter]

    @property
    def allowed(self) -> Any:
        """Where the pad centre may go: the table less its edge margin, within reach."""
        return self.planar.allowed

    @property
    def keepouts(self) -> list[Any]:
        """The clutter footprints grown by the keep-out margin."""
        return [k for _, k in self.planar.keepouts]

    @property
    def time_scale(self) -> float:
        return self.planar.limits.time_scale

    # -- geometry --------------------------------------------------------------------
    def workspace(self) -> Any:
        """Where the tool point may go (:class:`anyuser.robot.HasWorkspace`): the table within
        reach, minus the clutter's keep-outs (what the translator refuses)."""
        return self.planar.reachable()

    def _keepouts(self) -> list[tuple[str, Any]]:
        """Where the pad's centre may not go: each clutter footprint grown by the pad's radius and
        the margin its edge keeps, and a tall object's by at least the margin the wrist keeps
        (0.06 m more than the pad's margin: already wider than the pad)."""
        pad = self.limits.keepout_margin_m + PAD_RADIUS_M
        wrist = self.limits.keepout_margin_m + TALL_MARGIN_M
        names = [c.name for c in self.scene.clutter]
        return list(zip(names, self.scene.keepouts(pad, tall_margin_m=max(0.0, wrist - pad)), strict=True))

    def _workspace(self) -> Any:
        L = self.limits
        bx, by, _ = self.base_xyz
        annulus = shapely.Point(bx, by).buffer(L.reach_max_m).difference(
            shapely.Point(bx, by).buffer(L.reach_min_m))
        return self.scene.table.buffer(-L.edge_margin_m).intersection(annulus)

    def _target_xyz(self, xy: np.ndarray) -> np.ndarray:
        return np.array([xy[0], xy[1], self.scene.top_z_m - self.limits.press_m])

    def _set_qpos(self, q: np.ndarray) -> None:
        full = np.zeros(len(self.joints))
        full[self._order] = q
        self.art.set_qpos(full)
        self.art.set_qvel(np.zeros(len(full)))
        for name, v in zip(JOINT_NAMES, q, strict=True):
            self.joints[name].set_drive_target(float(v))
        self.ik.set_q(q)

    def _qpos(self) -> np.ndarray:
        return np.asarray(self.art.get_qpos())[self._order]

    def _tick(self, target_xyz: np.ndarray) -> None:
        """One control period: placo step toward the target, drive, physics substeps."""
        q_prev = self.ik.q()
        q = self.ik.step_toward(target_xyz, iterations=2)
        # placo bounds joint speed; clamp again so no command ever exceeds the caps.
        dq = np.clip(q - q_prev, -JOINT_VEL_RAD_S * self.control_dt_s, JOINT_VEL_RAD_S * self.control_dt_s)
        q = q_prev + dq
        self.ik.set_q(q)
        v = dq / self.control_dt_s
        for i, name in enumerate(JOINT_NAMES):
            self.joints[name].set_drive_target(float(q[i]))
            self.joints[name].set_drive_velocity_target(float(v[i]))
        before = self.tip_xyz()
        self.world.step(self.substeps)
        after = self.tip_xyz()
        self.max_tool_speed_mps = max(self.max_tool_speed_mps,
                                      float(np.linalg.norm(after[:2] - before[:2])) / self.control_dt_s)
        self.tracking_errors_m.append(float(np.linalg.norm(after - self.ik.fk()[:3, 3])))
        self._check_contacts()

    def _check_contacts(self) -> None:
        """Record anything the arm touches besides the table top (the pad's expected contact)
        and the pedestal it is bolted to."""
        self.contacts += self.world.touching(self._robot_entities, _EXPECTED)

    def tip_xyz(self) -> np.ndarray:
        return np.asarray(self._tip.entity_pose.p, float)

    # -- primitives: the planar translator's (PlanarToolRobot) ----------------------
    def translator(self) -> Translator:
        return self.planar

    def _under_obstacle(self) -> ManeuverResult:
        c = self.clearance_under()
        if c is None or c < PAD_THICK_M + 0.01:
            return ManeuverResult(False, 0.0, "no room under the object for the pad")
        return ManeuverResult(False, 0.0, "the wiping pad does not reach under table objects")

    # -- joint drive (anyuser.robot.HasJointDrive: what sim-ros2 serves as a ROS 2 arm) ---------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(JOINT_NAMES)

    @property
    def joint_velocity_limits(self) -> np.ndarray:
        return JOINT_VEL_RAD_S.copy()

    @property
    def urdf_path(self) -> str:
        return str(URDF_PATH)

    def T_world_base(self) -> np.ndarray:
        return self.ik.T_world_base.copy()

    def joint_positions(self) -> np.ndarray:
        return self._qpos()

    def drive_joints(self, q_target: np.ndarray, dt_s: float) -> str | None:
        """Toward ``q_target`` for ``dt_s`` in control ticks, each joint within its velocity cap and
        its limits, unpaced (the caller keeps time); a halt request stops it where it is; what the
        arm touches (besides the table top under the pad) is kept in ``contacts``."""
        q_goal = np.clip(np.asarray(q_target, float), -JOINT_LIMITS_RAD, JOINT_LIMITS_RAD)
        step = JOINT_VEL_RAD_S * self.control_dt_s
        for _ in range(max(1, round(dt_s / self.control_dt_s))):
            if self.halt_requested is not None and self.halt_requested():
                self.halt()
                return "halted"
            q_prev = self.ik.q()
            dq = np.clip(q_goal - q_prev, -step, step)
            q = q_prev + dq
            self.ik.set_q(q)
            for i, name in enumerate(JOINT_NAMES):
                self.joints[name].set_drive_target(float(q[i]))
                self.joints[name].set_drive_velocity_target(float(dq[i] / self.control_dt_s))
            self.world.step(self.substeps)
            self._check_contacts()
        return None

    def _stop_joints(self) -> None:
        """Hold the joints where they are (the translator's ``halt``)."""
        q = self._qpos()
        for name, v in zip(JOINT_NAMES, q, strict=True):
            self.joints[name].set_drive_target(float(v))
            self.joints[name].set_drive_velocity_target(0.0)
        self.ik.set_q(q)

