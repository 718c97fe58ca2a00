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


class DepthRig:
    """Renders the robot's depth cameras and returns fused base-frame points.

    Args:
        world: The :class:`anyuser.sim.world.SimWorld`.
        articulation: The robot (its links are masked out of every picture).
    """

    def __init__(self, world: Any, articulation: Any, specs: tuple[DepthCameraSpec, ...] = CAMERAS):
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

    def points_base(self, T_world_base: np.ndarray) -> np.ndarray:
        """N×3 points (base frame) that the cameras see, robot pixels removed."""
        self.world.scene.update_render()
        T_base_world = np.linalg.inv(T_world_base)
        out = []
        for cam in self.cameras.values():
            cam.camera.take_picture()
            self.renders += 1
            pts = cam.points_world()
            seg = cam.segmentation()
            keep = ~np.isnan(pts[..., 0]) & ~np.isin(seg, self._robot_ids)
            p = pts[keep]
            out.append(p @ T_base_world[:3, :3].T + T_base_world[:3, 3])
        return np.vstack(out) if out else np.zeros((0, 3))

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
