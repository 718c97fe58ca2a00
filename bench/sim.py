"""Simulation speed: real-time factor of the robots' primitives in SAPIEN (CPU). Prints
figures; asserts nothing.

    .venv/bin/python bench/sim.py [--before REV]

``--before REV`` runs the same lanes with git revision REV's code first, in the same run.
"""

from __future__ import annotations

import argparse
import math
import time

LABEL = "this tree"


def aidal_base() -> None:
    from anyuser_robot_realman_aidal.robot import AidalRobot

    r = AidalRobot(category="open_region", seed=0)
    W = r.scene.room_xy[0]
    r.reset((1.0, 2.9, 0.0))  # a lane clear of the plant and the table of this seed
    r.obstacle_ahead(0.35)  # first render (shader set-up) outside the timing
    t_sim, t0 = r.world.time_s, time.perf_counter()
    n = 0
    length = min(10.0, W - 2.5)
    legs = max(1, math.floor(10.0 / length))
    for _ in range(legs):
        for _step in range(round(length / 0.05)):
            r.obstacle_ahead(0.35)  # what `forward` asks before every step
            r.move_step(0.05)
            n += 1
        r.rotate(math.pi)
    wall = time.perf_counter() - t0
    sim = r.world.time_s - t_sim
    print(f"[{LABEL}] AIDAL base: {n * 0.05:.1f} m in 5 cm steps, depth-camera check before each, "
          f"2 × 180° turns: sim {sim:.1f} s, wall {wall:.2f} s, RTF {sim / wall:.1f}×, "
          f"{r.sensors.renders} depth renders, mop height error ≤ {r.mop_height_err_m * 1e3:.1f} mm")


def aidal_table() -> None:
    from anyuser_robot_realman_aidal.table import AidalTableRobot

    t0 = time.perf_counter()
    r = AidalTableRobot(seed=1)
    build = time.perf_counter() - t0
    r.reset((0.52, -0.40))
    t_sim, t0 = r.world.time_s, time.perf_counter()
    for heading in (0.0, math.pi / 2, math.pi, -math.pi / 2):
        r.rotate(heading - r.pose().yaw_rad)
        for _ in range(10):
            r.move_step(0.02)
    wall = time.perf_counter() - t0
    sim = r.world.time_s - t_sim
    print(f"[{LABEL}] AIDAL table: build + reach map {build:.2f} s; 0.8 m of wiping in 2 cm steps: "
          f"sim {sim:.1f} s, "
          f"wall {wall:.2f} s, RTF {sim / wall:.1f}×, tracking ≤ {max(r.tracking_errors_m) * 1e3:.1f} mm, "
          f"arm clearance ≥ {min(r.arm_clearances_m):.3f} m")


def iiwa() -> None:
    from anyuser_robot_kuka_iiwa.robot import IiwaRobot

    r = IiwaRobot(seed=3, clutter=0)
    r.reset((0.35, -0.2))
    t_sim, t0 = r.world.time_s, time.perf_counter()
    for _ in range(25):
        r.move_step(0.015)
    wall = time.perf_counter() - t0
    sim = r.world.time_s - t_sim
    print(f"[{LABEL}] iiwa: 0.375 m of wiping in 1.5 cm steps: sim {sim:.1f} s, wall {wall:.2f} s, "
          f"RTF {sim / wall:.1f}×, tracking ≤ {max(r.tracking_errors_m) * 1e3:.1f} mm")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", help="a git revision to measure first, in the same run")
    ap.add_argument("--label", default=LABEL)
    a = ap.parse_args()
    if a.before:
        from before import run_with_revision

        run_with_revision(a.before, __file__, [])
    LABEL = a.label
    aidal_base()
    aidal_table()
    iiwa()
