"""``make demo``: plan an example sketch and execute it on the kinematic robot.

Writes, per job, the photo with the plan overlaid, a top-down plot of sketched vs
executed path, and the ``anyuser.result/1`` JSON. (The simulation issue replaces the
kinematic robot with SAPIEN.)
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from anyuser.errors import ValidationError
from anyuser.job import Job, parse_camera, parse_sketch
from anyuser.pipeline import JobRun, result_message, run_job
from anyuser.plugins import get_catalog
from anyuser.viz import plan_overlay, topdown_plot

DEFAULT_EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "living_room"


@dataclass(frozen=True)
class DemoReport:
    """What the demo produced."""

    run: JobRun
    files: dict[str, Path]
    elapsed_s: float


def run_demo(example_dir: str | Path = DEFAULT_EXAMPLE, out_dir: str | Path = "anyuser-demo", *,
             mode: str = "paper", on_event: Callable[[dict[str, Any]], None] | None = None
             ) -> DemoReport:
    """Run the example job in ``example_dir`` on the kinematic robot, writing to ``out_dir``.

    The example folder holds ``photo.png``, ``camera.json``, ``sketch.json`` and
    ``scene.json`` (room bounds, robot start, box obstacles, the text cue).
    """
    import time

    from anyuser.testing.kinematic import Box

    ex, out = Path(example_dir), Path(out_dir)
    if not (ex / "scene.json").is_file():
        raise ValidationError(f"{ex} has no scene.json", code="file_not_found", field="example")
    out.mkdir(parents=True, exist_ok=True)
    scene = json.loads((ex / "scene.json").read_text())
    camera = parse_camera((ex / "camera.json").read_bytes())
    sketch = parse_sketch((ex / "sketch.json").read_bytes())
    photo = (ex / "photo.png").read_bytes()
    boxes = [Box(b["name"], tuple(b["center_xy"]), tuple(b["size_xy"]),
                 height_m=b.get("height_m", 0.75), clearance_m=b.get("clearance_m", 0.0))
             for b in scene.get("boxes", [])]
    spec = get_catalog().robot("kinematic")
    robot = spec.factory(start=tuple(scene.get("robot_start", (0.0, 0.0, 0.0))), boxes=boxes,
                         bounds_m=tuple(scene.get("room_m", (-10, -10, 10, 10))))
    job = Job(sketch, job_id="demo", robot="kinematic", camera=camera, text=scene.get("text"),
              params={"mode": mode, "tool_width_m": spec.tool_width_m})
    t0 = time.perf_counter()
    run = run_job(job, robot, robot_defaults=dict(spec.default_params), on_event=on_event)
    elapsed = time.perf_counter() - t0
    files = {"overlay": out / "overlay.png", "topdown": out / "topdown.png",
             "result": out / "result.json"}
    plan_overlay(run.plan, photo, path=files["overlay"])
    topdown_plot(run.plan, run.result, files["topdown"],
                 obstacles=[b.footprint() for b in boxes],
                 tool_width_m=run.params.tool_width_m,
                 title=f"kinematic robot, {mode} mode: sketched (dashed) vs executed")
    files["result"].write_bytes(msgspec.json.format(msgspec.json.encode(
        result_message("demo", run)), indent=1))
    return DemoReport(run, files, elapsed)
