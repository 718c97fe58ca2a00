"""AnyUser robot plugin ``ros2``: a ROS 2 mobile base driven over Zenoh (rmw_zenoh or
zenoh-bridge-ros2dds), with no ROS installed on the AnyUser side; and ``anyuser sim-ros2``, which
serves a simulated robot as a ROS 2 robot.

Importing this module is cheap: rosbags and the Zenoh session load inside the factory.
"""

from __future__ import annotations

from typing import Any

from anyuser import CommandSpec, RobotSpec, hookimpl
from anyuser_robot_ros2.config import OPTIONS

__version__ = "0.1.0"
__all__ = ["__version__", "anyuser_register_commands", "anyuser_register_robots"]


def _make(**options: Any) -> Any:
    from anyuser_robot_ros2.config import Ros2Config

    config = Ros2Config.from_options(options)
    if config.camera_image_topic:
        from anyuser_robot_ros2.camera import Ros2CameraRobot

        return Ros2CameraRobot(config)
    from anyuser_robot_ros2.robot import Ros2Robot

    return Ros2Robot(config)


@hookimpl
def anyuser_register_robots(register: Any) -> None:
    register(
        RobotSpec(
            name="ros2",
            description="A ROS 2 mobile base over Zenoh (rmw_zenoh or zenoh-bridge-ros2dds)",
            factory=_make,
            platform="mobile",
            work_plane="floor",
            tool_width_m=0.30,
            # closed loop (odometry), and steps of 15 cm: the base runs on between them (the scan is
            # read every control tick within one)
            default_params={"mode": "closed_loop", "d_step_m": 0.15},
            cameras=("camera",),
            options=OPTIONS,
        )
    )


@hookimpl
def anyuser_register_commands(register: Any) -> None:
    from anyuser_robot_ros2.cli import add_arguments, run

    register(
        CommandSpec(
            "sim-ros2",
            "serve a simulated robot (SAPIEN, kinematic) as a ROS 2 robot over rmw_zenoh",
            add_arguments,
            run,
        )
    )
