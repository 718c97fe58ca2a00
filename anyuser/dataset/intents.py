"""What a user means, before they draw: intended paths and areas on the work plane of a scene,
as seen from a person's viewpoint (free of furniture, inside the photo), and the labels
that follow from them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from anyuser.camera import CameraModel
from anyuser.policy.vocab import turn_for

LENGTHS = {"short": (0, 2), "medium": (3, 5), "long": (6, 12)}
ROBOT_HALF_WIDTH_M = 0.3


@dataclass
class Intent:
    """One instruction's intended geometry (work-plane metres) and semantics.

    Attributes:
        instruction_class: ``path``, ``area`` or ``interaction``.
        path: Intended polyline (paths, interactions), else None.
        region: Intended area polygon (areas), after language constraints.
        drawn_region: The polygon the user outlines (areas), before constraints.
        keepouts: Regions the words exclude.
        target: The furniture an interaction asks about (name, kind, clearance).
        constraint: ``avoid``, ``no_under``, ``half`` or None.
        corners: Intended corner count.
    """

    instruction_class: str
    path: np.ndarray | None = None
    region: BaseGeometry | None = None
    drawn_region: BaseGeometry | None = None
    keepouts: list[BaseGeometry] = field(default_factory=list)
    target: dict[str, Any] | None = None
    constraint: str | None = None
    corners: int = 0


class Space:
    """Where intents may go: free work-plane space that the camera sees.

    Args:
        free: Free polygon on the work plane (room minus furniture, grown by the robot).
        camera: The user's camera.
        margin_px: Keep points this far inside the image.
    """

    def __init__(
        self,
        free: BaseGeometry,
        camera: CameraModel,
        sees_plane: np.ndarray | None = None,
        margin_px: float = 12.0,
        max_range_m: float = 7.0,
    ):
        self.free = free
        shapely.prepare(self.free)
        self.camera, self.margin, self.max_range = camera, margin_px, max_range_m
        self.sees_plane = sees_plane  # per rendered pixel: the photo shows the work plane there

    def visible(self, xy: np.ndarray, *, occlusion: bool = True) -> np.ndarray:
        """In the photo (inside the margins, in front, in range) and, with ``occlusion``, not
        hidden behind furniture: what a user can draw on."""
        c = self.camera
        world = np.column_stack([xy, np.full(len(xy), c.plane_z_m)])
        uv, depth = c.project(world)
        inside = (
            (
                (uv[:, 0] > self.margin)
                & (uv[:, 0] < c.width - self.margin)
                & (uv[:, 1] > self.margin)
                & (uv[:, 1] < c.height - self.margin)
            )
            & (depth > 0.3)
            & (depth < self.max_range)
        )
        if occlusion and self.sees_plane is not None and inside.any():
            h, w = self.sees_plane.shape
            iu = np.clip((uv[inside, 0] * w / c.width).astype(int), 0, w - 1)
            iv = np.clip((uv[inside, 1] * h / c.height).astype(int), 0, h - 1)
            ok = inside.copy()
            ok[inside] = self.sees_plane[iv, iu]
            return ok
        return inside

    def ok_segment(self, a: np.ndarray, b: np.ndarray, *, free: bool = True) -> bool:
        n = max(2, int(np.linalg.norm(b - a) / 0.08) + 1)
        pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
        if not self.visible(pts).all():
            return False
        return not free or bool(shapely.contains_xy(self.free, pts[:, 0], pts[:, 1]).all())

    def random_point(self, rng: np.random.Generator, tries: int = 200) -> np.ndarray | None:
        x0, y0, x1, y1 = self.free.bounds
        for _ in range(tries):
            p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if self.free.contains(shapely.Point(p)) and self.visible(p[None])[0]:
                return p
        return None


def _turn(rng: np.random.Generator) -> float:
    """A turn as people draw them: mostly near ±45° or ±90°, sometimes anything in between."""
    sign = rng.choice([-1.0, 1.0])
    if rng.random() < 0.7:
        return sign * math.radians(float(rng.choice([45.0, 90.0])) + rng.normal(0, 5))
    return sign * math.radians(rng.uniform(25, 120))


def sample_path(
    space: Space,
    rng: np.random.Generator,
    corners: int,
    seg_m: tuple[float, float],
    start: np.ndarray | None = None,
    heading: float | None = None,
) -> np.ndarray | None:
    """A free, visible polyline with ``corners`` turns (some corners drawn as smooth curves)."""
    for _ in range(30):
        p = start if start is not None else space.random_point(rng)
        if p is None:
            return None
        h = rng.uniform(-math.pi, math.pi) if heading is None else heading
        pts = [p]
        ok = True
        for i in range(corners + 1):
            placed = False
            for _ in range(10):
                hi = h + (_turn(rng) if i > 0 else 0.0)
                q = pts[-1] + rng.uniform(*seg_m) * np.array([math.cos(hi), math.sin(hi)])
                if space.ok_segment(pts[-1], q):
                    pts.append(q)
                    h, placed = hi, True
                    break
            if not placed:
                ok = False
                break
        if ok:
            return _curve_some_corners(np.asarray(pts), rng)
    return None


def _curve_some_corners(pts: np.ndarray, rng: np.random.Generator, p: float = 0.15) -> np.ndarray:
    """Replace a few sharp corners by arcs (the intent is a curve there, not a corner)."""
    out = [pts[0]]
    for i in range(1, len(pts) - 1):
        if rng.random() < p:
            a, b, c = pts[i - 1], pts[i], pts[i + 1]
            t = 0.35 * min(np.linalg.norm(a - b), np.linalg.norm(c - b))
            p0 = b + (a - b) / np.linalg.norm(a - b) * t
            p1 = b + (c - b) / np.linalg.norm(c - b) * t
            s = np.linspace(0, 1, 7)[:, None]
            out.extend((1 - s) ** 2 * p0 + 2 * s * (1 - s) * b + s**2 * p1)
        else:
            out.append(pts[i])
    out.append(pts[-1])
    return np.asarray(out)


def count_corners(path: np.ndarray, min_deg: float = 30.0) -> int:
    """Corners of an intended path: each turn of at least ``min_deg``, and each run of small
    turns (a curve) that adds up to at least ``min_deg``, counted once."""
    d = np.diff(path, axis=0)
    turns = np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0])))
    lim = math.radians(min_deg)
    n, run = 0, 0.0
    for t in [*turns, 0.0]:  # a trailing 0 closes the last run
        if abs(t) >= lim:
            n += 1 + (abs(run) >= lim)
            run = 0.0
        elif abs(t) > 1e-6 and (run == 0.0 or np.sign(t) == np.sign(run)):
            run += t
        else:
            n += abs(run) >= lim
            run = t if abs(t) > 1e-6 else 0.0
    return int(n)


def sample_area(space: Space, rng: np.random.Generator, size_m: tuple[float, float]) -> BaseGeometry | None:
    """A closed outline (rotated rectangle, quadrilateral or ellipse) in free visible space."""
    for _ in range(40):
        c = space.random_point(rng)
        if c is None:
            return None
        w, h = rng.uniform(*size_m), rng.uniform(*size_m)
        kind = rng.choice(["rect", "quad", "ellipse"], p=[0.5, 0.3, 0.2])
        if kind == "ellipse":
            t = np.linspace(0, 2 * math.pi, 24, endpoint=False)
            pts = np.column_stack([w / 2 * np.cos(t), h / 2 * np.sin(t)])
        else:
            pts = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
            if kind == "quad":
                pts = pts + rng.normal(0, 0.08 * min(w, h), pts.shape)
        a = rng.uniform(0, math.pi)
        R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        poly = shapely.Polygon(pts @ R.T + c)
        ring = np.asarray(poly.exterior.coords)
        if poly.is_valid and all(space.ok_segment(p, q) for p, q in itertools.pairwise(ring)):
            return poly
    return None


def chord_labels(segments: list[Any], intent: Intent) -> tuple[list[str], list[float | None]]:
    """Per drawn segment, the macro its intended geometry calls for (rules 1 and 2 applied to the
    intended chords, not the noisy ones), and ``check_under`` for an interaction's last segment.

    Returns:
        (labels, intended dψ in degrees per segment; None for areas).
    """
    line = shapely.LineString(intent.path) if intent.path is not None and len(intent.path) > 1 else None
    labels: list[str] = []
    dpsis: list[float | None] = []
    prev_dir: dict[int, np.ndarray] = {}
    for s in segments:
        if s.is_area or line is None:
            labels.append("cover_area" if s.is_area else "forward")
            dpsis.append(None if s.is_area else 0.0)
            continue
        g = np.asarray(s.ground, float)
        a, b = line.project(shapely.Point(g[0])), line.project(shapely.Point(g[-1]))
        pa, pb = np.asarray(line.interpolate(a).coords[0]), np.asarray(line.interpolate(b).coords[0])
        d = pb - pa
        if np.linalg.norm(d) < 1e-6:  # both ends project to one point: no direction of its own
            labels.append("forward")
            dpsis.append(0.0)
            continue
        d = d / np.linalg.norm(d)
        prev = prev_dir.get(s.stroke)  # a stroke's first segment turns by 0, as in the segmenter
        dpsi = 0.0 if prev is None else math.degrees(math.atan2(prev[0] * d[1] - prev[1] * d[0], prev @ d))
        prev_dir[s.stroke] = d
        labels.append(turn_for(dpsi)[0])
        dpsis.append(round(dpsi, 2))
    if intent.instruction_class == "interaction" and intent.constraint != "no_under":
        last = max(i for i, s in enumerate(segments) if not s.is_area)
        labels[last] = "check_under"
    return labels, dpsis
