"""KUKA LBR iiwa 7 R800 wiping a table, in SAPIEN, with placo IK. Registers robot ``kuka_iiwa``.

Importing this module is cheap: SAPIEN and placo load inside the factory.
"""

from __future__ import annotations

from typing import Any

from anyuser import RobotSpec, hookimpl
from anyuser_robot_kuka_iiwa.urdf_gen import PAD_RADIUS_M, URDF_PATH

__version__ = "0.1.0"

DEFAULT_PARAMS = {
    "d_step_m": 0.015,         # 1–2 cm steps on a table
    "d_safety_m": 0.03,        # stop 3 cm before clutter
    "h_clearance_m": 0.05,     # a tabletop: 5 cm under an object counts as room
    "adherence_band_m": 0.05,  # the paper's ±5 cm table band
    "tool_width_m": 2 * PAD_RADIUS_M,
    "coverage_overlap": 0.15,
}


def _make(**options: Any) -> Any:
    from anyuser_robot_kuka_iiwa.robot import IiwaRobot

    return IiwaRobot(**options)


@hookimpl
def anyuser_register_robots(register: Any) -> None:
    register(RobotSpec(
        name="kuka_iiwa",
        description="KUKA LBR iiwa 7 R800 with a round wiping pad beside a table (SAPIEN + placo)",
        factory=_make, platform="arm", work_plane="table", tool_width_m=2 * PAD_RADIUS_M,
        default_params=DEFAULT_PARAMS, urdf_path=str(URDF_PATH), cameras=("overhead",),
        options={
            "seed": "table scene seed (size, clutter, light)",
            "start_xy": "initial pad position on the table [x, y] (m)",
            "start_free": "a start_xy out of reach becomes the nearest point in reach (true/false)",
            "base_xyz": "arm base position [x, y, z] (m)",
            "cup_at": "put a cup at [x, y] on the table (m)",
            "clutter": "number of seeded clutter objects",
            "table_size_xy": "table size [x, y] (m)",
            "origin_xy": "where the cell stands in the world [x, y] (m)",
            "time_scale": "wall seconds per second of motion (0: as fast as possible, 1: real time)",
        }))
