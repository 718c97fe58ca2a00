"""Registers the kinematic test robot (entry point ``kinematic`` of distribution anyuser)."""

from __future__ import annotations

from typing import Any

from anyuser.hookspecs import hookimpl
from anyuser.specs import RobotSpec


def _factory(**options: Any) -> Any:
    from anyuser.testing.kinematic import KinematicRobot

    return KinematicRobot(**options)


@hookimpl
def anyuser_register_robots(register: Any) -> None:
    register(RobotSpec(
        name="kinematic",
        description="Kinematic planar robot with box obstacles and range sensing (no simulator)",
        factory=_factory, platform="mobile", work_plane="floor", tool_width_m=0.30,
        options={
            "start": "initial pose [x, y, yaw] (m, m, rad)",
            "boxes": "box obstacles: [{name, center_xy, size_xy, yaw_rad, height_m, clearance_m}, ...]",
            "bounds_m": "workspace [xmin, ymin, xmax, ymax] the robot's centre stays in",
            "radius_m": "footprint radius", "height_m": "robot height (lower free heights block it)",
            "v_max_mps": "linear velocity cap", "w_max_rps": "yaw-rate cap",
            "max_step_m": "longest single move_step", "sensor_range_m": "range of the simulated depth",
            "tool_height_m": "lowest free height the tool works under",
            "tool_reach_m": "how far the tool reaches under an obstacle",
            "time_scale": "wall seconds per second of motion (0: instant, 1: real time)",
        }))
