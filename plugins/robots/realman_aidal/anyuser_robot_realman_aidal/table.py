"""The stand-alone AIDAL table cell (robot ``realman_aidal_table``), and the right pad's reach map
at one table height, which every parked AIDAL uses.

The cell builds a seeded table with clutter and an overhead camera, parks the base facing it
and hands the arm work to :class:`anyuser_robot_realman_aidal.tablework.TableWork` (the right
arm wipes, the left arm yields, the arms keep their clearance). The two-plane
``realman_aidal`` parks at a household table by itself and uses the same ``TableWork``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import shapely

from anyuser.sim.planar import PlanarToolRobot, Translator
from anyuser_robot_realman_aidal.reachmap import lift_for_top, table_postures
from anyuser_robot_realman_aidal.tablework import TABLE_TOOL_WIDTH_M, ParkedTable, TableLimits, TableWork
from anyuser_robot_realman_aidal.urdf_gen import BASE_SIZE, URDF_PATH

__all__ = ["TABLE_TOOL_WIDTH_M", "AidalTableRobot", "TableLimits", "lift_for_top", "table_postures"]

TABLE_GAP_M = 0.03  # base front to the table's near edge


class AidalTableRobot(PlanarToolRobot):
    """The AIDAL parked at a SAPIEN table cell, wiping it with the right arm.

    Args:
        world: A :class:`anyuser.sim.SimWorld` (made if omitted).
        seed: Table layout seed.
        top_z_m: Table-top height.
        table_size_xy: Table size (depth along the robot's heading, width).
        clutter: Number of clutter objects (default: seeded).
        cup_at: Place a cup here (world x, y).
        start_xy: Initial pad position on the table.
        limits: Translator limits.
        control_dt_s: Control period (4 physics substeps each).
        origin_xy: Where the parked base stands (facing +x); the table is ahead of it.
        time_scale: Wall-clock seconds per simulated second of motion (0: as fast as the
            machine goes; 1: real time, as a served robot's users would see it).

    The primitives are ``self.work``'s translator's (:class:`anyuser.sim.planar.PlanarToolRobot`);
    the yielding left arm and the per-job figures are ``self.work``'s
    (:class:`~anyuser_robot_realman_aidal.tablework.TableWork`); this class builds the cell.
    """

    name = "realman_aidal_table"

    def __init__(self, world: Any = None, *, seed: int = 0, top_z_m: float = 0.72,
                 table_size_xy: tuple[float, float] = (0.7, 0.9), clutter: int | None = 0,
                 cup_at: tuple[float, float] | None = None, start_xy: tuple[float, float] | None = None,
                 limits: TableLimits | None = None, control_dt_s: float = 1 / 60,
                 origin_xy: tuple[float, float] = (0.0, 0.0), time_scale: float = 0.0):
        from anyuser.sim.tabletop import TOP_NAMES, build_tabletop
        from anyuser.sim.world import SimWorld

        self.world = world or SimWorld(timestep_s=control_dt_s / 4)
        self.world.add_ground()
        sx, sy = table_size_xy
        near_x = BASE_SIZE[0] / 2 + TABLE_GAP_M
        self.origin = np.asarray(origin_xy, float)
        ox, oy = self.origin
        self.scene = build_tabletop(self.world, seed, center_xy=(ox + near_x + sx / 2, oy - 0.30),
                                    size_xy=(sx, sy), top_z_m=top_z_m, clutter=clutter, cup_at=cup_at)
        self.art = self.world.load_urdf(str(URDF_PATH), stiffness=2e5, damping=2e4, force_limit=1e6)
        self._names = [j.name for j in self.art.get_active_joints()]
        self.control_dt_s = control_dt_s
        self.substeps = max(1, round(control_dt_s / self.world.timestep_s))
        # Polled every control tick; a worker sets it (e-stop, cancel) to halt within one tick.
        self.halt_requested: Callable[[], bool] = lambda: False
        table = ParkedTable(self.scene.table, self.scene.top_z_m, self.scene.clutter, TOP_NAMES,
                            (float(ox), float(oy)), 0.0)
        self.work = TableWork(self.world, self.art, table, limits=limits, control_dt_s=control_dt_s,
                              time_scale=time_scale,
                              halt_requested=lambda: (self.halt_requested is not None
                                                      and self.halt_requested()))
        tc = self.scene.table.centroid
        top = self.scene.top_z_m
        self.photo_plane_z_m = float(self.scene.top_z_m)  # the overhead photo: on the table top
        self.camera = self.world.add_camera("overhead", width=640, height=480, fovy_deg=58.0,
                                            eye=(tc.x + 0.35, tc.y, top + 1.1), target=(tc.x, tc.y, top))
        self.reset(start_xy or self.work.start_point())

    # -- what the cell shows ---------------------------------------------------------
    def scenery_footprints(self) -> list[Any]:
        """The clutter's footprints on the table (for plots and recordings)."""
        return [c.footprint for c in self.scene.clutter]

    def reset(self, xy: tuple[float, float], yaw_rad: float = 0.0, *,
              left_q: dict[str, float] | None = None) -> None:
        """Teleport the pad to ``xy`` on the table (the left arm tucked, or at ``left_q``: it
        yields back toward its tuck from there), at rest."""
        xy_a = np.asarray(xy, float)
        if not self.work.allowed.covers(shapely.Point(*xy_a)):
            raise ValueError(f"start {tuple(xy)} is outside the right arm's table workspace")
        q = self.work.arm_q(xy_a, left_q)
        qpos = np.zeros(len(self._names))
        for n, v in {**q, "base_x": self.origin[0], "base_y": self.origin[1]}.items():
            if n in self._names:
                qpos[self._names.index(n)] = v
        self.art.set_qpos(qpos)
        self.art.set_qvel(np.zeros(len(qpos)))
        for j, v in zip(self.art.get_active_joints(), qpos, strict=True):
            j.set_drive_target(float(v))
            j.set_drive_velocity_target(0.0)
        self.work.begin(xy_a, q, yaw_rad)
        self.world.step(self.substeps * 4)
        self.work.contacts.clear()

    # -- the work's state, as the cell's own ------------------------------------------
    @property
    def allowed(self) -> Any:
        return self.work.allowed

    @property
    def keepouts(self) -> list[Any]:
        return self.work.keepouts

    @property
    def planar(self) -> Any:
        return self.work.planar

    @property
    def left(self) -> Any:
        return self.work.left

    @property
    def limits(self) -> TableLimits:
        return self.work.limits

    @property
    def tool_footprint(self) -> Any:
        return self.work.tool_footprint

    @property
    def time_scale(self) -> float:
        return self.work.planar.limits.time_scale

    @property
    def tracking_errors_m(self) -> list[float]:
        return self.work.tracking_errors_m

    @property
    def arm_clearances_m(self) -> list[float]:
        return self.work.arm_clearances_m

    @property
    def clutter_clearances_m(self) -> list[float]:
        return self.work.clutter_clearances_m

    @property
    def contacts(self) -> list[str]:
        return self.work.contacts

    @property
    def max_tool_speed_mps(self) -> float:
        return self.work.max_tool_speed_mps

    def pad_xyz(self) -> np.ndarray:
        return self.work.pad_xyz()

    def workspace(self) -> Any:
        """Where the tool point may go (:class:`anyuser.robot.HasWorkspace`)."""
        return self.work.workspace()

    def start_metrics(self) -> None:
        self.work.start_metrics()

    def job_metrics(self) -> dict[str, float]:
        return self.work.job_metrics()

    # -- primitives: the table work's translator (PlanarToolRobot) ----------------------
    def translator(self) -> Translator:
        return self.work.translator
