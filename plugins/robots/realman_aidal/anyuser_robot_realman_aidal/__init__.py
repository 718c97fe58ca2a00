"""Realman AIDAL dual-arm lifting mobile manipulator in SAPIEN. Registers robot ``realman_aidal``.

Importing this module is cheap: SAPIEN and placo load inside the factory.
"""

from __future__ import annotations

from typing import Any

from anyuser import RobotSpec, hookimpl
from anyuser_robot_realman_aidal.urdf_gen import URDF_PATH

__version__ = "0.1.0"

DEFAULT_PARAMS = {"d_step_m": 0.05, "d_safety_m": 0.30, "h_clearance_m": 1.0, "tool_width_m": 0.45,
                  "adherence_band_m": 0.25}


def _make(**options: Any) -> Any:
    from anyuser_robot_realman_aidal.robot import AidalRobot

    return AidalRobot(**options)


@hookimpl
def anyuser_register_robots(register: Any) -> None:
    register(RobotSpec(
        name="realman_aidal",
        description="Realman AIDAL dual-arm lifting mobile manipulator in a household scene (SAPIEN)",
        factory=_make, platform="mobile", work_plane="floor", tool_width_m=0.45,
        default_params=DEFAULT_PARAMS, urdf_path=str(URDF_PATH), cameras=("head",)))
