"""The photographer's renderer and the per-patch targets of each photo.

One SAPIEN world per process is reused for every scene (a new scene's first picture costs
seconds; a reused one's ~50 ms). When a scene is built, every entity it adds is labelled
with a semantic class and a free-height rule, from its name; after a render, the per-patch
targets are reduced from the arrays that render already has (surface points, per-entity
segmentation), with no second pass over the scene.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from anyuser.dataset.storage import FREE_CAP_M, PATCH_GRID, SEMANTIC_CLASSES
from anyuser.grounding.camera import CameraModel
from anyuser.sim.household import plan_household

PHOTO_WH = (640, 480)
TABLE_TOP_THICK_M = 0.04  # tabletop.build_tabletop's slab: its underside is top_z - this
FLOOR_RULE = math.nan  # an entity's free height comes from what stands over its floor point
_CLS = {c: i for i, c in enumerate(SEMANTIC_CLASSES)}


def _household_labels(scene: Any) -> tuple[dict[str, tuple[str, float]], list[tuple[Any, float]]]:
    """Entity name → (class, free height or FLOOR_RULE), and the obstacles over the floor."""
    labels: dict[str, tuple[str, float]] = {"floor": ("floor", FLOOR_RULE)}
    for w in ("s", "n", "w", "e"):
        labels[f"wall_{w}"] = ("wall", 0.0)
    for f in scene.furniture:
        if f.traversable:  # rugs: floor you drive over, with the floor's free height
            labels[f.name] = (f.kind, FLOOR_RULE)
            continue
        top = f.clearance_m if f.clearance_m > 0 else 0.0
        # _build_piece's parts: the top (name itself), _upper, _leaves, _leg0..3, stairs _0..4
        labels[f.name] = (f.kind, top)
        labels[f"{f.name}_upper"] = (f.kind, top)
        labels[f"{f.name}_leaves"] = (f.kind, 0.0)
        for k in range(5):
            labels[f"{f.name}_leg{k}"] = (f.kind, 0.0)  # a leg is solid to the floor
            labels[f"{f.name}_{k}"] = (f.kind, 0.0)
    return labels, [(f.footprint, f.clearance_m) for f in scene.obstacles()]


def _tabletop_labels(scene: Any) -> tuple[dict[str, tuple[str, float]], list[tuple[Any, float]]]:
    """The table top is the work plane: nothing hangs over it (the cap), clutter is solid."""
    labels: dict[str, tuple[str, float]] = {"table_top": ("table", FREE_CAP_M)}
    for k in range(4):
        labels[f"table_leg_{k}"] = ("table", 0.0)
    for c in scene.clutter:
        labels[c.name] = labels[f"{c.name}_leaves"] = ("clutter", 0.0)
    # the ground around keeps the floor's meaning: the table's underside over it, else open
    return labels, [(scene.table, scene.top_z_m - TABLE_TOP_THICK_M)]


class SceneRenderer:
    """One reused SAPIEN world: clear, build a scene, point the user's camera, render."""

    def __init__(self) -> None:
        from anyuser.sim.world import SimWorld

        self.world = SimWorld()
        ground = self.world.add_ground()
        w, h = PHOTO_WH
        # rendered at half resolution, stored smaller still; the camera model stays full-res
        self.cam = self.world.add_camera(
            "user", width=w // 2, height=h // 2, fovy_deg=60, eye=(0, 0, 1.5), target=(1, 0, 0)
        )
        self._base = set(self.world.scene.entities)
        self._ground_id = int(ground.per_scene_id)
        rows = ((np.arange(h // 2) + 0.5) * PATCH_GRID // (h // 2)).astype(np.int64)
        cols = ((np.arange(w // 2) + 0.5) * PATCH_GRID // (w // 2)).astype(np.int64)
        # each rendered pixel's patch (by its centre), the same region in the stored S×S image
        self._patch_of = (rows[:, None] * PATCH_GRID + cols[None, :]).ravel()
        self._obstacles: list[tuple[Any, float]] = []
        self._cls_lut = np.zeros(1, np.uint8)
        self._free_lut = np.zeros(1, np.float32)
        self.unlabelled: list[str] = []

    def build(self, kind: str, scene_seed: int) -> Any:
        for e in list(self.world.scene.entities):
            if e not in self._base:
                self.world.scene.remove_entity(e)
        self.world.mark_changed()
        if kind == "tabletop":
            from anyuser.sim.tabletop import build_tabletop

            rng = np.random.default_rng(scene_seed)
            self.world.scene.set_ambient_light([float(rng.uniform(0.25, 0.7))] * 3)
            scene: Any = build_tabletop(
                self.world, scene_seed, center_xy=(0.0, 0.0), clutter=int(rng.integers(1, 4))
            )
            labels, self._obstacles = _tabletop_labels(scene)
        else:
            scene = plan_household(kind, scene_seed)
            scene.build(self.world)
            labels, self._obstacles = _household_labels(scene)
        self._label_entities(labels)
        return scene

    def _label_entities(self, labels: dict[str, tuple[str, float]]) -> None:
        """Lookup tables by entity id (the segmentation's actor channel); ids grow with every
        scene a reused world builds, so the tables are sized to this scene's largest."""
        ents = [e for e in self.world.scene.entities if e not in self._base]
        n = max([self._ground_id, *(int(e.per_scene_id) for e in ents)]) + 1
        cls = np.zeros(n, np.uint8)  # void: nothing hit (id 0), lights, the camera
        free = np.zeros(n, np.float32)
        cls[self._ground_id], free[self._ground_id] = _CLS["floor"], FLOOR_RULE
        for e in ents:
            if e.name in labels:
                c, f = labels[e.name]
                cls[e.per_scene_id], free[e.per_scene_id] = _CLS[c], f
        self._cls_lut, self._free_lut = cls, free
        # named entities the labels missed (a builder's new part): they would read as void
        self.unlabelled = sorted(e.name for e in ents if e.name and e.name not in labels)

    def render(
        self, eye: np.ndarray, target: np.ndarray, fovy_deg: float, plane_z: float
    ) -> tuple[Any, CameraModel]:
        from anyuser.sim.world import look_at_pose

        c = self.cam.camera
        c.set_fovy(math.radians(fovy_deg), compute_x=True)
        c.set_entity_pose(look_at_pose(list(eye), list(target)))
        self.cam.capture()
        pts = self.cam.points_world()
        self.sees_plane = np.abs(np.nan_to_num(pts[..., 2], nan=1e3) - plane_z) < 0.02
        self._pts, self._eye = pts, np.asarray(eye, float)
        forward = np.asarray(target, float) - self._eye
        self._forward = forward / np.linalg.norm(forward)  # look_at_pose's optical axis
        small = self.cam.model(plane_z)
        s = PHOTO_WH[0] / small.width  # the same camera at full resolution
        full = CameraModel(
            PHOTO_WH[0],
            PHOTO_WH[1],
            small.fx * s,
            small.fy * s,
            (small.cx + 0.5) * s - 0.5,
            (small.cy + 0.5) * s - 0.5,
            small.T_world_camera,
            plane_z,
            "user",
        )
        return self.cam.rgb(), full

    def patch_targets(self) -> dict[str, np.ndarray]:
        """The last render's per-patch targets (see storage's module docstring): majority class,
        median free height and median optical-axis depth on a 14 × 14 grid."""
        # fetched here, not at render: a viewpoint whose intent fails never needs it
        ids = self.cam.segmentation().ravel()
        ids = np.where(ids < len(self._cls_lut), ids, 0)  # an unlabelled id is void
        cls = self._cls_lut[ids]
        free = self._free_lut[ids]
        pts = self._pts.reshape(-1, 3)
        hit = ~np.isnan(pts[:, 0])
        depth = (pts - self._eye.astype(pts.dtype)) @ self._forward.astype(pts.dtype)
        depth[~hit] = 0.0
        rule = np.isnan(free)  # only hit pixels carry a floor rule (void is id 0)
        free[rule] = floor_free_height(pts[rule, 0], pts[rule, 1], self._obstacles)
        p = self._patch_of
        n = PATCH_GRID * PATCH_GRID
        votes = np.bincount(p * len(SEMANTIC_CLASSES) + cls, minlength=n * len(SEMANTIC_CLASSES))
        g = (PATCH_GRID, PATCH_GRID)
        return {
            "patch_class": votes.reshape(n, -1).argmax(axis=1).astype(np.uint8).reshape(g),
            "patch_free_m": patch_median(free, p, n, FREE_CAP_M).astype(np.float16).reshape(g),
            "patch_depth_m": patch_median(depth, p, n, 64.0).astype(np.float16).reshape(g),
        }


def floor_free_height(x: np.ndarray, y: np.ndarray, obstacles: list[tuple[Any, float]]) -> np.ndarray:
    """:meth:`HouseholdScene.clearance_at` for many floor points at once: the clearance of the
    lowest obstacle whose footprint covers each (x, y), :data:`FREE_CAP_M` where none does."""
    out = np.full(len(x), FREE_CAP_M)
    for poly, clearance in obstacles:
        x0, y0, x1, y1 = poly.bounds
        # the bounding box first: most pixels are nowhere near a given piece
        near = np.flatnonzero((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
        if len(near):
            inside = near[shapely.contains_xy(poly, x[near], y[near])]
            out[inside] = np.minimum(out[inside], min(clearance, FREE_CAP_M))
    return out


def patch_median(v: np.ndarray, patch: np.ndarray, n: int, span: float) -> np.ndarray:
    """Median of ``v`` per patch id, in one sort: values in [0, span) are offset by their
    patch's id × span, so sorting the sums sorts by patch, then by value."""
    counts = np.bincount(patch, minlength=n)
    key = np.sort(patch * span + np.clip(v, 0.0, span * (1 - 1e-9)))
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    lo = key[start + (counts - 1) // 2] - np.arange(n) * span
    hi = key[start + counts // 2] - np.arange(n) * span
    return np.clip((lo + hi) / 2, 0.0, span)
