"""Simulation speed: real-time factor of the robots' primitives in SAPIEN (CPU). Prints
figures; asserts nothing.

    .venv/bin/python bench/sim.py [--before REV] [--repeats N]

``--before REV`` runs the same lanes with git revision REV's code first, in the same run. Each
lane is run ``--repeats`` times from the same start (default 3) and the best wall time is kept,
as ``timeit`` does: on this shared 2-core machine one run's wall time varies by ±25 %.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from typing import Any

LABEL = "this tree"
REPEATS = 3


def best_of(reset: Callable[[], None], lane: Callable[[], Any], world: Any) -> tuple[float, float, Any]:
    """(simulated s, best wall s, the last run's result) over REPEATS runs of ``lane``."""
    walls, sim, out = [], 0.0, None
    for _ in range(REPEATS):
        reset()
        t_sim, t0 = world.time_s, time.perf_counter()
        out = lane()
        walls.append(time.perf_counter() - t0)
        sim = world.time_s - t_sim
    return sim, min(walls), out


def aidal_base() -> None:
    from anyuser_robot_realman_aidal.robot import AidalRobot

    r = AidalRobot(category="open_region", seed=0)
    W = r.scene.room_xy[0]
    length = min(10.0, W - 2.5)
    legs = max(1, math.floor(10.0 / length))

    def reset() -> None:
        r.reset((1.0, 2.9, 0.0))  # a lane clear of the plant and the table of this seed
        r.mop_height_err_m = 0.0

    def lane() -> tuple[int, int]:
        n, renders = 0, r.sensors.renders
        for _ in range(legs):
            for _step in range(round(length / 0.05)):
                r.obstacle_ahead(0.35)  # what `forward` asks before every step
                r.move_step(0.05)
                n += 1
            r.rotate(math.pi)
        return n, r.sensors.renders - renders

    reset()
    r.obstacle_ahead(0.35)  # first render (shader set-up) outside the timing
    sim, wall, (n, renders) = best_of(reset, lane, r.world)
    print(f"[{LABEL}] AIDAL base: {n * 0.05:.1f} m in 5 cm steps, depth-camera check before each, "
          f"2 × 180° turns: sim {sim:.1f} s, wall {wall:.2f} s, RTF {sim / wall:.1f}×, "
          f"{renders} depth renders, mop height error ≤ {r.mop_height_err_m * 1e3:.1f} mm")


def aidal_table() -> None:
    from anyuser_robot_realman_aidal.table import AidalTableRobot

    t0 = time.perf_counter()
    r = AidalTableRobot(seed=1)
    build = time.perf_counter() - t0

    def lane() -> None:
        for heading in (0.0, math.pi / 2, math.pi, -math.pi / 2):
            r.rotate(heading - r.pose().yaw_rad)
            for _ in range(10):
                r.move_step(0.02)

    sim, wall, _ = best_of(lambda: r.reset((0.52, -0.40)), lane, r.world)
    print(f"[{LABEL}] AIDAL table: build + reach map {build:.2f} s; 0.8 m of wiping in 2 cm steps: "
          f"sim {sim:.1f} s, "
          f"wall {wall:.2f} s, RTF {sim / wall:.1f}×, tracking ≤ {max(r.tracking_errors_m) * 1e3:.1f} mm, "
          f"arm clearance ≥ {min(r.arm_clearances_m):.3f} m")


def iiwa() -> None:
    from anyuser_robot_kuka_iiwa.robot import IiwaRobot

    r = IiwaRobot(seed=3, clutter=0)

    def lane() -> None:
        for _ in range(25):
            r.move_step(0.015)

    sim, wall, _ = best_of(lambda: r.reset((0.35, -0.2)), lane, r.world)
    print(f"[{LABEL}] iiwa: 0.375 m of wiping in 1.5 cm steps: sim {sim:.1f} s, wall {wall:.2f} s, "
          f"RTF {sim / wall:.1f}×, tracking ≤ {max(r.tracking_errors_m) * 1e3:.1f} mm")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", help="a git revision to measure first, in the same run")
    ap.add_argument("--label", default=LABEL)
    ap.add_argument("--repeats", type=int, default=REPEATS)
    a = ap.parse_args()
    REPEATS = a.repeats
    if a.before:
        from before import run_with_revision

        run_with_revision(a.before, __file__, ["--repeats", str(a.repeats)])
    LABEL = a.label
    aidal_base()
    aidal_table()
    iiwa()
