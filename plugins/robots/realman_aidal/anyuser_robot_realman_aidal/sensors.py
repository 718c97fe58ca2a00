"""The AIDAL's depth cameras, rendered in SAPIEN, fused into one point cloud in the base frame.

Three cameras, as on the platform: the head D435 (RGB-D, on the lift platform, pitched
down at the floor ahead) and two depth cameras on the base's front face, one level and
one pitched up to see the underside of furniture. The robot's own pixels (arms, sticks,
pads) are removed through the renderer's per-entity segmentation, so the robot never
detects itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from anyuser.sim.world import SimCamera


@dataclass(frozen=True)
class DepthCameraSpec:
    """A mounted depth camera: link, pose on it (x forward, z up), pitch (down > 0), image."""

    name: str
    link: str
    xyz_m: tuple[float, float, float]
    pitch_rad: float
    width: int
    height: int
    fovy_deg: float
    far_m: float = 4.0


CAMERAS = (
    # D435 depth: 87° × 58°; rendered small, the geometry is what matters here.
    DepthCameraSpec("head", "head_camera", (0.0, 0.0, 0.0), math.radians(35), 160, 100, 58.0),
    DepthCameraSpec("front", "base_link", (0.325, 0.0, 0.20), 0.0, 128, 80, 58.0),
    DepthCameraSpec("front_up", "base_link", (0.325, 0.0, 0.12), math.radians(-40), 128, 80, 58.0),
)


@dataclass(frozen=True)
class DepthReuse:
    """When a render may answer for the base's new pose (all must hold).

    Attributes:
        ahead_m: At most this far driven ahead since the render (never backwards: what is
            behind the old view was not seen).
        lateral_m: Sideways drift from the old line, at most.
        yaw_rad: Heading change, at most. The cameras see ±41.6° across: turned by 3°, what
            the old view misses of the new one is a 3° sliver at its edges, which meets the
            lane (±0.37 m) only 0.42–0.46 m in front of the cameras at the lane's very side
            (the small heading corrections of a path being tracked stay within it).
        posture_rad: Largest change of any arm or lift joint (the arms occlude the view).
        age_s: Simulated seconds since the render, at most (a bound on staleness).
    """

    ahead_m: float = 0.5
    lateral_m: float = 0.03
    yaw_rad: float = math.radians(3.0)
    posture_rad: float = 1e-3
    age_s: float = 2.0


class DepthRig:
    """Renders the robot's depth cameras and returns fused base-frame points.

    Args:
        world: The :class:`anyuser.sim.world.SimWorld`.
        articulation: The robot (its links are masked out of every picture).
        base_joints: The articulation's joints that move the base (not its posture).
        reuse: When a render is reused (None: render every time).
    """

    def __init__(self, world: Any, articulation: Any, specs: tuple[DepthCameraSpec, ...] = CAMERAS,
                 *, base_joints: tuple[str, ...] = (), reuse: DepthReuse | None = DepthReuse()):
        import sapien

        links = {link.name: link for link in articulation.get_links()}
        self.world = world
        self.cameras: dict[str, SimCamera] = {}
        for s in specs:
            q = [math.cos(s.pitch_rad / 2), 0.0, math.sin(s.pitch_rad / 2), 0.0]  # about y
            cam = world.scene.add_mounted_camera(s.name, links[s.link].entity, sapien.Pose(s.xyz_m, q),
                                                 s.width, s.height, math.radians(s.fovy_deg), 0.03, s.far_m)
            self.cameras[s.name] = SimCamera(s.name, cam, world)
        self._robot_ids = np.array(sorted(link.entity.per_scene_id for link in articulation.get_links()))
        self.renders = 0
        self.reused = 0
        self.reuse = reuse
        self.articulation = articulation
        joints = articulation.get_active_joints()
        self._posture_idx = np.array([i for i, j in enumerate(joints) if j.name not in base_joints], int)
        # the last render: world points, the base pose it was taken from, when, of what
        self._seen: tuple[np.ndarray, np.ndarray, float, tuple[int, int], np.ndarray] | None = None

    def points_base(self, T_world_base: np.ndarray) -> np.ndarray:
        """N×3 points (base frame) that the cameras see, robot pixels removed."""
        T_base_world = np.linalg.inv(T_world_base)
        if self._reusable(T_world_base):
            assert self._seen is not None
            self.reused += 1
            pts = self._seen[0]
        else:
            self.world.scene.update_render()
            out = []
            for cam in self.cameras.values():
                cam.camera.take_picture()
                self.renders += 1
                p = cam.points_world()
                seg = cam.segmentation()
                out.append(p[~np.isnan(p[..., 0]) & ~np.isin(seg, self._robot_ids)])
            pts = np.vstack(out) if out else np.zeros((0, 3))
            self._seen = (pts, np.array(T_world_base, float), self.world.time_s, self._scene_key(),
                          self._posture())
        return pts @ T_base_world[:3, :3].T + T_base_world[:3, 3]

    def depth_image(self, name: str) -> tuple[np.ndarray, Any]:
        """A fresh depth picture of camera ``name`` (metres; 0: no return, and the robot's own
        pixels) and its camera model."""
        cam = self.cameras[name]
        cam.capture()
        self.renders += 1
        depth = cam.depth_m()
        return np.where(np.isin(cam.segmentation(), self._robot_ids), 0.0, depth), cam.model()

    def forget(self) -> None:
        """Render afresh at the next call (something changed that the reuse rule cannot see)."""
        self._seen = None

    def _scene_key(self) -> tuple[int, int]:
        # the world's own count of changes, and the number of entities (for callers that add
        # or remove one through SAPIEN directly)
        return self.world.version, len(self.world.scene.entities)

    def _posture(self) -> np.ndarray:
        return np.asarray(self.articulation.get_qpos(), float)[self._posture_idx]

    def _reusable(self, T_world_base: np.ndarray) -> bool:
        if self.reuse is None or self._seen is None:
            return False
        _, T_then, t_then, version, posture = self._seen
        r = self.reuse
        if version != self._scene_key() or self.world.time_s - t_then > r.age_s:
            return False
        T_rel = np.linalg.solve(T_then, T_world_base)  # the new base pose in the old base frame
        dx, dy, dz = T_rel[:3, 3]
        if not (0.0 <= dx <= r.ahead_m and abs(dy) <= r.lateral_m and abs(dz) <= r.lateral_m):
            return False
        if math.acos(max(-1.0, min(1.0, (np.trace(T_rel[:3, :3]) - 1) / 2))) > r.yaw_rad:
            return False
        return len(posture) == 0 or float(np.abs(self._posture() - posture).max()) <= r.posture_rad

    def points_world(self, cameras: tuple[str, ...] = ("head",)) -> np.ndarray:
        """N×3 world points the named cameras see now, robot pixels removed."""
        self.world.scene.update_render()
        out = []
        for name in cameras:
            cam = self.cameras[name]
            cam.camera.take_picture()
            self.renders += 1
            pts, seg = cam.points_world(), cam.segmentation()
            out.append(pts[~np.isnan(pts[..., 0]) & ~np.isin(seg, self._robot_ids)])
        return np.vstack(out) if out else np.zeros((0, 3))

    def head_rgbd(self) -> tuple[np.ndarray, np.ndarray]:
        """The head camera's colour and depth pictures (P_t), after a fresh render."""
        cam = self.cameras["head"]
        cam.capture()
        return cam.rgb(), cam.depth_m()
