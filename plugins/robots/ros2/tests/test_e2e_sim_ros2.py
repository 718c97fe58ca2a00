"""End to end, three processes on loopback: ``anyuser sim-ros2`` serves the SAPIEN AIDAL as a ROS 2
robot over rmw_zenoh; ``anyuser serve --robot ros2`` drives it as a ROS 2 base; a job drawn on the
ROS camera's photo goes in with ``anyuser submit``. The base's path in SAPIEN (its odometry, as the
job reports it) must keep to the drawing within the adherence band, as the direct plugin's does."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

from anyuser.demo import draw_on_camera
from anyuser.service.client import Client
from anyuser.testing.workers import free_port, start_worker

pytestmark = [pytest.mark.e2e, pytest.mark.sim]
ANYUSER = str(Path(sys.executable).with_name("anyuser"))
ROUTE = [[1.2, 2.0], [1.9, 2.0], [1.9, 2.5]]  # an L in front of the robot, in the living room of seed 4
AIDAL = ["--option", "seed=4", "--option", "start=[1.2, 2.0, 0.0]"]
BASE = [
    "--option",
    "camera_image=camera/image_raw",
    "--option",
    "camera_info=camera/camera_info",
    "--option",
    "front_m=0.8",
    "--option",
    "half_width_m=0.45",
    "--option",
    "start_timeout_s=60",
]


def start_sim(workdir: Path, port: int, extra: list[str]) -> subprocess.Popen:
    log = (workdir / "sim.log").open("wb")
    proc = subprocess.Popen(
        [
            ANYUSER,
            "sim-ros2",
            "--robot",
            "realman_aidal",
            "--scene",
            "living_room",
            *extra,
            "--listen",
            f"tcp/127.0.0.1:{port}",
        ],
        stdout=subprocess.PIPE,
        stderr=log,
    )
    line = proc.stdout.readline()  # type: ignore[union-attr]
    if not line:
        raise RuntimeError(f"sim-ros2 did not start:\n{(workdir / 'sim.log').read_text()}")
    return proc


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim_ros2")
    port = free_port()
    sim = start_sim(d, port, AIDAL)
    try:
        wp = start_worker("ros2", "rosbase", d, extra=["--option", f"connect=tcp/127.0.0.1:{port}", *BASE])
        yield d, wp, sim
        wp.stop()
    finally:
        sim.terminate()
        sim.wait(20)


def test_a_job_drawn_on_the_ros_camera_is_driven_by_the_ros_base_within_the_band(stack):
    d, wp, _ = stack
    with Client(wp.endpoint) as c:
        state = c.state("rosbase")
        assert state["robot"] == "ros2" and state["cameras"] == ["camera"]
        photo = c.photo("rosbase", "camera")
        assert photo.camera.width == 640 and abs(photo.camera.plane_z_m) < 1e-9
    sketch = draw_on_camera(
        {"strokes": [{"points": ROUTE, "closed": False}], "jitter_px": 0.5, "seed": 1}, photo.camera
    )
    (d / "sketch.json").write_text(json.dumps(sketch.to_dict()))
    out = subprocess.run(
        [
            ANYUSER,
            "submit",
            "--connect",
            wp.endpoint,
            "--robot",
            "rosbase",
            "--snapshot",
            "camera",
            "--sketch",
            str(d / "sketch.json"),
            "--wait",
            "--json",
            "--wait-timeout",
            "240",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr + out.stdout
    rec = json.loads(out.stdout)
    result = rec["result"]
    assert rec["state"] == "completed", result
    path = np.asarray(result["trajectory"], float)[:, :2]
    drawn = shapely.LineString(ROUTE)
    deviation = shapely.distance(drawn, shapely.points(path))
    assert deviation.max() <= 0.25, deviation.max()  # the paper's adherence band (ExecutionParams)
    assert np.linalg.norm(path[-1] - ROUTE[-1]) <= 0.25
    assert result["metrics"]["robot"].get("max_v_cmd_mps", 0.0) <= 0.30 + 1e-9
