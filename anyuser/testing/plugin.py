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
        factory=_factory, platform="mobile", work_plane="floor", tool_width_m=0.30))
