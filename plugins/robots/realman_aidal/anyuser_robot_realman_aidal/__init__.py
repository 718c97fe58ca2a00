"""Realman AIDAL dual-arm lifting mobile manipulator in SAPIEN. Registers robots ``realman_aidal``
(one robot, two work planes: it mops the floor of a household scene, and parks by itself at the
table in front of it to wipe it with the right arm while the left arm yields) and
``realman_aidal_table`` (a table cell of its own: the arm work alone, at a table built for it).

Importing this module is cheap: SAPIEN and placo load inside the factory.
"""

from __future__ import annotations

from typing import Any

from anyuser import RobotSpec, hookimpl
from anyuser_robot_realman_aidal.body import DEFAULT_PARAMS, TABLE_PARAMS
from anyuser_robot_realman_aidal.urdf_gen import URDF_PATH

__version__ = "0.1.0"
__all__ = ["DEFAULT_PARAMS", "TABLE_PARAMS", "__version__", "anyuser_register_robots"]


def _make(**options: Any) -> Any:
    from anyuser_robot_realman_aidal.robot import AidalRobot

    return AidalRobot(**options)


@hookimpl
def anyuser_register_robots(register: Any) -> None:
    register(RobotSpec(
        name="realman_aidal",
        description="Realman AIDAL dual-arm lifting mobile manipulator in a household scene (SAPIEN)",
        factory=_make, platform="mobile", work_plane="floor", tool_width_m=0.45,
        default_params=DEFAULT_PARAMS, urdf_path=str(URDF_PATH),
        cameras=("room", "head", "front", "front_up"),
        options={
            "category": "household scene category (living_room, bedroom, kitchen, ...)",
            "seed": "scene seed",
            "start": "initial base pose [x, y, yaw] (m, m, rad)",
            "time_scale": "wall seconds per second of motion (0: as fast as possible, 1: real time)",
            "table_clutter": "seeded objects (cups, books, ...) to stand on each table of the scene",
            "start_free": "where the mop does not fit at start, start at the nearest pose where the "
                          "stowed robot does, pads up (true/false)",
            "start_at_mop": "start is where the mop starts: the base a mop's distance behind it (true/false)",
        }))
    register(RobotSpec(
        name="realman_aidal_table",
        description="Realman AIDAL parked at a table: right arm wipes, left arm tucked (SAPIEN + placo)",
        factory=_make_table, platform="arm", work_plane="table", tool_width_m=0.15,
        default_params=TABLE_PARAMS, urdf_path=str(URDF_PATH), cameras=("overhead",),
        options={
            "seed": "table scene seed",
            "top_z_m": "table top height (m)",
            "table_size_xy": "table size [x, y] (m)",
            "clutter": "number of seeded clutter objects",
            "cup_at": "put a cup at [x, y] on the table (m)",
            "start_xy": "initial pad position on the table [x, y] (m)",
            "origin_xy": "where the cell stands in the world [x, y] (m)",
            "time_scale": "wall seconds per second of motion (0: as fast as possible, 1: real time)",
        }))


def _make_table(**options: Any) -> Any:
    from anyuser_robot_realman_aidal.table import AidalTableRobot

    return AidalTableRobot(**options)
