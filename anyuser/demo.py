"""``make demo``: example jobs end to end, each through the full pipeline.

Each example folder has a ``scene.json``. Two kinds:

* a photo example (``photo.png``, ``camera.json``, ``sketch.json``) run on the kinematic
  robot with the scene's box obstacles;
* a simulated example (``"robot"`` names a SAPIEN robot plugin): the robot's own camera
  takes the photo, the sketch is drawn on it by projecting ``sketch_world`` strokes
  (work-plane metres) through that camera with hand jitter, and the job runs in SAPIEN.

Every job writes the photo with the plan overlaid, a top-down plot of sketched vs
executed path, a rerun recording, and the ``anyuser.result/1`` JSON.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from anyuser.errors import ValidationError
from anyuser.job import Job, parse_camera, parse_sketch
from anyuser.pipeline import JobRun, result_message, run_job
from anyuser.plugins import get_catalog
from anyuser.recording import write_recording
from anyuser.sketch import Sketch
from anyuser.viz import plan_overlay, topdown_plot

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
DEFAULT_EXAMPLES = ("aidal_living_room", "table_wipe")


@dataclass(frozen=True)
class DemoReport:
    """What one demo job produced."""

    name: str
    robot: str
    run: JobRun
    files: dict[str, Path]
    elapsed_s: float


def draw_on_camera(sketch_world: dict[str, Any], camera: Any) -> Sketch:
    """Project work-plane strokes into a camera's image as a hand would draw them: points
    every ~4 px along each stroke, Gaussian jitter, clipped to the image."""
    rng = np.random.default_rng(int(sketch_world.get("seed", 0)))
    jitter = float(sketch_world.get("jitter_px", 0.5))
    strokes = []
    for s in sketch_world["strokes"]:
        pts = np.asarray(s["points"], float)
        if s.get("closed"):
            pts = np.vstack([pts, pts[:1]])
        px = camera.plane_to_pixel(pts)
        out = [px[0]]
        for a, b in itertools.pairwise(px):
            n = max(2, int(np.linalg.norm(b - a) / 4))
            out.extend(a + (b - a) * t for t in np.linspace(0, 1, n + 1)[1:])
        arr = np.asarray(out) + rng.normal(0, jitter, (len(out), 2))
        strokes.append(np.clip(arr, 0, [camera.width, camera.height]))
    return Sketch(camera.width, camera.height, tuple(strokes))


def _kinematic_robot(scene: dict[str, Any]) -> tuple[Any, list[Any]]:
    from anyuser.testing.kinematic import Box

    boxes = [Box(b["name"], tuple(b["center_xy"]), tuple(b["size_xy"]),
                 height_m=b.get("height_m", 0.75), clearance_m=b.get("clearance_m", 0.0))
             for b in scene.get("boxes", [])]
    robot = get_catalog().robot("kinematic").factory(
        start=tuple(scene.get("robot_start", (0.0, 0.0, 0.0))), boxes=boxes,
        bounds_m=tuple(scene.get("room_m", (-10, -10, 10, 10))))
    return robot, [b.footprint() for b in boxes]


def run_example(example_dir: str | Path, out_dir: str | Path, *, mode: str = "paper",
                on_event: Callable[[dict[str, Any]], None] | None = None) -> DemoReport:
    """Run one example job and write its outputs into ``out_dir``."""
    ex, out = Path(example_dir), Path(out_dir)
    if not (ex / "scene.json").is_file():
        raise ValidationError(f"{ex} has no scene.json", code="file_not_found", field="example")
    out.mkdir(parents=True, exist_ok=True)
    scene = json.loads((ex / "scene.json").read_text())
    robot_name = scene.get("robot", "kinematic")
    spec = get_catalog().robot(robot_name)
    t0 = time.perf_counter()
    if robot_name == "kinematic":
        robot, obstacles = _kinematic_robot(scene)
        camera = parse_camera((ex / "camera.json").read_bytes())
        sketch = parse_sketch((ex / "sketch.json").read_bytes())
        photo = (ex / "photo.png").read_bytes()
    else:
        robot = spec.factory(**scene.get("robot_options", {}))
        camera = robot.camera_model()
        photo = robot.photo_png()
        sketch = draw_on_camera(scene["sketch_world"], camera)
        scene_items = getattr(robot.scene, "clutter", None) or robot.scene.obstacles()
        obstacles = [c.footprint for c in scene_items]
        (out / "sketch.json").write_text(json.dumps(sketch.to_dict()) + "\n")
    job = Job(sketch, job_id=ex.name, robot=robot_name, camera=camera, text=scene.get("text"),
              params={"mode": mode})
    run = run_job(job, robot, robot_defaults=dict(spec.default_params), on_event=on_event)
    elapsed = time.perf_counter() - t0
    files = {"overlay": out / "overlay.png", "topdown": out / "topdown.png",
             "result": out / "result.json"}
    plan_overlay(run.plan, photo, path=files["overlay"])
    topdown_plot(run.plan, run.result, files["topdown"], obstacles=obstacles,
                 tool_width_m=run.params.tool_width_m,
                 title=f"{robot_name}, {mode} mode: sketched (dashed) vs executed")
    files["recording"] = write_recording(run, out / "recording.rrd", photo_png=photo, camera=camera,
                                         obstacles=obstacles, name=ex.name)
    files["result"].write_bytes(msgspec.json.format(msgspec.json.encode(
        result_message(ex.name, run)), indent=1))
    return DemoReport(ex.name, robot_name, run, files, elapsed)


def run_demo(out_dir: str | Path = "anyuser-demo", *, examples: tuple[str, ...] = DEFAULT_EXAMPLES,
             mode: str = "paper", on_event: Callable[[str, dict[str, Any]], None] | None = None
             ) -> list[DemoReport]:
    """Run the example jobs (names under ``examples/`` or folders), one output folder each."""
    reports = []
    for name in examples:
        ex = Path(name) if Path(name).is_dir() else EXAMPLES / name
        cb = None if on_event is None else (lambda ev, n=ex.name: on_event(n, ev))
        reports.append(run_example(ex, Path(out_dir) / ex.name, mode=mode, on_event=cb))
    return reports
