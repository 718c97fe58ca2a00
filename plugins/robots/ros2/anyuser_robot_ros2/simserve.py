"""A simulated robot served as a ROS 2 robot over rmw_zenoh (``anyuser sim-ros2``).

``cmd_vel`` in (geometry_msgs/msg/Twist, a 0.2 s timeout as base drivers keep, ``/estop``
std_msgs/msg/Bool obeyed); ``odom`` (nav_msgs/msg/Odometry) and ``/tf`` (odom → base_link) at the
control rate, ``scan`` (sensor_msgs/msg/LaserScan) ray-cast against the scene's footprints, and the
user camera's ``image_raw`` + ``camera_info`` (with its pose on ``/tf``) at their own rates. The
simulator's world frame is the odometry frame. Any robot with
:class:`anyuser.robot.HasVelocityDrive` can be served (the AIDAL in SAPIEN, the kinematic one);
an arm with :class:`anyuser.robot.HasJointDrive` (the iiwa) is served as a ros2_control arm
instead (:mod:`anyuser_robot_ros2.simarm`: joint states, the FollowJointTrajectory action, its
base and camera on ``/tf`` in ``world``).
"""

from __future__ import annotations

import io
import logging
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from anyuser.errors import ValidationError
from anyuser.polyline import wrap_rad
from anyuser.robot import HasCamera, HasDepthCameras, HasJointDrive, HasScenery, HasVelocityDrive
from anyuser_robot_ros2.base import Latest
from anyuser_robot_ros2.keys import SENSOR_QOS, Attachment
from anyuser_robot_ros2.node import Ros2Node

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimRos2Config:
    """What ``anyuser sim-ros2`` serves.

    Attributes:
        robot: Registered robot name (it must take velocity commands).
        options: Its factory options.
        domain_id, namespace, node_name, distro: Where it appears on the ROS graph.
        attachment, wire: rmw_zenoh's attachment form; ``bridge``: zenoh-bridge-ros2dds' keys
            instead (what a robot behind a bridge looks like; tests).
        rate_hz: Control, odometry and tf rate.
        scan_hz: Laser scan rate (0: none); ``scan_beams`` over 360°, ``scan_range_m``.
        camera_hz: User camera rate (0: none).
        depth_camera: One of the robot's depth cameras to publish (:class:`HasDepthCameras`;
            '' for none), at ``depth_hz``.
        cmd_timeout_s: The base stops when ``cmd_vel`` is older than this (as base drivers do).
        listen, connect: Zenoh endpoints (none: the hub's loopback default, as workers take it).
        duration_s: Stop after this long (0: until interrupted).
    """

    robot: str
    options: Mapping[str, Any] = field(default_factory=dict)
    domain_id: int = 0
    namespace: str = "/"
    node_name: str = "anyuser_sim"
    distro: str = "jazzy"
    attachment: Attachment = "positional"
    wire: str = "rmw_zenoh"
    rate_hz: float = 50.0
    scan_hz: float = 10.0
    scan_beams: int = 360
    scan_range_m: float = 8.0
    camera_hz: float = 1.0
    depth_camera: str = ""
    depth_hz: float = 5.0
    cmd_timeout_s: float = 0.2
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    duration_s: float = 0.0


class SimRos2:
    """Serves one simulated robot as a ROS 2 robot until :meth:`stop` (or ``duration_s``).

    Args:
        config: What to serve.
        robot: An already built robot (tests); else built from the config.
        session: An open Zenoh session (tests); else a worker's peer session.
    """

    def __init__(self, config: SimRos2Config, *, robot: Any = None, session: Any = None):
        from anyuser import get_robots
        from anyuser_robot_ros2.node import open_peer

        self.config = c = config
        self.robot = robot if robot is not None else get_robots().get(c.robot).spec.create(**dict(c.options))
        self.is_arm = isinstance(self.robot, HasJointDrive) and not isinstance(self.robot, HasVelocityDrive)
        if not (self.is_arm or isinstance(self.robot, HasVelocityDrive)):
            raise ValidationError(
                f"robot {c.robot!r} takes neither velocity commands (drive()) nor joint targets "
                "(drive_joints()): it cannot be served as a ROS 2 robot",
                code="invalid_value",
                field="robot",
            )
        self.world_frame = "world" if self.is_arm else "odom"
        if c.depth_camera and not (isinstance(self.robot, HasDepthCameras)
                                   and c.depth_camera in self.robot.depth_cameras):
            have = ", ".join(self.robot.depth_cameras) if isinstance(self.robot, HasDepthCameras) else "none"
            raise ValidationError(f"robot {c.robot!r} has no depth camera {c.depth_camera!r} (it has {have})",
                                  code="invalid_value", field="depth_camera")
        self._own_session = session is None
        self.session = session if session is not None else open_peer(c.listen, c.connect)
        self.node = Ros2Node(
            self.session, c.node_name, c.namespace, c.domain_id, distro=c.distro, attachment=c.attachment,
            wire=c.wire,
        )
        m = self.node.msgs
        ns = c.namespace.rstrip("/")
        self.cmd, self.estop = Latest(), Latest()
        self._tf = self.node.publisher("/tf", "tf2_msgs/msg/TFMessage")
        self.arm = None
        if self.is_arm:  # joint_states, the trajectory action, /estop (simarm)
            from anyuser_robot_ros2.simarm import SimArmServer

            self.arm = SimArmServer(self.node, self.robot, ns)
            self._odom = self._scan = None
        else:
            self.node.subscribe(f"{ns}/cmd_vel", "geometry_msgs/msg/Twist", self.cmd.put)
            self.node.subscribe(f"{ns}/estop", "std_msgs/msg/Bool", self.estop.put)
            self._odom = self.node.publisher(f"{ns}/odom", "nav_msgs/msg/Odometry")
            self._scan = (self.node.publisher(f"{ns}/scan", "sensor_msgs/msg/LaserScan", SENSOR_QOS)
                          if c.scan_hz > 0 else None)
        self._depth = self._depth_info = None
        if c.depth_camera:
            base = f"{ns}/{c.depth_camera}/depth"
            self._depth = self.node.publisher(f"{base}/image_raw", "sensor_msgs/msg/Image", SENSOR_QOS)
            self._depth_info = self.node.publisher(f"{base}/camera_info", "sensor_msgs/msg/CameraInfo")
        has_cam = c.camera_hz > 0 and isinstance(self.robot, HasCamera)
        self._image = (
            self.node.publisher(f"{ns}/camera/image_raw", "sensor_msgs/msg/Image", SENSOR_QOS)
            if has_cam else None
        )
        self._info = (
            self.node.publisher(f"{ns}/camera/camera_info", "sensor_msgs/msg/CameraInfo") if has_cam else None
        )
        self._msgs = m
        self._obstacles = None
        if isinstance(self.robot, HasScenery) and (prints := self.robot.scenery_footprints()):
            import shapely

            self._obstacles = shapely.union_all(prints)
            shapely.prepare(self._obstacles)
        self._stop = threading.Event()
        self._poses: list[Any] = []
        self.ticks = 0
        self.refusals: list[str] = []
        self.last_cmd: tuple[float, float] = (0.0, 0.0)

    # -- the loop -----------------------------------------------------------------------
    def run(self) -> None:
        """Serve until :meth:`stop` or ``duration_s``."""
        c = self.config
        dt = 1.0 / c.rate_hz
        t0 = time.monotonic()
        next_scan = next_cam = next_depth = t0
        k = 0
        while not self._stop.is_set():
            k += 1
            now = time.monotonic()
            if c.duration_s and now - t0 >= c.duration_s:
                break
            stamp = time.time()
            if self.arm is not None:
                self.arm.tick(dt, stamp)
                if now >= next_scan:  # the arm's base in the world, as robot_state_publisher says it
                    next_scan = max(next_scan + 0.1, now)
                    self._publish_base(stamp)
                pose = None
            else:
                v, w = self._command()
                why = self.robot.drive(v, w, dt) if (v or w) else None
                if why is not None and (not self.refusals or self.refusals[-1] != why):
                    self.refusals.append(why)
                    log.info("cmd_vel (%.2f, %.2f) not driven: %s", v, w, why)
                pose = self.robot.pose()
                self._publish_odom(pose, dt, stamp)
            if self._scan is not None and now >= next_scan:
                next_scan = max(next_scan + 1.0 / c.scan_hz, now)
                self._publish_scan(pose, stamp)
            if self._depth is not None and now >= next_depth:
                next_depth = max(next_depth + 1.0 / c.depth_hz, time.monotonic())
                self._publish_depth(stamp)
            if self._image is not None and now >= next_cam:
                next_cam = max(next_cam + 1.0 / c.camera_hz, time.monotonic())
                self._publish_camera(stamp)
            self.ticks += 1
            late = time.monotonic() - (t0 + k * dt)
            if late > dt:  # a slow tick (a render): the schedule moves on, no burst of ticks after it
                t0 += late
            time.sleep(max(0.0, t0 + k * dt - time.monotonic()))

    def _command(self) -> tuple[float, float]:
        estop, _ = self.estop.get()
        if estop is not None and estop.data:
            return 0.0, 0.0
        msg, age = self.cmd.get()
        if msg is None or age > self.config.cmd_timeout_s:
            self.last_cmd = (0.0, 0.0)
        else:
            self.last_cmd = (float(msg.linear.x), float(msg.angular.z))
        return self.last_cmd

    def cmd_latency_s(self) -> list[float]:
        """How old the last ``cmd_vel`` samples were when they came (source timestamp to arrival)."""
        subs = [p for p in self.node._parts if p.topic.endswith("/cmd_vel")]
        return [x for p in subs for x in getattr(p, "latency_s", [])]

    def topics(self) -> list[str]:
        """The topics it publishes and subscribes to."""
        return [p.topic for p in self.node._parts if hasattr(p, "topic")]

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        self.node.close()
        if self._own_session:
            self.session.close()

    # -- what it publishes ------------------------------------------------------------------
    def _transform(self, stamp: float, parent: str, child: str, xyz: Any, quat: Any) -> Any:
        m = self._msgs
        return m.new(
            "geometry_msgs/msg/TransformStamped",
            header=m.header(stamp, parent),
            child_frame_id=child,
            transform=m.new("geometry_msgs/msg/Transform", translation=m.vector3(*xyz), rotation=quat),
        )

    def _publish_base(self, stamp: float) -> None:
        """``world`` → the arm URDF's root link on ``/tf``."""
        import xml.etree.ElementTree as ET

        if not hasattr(self, "_root_link"):
            urdf = ET.parse(self.robot.urdf_path).getroot()
            children = {c.get("link") for j in urdf.iter("joint") if (c := j.find("child")) is not None}
            self._root_link = sorted({e.get("name") for e in urdf.iter("link")} - children)[0]
        T = np.asarray(self.robot.T_world_base(), float)
        q = _quat(T[:3, :3])
        m = self._msgs
        tf = self._transform(stamp, "world", self._root_link, T[:3, 3],
                             m.new("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3]))
        self._tf.publish(m.new("tf2_msgs/msg/TFMessage", transforms=[tf]))

    def _publish_odom(self, pose: Any, dt: float, stamp: float) -> None:
        m = self._msgs
        yaw = pose.yaw_rad
        q = m.quaternion_yaw(yaw)
        # the twist over the last few ticks: a robot that steps its physics in ticks of its own
        # moves 0, 1 or 2 of them per loop
        self._poses.append(pose)
        del self._poses[:-6]
        span = (len(self._poses) - 1) * dt
        first = self._poses[0]
        if span <= 0:
            v = w = 0.0
        else:
            dx, dy = pose.x_m - first.x_m, pose.y_m - first.y_m
            v = (dx * math.cos(yaw) + dy * math.sin(yaw)) / span
            w = wrap_rad(yaw - first.yaw_rad) / span
        zeros36 = np.zeros(36)
        odom = m.new(
            "nav_msgs/msg/Odometry",
            header=m.header(stamp, "odom"),
            child_frame_id="base_link",
            pose=m.new(
                "geometry_msgs/msg/PoseWithCovariance",
                pose=m.new(
                    "geometry_msgs/msg/Pose",
                    position=m.new("geometry_msgs/msg/Point", x=pose.x_m, y=pose.y_m, z=0.0),
                    orientation=q,
                ),
                covariance=zeros36,
            ),
            twist=m.new("geometry_msgs/msg/TwistWithCovariance", twist=m.twist(v, w), covariance=zeros36),
        )
        self._odom.publish(odom)
        tf = self._transform(stamp, "odom", "base_link", (pose.x_m, pose.y_m, 0.0), q)
        self._tf.publish(m.new("tf2_msgs/msg/TFMessage", transforms=[tf]))

    def scan_ranges(self, pose: Any) -> np.ndarray:
        """Ranges of ``scan_beams`` rays from the base's centre (angle 0: its heading) to the scene's
        footprints (inf: nothing within range)."""
        import shapely

        c = self.config
        a = pose.yaw_rad + np.linspace(-math.pi, math.pi, c.scan_beams, endpoint=False)
        ranges = np.full(c.scan_beams, np.inf)
        if self._obstacles is None:
            return ranges
        x, y = pose.x_m, pose.y_m
        ends = np.column_stack([x + c.scan_range_m * np.cos(a), y + c.scan_range_m * np.sin(a)])
        rays = shapely.linestrings(np.stack([np.tile([x, y], (len(a), 1)), ends], axis=1))
        hit = shapely.intersection(rays, self._obstacles)
        some = ~shapely.is_empty(hit)
        if some.any():
            ranges[some] = shapely.distance(shapely.points(x, y), hit[some])
        return ranges

    def _publish_scan(self, pose: Any, stamp: float) -> None:
        c = self.config
        m = self._msgs
        inc = 2 * math.pi / c.scan_beams
        scan = m.new(
            "sensor_msgs/msg/LaserScan",
            header=m.header(stamp, "base_link"),
            angle_min=-math.pi,
            angle_max=math.pi - inc,
            angle_increment=inc,
            time_increment=0.0,
            scan_time=1.0 / c.scan_hz,
            range_min=0.05,
            range_max=c.scan_range_m,
            ranges=self.scan_ranges(pose).astype(np.float32),
            intensities=np.zeros(0, np.float32),
        )
        assert self._scan is not None
        self._scan.publish(scan)

    def _publish_camera(self, stamp: float) -> None:
        from PIL import Image

        rgb = np.asarray(Image.open(io.BytesIO(self.robot.photo_png())).convert("RGB"))
        w = rgb.shape[1]
        self._publish_picture(stamp, self._image, self._info, "camera_optical", self.robot.camera_model(),
                              "rgb8", 3 * w, np.ascontiguousarray(rgb).reshape(-1))

    def _publish_depth(self, stamp: float) -> None:
        depth, cam = self.robot.depth_image(self.config.depth_camera)
        d = np.ascontiguousarray(depth, np.float32)
        frame = f"{self.config.depth_camera}_depth_optical"
        self._publish_picture(stamp, self._depth, self._depth_info, frame, cam, "32FC1", 4 * d.shape[1],
                              np.frombuffer(d.tobytes(), np.uint8))

    def _publish_picture(self, stamp: float, image_pub: Any, info_pub: Any, frame: str, cam: Any,
                         encoding: str, step: int, data: np.ndarray) -> None:
        """An Image, its CameraInfo and the camera's pose on ``/tf`` (odom, an arm's world → ``frame``)."""
        m = self._msgs
        h, w = int(cam.height), int(cam.width)
        image_pub.publish(m.new("sensor_msgs/msg/Image", header=m.header(stamp, frame), height=h, width=w,
                                encoding=encoding, is_bigendian=0, step=step, data=data))
        k = np.array([cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1], float)
        p = np.array([cam.fx, 0, cam.cx, 0, 0, cam.fy, cam.cy, 0, 0, 0, 1, 0], float)
        roi = m.new("sensor_msgs/msg/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0,
                    do_rectify=False)
        info_pub.publish(m.new("sensor_msgs/msg/CameraInfo", header=m.header(stamp, frame), height=h, width=w,
                               distortion_model="plumb_bob", d=np.zeros(5), k=k, r=np.eye(3).reshape(-1), p=p,
                               binning_x=0, binning_y=0, roi=roi))
        T = np.asarray(cam.T_world_camera, float)
        q = _quat(T[:3, :3])
        tf = self._transform(stamp, self.world_frame, frame, T[:3, 3],
                             m.new("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3]))
        self._tf.publish(m.new("tf2_msgs/msg/TFMessage", transforms=[tf]))


def _quat(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return float(x), float(y), float(z), float(w)
