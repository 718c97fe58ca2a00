"""The user's camera on a ROS 2 robot: an Image and its CameraInfo, posed by tf."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from anyuser_robot_ros2.base import Latest
from anyuser_robot_ros2.errors import TopicError
from anyuser_robot_ros2.robot import Ros2Robot, wait_for, wait_for_tf

PHOTO_STALE_S = 5.0  # a photo older than this is refused (cameras here publish at 1 Hz or more)
_ENCODINGS = {
    "rgb8": (3, False),
    "bgr8": (3, True),
    "rgba8": (4, False),
    "bgra8": (4, True),
    "mono8": (1, False),
}


class Ros2CameraRobot(Ros2Robot):
    """A ROS 2 base whose camera users sketch on (:class:`anyuser.robot.HasCamera`): the photo
    is the latest ``camera_image``, its model the latest ``camera_info`` and the camera's pose in
    the odometry frame from ``/tf`` (``odom_frame`` → ``camera_frame``, one transform, as a
    fixed room camera or a calibrated mount publishes it). The work plane is the floor, z = 0."""

    def __init__(self, config: Any):
        self.image, self.info = Latest(), Latest()
        super().__init__(config)
        try:
            subscribe(self)
        except BaseException:
            self.close()
            raise

    def photo_png(self) -> bytes:
        """The latest image, PNG-encoded."""
        return photo_png(self)

    def camera_model(self) -> Any:
        """Intrinsics from ``camera_info``, ``T_world_camera`` from tf; grounded on the floor."""
        return camera_model(self, 0.0)


def subscribe(robot: Any) -> None:
    """Subscribe ``robot`` (with ``node``, ``config``, ``image``, ``info``, ``tf``) to its camera and
    wait for the camera's first picture, info and tf chain (a :class:`TopicError` otherwise)."""
    c = robot.config
    robot.node.subscribe(c.camera_image_topic, "sensor_msgs/msg/Image", robot.image.put)
    robot.node.subscribe(c.camera_info_topic, "sensor_msgs/msg/CameraInfo", robot.info.put)
    wait_for(robot, robot.info, c.camera_info_topic, "sensor_msgs/msg/CameraInfo", "options.camera_info")
    wait_for(robot, robot.image, c.camera_image_topic, "sensor_msgs/msg/Image", "options.camera_image")
    wait_for_tf(robot, c.camera_frame, "options.camera_frame")


def photo_png(robot: Any) -> bytes:
    """The latest image of ``robot``'s camera, PNG-encoded."""
    from PIL import Image

    msg = _fresh_image(robot)
    channels, bgr = _ENCODINGS[msg.encoding]
    rows = np.asarray(msg.data, np.uint8).reshape(msg.height, msg.step)[:, : msg.width * channels]
    px = rows.reshape(msg.height, msg.width, channels) if channels > 1 else rows
    if bgr:
        px = px[..., [2, 1, 0, *([3] if channels == 4 else [])]]
    out = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(px)).convert("RGB").save(out, format="PNG")
    return out.getvalue()


def _fresh_image(robot: Any) -> Any:
    config = robot.config
    msg, age = robot.image.get()
    if msg is None:
        raise TopicError(f"no image on {config.camera_image_topic} yet", field="options.camera_image")
    if age > PHOTO_STALE_S:  # a dead camera's last frame is not what a user should draw on
        raise TopicError(f"{config.camera_image_topic} was last heard {age:.1f} s ago (limit "
                         f"{PHOTO_STALE_S:g} s): no fresh photo", code="camera_stale",
                         field="options.camera_image")
    if msg.encoding not in _ENCODINGS:
        raise TopicError(
            f"{config.camera_image_topic} is {msg.encoding!r}; AnyUser reads {', '.join(_ENCODINGS)}",
            code="topic_type",
            field="options.camera_image",
        )
    return msg


def camera_model(robot: Any, plane_z_m: float) -> Any:
    """``robot``'s camera: intrinsics from ``camera_info``, ``T_world_camera`` from tf (from
    ``config.odom_frame``), grounded on the plane z = ``plane_z_m``."""
    from anyuser.grounding.camera import CameraModel

    c = robot.config
    info, _ = robot.info.get()
    T = robot.tf.lookup(c.odom_frame, c.camera_frame)
    if T is None:
        raise TopicError(
            f"tf has no transform {c.odom_frame} -> {c.camera_frame} (on /tf or /tf_static): the photo "
            "cannot be put on the work plane",
            code="tf_missing",
            field="options.camera_frame",
        )
    k = np.asarray(info.k, float)
    return CameraModel(int(info.width), int(info.height), float(k[0]), float(k[4]), float(k[2]), float(k[5]),
                       T, float(plane_z_m), name="camera")
