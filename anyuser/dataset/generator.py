"""HouseholdSketch-Sim generation: scenes → viewpoints → intents → human-like strokes → labels →
photos, written as shards (see :mod:`anyuser.dataset.storage`).

One SAPIEN world per process is reused for every scene (:class:`SceneRenderer`, which also
reduces each photo to its per-patch targets). Everything is seeded: the same ``seed`` gives
the same dataset, shard by shard. Scenes are split by seed (``split_of``), so a test scene
is never a training scene.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import shapely

from anyuser.dataset import intents as it
from anyuser.dataset.language import phrase
from anyuser.dataset.render import PHOTO_WH, SceneRenderer
from anyuser.dataset.strokes import StrokeModel, arrowhead, draw
from anyuser.dataset.sweeps import as_sweep, room_top, sample_sweep, top_viewpoint
from anyuser.errors import AnyuserError
from anyuser.grounding.camera import CameraModel
from anyuser.sim.household import CATEGORIES
from anyuser.sketch import SegmentationConfig, Sketch, segment_sketch

log = logging.getLogger(__name__)
SCENE_KINDS = (*CATEGORIES, "tabletop")
CLASSES = ("path", "area", "interaction")
TABLE_CLASSES = ("path", "area", "sweep")
TASKS_PER_SCENE = 3
H_CLEARANCE_M = 1.0
MAX_FAILURES_IN_A_ROW = 300


def split_of(scene_seed: int) -> str:
    """Split by scene seed: 80 % train, 10 % val, 10 % test."""
    r = (scene_seed * 2654435761) % 100
    return "train" if r < 80 else ("val" if r < 90 else "test")


@dataclass(frozen=True)
class GenConfig:
    """Generation settings.

    Attributes:
        seed: Dataset seed.
        image_size: Stored image side (square), px.
        text_fraction: Share of samples with words.
        split: Only scenes of this split (None: all, each scene in its own split).
    """

    seed: int = 0
    image_size: int = 224
    text_fraction: float = 0.67
    split: str | None = None


def _viewpoint(kind: str, scene: Any, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """A person photographing the room (or the table): eye 1.2–1.8 m, looking down at the floor."""
    if kind == "tabletop":
        c = scene.table.centroid
        a = rng.uniform(-math.pi, math.pi)
        d = rng.uniform(0.9, 1.6)
        eye = np.array([c.x + d * math.cos(a), c.y + d * math.sin(a), rng.uniform(1.2, 1.8)])
        return (
            eye,
            np.array([c.x, c.y, scene.top_z_m]) + np.r_[rng.normal(0, 0.08, 2), 0],
            rng.uniform(50, 70),
        )
    W, D = scene.room_xy
    free = scene.room.buffer(-0.3)
    for f in scene.obstacles():
        free = free.difference(f.footprint.buffer(0.25))
    for _ in range(50):
        p = np.array([rng.uniform(0.3, W - 0.3), rng.uniform(0.3, D - 0.3)])
        if not free.contains(shapely.Point(p)):
            continue
        a = math.atan2(D / 2 - p[1], W / 2 - p[0]) + rng.normal(0, 0.5)
        dist = rng.uniform(1.5, 3.5)
        tgt = p + dist * np.array([math.cos(a), math.sin(a)])
        if scene.room.buffer(-0.2).contains(shapely.Point(tgt)):
            return np.array([*p, rng.uniform(1.2, 1.8)]), np.array([*tgt, 0.0]), rng.uniform(50, 75)
    return np.array([W / 2, 0.2, 1.6]), np.array([W / 2, D / 2, 0.0]), 62.0


def _free_space(kind: str, scene: Any) -> Any:
    if kind == "tabletop":
        free = scene.table.buffer(-0.06)
        for k in scene.keepouts(0.05):
            free = free.difference(k)
        return free
    free = scene.room.buffer(-it.ROBOT_HALF_WIDTH_M)
    for f in scene.obstacles():
        free = free.difference(f.footprint.buffer(it.ROBOT_HALF_WIDTH_M))
    return free


def _free_top(scene: Any) -> Any:
    """The table top a sweep can wipe: the top minus what stands on it."""
    return scene.table.difference(shapely.union_all(scene.keepouts(0.02, tall_margin_m=0.0)))


def _intent(
    kind: str, scene: Any, space: it.Space, cls: str, rng: np.random.Generator, length: str,
    top: Any = None,
) -> it.Intent | None:
    table = kind == "tabletop"
    lo, hi = it.LENGTHS[length]
    # many corners fit a photo's free floor only with shorter legs (people draw them smaller too)
    seg_m = {"short": (0.4, 1.1), "medium": (0.35, 0.9), "long": (0.3, 0.6)}[length]
    if table:
        seg_m = (seg_m[0] / 5, seg_m[1] / 5)
    if cls == "sweep":
        return sample_sweep(space, rng, top.footprint if top is not None else _free_top(scene))
    if cls == "path":
        k = int(rng.integers(lo, hi + 1))
        path = it.sample_path(space, rng, k, seg_m)
        return None if path is None else it.Intent("path", path=path, corners=it.count_corners(path))
    if cls == "area":
        poly = it.sample_area(space, rng, (0.12, 0.35) if table else (0.8, 2.0))
        if poly is None:
            return None
        intent = it.Intent("area", region=poly, drawn_region=poly, corners=0)
        # a rug that takes a real share of the area and leaves most of it: "avoid the rug"
        rugs = (
            []
            if table
            else [
                f
                for f in scene.furniture
                if f.kind == "rug" and 0.05 < f.footprint.intersection(poly).area / poly.area < 0.7
            ]
        )
        if rugs and rng.random() < 0.7:
            intent.constraint, intent.keepouts = "avoid", [rugs[0].footprint.intersection(poly)]
            intent.region = poly.difference(rugs[0].footprint)
            intent.target = {"name": rugs[0].name, "kind": "rug", "clearance_m": 0.0}
        elif rng.random() < 0.15:
            intent.constraint = "half"
        return intent
    # interaction: a path that ends under furniture with some free height under it
    under = [f for f in scene.obstacles() if 0.05 < f.clearance_m < H_CLEARANCE_M]
    if table or not under:
        return None
    seen = [f for f in under if space.visible(np.asarray([f.center_xy]), occlusion=False)[0]] or under
    f = seen[int(rng.integers(len(seen)))]
    inside = f.footprint.buffer(-0.15)
    if inside.is_empty:
        return None
    c = np.asarray(f.footprint.centroid.coords[0])
    eye = space.camera.T_world_camera[:2, 3]
    toward = math.atan2(eye[1] - c[1], eye[0] - c[0])  # approach from the photographer's side: in view
    for _ in range(40):
        a = toward + rng.normal(0, 0.8)
        u = np.array([math.cos(a), math.sin(a)])  # from the end, out from under the furniture
        end = c + rng.uniform(0.0, 0.4) * u
        if not inside.contains(shapely.Point(end)):
            continue
        hit = shapely.LineString([end, end + 10 * u]).intersection(f.footprint.boundary)
        if hit.is_empty:
            continue
        edge = np.asarray(shapely.get_coordinates(hit)[0])
        start = edge + rng.uniform(0.7, 1.4) * u
        # under the furniture the floor is hidden in the photo: the end only has to be in frame
        if (
            not space.ok_segment(edge + 0.45 * u, start)
            or not space.visible(np.array([end]), occlusion=False)[0]
        ):
            continue
        k = int(rng.integers(lo, hi + 1))
        head = np.array([start])
        if k > 0:
            back = it.sample_path(space, rng, k - 1, seg_m, start=start, heading=a + rng.normal(0, 0.8),
                                  avoid=shapely.LineString([start, end]))
            if back is None:
                continue
            head = back[::-1]
        path = np.vstack([head, end])
        intent = it.Intent(
            "interaction",
            path=path,
            corners=it.count_corners(path),
            target={"name": f.name, "kind": f.kind, "clearance_m": round(f.clearance_m, 4)},
        )
        if rng.random() < 0.2:
            intent.constraint = "no_under"
            intent.path = np.vstack([head, edge + 0.45 * u])
        return intent
    return None


def make_task(
    renderer: SceneRenderer,
    kind: str,
    scene: Any,
    scene_seed: int,
    t: int,
    cfg: GenConfig,
    stroke_model: StrokeModel | None = None,
) -> dict[str, Any] | None:
    """One sample (annotation dict, its photo and its per-patch targets), or None if this
    viewpoint/intent failed.

    In order, each drawing from the task's own random stream (so a task is the same whatever
    else is generated): the photo's viewpoint, the instruction and what it means, the drawing,
    its segmentation (a drawing that reads as another kind of instruction is redrawn), the words."""
    rng = np.random.default_rng([cfg.seed, scene_seed, t])
    split = split_of(scene_seed)
    top, (eye, target, fovy), plane_z, free = _view(kind, scene, rng)
    rgb, cam = renderer.render(eye, target, fovy, plane_z)
    space = it.Space(free, cam, renderer.sees_plane)
    intent = _pick_intent(kind, scene, space, rng, top)
    if intent is None:
        return None
    drawn = _draw(intent, cam, rng, stroke_model or StrokeModel(), kind, scene)
    if drawn is None:
        return None
    intent, sketch, arrow, noise_px = drawn
    seg = segment_sketch(sketch, SegmentationConfig(), cam)
    areas = [s.is_area for s in seg.segments]
    if not seg.segments or (any(areas) != (intent.instruction_class == "area")):
        return None  # the drawing reads as another kind of instruction than meant: redraw
    if intent.instruction_class == "sweep" and not seg.arrowheads:
        return None  # a sweep without a readable head has no direction: redraw
    on_table = kind == "tabletop" or top is not None
    text, tid = _words(intent, rng, cfg, split, cam, on_table=on_table, room=kind)
    in_view = sorted(
        {
            f.kind
            for f in getattr(scene, "furniture", ())
            if space.visible(np.asarray([f.center_xy]), occlusion=False)[0]
        }
        | ({c.kind for c in scene.clutter} | {"table"} if kind == "tabletop" else set())
    )
    sample = {
        "id": f"{cfg.seed}-{scene_seed}-{t}",
        "split": split,
        # a sweep on a table in a room names that table: its top is the work plane
        "scene": {"category": kind, "seed": scene_seed, **({"top": top.name} if top is not None else {})},
        "camera": cam.to_dict(),
        "sketch": sketch.to_dict(),
        "text": text,
        "text_template": tid,
        "instruction_class": intent.instruction_class,
        "constraint": intent.constraint,
        "length_category": seg.length_category,
        "corners": seg.corners,
        "intended_corners": intent.corners,
        "noise_bound_px": noise_px,
        "arrowhead": arrow,
        "arrowhead_read": bool(seg.arrowheads),
        "objects_in_view": in_view,
        "target": intent.target,
        "intended": _intended(intent),
        "segments": _segment_records(seg, intent),
    }
    return {"rgb": rgb, "patches": renderer.patch_targets(), "sample": sample}


def _view(kind: str, scene: Any, rng: np.random.Generator) -> tuple[Any, tuple[Any, Any, float], float, Any]:
    """Where the photo is taken from: (the table top in a room it looks down at, or None;
    (eye, target, fovy); the work plane's height; the free space a drawing may use)."""
    top = room_top(kind, scene, rng)
    view = top_viewpoint(top, scene, rng) if top is not None else None
    if view is not None:  # a sweep on a table in the room: its top is the work plane
        return top, view, top.height_m, top.footprint.buffer(-0.06)
    plane_z = scene.top_z_m if kind == "tabletop" else 0.0
    return None, _viewpoint(kind, scene, rng), plane_z, _free_space(kind, scene)


def _pick_intent(kind: str, scene: Any, space: Any, rng: np.random.Generator, top: Any) -> Any:
    """The instruction's class and length, and what it means in the scene; None when the photo
    has no room for it (a length class it lacks room for steps down one at a time)."""
    classes = ("sweep",) if top is not None else TABLE_CLASSES if kind == "tabletop" else CLASSES
    cls = classes[int(rng.integers(len(classes)))]
    length = ("short", "medium", "long")[int(rng.integers(3))]
    intent = None
    order = ("long", "medium", "short")
    for attempt in range(6):
        intent = _intent(kind, scene, space, cls, rng, length, top)
        if intent is not None:
            break
        if attempt % 2 == 1:
            length = order[min(order.index(length) + 1, 2)]
    return intent


def _draw(intent: Any, cam: Any, rng: np.random.Generator, model: StrokeModel, kind: str,
          scene: Any) -> tuple[Any, Sketch, Any, float] | None:
    """The drawing a person makes of ``intent`` on the photo: (the intent, a straight arrow on a
    table now a sweep; the sketch; its arrowhead, if drawn; the pen's noise bound, px); None when
    a table's straight arrow leaves no sweep."""
    strokes, times, bounds = [], [], []
    arrow = None
    if intent.path is not None:
        line = shapely.LineString(intent.path).segmentize(0.05)
        px = cam.plane_to_pixel(np.asarray(line.coords))
        diag = float(np.linalg.norm(np.ptp(px, axis=0))) or 1.0  # the drawing's own size, as people scale
        pieces = [px]
        if len(px) > 30 and rng.random() < 0.08:  # the finger lifts once and goes on
            cut = int(rng.integers(10, len(px) - 10))
            pieces = [px[: cut + 1], px[cut + 1 :]]
        for piece in pieces:
            pts, tt, b = draw(_simplify(piece), rng, model, diag)
            strokes.append(pts)
            times.append(tt)
            bounds.append(b)
        last = _simplify(pieces[-1])  # the barbs follow the intended path's last leg
        # a sweep is an arrow: its head is what says which way to wipe
        head_model = replace(model, arrow_prob=1.0) if intent.instruction_class == "sweep" else model
        arrow = arrowhead(strokes, times, rng, head_model, diag,
                          direction=last[-1] - last[-2] if len(last) > 1 else None)
        if kind == "tabletop" and intent.instruction_class == "path" and intent.corners == 0 and arrow:
            intent = as_sweep(intent, _free_top(scene))  # a straight arrow on a table is a sweep
            if intent is None:
                return None
    else:
        assert intent.drawn_region is not None, "an area intent has the region it outlines"
        ring = np.asarray(intent.drawn_region.exterior.coords)[:-1]
        ring = np.asarray(shapely.LineString(np.vstack([ring, ring[:1]])).segmentize(0.05).coords)[:-1]
        ring_px = cam.plane_to_pixel(ring)
        pts, tt, b = draw(
            _simplify(ring_px), rng, model, float(np.linalg.norm(np.ptp(ring_px, axis=0))), closed=True
        )
        strokes.append(pts)
        times.append(tt)
        bounds.append(b)
    w, h = PHOTO_WH
    strokes = [np.clip(s, 0, [w, h]) for s in strokes]
    return intent, Sketch(w, h, tuple(strokes), tuple(times)), arrow, round(float(max(bounds)), 2)


def _words(intent: Any, rng: np.random.Generator, cfg: GenConfig, split: str, cam: Any, *,
           on_table: bool, room: str) -> tuple[str | None, str | None]:
    """The words with the drawing, if any (always with a constraint), and their template id; a
    "half" constraint narrows the intent's region to the side the words keep."""
    if not (rng.random() < cfg.text_fraction or intent.constraint is not None):
        return None, None
    obj = (intent.target or {}).get("kind", "table")
    plane = "table" if on_table else "floor"
    p = phrase(intent.instruction_class, rng, split=split, plane=plane, obj=obj, room=room)
    text, tid = p.text, p.template_id
    if intent.constraint is not None:
        side = "left"
        if intent.constraint == "half":
            side = str(rng.choice(["left", "right"]))
            intent.region = _half(intent.drawn_region, cam, side)
        c = phrase(intent.constraint, rng, split=split, plane=plane, obj=obj, side=side)
        text, tid = f"{text}, {c.text}", f"{tid}+{c.template_id}"
    return text, tid


def _intended(intent: Any) -> dict[str, Any]:
    """What the drawing means on the work plane, as stored (a sweep's arrow apart: a sweep has
    no path to follow)."""
    sweep = intent.instruction_class == "sweep"
    return {
        "path": None if intent.path is None or sweep else np.round(intent.path, 4).tolist(),
        "arrow": np.round(intent.path, 4).tolist() if sweep and intent.path is not None else None,
        "region": None if intent.region is None else shapely.geometry.mapping(intent.region),
        "drawn_region": _coords(intent.drawn_region),
        "keepouts": [shapely.geometry.mapping(k) for k in intent.keepouts],
    }


def _segment_records(seg: Any, intent: Any) -> list[dict[str, Any]]:
    """Each segment as stored, with its label (the macro the intent asks for there)."""
    labels, intended_dpsi = it.chord_labels(list(seg.segments), intent)
    return [
        {
            "index": s.index,
            "stroke": s.stroke,
            "macro": lab,
            "is_area": s.is_area,
            "dpsi_deg": round(s.dpsi_deg, 2),
            "intended_dpsi_deg": idp,
            "length_m": None if s.length_m is None else round(s.length_m, 4),
            "points": np.round(s.normalized, 4).tolist(),
            "point_range": [s.start, s.stop],
            "keypoints": [{"type": k.type, "xy": _norm(k.xy, s)} for k in s.keypoints],
        }
        for s, lab, idp in zip(seg.segments, labels, intended_dpsi, strict=True)
    ]


def _simplify(px: np.ndarray) -> np.ndarray:
    """The intended line's corners (the stroke model rounds them itself)."""
    return np.asarray(shapely.LineString(px).simplify(0.5).coords)


def _half(poly: Any, cam: CameraModel, side: str) -> Any:
    """The left/right half of an area as the user sees it (split at its centroid's image column)."""
    ring = np.asarray(poly.exterior.coords)
    uv = cam.plane_to_pixel(ring)
    u0 = float(shapely.Polygon(uv).centroid.x)
    big = 1e4
    box = shapely.box(-big, -big, u0, big) if side == "left" else shapely.box(u0, -big, big, big)
    half_px = shapely.Polygon(uv).intersection(box)
    if half_px.is_empty or half_px.geom_type != "Polygon":
        return poly
    return shapely.Polygon(cam.pixel_to_plane(np.asarray(half_px.exterior.coords)))


def _coords(g: Any) -> list[list[float]] | None:
    if g is None or g.is_empty:
        return None
    g = g if g.geom_type == "Polygon" else max(getattr(g, "geoms", [g]), key=lambda x: x.area)
    return np.round(np.asarray(g.exterior.coords), 4).tolist()


def _norm(xy: Any, s: Any) -> list[float]:
    p = np.asarray(s.polyline, float)  # (a segment may own no input point; its polyline has two)
    lo, hi = p.min(axis=0), p.max(axis=0)
    c, r = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-9)
    return [round(float((xy[0] - c[0]) / r), 4), round(float((xy[1] - c[1]) / r), 4)]


def scene_seeds(cfg: GenConfig, shard: int, n_shards: int) -> Any:
    """This shard's scene seeds, in order: of the seeds in the requested split (all, if none),
    every ``n_shards``-th one, so every shard gets its share of any split."""
    m = 0
    for j in itertools.count():
        s = cfg.seed * 1_000_003 + j
        if cfg.split is not None and split_of(s) != cfg.split:
            continue
        if m % n_shards == shard:
            yield s
        m += 1


def generate_shard(
    cfg: GenConfig,
    n_tasks: int,
    shard: int,
    n_shards: int,
    on_task: Callable[[dict[str, Any], np.ndarray, dict[str, np.ndarray]], None],
    progress: Callable[[int], None] | None = None,
) -> int:
    """Generate ``n_tasks`` samples of one shard, calling ``on_task(sample, rgb, patches)`` for
    each (``patches``: :meth:`SceneRenderer.patch_targets`)."""
    renderer = SceneRenderer()
    done = failed = 0
    for scene_seed in scene_seeds(cfg, shard, n_shards):
        kind = SCENE_KINDS[scene_seed % len(SCENE_KINDS)]
        scene = renderer.build(kind, scene_seed)
        for t in range(TASKS_PER_SCENE):
            if done >= n_tasks:
                return done
            try:
                task = make_task(renderer, kind, scene, scene_seed, t, cfg)
            except Exception:  # a geometry corner case costs one task, not the shard (deterministic)
                log.warning("task %s-%s-%s skipped", cfg.seed, scene_seed, t, exc_info=True)
                task = None
            if task is None:
                failed += 1
                if failed > MAX_FAILURES_IN_A_ROW:
                    raise AnyuserError(
                        f"{failed} tasks in a row could not be made (last scene {scene_seed})",
                        code="generation_failed",
                        field="seed",
                    )
                continue
            failed = 0
            on_task(task["sample"], task["rgb"], task["patches"])
            done += 1
            if progress is not None:
                progress(1)
        if done >= n_tasks:
            return done
    return done
