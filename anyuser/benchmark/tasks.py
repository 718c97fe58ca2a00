"""A HouseholdSketch-Sim task as the benchmark runs it: the job a user would send, the robot
in the task's rebuilt scene, and the intended geometry it is scored against.

**Start pose.** The robot starts at the first point of the intended path, facing along its
first chord (an area task: at the first vertex of the drawn outline, facing along its first
edge). The paper starts each trial "at the sketch's start"; starting on the intended path
rather than the drawn one keeps the start free of furniture (the drawn stroke may graze it)
and measures execution, not where a person lifted the pen.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from shapely.geometry import Polygon, shape
from shapely.geometry.base import BaseGeometry

from anyuser.errors import ValidationError

LANES = ("auto", "kinematic")
FLOOR_ROBOT, TABLE_ROBOT = "realman_aidal", "kuka_iiwa"
# the dataset builds every table centred on the origin; the iiwa stands 0.48 m behind it
IIWA_TABLE_AHEAD_M = 0.48


@dataclass(frozen=True)
class BenchTask:
    """One dataset task, ready to run.

    Attributes:
        id: The sample id.
        category: Scene category (``tabletop`` or a room category).
        scene_seed: The seed its scene is rebuilt from.
        length: ``short``, ``medium`` or ``long`` (the dataset's length class).
        sample: The dataset sample.
        path: Intended path (work-plane metres), None for areas.
        region: Intended region after the words' constraint (areas), else None.
        keepouts: What the words exclude ("avoid the rug"), work-plane polygons.
        truth_clearance_m: The true free height under an interaction's target.
        start: The start pose (x, y, yaw) (module docstring).
    """

    id: str
    category: str
    scene_seed: int
    length: str
    sample: Any
    path: np.ndarray | None
    region: BaseGeometry | None
    keepouts: tuple[BaseGeometry, ...]
    truth_clearance_m: float | None
    start: tuple[float, float, float]

    @property
    def table(self) -> bool:
        return self.category == "tabletop"


def from_sample(sample: Any) -> BenchTask:
    """The benchmark's view of a dataset sample."""
    it = sample.intended
    path = np.asarray(it["path"], float) if it.get("path") else None
    region = shape(it["region"]).buffer(0) if it.get("region") else None
    keepouts = tuple(shape(k).buffer(0) for k in it.get("keepouts") or [])
    if getattr(sample, "constraint", None) == "half" and region is not None and it.get("drawn_region"):
        # "only the left half": the other half of what was drawn is not to be cleaned either; more
        # than the band into it counts as entered (the paper's tolerance for minor departures)
        from anyuser.benchmark.metrics import thresholds_for

        other = Polygon(it["drawn_region"]).buffer(0).difference(region)
        other = other.buffer(-thresholds_for(sample.scene["category"]).band_m)
        if not other.is_empty:
            keepouts = (*keepouts, other)
    if path is not None and len(path) >= 2:
        d = path[1] - path[0]
        start = (float(path[0, 0]), float(path[0, 1]), math.atan2(d[1], d[0]))
    else:
        outline = it.get("drawn_region") or (list(region.exterior.coords) if region is not None else None)
        if not outline:
            raise ValidationError(f"task {sample.id} has neither an intended path nor a region",
                                  code="invalid_task", field="intended")
        ring = np.asarray(outline, float)
        d = ring[1] - ring[0]
        start = (float(ring[0, 0]), float(ring[0, 1]), math.atan2(d[1], d[0]))
    target = sample.target or {}
    clearance = target.get("clearance_m") if sample.instruction_class == "interaction" else None
    return BenchTask(
        sample.id,
        sample.scene["category"],
        int(sample.scene["seed"]),
        sample.length_category,
        sample,
        path,
        region,
        keepouts,
        None if clearance is None else float(clearance),
        start,
    )


def job_message(
    task: BenchTask,
    photo_png: bytes,
    *,
    policy: str,
    policy_options: dict[str, Any] | None,
    params: dict[str, Any] | None,
    robot: str,
) -> dict[str, Any]:
    """The ``anyuser.job/1`` message a user would send for this task: the photo, its camera,
    the drawn sketch, the words."""
    s = task.sample
    job: dict[str, Any] = {
        "schema": "anyuser.job/1",
        "job_id": f"bench-{s.id}",
        "robot": robot,
        "sketch": s.sketch,
        "camera": {**s.camera, "schema": "anyuser.camera/1"},
        "image": {"data_b64": base64.b64encode(photo_png).decode(), "media_type": "image/png"},
        "policy": policy,
    }
    if s.text:
        job["text"] = s.text
    if policy_options:
        job["policy_options"] = policy_options
    if params:
        job["params"] = params
    return job


def stored_photo_png(dataset: Any, sample: Any) -> bytes:
    """The task's photo from the dataset (stored small), at the sketch's resolution: the photo
    the task's job carries (the one its sketch was drawn on)."""
    import io

    from PIL import Image

    img = Image.fromarray(dataset.image(sample)).resize(
        (sample.sketch["width"], sample.sketch["height"]), Image.Resampling.BILINEAR
    )
    buf = io.BytesIO()
    # lossless either way; the lightest deflate costs a few ms where the default cost 40 (half a
    # kinematic task)
    img.save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def kinematic_options(task: BenchTask, extra: Perturbation | None = None) -> dict[str, Any]:
    """The ``kinematic`` robot in the task's scene: the furniture (or the table's clutter) as
    boxes with their free height, the room (or the table top) as its workspace; ``extra``: an
    unseen obstacle put on the path."""
    opts = _kinematic_options(task)
    if extra is not None:
        # not in the photo, so not in the scene the robot was given: only sensed
        opts["boxes"].append({"name": "unseen", **extra.to_dict(), "known": False})
    return opts


def _kinematic_options(task: BenchTask) -> dict[str, Any]:
    if task.table:
        scene = _tabletop_plan(task.scene_seed)
        x0, y0, x1, y1 = scene.table.bounds
        boxes = [
            {
                "name": c.name,
                "center_xy": list(c.footprint.centroid.coords[0]),
                "size_xy": _extent(c.footprint),
                "height_m": c.height_m,
                "clearance_m": 0.0,
            }
            for c in scene.clutter
        ]
        # a wiping pad on a table: small, slow, as the iiwa's translator caps it
        return {
            "start": list(task.start),
            "boxes": boxes,
            "bounds_m": [x0, y0, x1, y1],
            "radius_m": 0.04,
            "height_m": 0.05,
            "v_max_mps": 0.15,
            "max_step_m": 0.05,
            "sensor_range_m": 0.5,
        }
    from anyuser.sim.household import plan_household

    room = plan_household(task.category, task.scene_seed)
    W, D = room.room_xy
    boxes = [
        {
            "name": f.name,
            "center_xy": list(f.center_xy),
            "size_xy": list(f.size_xy),
            "yaw_rad": f.yaw_rad,
            "height_m": f.height_m,
            "clearance_m": f.clearance_m,
        }
        for f in room.obstacles()
    ]
    return {"start": list(task.start), "boxes": boxes, "bounds_m": [0.0, 0.0, W, D]}


@dataclass(frozen=True)
class Perturbation:
    """An object put on the intended path after the photo was taken (the photo does not show
    it): the paper's unexpected-obstacle trial.

    Attributes:
        center_xy: Where, on the work plane (on the intended path, past its middle).
        size_xy: Footprint, along and across the path.
        yaw_rad: Along the path there.
        height_m: Its height.
        clearance_m: Free height under it (a low stool the base cannot pass, a chair it might).
    """

    center_xy: tuple[float, float]
    size_xy: tuple[float, float]
    yaw_rad: float
    height_m: float
    clearance_m: float

    @property
    def footprint(self) -> BaseGeometry:
        from shapely import affinity, box

        w, d = self.size_xy
        return affinity.translate(
            affinity.rotate(box(-w / 2, -d / 2, w / 2, d / 2), self.yaw_rad, origin=(0, 0), use_radians=True),
            *self.center_xy,
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "center_xy": list(self.center_xy),
            "size_xy": list(self.size_xy),
            "yaw_rad": self.yaw_rad,
            "height_m": self.height_m,
            "clearance_m": self.clearance_m,
        }


def perturbation(task: BenchTask) -> Perturbation | None:
    """The unseen obstacle of a path task (seeded by the task id: every run of the benchmark
    meets the same one), at 55–75 % of the intended path's length; None for area tasks."""
    if task.path is None or len(task.path) < 2:
        return None
    from anyuser.polyline import arclength, point_at

    rng = np.random.default_rng(list(task.id.encode()))
    cum = arclength(task.path)
    at = float(rng.uniform(0.55, 0.75)) * float(cum[-1])
    c = point_at(task.path, at, cum)
    ahead = point_at(task.path, min(at + 0.05, float(cum[-1])), cum)
    behind = point_at(task.path, max(at - 0.05, 0.0), cum)
    yaw = math.atan2(ahead[1] - behind[1], ahead[0] - behind[0])
    if task.table:  # a box someone put down on the table: solid, low
        return Perturbation((float(c[0]), float(c[1])), (0.08, 0.08), yaw, 0.06, 0.0)
    # on a floor: a solid box, or a stool with free height under it (lower than the AIDAL)
    stool = bool(rng.random() < 0.5)
    return Perturbation(
        (float(c[0]), float(c[1])), (0.35, 0.35), yaw, 0.45 if stool else 0.3, 0.3 if stool else 0.0
    )


def add_perturbation(robot: Any, p: Perturbation, *, table_top_z_m: float | None = None) -> None:
    """Put the unseen obstacle into a SAPIEN robot's world (after its photo was taken)."""
    world = robot.world
    z0 = table_top_z_m or 0.0
    w, d = p.size_xy
    if p.clearance_m > 0:  # a seat on four legs
        top = p.height_m - 0.03
        world.add_box(
            "unseen_seat",
            (*p.center_xy, z0 + top + 0.015),
            (w / 2, d / 2, 0.015),
            (0.45, 0.3, 0.2),
            yaw_rad=p.yaw_rad,
        )
        c, s = math.cos(p.yaw_rad), math.sin(p.yaw_rad)
        for i, (dx, dy) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1))):
            lx, ly = dx * (w / 2 - 0.02), dy * (d / 2 - 0.02)
            world.add_box(
                f"unseen_leg_{i}",
                (p.center_xy[0] + lx * c - ly * s, p.center_xy[1] + lx * s + ly * c, z0 + top / 2),
                (0.015, 0.015, top / 2),
                (0.3, 0.2, 0.1),
            )
    else:
        world.add_box(
            "unseen_box",
            (*p.center_xy, z0 + p.height_m / 2),
            (w / 2, d / 2, p.height_m / 2),
            (0.6, 0.35, 0.2),
            yaw_rad=p.yaw_rad,
        )


def scenery(task: BenchTask) -> list[BaseGeometry]:
    """What stands on the task's work plane (footprints), for pictures."""
    if task.table:
        return [c.footprint for c in _tabletop_plan(task.scene_seed).clutter]
    from anyuser.sim.household import plan_household

    return [f.footprint for f in plan_household(task.category, task.scene_seed).obstacles()]


def _extent(fp: BaseGeometry) -> list[float]:
    x0, y0, x1, y1 = fp.bounds
    return [x1 - x0, y1 - y0]


class _Nowhere:
    """A world that builds nothing: the table's layout without SAPIEN (the kinematic lane)."""

    def add_box(self, *args: Any, **kwargs: Any) -> None:
        return None

    add_cylinder = add_box


def _tabletop_plan(seed: int) -> Any:
    """The table the dataset built for ``seed`` (its layout: the same seeded draws)."""
    from anyuser.sim.tabletop import build_tabletop

    return build_tabletop(_Nowhere(), seed, center_xy=(0.0, 0.0), clutter=_table_clutter(seed))  # type: ignore[arg-type]


def _table_clutter(seed: int) -> int:
    rng = np.random.default_rng(seed)
    rng.uniform(0.25, 0.7)  # the dataset's ambient light draw comes first (anyuser.dataset.render)
    return int(rng.integers(1, 4))


def sapien_robot(task: BenchTask, world: Any = None) -> tuple[str, dict[str, Any]]:
    """The SAPIEN robot for a task (name, options): the AIDAL in the rebuilt room for floor
    tasks, the iiwa beside the rebuilt table for tabletop tasks (its base placed so the table
    stands where the dataset built it)."""
    if task.table:
        return TABLE_ROBOT, {
            "seed": task.scene_seed,
            "clutter": _table_clutter(task.scene_seed),
            "origin_xy": [-IIWA_TABLE_AHEAD_M, 0.0],
            "start_xy": list(task.start[:2]),
            "start_free": True,
        }
    # where a robot in a home would stand: the nearest pose to the stroke's start where it fits
    # (docs/metrics.md, start pose); the approach from there is driven, not scored
    # (its mop on the task's start: the path is the mop's)
    return FLOOR_ROBOT, {"category": task.category, "seed": task.scene_seed, "start": list(task.start),
                         "start_free": True, "start_at_mop": True}
