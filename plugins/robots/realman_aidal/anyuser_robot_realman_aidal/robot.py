"""The AIDAL translator for the base: primitives → (v, ω) → dummy planar joints in SAPIEN.

Each control period integrates (v, ω), clamped to the caps, into position targets with
velocity feed-forward on the dummy joints ``base_x``, ``base_y``, ``base_yaw``. A command
whose end pose leaves the room or overlaps furniture the robot cannot pass under is
refused before anything moves. Sensing uses depth rays from the robot's front (the
geometry a forward depth camera sees) and upward rays for free height under furniture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely import affinity

from anyuser.robot import ManeuverResult, MotionResult, Pose2D
from anyuser_robot_realman_aidal.urdf_gen import BASE_SIZE, URDF_PATH

ROBOT_HEIGHT_M = 1.72


@dataclass(frozen=True)
class BaseLimits:
    """Translator limits: the paper's 0.30 m/s, a yaw-rate cap, footprint margin."""

    v_max_mps: float = 0.30
    w_max_rps: float = 0.8
    footprint_margin_m: float = 0.02
    sensor_range_m: float = 3.0


class AidalRobot:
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
    """

    name = "realman_aidal"

    def __init__(self, world: Any = None, scene: Any = None, *, category: str = "living_room",
                 seed: int = 0, start: tuple[float, float, float] | None = None,
                 limits: BaseLimits | None = None, control_dt_s: float = 1 / 60):
        from anyuser.sim.household import plan_household
        from anyuser.sim.world import SimWorld

        self.limits = limits or BaseLimits()
        self.world = world or SimWorld(timestep_s=control_dt_s / 4)
        if scene is None:
            scene = plan_household(category, seed)
            scene.build(self.world)
        self.scene = scene
        self.art = self.world.load_urdf(str(URDF_PATH), stiffness=2e5, damping=2e4, force_limit=1e6)
        self.joints = {j.name: j for j in self.art.get_active_joints()}
        self._names = list(self.joints)
        self._robot_entities = {link.entity for link in self.art.get_links()}
        self.control_dt_s = control_dt_s
        self.substeps = max(1, round(control_dt_s / self.world.timestep_s))
        W, D = scene.room_xy
        self.room = shapely.box(0, 0, W, D)
        self.blocking = [f.footprint for f in scene.obstacles() if f.clearance_m < ROBOT_HEIGHT_M]
        self.max_v_cmd = 0.0
        self.max_w_cmd = 0.0
        # The user's photo: a person at the room's south wall photographing the floor.
        self.camera = self.world.add_camera("room", width=640, height=480, fovy_deg=62.0,
                                            eye=scene.camera_eye, target=scene.camera_target)
        self.reset(start or scene.robot_start)

    def camera_model(self) -> Any:
        """The room camera's model, grounded on the floor."""
        return self.camera.model(plane_z_m=0.0)

    def photo_png(self) -> bytes:
        """A fresh photo from the room camera (the image users sketch on)."""
        self.camera.capture()
        return self.camera.png()

    def reset(self, pose: tuple[float, float, float]) -> None:
        """Teleport the base to a pose, at rest, with the arms folded and the lift down."""
        self._x, self._y, self._yaw = (float(v) for v in pose)
        q = np.zeros(len(self._names))
        home = {"l_joint_2": 0.6, "r_joint_2": 0.6, "l_joint_3": 1.6, "r_joint_3": 1.6}
        for name, v in {"base_x": self._x, "base_y": self._y, "base_yaw": self._yaw, **home}.items():
            q[self._names.index(name)] = v
        self.art.set_qpos(q)
        self.art.set_qvel(np.zeros(len(q)))
        for name, j in self.joints.items():
            j.set_drive_target(float(q[self._names.index(name)]))
            j.set_drive_velocity_target(0.0)
        self.world.step(self.substeps * 2)

    # -- helpers ---------------------------------------------------------------------
    def footprint(self, x: float, y: float, yaw: float) -> Any:
        lx, ly, _ = BASE_SIZE
        m = self.limits.footprint_margin_m
        box = shapely.box(-lx / 2 - m, -ly / 2 - m, lx / 2 + m, ly / 2 + m)
        return affinity.translate(affinity.rotate(box, yaw, use_radians=True), x, y)

    def _refusal(self, x: float, y: float, yaw: float) -> str | None:
        fp = self.footprint(x, y, yaw)
        if not self.room.contains(fp):
            return "workspace: outside the room"
        for f, b in zip(self.scene.obstacles(), self.blocking, strict=False):
            if fp.intersects(b):
                return f"collision: would hit {f.name}"
        return None

    def _drive(self, v: float, w: float, ticks: int) -> None:
        v = max(-self.limits.v_max_mps, min(self.limits.v_max_mps, v))
        w = max(-self.limits.w_max_rps, min(self.limits.w_max_rps, w))
        self.max_v_cmd, self.max_w_cmd = max(self.max_v_cmd, abs(v)), max(self.max_w_cmd, abs(w))
        dt = self.control_dt_s
        for _ in range(ticks):
            self._yaw += w * dt
            vx, vy = v * math.cos(self._yaw), v * math.sin(self._yaw)
            self._x += vx * dt
            self._y += vy * dt
            targets = (("base_x", self._x, vx), ("base_y", self._y, vy), ("base_yaw", self._yaw, w))
            for name, p, vel in targets:
                self.joints[name].set_drive_target(p)
                self.joints[name].set_drive_velocity_target(vel)
            self.world.step(self.substeps)
        for name in ("base_x", "base_y", "base_yaw"):
            self.joints[name].set_drive_velocity_target(0.0)
        self.world.step(self.substeps)

    # -- primitives ------------------------------------------------------------------
    def pose(self) -> Pose2D:
        q = np.asarray(self.art.get_qpos())
        return Pose2D(float(q[self._names.index("base_x")]), float(q[self._names.index("base_y")]),
                      math.remainder(float(q[self._names.index("base_yaw")]), math.tau))

    def move_step(self, d_m: float) -> MotionResult:
        d = float(d_m)
        nx, ny = self._x + d * math.cos(self._yaw), self._y + d * math.sin(self._yaw)
        if (why := self._refusal(nx, ny, self._yaw)) is not None:
            return MotionResult(0.0, d, refused=True, reason=why)
        ticks = max(1, math.ceil(abs(d) / (self.limits.v_max_mps * self.control_dt_s) - 1e-9))
        self._drive(d / (ticks * self.control_dt_s), 0.0, ticks)
        return MotionResult(d, d)

    def rotate(self, dtheta_rad: float) -> MotionResult:
        d = float(dtheta_rad)
        if (why := self._refusal(self._x, self._y, self._yaw + d)) is not None:
            return MotionResult(0.0, d, refused=True, reason=why)
        ticks = max(1, math.ceil(abs(d) / (self.limits.w_max_rps * self.control_dt_s) - 1e-9))
        self._drive(0.0, d / (ticks * self.control_dt_s), ticks)
        return MotionResult(d, d)

    def _rays_ahead(self) -> float | None:
        """Nearest hit ahead of the front face over its width and the robot's height."""
        lx, ly, _ = BASE_SIZE
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        best = None
        for lat in np.linspace(-ly / 2, ly / 2, 5):
            ox = self._x + (lx / 2 + 0.01) * c - lat * s
            oy = self._y + (lx / 2 + 0.01) * s + lat * c
            for z in np.arange(0.03, ROBOT_HEIGHT_M, 0.04):
                hit = self.world.raycast((ox, oy, z), (c, s, 0.0), self.limits.sensor_range_m)
                if hit is not None and hit[1] not in self._robot_entities and (best is None or hit[0] < best):
                    best = hit[0]
        return best

    def obstacle_ahead(self, d_m: float) -> bool:
        hit = self._rays_ahead()
        return hit is not None and hit <= d_m

    def clearance_under(self, region: Any = None) -> float | None:
        dist = self._rays_ahead()
        if dist is None:
            return None
        lx, ly, _ = BASE_SIZE
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        # Look up from the floor just past where the ray hit: the free height under it.
        reach = lx / 2 + dist + 0.06
        heights = []
        for lat in (-ly / 4, 0.0, ly / 4):
            px, py = self._x + reach * c - lat * s, self._y + reach * s + lat * c
            hit = self.world.raycast((px, py, 0.002), (0, 0, 1), 3.0)
            if hit is not None and hit[1] not in self._robot_entities:
                heights.append(hit[0] + 0.002)
        return min(heights) if heights else None

    def under_obstacle_maneuver(self) -> ManeuverResult:
        # The whole-body mop sequence (lower the lift, extend a mop under, sweep, retract)
        # arrives with the arms' placo controller; until then the platform says so.
        return ManeuverResult(False, 0.0, "under-obstacle mop maneuver not available on this build")

    def halt(self) -> None:
        p = self.pose()
        self._x, self._y, self._yaw = p.x_m, p.y_m, p.yaw_rad
        self._drive(0.0, 0.0, 1)
