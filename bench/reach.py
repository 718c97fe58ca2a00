"""Which SAPIEN-lane tasks the robot could do at all: each task's intended route (or area) against
the robot's own geometry in its scene, no physics, no policy. Prints figures; asserts nothing.

    .venv/bin/python bench/reach.py RUN_DIR [--data DIR]

For a floor task (the AIDAL, its mop 0.6 m ahead of the base) a route is *followable* when at
every point of it, every 5 cm, the mop's footprint with the base trailing along the route's
heading fits the room and misses the furniture it cannot pass under
(:meth:`HasToolAhead.fits_at`, what its translator refuses); *reachable by some heading* when at
every point some heading (of 16) fits, a weaker, necessary condition. For a table task (the iiwa)
the route is reachable when every point lies in the arm's workspace (the table within reach,
clutter kept out). An area: the share of it that is reachable.

Then the run's FTCR split by it: where the robot's geometry allows the route and where it does
not (there the task cannot be completed as drawn by this robot, however it is driven).
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import shapely

from anyuser.benchmark.runner import BenchConfig, Lane
from anyuser.benchmark.tasks import from_sample
from anyuser.dataset.storage import load
from anyuser.polyline import sample
from anyuser.robot import HasToolAhead, Pose2D

STEP_M = 0.05
HEADINGS = 16


def floor_route(robot, path: np.ndarray) -> tuple[bool, bool]:
    """(followable with the base trailing, every point reachable by some heading)."""
    _, pts = sample(np.asarray(path, float), STEP_M)
    tangent = np.gradient(pts, axis=0) if len(pts) > 1 else np.array([[1.0, 0.0]])
    ahead = robot.tool_ahead_m
    follow = some = True
    for p, t in zip(pts, tangent, strict=True):
        h = math.atan2(t[1], t[0])
        if not robot.fits_at(Pose2D(p[0] - ahead * math.cos(h), p[1] - ahead * math.sin(h), h)):
            follow = False
            if not any(robot.fits_at(Pose2D(p[0] - ahead * math.cos(a), p[1] - ahead * math.sin(a), a))
                       for a in np.linspace(-math.pi, math.pi, HEADINGS, endpoint=False)):
                some = False
                break
    return follow, some


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--data")
    args = ap.parse_args()
    conf = json.loads((Path(args.run) / "config.json").read_text())
    known = set(BenchConfig.__dataclass_fields__) - {"shard", "workers", "n"}
    cfg = BenchConfig(**{**{k: v for k, v in conf.items() if k in known}, "out": "/tmp/reach"})
    ds = load(args.data or cfg.data, cfg.split)
    by_id = {s.id: s for s in ds.samples}
    rows = [json.loads(x) for x in (Path(args.run) / "tasks.jsonl").read_text().splitlines() if x.strip()]
    lane = Lane(cfg, ds)
    kinds: Counter = Counter()
    done: Counter = Counter()
    for r in rows:
        task = from_sample(by_id[r["id"]])
        _, _, robot = lane.robot(task)
        table = not isinstance(robot, HasToolAhead)
        if task.path is not None and not table:
            follow, some = floor_route(robot, task.path)
            kind = "floor route: " + ("followable" if follow else
                                      "some heading at every point" if some else "a point no heading reaches")
        elif task.path is not None:
            ws = robot.workspace()
            inside = shapely.contains_xy(ws, *sample(np.asarray(task.path, float), STEP_M)[1].T)
            kind = "table route: in reach" if inside.all() else "table route: partly out of reach"
        else:
            region = task.region
            if table:
                share = region.intersection(robot.workspace()).area / max(region.area, 1e-9)
            else:  # grid points of the area the mop reaches with some heading
                x0, y0, x1, y1 = region.bounds
                g = np.array([(x, y) for x in np.arange(x0, x1, 0.1) for y in np.arange(y0, y1, 0.1)])
                g = g[shapely.contains_xy(region, *g.T)] if len(g) else g
                ahead = robot.tool_ahead_m
                ok = [any(robot.fits_at(Pose2D(p[0] - ahead * math.cos(a), p[1] - ahead * math.sin(a), a))
                          for a in np.linspace(-math.pi, math.pi, HEADINGS, endpoint=False)) for p in g]
                share = float(np.mean(ok)) if len(ok) else 0.0
            kind = f"{'table' if table else 'floor'} area: {'≥ 90 %' if share >= 0.9 else '< 90 %'} reachable"
        kinds[kind] += 1
        done[kind] += bool(r["ftc"])
        close = getattr(robot, "close", None)
        if close is not None:
            close()
    print(f"{args.run}: {len(rows)} tasks")
    print("| the robot's geometry against the drawing | tasks | FTCR |")
    print("|---|---|---|")
    for k in sorted(kinds):
        print(f"| {k} | {kinds[k]} | {100 * done[k] / kinds[k]:.1f} % |")


if __name__ == "__main__":
    main()
