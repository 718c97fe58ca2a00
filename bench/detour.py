"""Which planner the detours use: a visibility graph over the free-space polygon
(extremitypathfinder) against OMPL's sampling planners (RRTConnect, and RRT* given more time),
on the free space of seeded HouseholdSketch-Sim rooms (furniture the base cannot pass under,
inflated by the kinematic robot's 0.25 m radius and the 5 cm planning margin).

    .venv/bin/python bench/detour.py [--rooms 16] [--pairs 10] [--json out.json]

Prints per planner: ways found, time per query (p50 / p95), length against the shortest way.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import shapely

from anyuser.execution.detour import FreeSpace, ompl_way, shortest_way, way_length
from anyuser.sim.household import CATEGORIES, plan_household
from anyuser.testing.kinematic import KinematicRobot

ROBOT_HEIGHT_M = 1.2


def free_of(category: str, seed: int) -> FreeSpace:
    room = plan_household(category, seed)
    boxes = [{"name": f.name, "center_xy": list(f.center_xy), "size_xy": list(f.size_xy),
              "yaw_rad": f.yaw_rad, "height_m": f.height_m, "clearance_m": f.clearance_m}
             for f in room.obstacles()]
    W, D = room.room_xy
    robot = KinematicRobot((0.5, 0.5, 0.0), boxes, bounds_m=(0.0, 0.0, W, D), height_m=ROBOT_HEIGHT_M)
    return FreeSpace(robot.free_space(), (), body_radius_m=robot.body_radius_m)


def pairs(region, n: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    x0, y0, x1, y1 = region.bounds
    out: list[tuple[np.ndarray, np.ndarray]] = []
    while len(out) < n:
        a, b = rng.uniform((x0, y0), (x1, y1), size=(2, 2))
        # pairs the straight line does not join: a detour's question
        if shapely.contains_xy(region, *a) and shapely.contains_xy(region, *b) and \
                not region.contains(shapely.LineString([a, b])):
            out.append((a, b))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rooms", type=int, default=16)
    ap.add_argument("--pairs", type=int, default=10)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rng = np.random.default_rng(7)
    planners = {
        "visibility graph (extremitypathfinder)": lambda r, a, b: shortest_way(r, a, b),
        "the same, graph prepared once per room": lambda r, a, b: shortest_way(r, a, b, graphs=graphs),
        "OMPL RRTConnect, 0.25 s": lambda r, a, b: ompl_way(r, a, b, time_s=0.25),
        "OMPL RRT*, 1.0 s": lambda r, a, b: ompl_way(r, a, b, time_s=1.0, planner="RRTstar"),
    }
    stats: dict[str, dict[str, list[float]]] = {k: {"ms": [], "ratio": [], "found": []} for k in planners}
    for k in range(args.rooms):
        cat = CATEGORIES[k % len(CATEGORIES)]
        free = free_of(cat, 1000 + k)
        region = free.region
        # the largest piece: a way between two pieces is none for every planner
        region = max(getattr(region, "geoms", [region]), key=lambda g: g.area)
        graphs: dict = {}  # one room's prepared graph, as a job's FreeSpace keeps it
        for a, b in pairs(region, args.pairs, rng):
            best = None
            for name, plan in planners.items():
                t0 = time.perf_counter()
                way = plan(region, a, b)
                ms = 1000 * (time.perf_counter() - t0)
                stats[name]["ms"].append(ms)
                stats[name]["found"].append(way is not None)
                if way is None:
                    continue
                length = way_length(way)
                if best is None:  # the visibility graph's way is the shortest
                    best = length
                stats[name]["ratio"].append(length / best if best else 1.0)
    rows = {}
    print(f"{args.rooms} rooms × {args.pairs} pairs not joined by a straight line")
    print(f"{'planner':42} {'found':>7} {'p50 ms':>8} {'p95 ms':>8} {'length / shortest':>18}")
    for name, s in stats.items():
        found = 100 * float(np.mean(s["found"]))
        p50, p95 = np.percentile(s["ms"], [50, 95])
        ratio = float(np.mean(s["ratio"])) if s["ratio"] else float("nan")
        rows[name] = {"found_pct": round(found, 1), "p50_ms": round(float(p50), 2),
                      "p95_ms": round(float(p95), 2), "length_ratio": round(ratio, 3)}
        print(f"{name:42} {found:6.1f}% {p50:8.2f} {p95:8.2f} {ratio:18.3f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
