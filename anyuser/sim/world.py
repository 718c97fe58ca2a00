"""One SAPIEN world: scene, lights, static geometry, articulations, cameras, raycasts.

Rendering runs off-screen on any Vulkan device (lavapipe on CPU machines). Poses are
world-frame, z up; SAPIEN quaternions are [w, x, y, z].
"""

from __future__ import annotations

import io
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from anyuser.grounding.camera import CameraModel
from anyuser.sim.textures import Texture

log = logging.getLogger(__name__)

# SAPIEN's camera entity frame is x forward, y left, z up; the optical frame of
# CameraModel is x right, y down, z forward. Columns: optical axes in the entity frame.
_ENTITY_FROM_OPTICAL = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1.0]])
ROBOT_GROUP_BIT = 1 << 1  # collision_groups[2]: links sharing it ignore each other
MAX_TEXTURES = 48  # uploaded textures kept for reuse (a live material keeps its own reference)


def look_at_pose(eye: Sequence[float], target: Sequence[float]) -> Any:
    """A SAPIEN pose at ``eye`` whose x axis (camera forward) points at ``target``."""
    import sapien

    f = np.asarray(target, float) - np.asarray(eye, float)
    f /= np.linalg.norm(f)
    up = np.array([0.0, 0.0, 1.0])
    if abs(f @ up) > 0.999:
        up = np.array([1.0, 0.0, 0.0]) if abs(f[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    left = np.cross(up, f)
    left /= np.linalg.norm(left)
    u = np.cross(f, left)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([f, left, u])
    T[:3, 3] = eye
    return sapien.Pose(T)


@dataclass
class SimCamera:
    """A rendering camera in the world, with its :class:`CameraModel`."""

    name: str
    camera: Any
    world: SimWorld

    def model(self, plane_z_m: float = 0.0) -> CameraModel:
        """The calibrated pinhole model (intrinsics + T_world_camera) of this camera."""
        K = np.asarray(self.camera.get_intrinsic_matrix(), float)
        # the global pose: a camera mounted on a link has a pose of its own on it (a head's tilt)
        T_we = np.asarray(self.camera.get_global_pose().to_transformation_matrix(), float)
        T = T_we @ _ENTITY_FROM_OPTICAL
        return CameraModel(int(self.camera.width), int(self.camera.height), float(K[0, 0]),
                           float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), T, plane_z_m, self.name)

    def capture(self) -> None:
        self.world.scene.update_render()
        self.camera.take_picture()

    def rgb(self) -> np.ndarray:
        """H×W×3 uint8 colour picture (call :meth:`capture` first)."""
        c = np.asarray(self.camera.get_picture("Color"))[..., :3]
        return (np.clip(c, 0, 1) * 255).astype(np.uint8)

    def depth_m(self) -> np.ndarray:
        """H×W depth along the optical axis, metres; 0 where nothing was hit."""
        pos = np.asarray(self.camera.get_picture("Position"))
        d = -pos[..., 2]
        return np.where(pos[..., 3] < 1, d, 0.0)

    def points_world(self) -> np.ndarray:
        """H×W×3 world coordinates of each pixel's surface point (NaN where empty)."""
        pos = np.asarray(self.camera.get_picture("Position"))
        T = np.asarray(self.camera.get_model_matrix(), float)
        pts = pos[..., :3] @ T[:3, :3].T + T[:3, 3]
        return np.where((pos[..., 3] < 1)[..., None], pts, np.nan)

    def segmentation(self) -> np.ndarray:
        """H×W per-entity ids (the picture's actor-level channel)."""
        return np.asarray(self.camera.get_picture("Segmentation"))[..., 1]

    def png(self) -> bytes:
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(self.rgb()).save(buf, "PNG")
        return buf.getvalue()


class CameraPhotos:
    """The photo abilities of a simulated robot whose users sketch on one camera's picture
    (:class:`anyuser.robot.HasCamera`, :class:`anyuser.robot.HasPhotoDepth`), written once for
    every robot here: the robot has ``camera`` (a :class:`SimCamera`) and ``photo_plane_z_m``, the
    height of the plane the photo is grounded on (the floor, a table top)."""

    camera: SimCamera
    photo_plane_z_m: float

    def camera_model(self) -> CameraModel:
        """The photo camera's model, grounded on the work plane of the photo."""
        return self.camera.model(plane_z_m=self.photo_plane_z_m)

    def photo_png(self) -> bytes:
        """A fresh photo from the camera (the image users sketch on)."""
        self.camera.capture()
        return self.camera.png()

    def photo_depth_m(self) -> np.ndarray:
        """Depth of the latest photo (the same render), metres along the optical axis."""
        return self.camera.depth_m()


def _real(contact: Any) -> bool:
    """A contact with penetration or impulse at some point (not a near miss)."""
    return any(p.separation <= 0 or bool(np.any(p.impulse)) for p in contact.points)


class SimWorld:
    """A SAPIEN scene with the settings AnyUser uses.

    Args:
        timestep_s: Physics step.
        ambient: Ambient light level (dim to bright scenes vary it).
        sun: Directional light intensity.
    """

    def __init__(self, *, timestep_s: float = 1 / 240, ambient: float = 0.45, sun: float = 0.8):
        from anyuser.errors import require

        sapien = require("sapien", extra="sim", what="a SAPIEN robot or scene")
        self.sapien = sapien
        self.scene = sapien.Scene()
        self.scene.set_timestep(timestep_s)
        self.timestep_s = timestep_s
        self.scene.set_ambient_light([ambient] * 3)
        self.scene.add_directional_light([0.3, 0.5, -1.0], [sun] * 3, shadow=False)
        self.scene.add_point_light([0, 0, 2.5], [sun * 0.6] * 3)
        self.cameras: dict[str, SimCamera] = {}
        self.time_s = 0.0
        self._articulations: list[Any] = []
        self._ground: Any = None
        self._textures: dict[int, tuple[np.ndarray, Any]] = {}  # uploaded once per world
        # Bumped whenever the scene's content changes (an actor or a robot added, one taken
        # away): what a sensor saw before is stale then (DepthRig's reuse of a render).
        self.version = 0

    def mark_changed(self) -> None:
        """Note that the scene's content changed (every add here calls it; callers that add or
        remove entities through SAPIEN directly call it too)."""
        self.version += 1

    # -- geometry -------------------------------------------------------------------
    def add_ground(self, color: Sequence[float] = (0.62, 0.48, 0.34)) -> Any:
        """The infinite floor plane at z = 0 (added once; later calls return it)."""
        if self._ground is None:
            mat = self.sapien.render.RenderMaterial(base_color=[*color, 1.0])
            self._ground = self.scene.add_ground(0.0, render_material=mat)
        return self._ground

    def add_box(self, name: str, center: Sequence[float], half_size: Sequence[float],
                color: Sequence[float], *, yaw_rad: float = 0.0, static: bool = True,
                collision: bool = True, texture: Texture | None = None) -> Any:
        """A box actor (furniture part, clutter, wall).

        Args:
            texture: Drawn on every face at its physical size (``Texture.size_m``, repeating),
                instead of the flat ``color``.
        """
        b = self.scene.create_actor_builder()
        if collision:
            b.add_box_collision(half_size=list(half_size))
        if texture is None:
            b.add_box_visual(half_size=list(half_size), material=list(color)[:3])
        actor = b.build_static(name=name) if static else b.build(name=name)
        self.mark_changed()
        if texture is not None:
            render = self.sapien.render.RenderBodyComponent()
            render.attach(self._textured_box(half_size, texture))
            actor.add_component(render)
        q = [math.cos(yaw_rad / 2), 0, 0, math.sin(yaw_rad / 2)]
        actor.set_pose(self.sapien.Pose(list(center), q))
        return actor

    def _textured_box(self, half_size: Sequence[float], tex: Texture) -> Any:
        """A box mesh whose UVs are its faces' coordinates in metres over the texture's size.

        SAPIEN's own box visual maps a texture as a cube atlas (a sixth of it per face), so
        the mesh is built here: 4 vertices per face, UV = (a, b) / size_m.
        """
        key = id(tex.rgb)  # the entry holds the array, so its id cannot be reused while cached
        if key not in self._textures:
            while len(self._textures) >= MAX_TEXTURES:  # a reused world (datasets) sees thousands
                self._textures.pop(next(iter(self._textures)))
            img = np.concatenate([tex.rgb, np.full((*tex.rgb.shape[:2], 1), 255, np.uint8)], axis=2)
            levels = max(1, int(math.log2(max(img.shape[:2]))) - 2)  # mipmaps: no shimmer far away
            self._textures[key] = (tex.rgb, self.sapien.render.RenderTexture2D(
                np.ascontiguousarray(img), "R8G8B8A8Unorm", mipmap_levels=levels))
        mat = self.sapien.render.RenderMaterial(base_color=[1.0, 1.0, 1.0, 1.0], roughness=0.8)
        mat.base_color_texture = self._textures[key][1]
        h = np.asarray(half_size, float)
        V: list[np.ndarray] = []
        N: list[np.ndarray] = []
        UV: list[tuple[float, float]] = []
        F: list[tuple[int, int, int]] = []
        for k in range(3):
            i, j = [a for a in range(3) if a != k]
            for s in (-1.0, 1.0):
                base = len(V)
                for a, b in [(-1, -1), (1, -1), (1, 1), (-1, 1)]:
                    p = np.zeros(3)
                    p[k], p[i], p[j] = s * h[k], a * h[i], b * h[j]
                    V.append(p)
                    n = np.zeros(3)
                    n[k] = s
                    N.append(n)
                    UV.append(((p[i] + h[i]) / tex.size_m[0], (p[j] + h[j]) / tex.size_m[1]))
                # counter-clockwise seen from outside
                outward = np.cross(np.eye(3)[i], np.eye(3)[j])[k] * s > 0
                F += [(base, base + 1, base + 2), (base, base + 2, base + 3)] if outward else \
                     [(base, base + 2, base + 1), (base, base + 3, base + 2)]
        return self.sapien.render.RenderShapeTriangleMesh(
            np.asarray(V, np.float32), np.asarray(F, np.uint32), np.asarray(N, np.float32),
            np.asarray(UV, np.float32), mat)

    def add_cylinder(self, name: str, center: Sequence[float], radius: float, half_length: float,
                     color: Sequence[float], *, static: bool = True) -> Any:
        """An upright cylinder (cup, plant pot, table leg)."""
        b = self.scene.create_actor_builder()
        # SAPIEN cylinders run along x: rotate them upright.
        up = self.sapien.Pose(q=[math.cos(-math.pi / 4), 0, math.sin(-math.pi / 4), 0])
        b.add_cylinder_collision(pose=up, radius=radius, half_length=half_length)
        b.add_cylinder_visual(pose=up, radius=radius, half_length=half_length,
                              material=list(color)[:3])
        actor = b.build_static(name=name) if static else b.build(name=name)
        self.mark_changed()
        actor.set_pose(self.sapien.Pose(list(center)))
        return actor

    # -- robots ---------------------------------------------------------------------
    def load_urdf(self, path: str, *, fix_root: bool = True, stiffness: float = 4000.0,
                  damping: float = 400.0, force_limit: float = 1e4,
                  max_velocity: dict[str, float] | None = None) -> Any:
        """Load an articulation with position drives, velocity caps and no self-collision.

        SAPIEN's loader ignores ``<limit effort velocity>``: the force limit and per-joint
        velocity caps are applied here.
        """
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = fix_root
        robot = loader.load(path)
        self.mark_changed()
        if robot is None:
            raise RuntimeError(f"SAPIEN could not load {path}")
        for link in robot.get_links():
            for shape in link.get_collision_shapes():
                g = shape.get_collision_groups()
                g[2] |= ROBOT_GROUP_BIT
                shape.set_collision_groups(g)
        for j in robot.get_active_joints():
            j.set_drive_property(stiffness, damping, force_limit)
            if max_velocity and j.name in max_velocity:
                j.set_max_velocity(max_velocity[j.name])
        self._articulations.append(robot)
        return robot

    # -- cameras --------------------------------------------------------------------
    def add_camera(self, name: str, *, width: int, height: int, fovy_deg: float,
                   eye: Sequence[float], target: Sequence[float], near: float = 0.02,
                   far: float = 20.0) -> SimCamera:
        """A fixed camera at ``eye`` looking at ``target``."""
        cam = self.scene.add_camera(name, width, height, math.radians(fovy_deg), near, far)
        cam.set_entity_pose(look_at_pose(eye, target))
        sc = SimCamera(name, cam, self)
        self.cameras[name] = sc
        return sc

    # -- stepping and queries -------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance physics by n steps, compensating gravity on every articulation (at each
        step: once per control period instead changes how the AIDAL's arms wipe a table)."""
        for _ in range(n):
            for robot in self._articulations:
                robot.set_qf(robot.compute_passive_force(gravity=True, coriolis_and_centrifugal=True))
            self.scene.step()
            self.time_s += self.timestep_s

    def raycast(self, origin: Sequence[float], direction: Sequence[float], distance: float
                ) -> tuple[float, Any] | None:
        """First hit along a ray: (distance, entity), or None."""
        d = np.asarray(direction, float)
        d = d / np.linalg.norm(d)
        hit = self.scene.physx_system.raycast(list(map(float, origin)), list(map(float, d)),
                                              float(distance))
        if hit is None:
            return None
        return float(hit.distance), hit.component.entity

    def contacts(self) -> list[Any]:
        """Contacts with real penetration or impulse (near misses filtered out)."""
        return [c for c in self.scene.get_contacts() if _real(c)]

    def touching(self, entities: set[Any] | frozenset[Any], expected: set[str] | frozenset[str]
                 ) -> list[str]:
        """Names of what ``entities`` (a robot's links) touch now, those named in ``expected``
        left out: the same as filtering :meth:`contacts`, checked every control tick, so the
        pairs are sorted out by who is in them before any contact point is looked at."""
        hit: list[str] = []
        for c in self.scene.get_contacts():
            a, b = c.bodies[0].entity, c.bodies[1].entity
            ina, inb = a in entities, b in entities
            if not (ina or inb):
                continue
            others = [e.name for e, mine in ((a, ina), (b, inb)) if not mine and e.name not in expected]
            if others and _real(c):
                hit += others
        return hit
