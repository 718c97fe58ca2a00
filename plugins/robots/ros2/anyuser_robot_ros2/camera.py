"""The user's camera on a ROS 2 robot: an Image and its CameraInfo, posed by tf."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from anyuser_robot_ros2.base import Latest
from anyuser_robot_ros2.errors import TopicError
from anyuser_robot_ros2.robot import Ros2Robot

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
        c = config
        try:
            self.node.subscribe(c.camera_image_topic, "sensor_msgs/msg/Image", self.image.put)
            self.node.subscribe(c.camera_info_topic, "sensor_msgs/msg/CameraInfo", self.info.put)
            info, image = c.camera_info_topic, c.camera_image_topic
            self._wait_for(self.info, info, "sensor_msgs/msg/CameraInfo", "options.camera_info")
            self._wait_for(self.image, image, "sensor_msgs/msg/Image", "options.camera_image")
            self._wait_for_tf(c.camera_frame, "options.camera_frame")
        except BaseException:
            self.close()
            raise

    def photo_png(self) -> bytes:
        """The latest image, PNG-encoded."""
        from PIL import Image

        msg = self._fresh_image()
        channels, bgr = _ENCODINGS[msg.encoding]
        rows = np.asarray(msg.data, np.uint8).reshape(msg.height, msg.step)[:, : msg.width * channels]
        px = rows.reshape(msg.height, msg.width, channels) if channels > 1 else rows
        if bgr:
            px = px[..., [2, 1, 0, *([3] if channels == 4 else [])]]
        out = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(px)).convert("RGB").save(out, format="PNG")
        return out.getvalue()

    def _fresh_image(self) -> Any:
        msg, age = self.image.get()
        if msg is None:
            raise TopicError(
                f"no image on {self.config.camera_image_topic} yet", field="options.camera_image"
            )
        if age > PHOTO_STALE_S:  # a dead camera's last frame is not what a user should draw on
            raise TopicError(f"{self.config.camera_image_topic} was last heard {age:.1f} s ago (limit "
                             f"{PHOTO_STALE_S:g} s): no fresh photo", code="camera_stale",
                             field="options.camera_image")
        if msg.encoding not in _ENCODINGS:
            raise TopicError(
                f"{self.config.camera_image_topic} is {msg.encoding!r}; AnyUser reads "
                f"{', '.join(_ENCODINGS)}",
                code="topic_type",
                field="options.camera_image",
            )
        return msg

    def camera_model(self) -> Any:
        """Intrinsics from ``camera_info``, ``T_world_camera`` from tf; grounded on the floor."""
        from anyuser.grounding.camera import CameraModel

        info, _ = self.info.get()
        T = self.tf.lookup(self.config.odom_frame, self.config.camera_frame)
        if T is None:
            raise TopicError(
                f"tf has no transform {self.config.odom_frame} -> {self.config.camera_frame} "
                "(on /tf or /tf_static): the photo cannot be put on the floor",
                code="tf_missing",
                field="options.camera_frame",
            )
        k = np.asarray(info.k, float)
        return CameraModel(
            int(info.width),
            int(info.height),
            float(k[0]),
            float(k[4]),
            float(k[2]),
            float(k[5]),
            T,
            0.0,
            name="camera",
        )

