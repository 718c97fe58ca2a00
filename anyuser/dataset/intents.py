"""What a user means, before they draw: intended paths (routes toward a goal, around
furniture) and areas on the work plane of a scene, as seen from a person's viewpoint (free of
furniture, inside the photo), and the labels that follow from them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from anyuser.grounding.camera import CameraModel
from anyuser.policy.vocab import turn_for
from anyuser.polyline import wrap_rad

LENGTHS = {"short": (0, 2), "medium": (3, 5), "long": (6, 12)}
ROBOT_HALF_WIDTH_M = 0.3


@dataclass
class Intent:
    """One instruction's intended geometry (work-plane metres) and semantics.

    Attributes:
        instruction_class: ``path``, ``area``, ``interaction`` or ``sweep`` (a straight arrow
            over a table top: its band, :mod:`anyuser.dataset.sweeps`).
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
        # CameraModel.project for plane points, its inverse pose taken once: samplers ask a lot
        T_cw = np.linalg.inv(camera.T_world_camera)
        self._R2, self._t = T_cw[:3, :2].T, T_cw[:3, :3] @ [0, 0, camera.plane_z_m] + T_cw[:3, 3]

    def visible(self, xy: np.ndarray, *, occlusion: bool = True) -> np.ndarray:
        """In the photo (inside the margins, in front, in range) and, with ``occlusion``, not
        hidden behind furniture: what a user can draw on."""
        c = self.camera
        Pc = np.asarray(xy, float) @ self._R2 + self._t
        depth = Pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack([c.fx * Pc[:, 0] / depth + c.cx, c.fy * Pc[:, 1] / depth + c.cy])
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
            # inside the margins: the indices are in range already, the minimum only guards it
            iu = np.minimum((uv[inside, 0] * w / c.width).astype(int), w - 1)
            iv = np.minimum((uv[inside, 1] * h / c.height).astype(int), h - 1)
            ok = inside.copy()
            ok[inside] = self.sees_plane[iv, iu]
            return ok
        return inside

    def ok_segment(self, a: np.ndarray, b: np.ndarray, *, free: bool = True) -> bool:
        n = max(2, int(np.linalg.norm(b - a) / 0.08) + 1)
        pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
        # the cheaper test first: most rejected legs run into furniture or out of the room
        if free and not shapely.contains_xy(self.free, pts[:, 0], pts[:, 1]).all():
            return False
        return bool(self.visible(pts).all())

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


LOOP_SHARE = {"short": 0.0, "medium": 0.04, "long": 0.08}  # routes that deliberately loop back
ATTEMPTS = 15
MAX_OFF_GOAL = math.radians(110)  # a route's heading stays within this of its goal's bearing


def sample_path(
    space: Space,
    rng: np.random.Generator,
    corners: int,
    seg_m: tuple[float, float],
    start: np.ndarray | None = None,
    heading: float | None = None,
    avoid: BaseGeometry | None = None,
) -> np.ndarray | None:
    """A route: a free, visible polyline with ``corners`` turns (some corners drawn as smooth
    curves) that heads for a goal in the free space and goes around what is in the way.

    Each turn is one people draw (:func:`_turn`); its side is the one toward the goal (mostly:
    a route may swing out), a leg never runs back past ``MAX_OFF_GOAL`` from the goal's
    bearing, and no leg crosses or grazes an earlier one, so the line reads as a way through
    the room, not a tangle. Reaching its goal with turns to spare, the route heads for a new
    one. A few longer routes (``LOOP_SHARE``) loop back once on purpose: three turns to one
    side, the last leg across the first one.

    Args:
        space: Where the route may go.
        rng: The random stream.
        corners: Turns.
        seg_m: Leg length range, m.
        start: First point (default: anywhere free and visible).
        heading: First leg's heading (default: toward the goal).
        avoid: A line the route must keep clear of after its first leg (an interaction's
            last leg, which joins the route at ``start``).
    """
    gap = 0.5 * seg_m[0]  # no leg closer than this to any but its neighbours
    length_class = next(k for k, (lo, hi) in LENGTHS.items() if lo <= corners <= hi or k == "long")
    # fewer tries than a random walk needs: each one steps back where it gets stuck, and a
    # photo with no room for the route fails fast (the generator then asks for fewer corners)
    for attempt in range(ATTEMPTS):
        p = start if start is not None else space.random_point(rng)
        if p is None:
            return None
        reach = (corners + 1) * float(np.mean(seg_m)) * 0.6  # a zigzag gets ~0.6 of its length ahead
        goal = _goal(space, rng, p, reach, heading)
        if goal is None:  # no free, visible point drawn this time (a sliver of floor)
            continue
        loop_at = None
        if corners >= 4 and attempt < ATTEMPTS - 5 and rng.random() < LOOP_SHARE[length_class]:
            loop_at = int(rng.integers(1, corners - 1))  # turns loop_at .. loop_at + 2 make the loop
        pts = _route(space, rng, p, goal, corners, seg_m, heading, gap, loop_at, avoid)
        if pts is None:
            continue
        out = _curve_some_corners(pts, rng)
        # a curve cut across a corner could touch a close leg: only a planned loop may cross
        if loop_at is None and not shapely.LineString(out).is_simple:
            continue
        return out
    return None


def _goal(
    space: Space,
    rng: np.random.Generator,
    p: np.ndarray,
    reach: float,
    heading: float | None = None,
    away: BaseGeometry | None = None,
) -> np.ndarray | None:
    """A free, visible point about ``reach`` from ``p``: roughly ahead, given a heading; away
    from a route drawn so far, given one (the next place to go, not back over it)."""
    x0, y0, x1, y1 = space.free.bounds
    c = np.column_stack([rng.uniform(x0, x1, 256), rng.uniform(y0, y1, 256)])
    c = c[shapely.contains_xy(space.free, c[:, 0], c[:, 1])]
    c = c[space.visible(c)] if len(c) else c
    if not len(c):
        return None
    d = c - p
    cost = np.abs(np.hypot(d[:, 0], d[:, 1]) - reach * rng.uniform(0.7, 1.0))
    if heading is not None:
        off = np.abs(wrap_rad(np.arctan2(d[:, 1], d[:, 0]) - heading))
        cost = cost + reach * np.clip(off - math.radians(60), 0, None)
    if away is not None:
        near = shapely.distance(away, shapely.points(c))
        cost = cost + 2 * np.clip(0.5 * reach - near, 0, None)
    return np.asarray(c[int(np.argmin(cost))])


def _route(
    space: Space,
    rng: np.random.Generator,
    p: np.ndarray,
    goal: np.ndarray,
    corners: int,
    seg_m: tuple[float, float],
    heading: float | None,
    gap: float,
    loop_at: int | None,
    avoid: BaseGeometry | None,
) -> np.ndarray | None:
    """The legs of one try at a route from ``p`` (None: it got stuck, even stepping back)."""
    pts = [p]
    hs = [math.atan2(goal[1] - p[1], goal[0] - p[0]) + rng.normal(0, 0.3) if heading is None else heading]
    loop_sign = float(rng.choice([-1.0, 1.0]))
    backs = 4  # a leg that leaves no way on is taken back and drawn again, a few times
    while len(pts) < corners + 2:
        i, h = len(pts) - 1, hs[-1]
        stage = -1 if loop_at is None else i - loop_at  # 0, 1, 2: the loop's three turns
        in_loop = 0 <= stage <= 2
        for k in range(12):
            if i == 0:
                hi = h + (rng.normal(0, 0.4) if k and heading is None else 0.0)
            elif in_loop:
                hi = h + loop_sign * math.radians(90.0 + rng.normal(0, 5))
            else:
                hi = h + _toward(rng, h, math.atan2(goal[1] - pts[-1][1], goal[0] - pts[-1][0]))
            length = rng.uniform(*seg_m) * (1.0 if k < 8 else 0.75)  # a tight spot: shorter legs
            if stage == 1:  # shorter than the entry leg: the loop closes across it
                length = rng.uniform(0.4, 0.8) * float(np.linalg.norm(pts[-2] - pts[-3]))
            elif stage == 2:  # the closing leg runs on across the loop's first leg
                length = float(np.linalg.norm(pts[-2] - pts[-3])) + rng.uniform(*seg_m)
            q = pts[-1] + length * np.array([math.cos(hi), math.sin(hi)])
            if not space.ok_segment(pts[-1], q):
                continue
            leg = shapely.LineString([pts[-1], q])
            # earlier legs, all but the neighbour; a loop's closing leg may cross the loop's own
            upto = i - 2 if stage == 2 else len(pts) - 1
            if upto >= 2 and leg.distance(shapely.LineString(pts[:upto])) < gap:
                continue
            if avoid is not None and i > 0 and leg.distance(avoid) < gap:
                continue
            pts.append(q)
            hs.append(hi)
            break
        else:
            if backs == 0 or len(pts) < 2 or in_loop:
                return None
            backs -= 1
            pts.pop()
            hs.pop()
            continue
        if np.linalg.norm(goal - pts[-1]) < 0.5 * seg_m[1] and i < corners:
            left = (corners - i) * float(np.mean(seg_m)) * 0.6
            nxt = _goal(space, rng, pts[-1], left, away=shapely.LineString(pts))
            goal = goal if nxt is None else nxt  # arrived with turns to spare: on to the next place
    return np.asarray(pts)


def _toward(rng: np.random.Generator, h: float, bearing: float) -> float:
    """A drawn turn (:func:`_turn`'s sizes) to the side of the goal, mostly; never one that
    leaves the heading more than ``MAX_OFF_GOAL`` off the goal's bearing."""
    t = abs(_turn(rng))
    sides = sorted((-t, t), key=lambda s: abs(wrap_rad(h + s - bearing)))
    pick = sides[0] if rng.random() < 0.8 else sides[1]
    if abs(wrap_rad(h + pick - bearing)) > MAX_OFF_GOAL:
        pick = sides[0]
    return pick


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
    if intent.instruction_class == "sweep":  # every piece of the arrow asks for the band
        return ["cover_area"] * len(segments), [None] * len(segments)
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
