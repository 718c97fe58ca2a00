"""``make demo``: example jobs end to end, each through the full pipeline.

Each example folder has a ``scene.json`` naming a ``robot`` and its ``robot_options``
(built with :meth:`anyuser.specs.RobotSpec.create`, the same path ``anyuser serve`` takes).
What the sketch is drawn on depends on the files, never on the robot's name:

* a photo example (``photo.png``, ``camera.json``, ``sketch.json`` beside ``scene.json``):
  the sketch was drawn on that photo;
* otherwise the robot's own camera takes the photo (it must have :class:`~anyuser.robot.HasCamera`)
  and the sketch is drawn on it by projecting ``sketch_world`` strokes (work-plane metres)
  through that camera with hand jitter.

The examples ship inside the package (``anyuser/demos/``), so ``anyuser demo`` works
from an installed wheel. Robots with :class:`~anyuser.robot.HasScenery` have what stands
on their work plane drawn in the top-down plot and the recording.

A chained example (``stages`` in ``scene.json``: :func:`run_stages`) runs several jobs on one
robot, each sketched on a photo taken after the previous one ended (the AIDAL's floor sketch to
a table, then a sweeping arrow on its head camera's view of the table).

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

from anyuser.demos import DEFAULT_EXAMPLES, example_dir
from anyuser.errors import ValidationError
from anyuser.pipeline import JobRun, result_message, run_job
from anyuser.plugins import get_catalog
from anyuser.robot import HasCamera, HasScenery, HasWorkPlanes
from anyuser.sketch import Sketch
from anyuser.viz import plan_overlay, topdown_plot
from anyuser.viz.recording import write_recording
from anyuser.wire import Job, parse_camera, parse_sketch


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


def run_example(example_dir: str | Path, out_dir: str | Path, *, mode: str = "paper",
                on_event: Callable[[dict[str, Any]], None] | None = None) -> DemoReport:
    """Run one example job and write its outputs into ``out_dir``."""
    ex, out = Path(example_dir), Path(out_dir)
    if not (ex / "scene.json").is_file():
        raise ValidationError(f"{ex} has no scene.json", code="file_not_found", field="example")
    out.mkdir(parents=True, exist_ok=True)
    scene = json.loads((ex / "scene.json").read_text())
    if "robot" not in scene:
        raise ValidationError(f"{ex / 'scene.json'} names no robot", code="missing_field",
                              field="robot")
    robot_name = scene["robot"]
    spec = get_catalog().robot(robot_name)
    t0 = time.perf_counter()
    robot = spec.create(**scene.get("robot_options", {}))
    if "stages" in scene:
        raise ValidationError(f"example {ex.name} has stages: run it with run_stages", code="staged_example",
                              field="stages")
    if (ex / "photo.png").is_file():
        camera = parse_camera((ex / "camera.json").read_bytes())
        sketch = parse_sketch((ex / "sketch.json").read_bytes())
        photo = (ex / "photo.png").read_bytes()
    elif isinstance(robot, HasCamera):
        camera = robot.camera_model()
        photo = robot.photo_png()
        sketch = draw_on_camera(scene["sketch_world"], camera)
        (out / "sketch.json").write_text(json.dumps(sketch.to_dict()) + "\n")
    else:
        raise ValidationError(f"example {ex.name}: robot {robot_name!r} has no camera, so the "
                              "example needs photo.png, camera.json and sketch.json",
                              code="no_camera", field="example")
    job = Job(sketch, job_id=ex.name, robot=robot_name, camera=camera, text=scene.get("text"),
              params={"mode": mode})
    run = run_job(job, robot, robot_defaults=spec.execution_defaults, on_event=on_event)
    elapsed = time.perf_counter() - t0
    files = _outputs(out, ex.name, robot, robot_name, run, photo, camera, mode)
    return DemoReport(ex.name, robot_name, run, files, elapsed)


def run_stages(example_dir: str | Path, out_dir: str | Path, *, mode: str = "paper",
               on_event: Callable[[dict[str, Any]], None] | None = None) -> list[DemoReport]:
    """Run a chained example: ``scene.json`` lists ``stages``, each a job sketched (its
    ``sketch_world`` projected as a hand draws) on a photo the robot takes from the stage's
    ``camera`` after the previous stage ended, the way a user chains jobs (go there, then wipe
    this). A robot with several work planes (:class:`~anyuser.robot.HasWorkPlanes`) takes it
    as an idle robot would, and moves to the stage's plane by itself. Each stage's outputs go
    into ``<out>/<k>-<name>/``; the reports' ``elapsed_s`` count from the robot's creation."""
    ex, out = Path(example_dir), Path(out_dir)
    scene = json.loads((ex / "scene.json").read_text())
    robot_name = scene["robot"]
    spec = get_catalog().robot(robot_name)
    t0 = time.perf_counter()
    robot = spec.create(**scene.get("robot_options", {}))
    reports = []
    for k, stage in enumerate(scene["stages"], 1):
        name = stage.get("name", f"stage{k}")
        photo, camera = _stage_photo(robot, stage.get("camera"), ex.name)
        sketch = draw_on_camera(stage["sketch_world"], camera)
        sub = out / f"{k}-{name}"
        sub.mkdir(parents=True, exist_ok=True)
        (sub / "sketch.json").write_text(json.dumps(sketch.to_dict()) + "\n")
        (sub / "photo.png").write_bytes(photo)
        job = Job(sketch, job_id=f"{ex.name}-{name}", robot=robot_name, camera=camera, text=stage.get("text"),
                  params={"mode": mode})
        run = run_job(job, robot, robot_defaults=spec.execution_defaults, on_event=on_event)
        elapsed = time.perf_counter() - t0
        files = _outputs(sub, f"{ex.name}/{name}", robot, robot_name, run, photo, camera, mode)
        reports.append(DemoReport(f"{ex.name}/{name}", robot_name, run, files, elapsed))
    return reports


def _stage_photo(robot: Any, camera_name: str | None, example: str) -> tuple[bytes, Any]:
    if isinstance(robot, HasWorkPlanes) and camera_name:
        png, camera, _ = robot.photo(camera_name, may_move=True)
        return png, camera
    if isinstance(robot, HasCamera):
        return robot.photo_png(), robot.camera_model()
    raise ValidationError(f"example {example}: the robot has no camera to take a stage's photo",
                          code="no_camera", field="stages")


def _outputs(out: Path, name: str, robot: Any, robot_name: str, run: JobRun, photo: bytes, camera: Any,
             mode: str) -> dict[str, Path]:
    """The overlay, top-down plot, recording and result of one demo job."""
    obstacles = robot.scenery_footprints() if isinstance(robot, HasScenery) else []
    files = {"overlay": out / "overlay.png", "topdown": out / "topdown.png",
             "result": out / "result.json"}
    plan_overlay(run.plan, photo, path=files["overlay"])
    topdown_plot(run.plan, run.result, files["topdown"], obstacles=obstacles,
                 tool_width_m=run.params.tool_width_m,
                 title=f"{robot_name}, {mode} mode: sketched (dashed) vs executed")
    files["recording"] = write_recording(run, out / "recording.rrd", photo_png=photo, grounding=camera,
                                         obstacles=obstacles, name=name)
    files["result"].write_bytes(msgspec.json.format(msgspec.json.encode(
        result_message(name.replace("/", "-"), run)), indent=1))
    return files


def run_demo(out_dir: str | Path = "anyuser-demo", *, examples: tuple[str, ...] = DEFAULT_EXAMPLES,
             mode: str = "paper", on_event: Callable[[str, dict[str, Any]], None] | None = None
             ) -> list[DemoReport]:
    """Run the example jobs (shipped example names or folders), one output folder each."""
    reports = []
    for name in examples:
        ex = example_dir(name)
        cb = None if on_event is None else (lambda ev, n=ex.name: on_event(n, ev))
        if "stages" in json.loads((ex / "scene.json").read_text()):
            reports += run_stages(ex, Path(out_dir) / ex.name, mode=mode, on_event=cb)
        else:
            reports.append(run_example(ex, Path(out_dir) / ex.name, mode=mode, on_event=cb))
    return reports


def learned_plan(out_dir: str | Path, example: str = "living_room") -> dict[str, Any] | None:
    """The example job planned by the learned policy (the shipped checkpoint) next to the rules
    policy's plan: its overlay and both macro lists. None when no checkpoint ships;
    ``{"skipped": why}`` when the learned policy cannot run here (no torch, no encoder plugin)."""
    import importlib.util

    from anyuser.pipeline import decode_image, plan
    from anyuser.policy.learned import DEFAULT_CHECKPOINT

    if not DEFAULT_CHECKPOINT.is_file():
        return None
    missing = [m for m in ("torch", "anyuser_encoders_standard") if importlib.util.find_spec(m) is None]
    if missing:
        return {"skipped": f"the learned policy needs {' and '.join(missing)} (pip install torch, then "
                           "anyuser-encoders-standard)"}
    ex, out = example_dir(example), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = json.loads((ex / "scene.json").read_text())
    camera = parse_camera((ex / "camera.json").read_bytes())
    sketch = parse_sketch((ex / "sketch.json").read_bytes())
    photo = (ex / "photo.png").read_bytes()
    learned = plan(sketch, grounding=camera, text=scene.get("text"), policy="learned",
                   image=decode_image(photo))
    rules = plan(sketch, grounding=camera, text=scene.get("text"))
    path = out / "learned_plan.png"
    plan_overlay(learned, photo, path=path)
    return {"example": example, "learned": learned.macros, "rules": rules.macros,
            "constraint": learned.constraint, "overlay": str(path)}

