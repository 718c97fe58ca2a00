"""The ROS 2 plugin's figures: the same drawing driven by the direct SAPIEN AIDAL plugin and by the
``ros2`` plugin through ``anyuser sim-ros2`` (the AIDAL served as a ROS 2 robot), the base path's
deviation from the drawing for each, and cmd_vel's latency as the simulator measured it; then the
same for a table route wiped by the direct iiwa plugin and by ``ros2_arm`` through ``anyuser sim-ros2
--robot kuka_iiwa`` (FollowJointTrajectory goals).

    .venv/bin/python bench/ros2.py [--out runs/ros2] [--only base|arm]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import shapely

from anyuser.demo import draw_on_camera
from anyuser.service.client import Client
from anyuser.testing.workers import free_port, start_worker

ANYUSER = str(Path(sys.executable).with_name("anyuser"))
ROUTE = [[1.2, 2.0], [1.9, 2.0], [1.9, 2.5]]
AIDAL = ["--option", "seed=4", "--option", "start=[1.2, 2.0, 0.0]"]
BASE = ["--option", "camera_image=camera/image_raw", "--option", "camera_info=camera/camera_info",
        "--option", "front_m=0.8", "--option", "half_width_m=0.45", "--option", "start_timeout_s=60"]


IIWA = ["--option", "seed=3", "--option", "clutter=0"]


def run_job(wp, camera: str, mode: str, route: list | None = None) -> dict:
    route = route or ROUTE
    with Client(wp.endpoint) as c:
        photo = c.photo(wp.robot_id, camera)
        drawing = {"strokes": [{"points": route, "closed": False}], "jitter_px": 0.5, "seed": 1}
        sketch = draw_on_camera(drawing, photo.camera)
        t0 = time.monotonic()
        ack = c.submit(wp.robot_id, sketch=sketch.to_dict(), snapshot=photo, params={"mode": mode})
        rec = c.wait(wp.robot_id, ack["job_id"], timeout_s=300)
    (wp.log_path.parent / f"job-{wp.robot_id}-{mode}.json").write_text(json.dumps(rec, indent=1))
    res = rec.get("result")
    if not res:
        return {"state": rec["state"], "detail": rec.get("detail") or rec.get("reason")}
    path = np.asarray(res["trajectory"], float)[:, :2]
    dev = shapely.distance(shapely.LineString(route), shapely.points(path))
    return {"state": rec["state"], "job_s": round(time.monotonic() - t0, 1),
            "max_dev_m": round(float(dev.max()), 3), "mean_dev_m": round(float(dev.mean()), 3),
            "end_err_m": round(float(np.linalg.norm(path[-1] - route[-1])), 3),
            "robot": res["metrics"].get("robot"),
            "segments": [f"{s['macro']}: {s['status']}" + (f" ({s['detail']})" if s.get("detail") else "")
                         for s in res["segments"]]}


def ros2_run(out: Path, mode: str) -> tuple[dict, dict]:
    """A fresh sim-ros2 and a ros2 worker; one job; the job's figures and the simulator's."""
    port = free_port()
    with (out / "sim.log").open("wb") as log:
        sim = subprocess.Popen([ANYUSER, "sim-ros2", "--robot", "realman_aidal", "--scene", "living_room",
                                *AIDAL, "--listen", f"tcp/127.0.0.1:{port}"],
                               stdout=subprocess.PIPE, stderr=log)
    try:
        sim.stdout.readline()  # type: ignore[union-attr]
        wp = start_worker("ros2", "rosbase", out, extra=["--option", f"connect=tcp/127.0.0.1:{port}", *BASE])
        try:
            job = run_job(wp, "camera", mode)
        finally:
            wp.stop()
    finally:
        sim.terminate()
        sim.wait(30)
    tail = (out / "sim.log").read_text().strip().splitlines()
    return job, json.loads(tail[-1]) if tail else {}


def arm_runs(out: Path) -> dict:
    """The same L on the table, wiped by the direct iiwa (real time) and by ros2_arm."""
    figures: dict = {}
    wp = start_worker("kuka_iiwa", "direct_arm", out, extra=[*IIWA, "--option", "time_scale=1"])
    try:
        with Client(wp.endpoint) as c:
            x, y = c.state("direct_arm")["pose"][:2]
        route = [[x, y], [x + 0.12, y], [x + 0.12, y + 0.10]]
        figures["direct iiwa"] = run_job(wp, "overhead", "closed_loop", route)
    finally:
        wp.stop()
    port = free_port()
    with (out / "sim_arm.log").open("wb") as log:
        sim = subprocess.Popen([ANYUSER, "sim-ros2", "--robot", "kuka_iiwa", *IIWA, "--listen",
                                f"tcp/127.0.0.1:{port}"], stdout=subprocess.PIPE, stderr=log)
    try:
        said = json.loads(sim.stdout.readline())  # type: ignore[union-attr]
        opts = ["--option", f"connect=tcp/127.0.0.1:{port}", "--option", f"urdf={said['urdf']}",
                "--option", f"workspace={json.dumps(said['workspace'])}", "--option", "start_timeout_s=60",
                "--option", "camera_image=camera/image_raw", "--option", "camera_info=camera/camera_info"]
        wp = start_worker("ros2_arm", "rosarm", out, extra=opts)
        try:
            figures["ros2_arm"] = run_job(wp, "camera", "closed_loop", route)
        finally:
            wp.stop()
    finally:
        sim.terminate()
        sim.wait(30)
    return figures


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="runs/ros2")
    ap.add_argument("--only", choices=("base", "arm"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figures: dict = {}
    if args.only == "arm":
        figures = arm_runs(out)
        print(json.dumps(figures, indent=1))
        (out / "figures_arm.json").write_text(json.dumps(figures, indent=1))
        return
    # paper mode: the base follows the drawing (closed loop takes the AIDAL's mop, 0.6 m ahead of its
    # base, along it), as the ROS 2 base, which knows no mop, does in both modes; in real time
    wp = start_worker("realman_aidal", "direct", out, extra=["--scene", "living_room", *AIDAL,
                                                               "--option", "time_scale=1"])
    try:
        figures["direct, paper mode"] = run_job(wp, "room", "paper")
    finally:
        wp.stop()
    for mode in ("paper", "closed_loop"):
        figures[f"ros2, {mode}"], figures[f"sim, {mode}"] = ros2_run(out, mode)
    if args.only is None:
        figures |= {f"arm: {k}": v for k, v in arm_runs(out).items()}
    print(json.dumps(figures, indent=1))
    (out / "figures.json").write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
