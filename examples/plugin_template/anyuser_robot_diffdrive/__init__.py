"""A minimal third-party AnyUser robot plugin: registers one robot type.

Keep this module cheap to import: the robot class loads inside the factory.
"""

from __future__ import annotations

from typing import Any

from anyuser import RobotSpec, hookimpl

__version__ = "0.1.0"


def _make(**options: Any) -> Any:
    from anyuser_robot_diffdrive.robot import DiffDriveRobot

    return DiffDriveRobot(**options)


@hookimpl
def anyuser_register_robots(register: Any) -> None:
    register(RobotSpec(
        name="diffdrive",
        description="Planar differential-drive robot, pure kinematics (plugin template)",
        factory=_make, platform="mobile", work_plane="floor", tool_width_m=0.35,
        default_params={"d_step_m": 0.05},
        # What `anyuser serve --option K=V` may set; anything else is refused with this list.
        options={"start": "initial pose [x, y, yaw] (m, m, rad)",
                 "bounds_m": "workspace [xmin, ymin, xmax, ymax] (m)",
                 "v_max_mps": "linear velocity cap", "w_max_rps": "yaw-rate cap"}))
