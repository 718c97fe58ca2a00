"""AnyUser robot plugin ``ros2``: a ROS 2 mobile base (``ros2``) and a ROS 2 table arm
(``ros2_arm``, a FollowJointTrajectory controller) driven over Zenoh (rmw_zenoh or
zenoh-bridge-ros2dds), with no ROS installed on the AnyUser side; and ``anyuser sim-ros2``, which
serves a simulated robot (a base, or an arm) as a ROS 2 robot.

Importing this module is cheap: rosbags and the Zenoh session load inside the factory.
"""

from __future__ import annotations

from typing import Any

from anyuser import CommandSpec, RobotSpec, hookimpl
from anyuser_robot_ros2.armconfig import OPTIONS as ARM_OPTIONS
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


def _make_arm(**options: Any) -> Any:
    from anyuser_robot_ros2.armconfig import ArmConfig

    config = ArmConfig.from_options(options)
    if config.camera_image_topic:
        from anyuser_robot_ros2.arm import Ros2ArmCameraRobot

        return Ros2ArmCameraRobot(config)
    from anyuser_robot_ros2.arm import Ros2ArmRobot

    return Ros2ArmRobot(config)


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
    register(
        RobotSpec(
            name="ros2_arm",
            description="A ROS 2 arm on a table over Zenoh: FollowJointTrajectory out, joint states in",
            factory=_make_arm,
            platform="arm",
            work_plane="table",
            tool_width_m=0.09,
            # a table: 1.5 cm steps, the paper's ±5 cm band; closed loop (each step measured by
            # forward kinematics of the joint states)
            default_params={"mode": "closed_loop", "d_step_m": 0.015, "d_safety_m": 0.03,
                            "h_clearance_m": 0.05, "adherence_band_m": 0.05, "coverage_overlap": 0.15},
            cameras=("camera",),
            options=ARM_OPTIONS,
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
