"""Seeded procedural household scenes for the paper's eight scene categories.

Two phases: :func:`plan_household` draws a scene description from a seed (pure geometry,
no SAPIEN: cheap to test and to sample for datasets), and :meth:`HouseholdScene.build`
adds it to a :class:`anyuser.sim.world.SimWorld`. Same category and seed, same scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry.base import BaseGeometry

from anyuser.sim import textures

CATEGORIES = ("bedroom", "kitchen", "living_room", "bathroom", "corridor", "staircase",
              "open_region", "other_room")
FLOORS = {"wood": (0.62, 0.45, 0.30), "oak": (0.74, 0.58, 0.40), "tile": (0.82, 0.82, 0.80),
          "slate": (0.35, 0.36, 0.38), "carpet": (0.55, 0.52, 0.60), "concrete": (0.6, 0.6, 0.58)}
# floor name: texture kind and its options (oak: narrower planks; slate: big dark tiles)
FLOOR_TEXTURES: dict[str, tuple[str, dict[str, Any]]] = {
    "wood": ("wood", {}), "oak": ("wood", {"plank_m": (0.07, 0.12)}), "tile": ("tiles", {}),
    "slate": ("tiles", {"tile_m": (0.5, 0.8)}), "carpet": ("carpet", {}), "concrete": ("concrete", {})}
WALL_H_M = 2.5
WALL_T_M = 0.1


@dataclass(frozen=True)
class Furniture:
    """One piece of furniture (or floor item).

    Attributes:
        name: Unique in the scene.
        kind: ``table``, ``desk``, ``bed``, ``cabinet``, ``counter``, ``chair``, ``sofa``,
            ``rug``, ``plant``, ``pet_bed``, ``power_strip``, ``stairs``, ``console``.
        center_xy: Footprint centre.
        size_xy: Footprint size (before yaw).
        yaw_rad: Footprint rotation.
        height_m: Top height.
        clearance_m: Free height under it (0: solid to the floor).
        color: RGB.
        traversable: The robot drives over it (rugs).
    """

    name: str
    kind: str
    center_xy: tuple[float, float]
    size_xy: tuple[float, float]
    yaw_rad: float
    height_m: float
    clearance_m: float
    color: tuple[float, float, float]
    traversable: bool = False

    @property
    def footprint(self) -> BaseGeometry:
        w, d = self.size_xy
        box = shapely.box(-w / 2, -d / 2, w / 2, d / 2)
        return affinity.translate(affinity.rotate(box, self.yaw_rad, use_radians=True),
                                  *self.center_xy)


@dataclass(frozen=True)
class HouseholdScene:
    """A room: bounds, floor, lighting, furniture, and where the robot and camera start."""

    category: str
    seed: int
    room_xy: tuple[float, float]
    floor: str
    ambient: float
    furniture: tuple[Furniture, ...]
    robot_start: tuple[float, float, float]
    camera_eye: tuple[float, float, float]
    camera_target: tuple[float, float, float]
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def room(self) -> BaseGeometry:
        return shapely.box(0, 0, *self.room_xy)

    def obstacles(self) -> list[Furniture]:
        return [f for f in self.furniture if not f.traversable]

    def clearance_at(self, xy: tuple[float, float]) -> float | None:
        """True free height at a floor point (None: nothing above it)."""
        p = shapely.Point(xy)
        under = [f.clearance_m for f in self.obstacles() if f.footprint.covers(p)]
        return min(under) if under else None

    def build(self, world: Any, origin_xy: tuple[float, float] = (0.0, 0.0)) -> None:
        """Add the room to a SAPIEN world: floor, walls, furniture, lights.

        Args:
            world: The :class:`anyuser.sim.world.SimWorld`.
            origin_xy: Where the room's (0, 0) corner goes in the world (several scenes
                can share one world; the scene's own geometry stays in room coordinates).
        """
        W, D = self.room_xy
        ox, oy = origin_xy
        at = _Shifted(world, ox, oy)
        world.scene.set_ambient_light([self.ambient] * 3)
        world.add_ground()  # collision; the room's floor material is a visual slab on it
        kind, kw = FLOOR_TEXTURES[self.floor]
        at.add_box("floor", (W / 2, D / 2, 0.00025), (W / 2, D / 2, 0.00025), FLOORS[self.floor],
                   collision=False, texture=textures.make(kind, self._tex_seed(0), (W, D),
                                                          FLOORS[self.floor], **kw))
        wall = self.extra.get("wall_color", (0.85, 0.83, 0.78))
        paint = textures.make("paint", self._tex_seed(1), (2.0, 2.0), tuple(wall))
        t, h = WALL_T_M / 2, WALL_H_M / 2
        for name, center, half in [("wall_s", (W / 2, -t, h), (W / 2, t, h)),
                                   ("wall_n", (W / 2, D + t, h), (W / 2, t, h)),
                                   ("wall_w", (-t, D / 2, h), (t, D / 2, h)),
                                   ("wall_e", (W + t, D / 2, h), (t, D / 2, h))]:
            at.add_box(name, center, half, wall, texture=paint)
        world.scene.add_point_light([ox + W / 2, oy + D / 2, WALL_H_M - 0.1], [2.0 * self.ambient + 0.3] * 3)
        for i, f in enumerate(self.furniture):
            _build_piece(at, f, self._tex_seed(2 + i))

    def _tex_seed(self, i: int) -> int:
        """The seed of the scene's i-th texture (same scene, same textures)."""
        seq = np.random.SeedSequence([self.seed, CATEGORIES.index(self.category), i])
        return int(seq.generate_state(1)[0])


class _Shifted:
    """The world's builders with every centre moved by (dx, dy)."""

    def __init__(self, world: Any, dx: float, dy: float):
        self.world, self.dx, self.dy = world, dx, dy

    def add_box(self, name: str, center: Any, *args: Any, **kw: Any) -> Any:
        return self.world.add_box(name, (center[0] + self.dx, center[1] + self.dy, center[2]), *args, **kw)

    def add_cylinder(self, name: str, center: Any, *args: Any, **kw: Any) -> Any:
        return self.world.add_cylinder(name, (center[0] + self.dx, center[1] + self.dy, center[2]),
                                       *args, **kw)


def _piece_texture(f: Furniture, seed: int) -> textures.Texture:
    """Wood for tops and cases, cloth for beds, sofas and pet beds, a patterned rug."""
    if f.traversable:
        size = (float(f.size_xy[0]), float(f.size_xy[1]))
        return textures.make("fabric", seed, size, f.color, pattern=True)
    if f.kind in ("bed", "sofa", "pet_bed"):
        return textures.make("fabric", seed, (1.0, 1.0), f.color)
    if f.kind in ("bathtub", "plant"):
        return textures.make("concrete", seed, (1.0, 1.0), f.color)
    return textures.make("wood", seed, (1.0, 1.0), f.color, plank_m=(0.08, 0.16))


def _build_piece(world: Any, f: Furniture, seed: int = 0) -> None:
    tex = _piece_texture(f, seed)
    cx, cy = f.center_xy
    w, d = f.size_xy
    yaw = f.yaw_rad
    c, s = math.cos(yaw), math.sin(yaw)

    def at(dx: float, dy: float) -> tuple[float, float]:
        return (cx + dx * c - dy * s, cy + dx * s + dy * c)

    if f.traversable:  # rugs: flat, visual only
        world.add_box(f.name, (cx, cy, 0.003), (w / 2, d / 2, 0.003), f.color, yaw_rad=yaw, collision=False,
                       texture=tex)
    elif f.kind == "plant":
        # pot and leaves stay inside the planned footprint (w × d), which the robots' maps use
        world.add_cylinder(f.name, (cx, cy, f.height_m * 0.2), min(w, d) / 2, f.height_m * 0.2,
                           (0.5, 0.3, 0.2))
        world.add_box(f"{f.name}_leaves", (cx, cy, f.height_m * 0.7), (w / 2, d / 2, f.height_m * 0.3),
                      f.color, yaw_rad=yaw, texture=tex)
    elif f.kind == "stairs":
        steps = 5
        for i in range(steps):
            h = f.height_m * (i + 1) / steps
            world.add_box(f"{f.name}_{i}", (*at(-w / 2 + (i + 0.5) * w / steps, 0), h / 2),
                          (w / steps / 2, d / 2, h / 2), f.color, yaw_rad=yaw, texture=tex)
    elif f.clearance_m > 0:  # a top on legs (tables, desks, beds, consoles, chairs)
        slab = min(0.06, f.height_m - f.clearance_m)
        world.add_box(f.name, (cx, cy, f.clearance_m + slab / 2), (w / 2, d / 2, slab / 2), f.color,
                      yaw_rad=yaw, texture=tex)
        if f.height_m - f.clearance_m > slab + 0.02:  # bed mattress / chair back above the frame
            world.add_box(f"{f.name}_upper", (cx, cy, (f.clearance_m + slab + f.height_m) / 2),
                          (w / 2 - 0.02, d / 2 - 0.02, (f.height_m - f.clearance_m - slab) / 2),
                          tuple(min(1.0, k * 1.2) for k in f.color), yaw_rad=yaw, texture=tex)
        leg = 0.025
        for i, (sx, sy) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)]):
            foot = at(sx * (w / 2 - leg), sy * (d / 2 - leg))
            world.add_box(f"{f.name}_leg{i}", (*foot, f.clearance_m / 2), (leg, leg, f.clearance_m / 2),
                          tuple(0.7 * k for k in f.color), texture=tex)
    else:
        world.add_box(f.name, (cx, cy, f.height_m / 2), (w / 2, d / 2, f.height_m / 2), f.color, yaw_rad=yaw,
                      texture=tex)


# kind: (size range w, size range d, height range, clearance range, along a wall)
KINDS: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float],
                       tuple[float, float], bool]] = {
    "table": ((0.9, 1.6), (0.7, 1.0), (0.72, 0.78), (0.65, 0.72), False),
    "coffee_table": ((0.8, 1.2), (0.45, 0.7), (0.40, 0.50), (0.30, 0.42), False),
    "desk": ((1.0, 1.4), (0.55, 0.75), (0.72, 0.76), (0.62, 0.70), True),
    "bed": ((1.4, 1.8), (1.9, 2.1), (0.50, 0.60), (0.15, 0.32), True),
    "console": ((0.9, 1.3), (0.35, 0.45), (0.95, 1.3), (0.80, 1.20), True),
    "cabinet": ((0.6, 1.2), (0.4, 0.6), (0.8, 1.9), (0.0, 0.0), True),
    "counter": ((1.6, 2.6), (0.6, 0.65), (0.88, 0.92), (0.0, 0.0), True),
    "vanity": ((0.8, 1.2), (0.45, 0.55), (0.80, 0.85), (0.15, 0.20), True),
    "chair": ((0.42, 0.5), (0.42, 0.5), (0.85, 0.95), (0.42, 0.46), False),
    "sofa": ((1.8, 2.3), (0.8, 0.95), (0.80, 0.90), (0.0, 0.0), True),
    "bathtub": ((1.5, 1.7), (0.7, 0.8), (0.55, 0.60), (0.0, 0.0), True),
    "rug": ((1.2, 2.2), (0.8, 1.6), (0.006, 0.006), (0.0, 0.0), False),
    "plant": ((0.3, 0.45), (0.3, 0.45), (0.6, 1.2), (0.0, 0.0), False),
    "pet_bed": ((0.5, 0.8), (0.4, 0.6), (0.15, 0.22), (0.0, 0.0), False),
    "power_strip": ((0.3, 0.4), (0.06, 0.08), (0.04, 0.045), (0.0, 0.0), False),
    "stairs": ((1.2, 1.6), (0.9, 1.1), (0.85, 0.95), (0.0, 0.0), True),
}
RECIPES: dict[str, tuple[tuple[float, float], list[str], list[str]]] = {
    # room size range, always, sometimes
    "bedroom": ((3.2, 4.5), ["bed", "cabinet", "rug"], ["desk", "chair", "plant", "pet_bed", "console"]),
    "kitchen": ((3.0, 4.5), ["counter", "table", "chair"], ["chair", "cabinet", "plant", "power_strip"]),
    "living_room": ((4.0, 6.0), ["sofa", "coffee_table", "rug"],
                    ["console", "plant", "pet_bed", "power_strip", "cabinet", "table"]),
    "bathroom": ((2.2, 3.2), ["vanity", "bathtub"], ["rug", "cabinet", "plant"]),
    "corridor": ((1.4, 1.8), ["console"], ["plant", "cabinet", "rug", "power_strip"]),
    "staircase": ((3.0, 4.0), ["stairs"], ["rug", "plant", "console", "pet_bed"]),
    "open_region": ((6.0, 8.0), ["table"], ["chair", "plant", "sofa", "coffee_table"]),
    "other_room": ((3.0, 5.0), ["desk"], ["table", "cabinet", "plant", "pet_bed", "console", "rug"]),
}
COLORS = [(0.45, 0.30, 0.20), (0.70, 0.55, 0.40), (0.25, 0.30, 0.40), (0.80, 0.78, 0.72),
          (0.35, 0.45, 0.30), (0.55, 0.20, 0.20), (0.30, 0.30, 0.32), (0.85, 0.65, 0.45)]


def plan_household(category: str, seed: int) -> HouseholdScene:
    """Draw a room of one category from a seed (pure geometry; no SAPIEN)."""
    if category not in RECIPES:
        raise ValueError(f"unknown scene category {category!r}; known: {', '.join(CATEGORIES)}")
    rng = np.random.default_rng([seed, CATEGORIES.index(category)])
    (lo, hi), always, sometimes = RECIPES[category]
    if category == "corridor":
        W, D = float(rng.uniform(4.5, 7.0)), float(rng.uniform(lo, hi))
    else:
        W, D = float(rng.uniform(lo, hi)), float(rng.uniform(lo * 0.8, hi))
    kinds = always + [k for k in sometimes if rng.random() < 0.55]
    # The robot starts near the south-west corner with free space around it; the
    # photographer stands at the south wall.
    start = (0.6, 0.6, 0.0)
    reserved = [shapely.Point(start[:2]).buffer(0.6)]
    placed: list[Furniture] = []
    room = shapely.box(0, 0, W, D).buffer(-0.02)
    for i, kind in enumerate(kinds):
        (w0, w1), (d0, d1), (h0, h1), (c0, c1), along = KINDS[kind]
        for _ in range(40):
            w, d = float(rng.uniform(w0, w1)), float(rng.uniform(d0, d1))
            h = float(rng.uniform(h0, h1))
            clr = float(rng.uniform(c0, c1))
            if along:
                side = int(rng.integers(4))
                yaw = [0.0, math.pi / 2, math.pi, -math.pi / 2][side]
                t = float(rng.uniform(0.15, 0.85))
                gap = 0.03  # against the wall, inside the room's 2 cm margin
                cx, cy = [(t * W, D - d / 2 - gap), (W - d / 2 - gap, t * D), (t * W, d / 2 + gap),
                          (d / 2 + gap, t * D)][side]
            else:
                yaw = float(rng.choice([0.0, math.pi / 2])) + float(rng.normal(0, 0.05))
                cx, cy = float(rng.uniform(0.5, W - 0.5)), float(rng.uniform(0.5, D - 0.5))
            f = Furniture(f"{kind}_{i}", "table" if kind == "coffee_table" else kind, (cx, cy), (w, d),
                          yaw, h, clr, COLORS[int(rng.integers(len(COLORS)))], traversable=kind == "rug")
            fp = f.footprint
            if not room.contains(fp):
                continue
            if not f.traversable and (any(fp.intersects(r) for r in reserved) or any(
                    fp.distance(o.footprint) < 0.35 for o in placed if not o.traversable)):
                continue
            if f.traversable and any(fp.intersects(o.footprint) for o in placed if o.traversable):
                continue
            placed.append(f)
            break
    ambient = float(rng.uniform(0.12, 0.7))  # dim to bright
    floor = list(FLOORS)[int(rng.integers(len(FLOORS)))]
    eye = (W / 2 + float(rng.uniform(-0.3, 0.3)) * W, 0.15, float(rng.uniform(1.2, 1.8)))
    target = (W / 2, D * float(rng.uniform(0.45, 0.6)), 0.0)
    # rugs first so they are drawn under everything
    placed.sort(key=lambda f: not f.traversable)
    return HouseholdScene(category, seed, (W, D), floor, ambient, tuple(placed), start, eye, target)
