"""A depth camera as the range source: a depth sensor_msgs/msg/Image and its CameraInfo, the
camera posed by tf, back-projected into the base frame; obstacles in the robot's lane and the
free height under what is ahead."""

from __future__ import annotations

from typing import Any

import numpy as np

from anyuser_robot_ros2.base import Latest
from anyuser_robot_ros2.errors import SensorError
from anyuser_robot_ros2.tf import TfBuffer

_SCALE = {"32FC1": 1.0, "16UC1": 1e-3}  # to metres (16UC1: millimetres, as RealSense sends)
FLOOR_Z_M = 0.03  # a point lower than this is the floor, not an obstacle
UNDER_BAND_M = 0.25  # the free height is measured this far past the front of what is ahead


def back_project(depth_m: np.ndarray, k: np.ndarray, T_base_cam: np.ndarray, stride: int = 2) -> np.ndarray:
    """N×3 base-frame points of a depth picture (every ``stride``-th pixel with a return)."""
    d = depth_m[::stride, ::stride]
    v, u = np.mgrid[0 : depth_m.shape[0] : stride, 0 : depth_m.shape[1] : stride]
    ok = np.isfinite(d) & (d > 0)
    z = d[ok]
    x = (u[ok] - k[2]) * z / k[0]
    y = (v[ok] - k[5]) * z / k[4]
    pts = np.column_stack([x, y, z])
    return pts @ T_base_cam[:3, :3].T + T_base_cam[:3, 3]


def lane(points: np.ndarray, front_m: float, half_width_m: float, height_m: float) -> np.ndarray:
    """The points in the robot's lane ahead of its front, above the floor and below its height."""
    keep = ((points[:, 0] >= front_m - 0.02) & (np.abs(points[:, 1]) <= half_width_m)
            & (points[:, 2] > FLOOR_Z_M) & (points[:, 2] < height_m))
    return points[keep]


def clearance(points: np.ndarray, front_m: float, half_width_m: float) -> float | None:
    """The free height under the nearest thing in the lane, whatever its height (a table the robot
    passes under has one too): the lowest point of it above the floor within
    :data:`UNDER_BAND_M` past its front, across the lane (None: nothing ahead)."""
    ahead = lane(points, front_m, half_width_m, np.inf)
    if len(ahead) == 0:
        return None
    x0 = float(ahead[:, 0].min())
    band = ahead[ahead[:, 0] <= x0 + UNDER_BAND_M]
    return float(band[:, 2].min())


class DepthSource:
    """The latest depth picture of a camera, as base-frame points.

    Args:
        node: AnyUser's node (it subscribes the image and the info).
        config: The robot's config (topics, frames, lane).
        tf: The tf buffer ``/tf`` and ``/tf_static`` go into.
    """

    def __init__(self, node: Any, config: Any, tf: TfBuffer):
        self.config, self.tf = config, tf
        self.image, self.info = Latest(), Latest()
        node.subscribe(config.depth_image_topic, "sensor_msgs/msg/Image", self.image.put)
        node.subscribe(config.depth_info_topic, "sensor_msgs/msg/CameraInfo", self.info.put)

    def points_base(self, T_odom_base: np.ndarray, fresh: Any) -> np.ndarray:
        """N×3 base-frame points of the latest picture (``fresh(latest, topic)`` checks its age)."""
        c = self.config
        msg = fresh(self.image, c.depth_image_topic, c.depth_stale_s)
        info, _ = self.info.get()
        if msg.encoding not in _SCALE:
            raise SensorError(f"{c.depth_image_topic} is {msg.encoding!r}; AnyUser reads {', '.join(_SCALE)}",
                              field="options.depth_image")
        T_odom_cam = self.tf.lookup(c.odom_frame, c.depth_frame)
        if T_odom_cam is None:
            raise SensorError(f"tf has no chain {c.odom_frame} -> {c.depth_frame}: the depth picture cannot "
                             "be placed", field="options.depth_frame")
        dtype = np.float32 if msg.encoding == "32FC1" else np.uint16
        raw = np.frombuffer(bytes(np.asarray(msg.data, np.uint8)), dtype=dtype)
        row = msg.step // np.dtype(dtype).itemsize
        depth = raw.reshape(msg.height, row)[:, : msg.width].astype(float) * _SCALE[msg.encoding]
        return back_project(depth, np.asarray(info.k, float), np.linalg.solve(T_odom_base, T_odom_cam))
