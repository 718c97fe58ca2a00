"""Seeded tabletop scenes for the arm: a table of varied size and material, with clutter."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from anyuser.sim import textures
from anyuser.sim.world import SimWorld

TOP_NAMES = frozenset({"table_top"})  # the entity that is the table's top (a built tabletop's)
CLUTTER_KINDS = ("cup", "tissues", "book", "plant")
TABLE_COLORS = [(0.55, 0.38, 0.22), (0.85, 0.82, 0.76), (0.35, 0.35, 0.38), (0.72, 0.58, 0.40)]


@dataclass(frozen=True)
class Clutter:
    """An object standing on the table."""

    name: str
    kind: str
    center_xy: tuple[float, float]
    footprint: BaseGeometry
    height_m: float


@dataclass(frozen=True)
class TabletopScene:
    """What was built: table geometry in the world frame and the clutter on it.

    Attributes:
        table: Table-top polygon (world x, y).
        top_z_m: Table-top height.
        clutter: Objects on the table.
        seed: The seed it was built from.
    """

    table: BaseGeometry
    top_z_m: float
    clutter: tuple[Clutter, ...] = field(default_factory=tuple)
    seed: int = 0

    def keepouts(self, margin_m: float, *, tall_m: float = 0.12, tall_margin_m: float = 0.06
                 ) -> list[BaseGeometry]:
        """Clutter footprints grown by a margin (more for tall objects, which the arm's
        wrist would brush): where a tool must not go."""
        return [c.footprint.buffer(margin_m + (tall_margin_m if c.height_m > tall_m else 0.0))
                for c in self.clutter]


def build_tabletop(world: SimWorld, seed: int = 0, *, center_xy: tuple[float, float] = (0.55, 0.0),
                   size_xy: tuple[float, float] | None = None, top_z_m: float | None = None,
                   clutter: int | None = None, cup_at: tuple[float, float] | None = None
                   ) -> TabletopScene:
    """Build a table with clutter. Same seed, same scene.

    Args:
        world: Where to build it.
        seed: Layout seed.
        center_xy: Table centre.
        size_xy: Table size (default: seeded, 0.6–0.8 × 0.8–1.0 m).
        top_z_m: Table-top height (default: seeded, 0.70–0.76 m).
        clutter: Number of clutter objects (default: seeded, 1–3).
        cup_at: Place a cup here (the paper's table-wiping trial).
    """
    rng = np.random.default_rng(seed)
    sx, sy = size_xy or (float(rng.uniform(0.6, 0.8)), float(rng.uniform(0.8, 1.0)))
    top = top_z_m if top_z_m is not None else float(rng.uniform(0.70, 0.76))
    cx, cy = center_xy
    color = TABLE_COLORS[int(rng.integers(len(TABLE_COLORS)))]
    thick = 0.04
    # wood grain drawn from its own seed (the layout's random stream stays as it was)
    grain = textures.make("wood", int(np.random.SeedSequence([seed, 7]).generate_state(1)[0]), (sx, sy),
                          tuple(color), m_per_px=2e-3, plank_m=(0.06, 0.12))
    world.add_box("table_top", (cx, cy, top - thick / 2), (sx / 2, sy / 2, thick / 2), color, texture=grain)
    for i, (dx, dy) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)]):
        world.add_box(f"table_leg_{i}", (cx + dx * (sx / 2 - 0.04), cy + dy * (sy / 2 - 0.04),
                                         (top - thick) / 2), (0.025, 0.025, (top - thick) / 2),
                      tuple(0.7 * c for c in color))
    table = shapely.box(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)
    items: list[Clutter] = []
    if cup_at is not None:
        items.append(_cup(world, "cup", cup_at, top, (0.9, 0.9, 0.95)))
    n = int(rng.integers(1, 4)) if clutter is None else clutter
    tries = 0
    while len(items) < n + (cup_at is not None) and tries < 50:
        tries += 1
        kind = CLUTTER_KINDS[int(rng.integers(len(CLUTTER_KINDS)))]
        # Clutter stays on the far half so the near half is free to wipe.
        xy = (float(rng.uniform(cx, cx + sx / 2 - 0.08)), float(rng.uniform(cy - sy / 2 + 0.08,
                                                                               cy + sy / 2 - 0.08)))
        if any(c.footprint.distance(shapely.Point(xy)) < 0.12 for c in items):
            continue
        items.append(_place(world, kind, f"{kind}_{len(items)}", xy, top, rng))
    return TabletopScene(table, top, tuple(items), seed)


def clutter_on(world: SimWorld, outline: BaseGeometry, top_z_m: float, seed: int, n: int, *,
               prefix: str = "", keep_clear: BaseGeometry | None = None) -> tuple[Clutter, ...]:
    """``n`` seeded objects (cups, tissue boxes, books, plants) on a top of any outline (a
    household table), 8 cm in from its edges, 12 cm apart, off ``keep_clear``."""
    rng = np.random.default_rng([seed, 11])
    inner = outline.buffer(-0.08)
    if inner.is_empty:
        return ()
    x0, y0, x1, y1 = inner.bounds
    items: list[Clutter] = []
    for _ in range(50 * max(n, 1)):
        if len(items) >= n:
            break
        kind = CLUTTER_KINDS[int(rng.integers(len(CLUTTER_KINDS)))]
        xy = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
        p = shapely.Point(xy)
        if not inner.contains(p) or (keep_clear is not None and keep_clear.distance(p) < 0.08):
            continue
        if any(c.footprint.distance(p) < 0.12 for c in items):
            continue
        items.append(_place(world, kind, f"{prefix}{kind}_{len(items)}", xy, top_z_m, rng))
    return tuple(items)


def _place(world: SimWorld, kind: str, name: str, xy: tuple[float, float], top: float,
           rng: np.random.Generator) -> Clutter:
    if kind == "cup":
        return _cup(world, name, xy, top, tuple(rng.uniform(0.2, 0.9, 3)))
    if kind == "plant":
        r, h = 0.05, 0.22
        world.add_cylinder(name, (*xy, top + 0.06), r, 0.06, (0.55, 0.3, 0.2))
        world.add_box(f"{name}_leaves", (*xy, top + 0.16), (0.07, 0.07, 0.06), (0.2, 0.55, 0.2))
        return Clutter(name, kind, xy, shapely.Point(xy).buffer(0.07), h)
    hx, hy, hz = (0.06, 0.04, 0.035) if kind == "tissues" else (0.10, 0.075, 0.02)
    yaw = float(rng.uniform(0, np.pi))
    world.add_box(name, (*xy, top + hz), (hx, hy, hz), tuple(rng.uniform(0.2, 0.9, 3)), yaw_rad=yaw)
    fp = shapely.affinity.rotate(shapely.box(-hx, -hy, hx, hy), yaw, use_radians=True)
    return Clutter(name, kind, xy, shapely.affinity.translate(fp, *xy), 2 * hz)


def _cup(world: SimWorld, name: str, xy: tuple[float, float], top: float, color) -> Clutter:
    r, h = 0.04, 0.10
    world.add_cylinder(name, (xy[0], xy[1], top + h / 2), r, h / 2, color)
    return Clutter(name, "cup", xy, shapely.Point(xy).buffer(r), h)


class TableSensing:
    """What an overhead depth camera tells a wiping tool about the table ahead of it.

    Args:
        world: The SAPIEN world.
        top_z_m: Table-top height.
        skip: The robot's own entities (its links occlude pixels, they are not obstacles).
    """

    def __init__(self, world: SimWorld, top_z_m: float, skip: set[object]):
        self.world, self.top_z_m, self.skip = world, top_z_m, skip

    def height_at(self, xy: np.ndarray, *, top_names: frozenset[str] = TOP_NAMES) -> float | None:
        """Height above the table top of what a depth pixel looking down at xy sees (None:
        the bare table, an entity named in ``top_names``). Robot links in the way are looked
        past."""
        top = self.top_z_m
        origin = np.array([xy[0], xy[1], top + 1.0])
        hit = self.world.raycast(origin.tolist(), (0, 0, -1), 1.2)
        while hit is not None and hit[1] in self.skip:
            origin = origin - np.array([0, 0, hit[0] + 1e-3])
            hit = self.world.raycast(origin, (0, 0, -1), max(origin[2] - top + 0.1, 0.0))
        if hit is None or hit[1].name in top_names:
            return None
        return float(origin[2] - hit[0] - top)

    def obstacle_ahead(self, xy: np.ndarray, yaw_rad: float, half_width_m: float, d_m: float, *,
                       top_names: frozenset[str] = TOP_NAMES) -> bool:
        """Anything standing on the table within d_m ahead of a tool of half width half_width_m."""
        h = np.array([np.cos(yaw_rad), np.sin(yaw_rad)])
        n = np.array([-h[1], h[0]])
        for s in np.linspace(half_width_m, half_width_m + d_m, 6):
            for lat in (-half_width_m, 0.0, half_width_m):
                z = self.height_at(xy + s * h + lat * n, top_names=top_names)
                if z is not None and z > 0.005:
                    return True
        return False

    def clearance_under(self, xy: np.ndarray, yaw_rad: float, half_width_m: float) -> float | None:
        """Free height under the object just ahead of the tool (0 for a cup), None if nothing."""
        p = xy + (half_width_m + 0.05) * np.array([np.cos(yaw_rad), np.sin(yaw_rad)])
        hit = self.world.raycast((p[0], p[1], self.top_z_m + 0.001), (0, 0, 1), 1.0)
        if hit is None or hit[1] in self.skip:
            return None
        return float(hit[0] + 0.001)
