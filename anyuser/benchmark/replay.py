"""rerun recordings of a benchmark run's tasks (the report's worst five), made by running them
again: a task is rebuilt from its seed, so the run repeats itself."""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from anyuser.benchmark.runner import BenchConfig, Lane, execute_task
from anyuser.benchmark.tasks import from_sample, scenery
from anyuser.errors import AnyuserError

log = logging.getLogger(__name__)


def record_tasks(run_dir: str, ids: Sequence[str], out: str, *, data: str | None = None) -> list[str]:
    """Run tasks of a run folder again, with the run's settings, and write a rerun recording of
    each (``<out>/<run>-<id>.rrd``: the photo and its segments, the camera, the drawn sketch on
    the plane, the intended path or region, the furniture, the executed path over time, every
    segment's outcome). Tasks are rebuilt from their seeds, so the run repeats itself.

    Returns the files written (a task that cannot run again is left out, logged)."""
    from anyuser.dataset.storage import load
    from anyuser.grounding.camera import CameraModel
    from anyuser.viz.recording import write_recording

    conf = json.loads((Path(run_dir) / "config.json").read_text())
    known = set(BenchConfig.__dataclass_fields__) - {"shard", "workers", "n"}
    cfg = BenchConfig(**{**{k: v for k, v in conf.items() if k in known}, "out": run_dir})
    ds = load(data or cfg.data, cfg.split)
    by_id = {s.id: s for s in ds.samples}
    lane = Lane(cfg, ds)
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    files: list[str] = []
    for tid in ids:
        if tid not in by_id:
            continue
        task = from_sample(by_id[tid])
        try:
            run, photo, _ = execute_task(task, lane, cfg)
        except AnyuserError as exc:
            log.info("task %s did not run again: %s", tid, exc)
            continue
        cam = CameraModel.from_dict({**task.sample.camera, "schema": "anyuser.camera/1"})
        intended = [task.path] if task.path is not None else []
        if task.region is not None:
            intended += [np.asarray(g.exterior.coords) for g in getattr(task.region, "geoms", [task.region])]
        path = outp / f"{Path(run_dir).name}-{tid}.rrd"
        write_recording(
            run, path, photo_png=photo, grounding=cam, obstacles=scenery(task), intended=intended, name=tid
        )
        files.append(str(path))
    return files
