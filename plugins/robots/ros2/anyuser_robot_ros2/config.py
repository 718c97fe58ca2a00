"""The ``ros2`` robot's options: which topics, which wire, which limits."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from anyuser.errors import ValidationError
from anyuser_robot_ros2 import names
from anyuser_robot_ros2.messages import DISTROS

Wire = Literal["rmw_zenoh", "bridge"]

# option name → one line for ``anyuser plugins`` and the README's table
OPTIONS: dict[str, str] = {
    "connect": "Zenoh endpoints of the ROS 2 side (rmw_zenohd's router, or a bridge), comma-separated "
    "(default tcp/localhost:7447)",
    "mode": "this side's Zenoh mode: peer (default) or client",
    "wire": "rmw_zenoh (ROS 2 nodes on rmw_zenoh_cpp) or bridge (zenoh-bridge-ros2dds keys)",
    "attachment": "rmw_zenoh's sample attachment: positional (rmw_zenoh 0.2.4 and later of Jazzy; Kilted, "
    "Rolling) or labelled (Jazzy 0.2.0-0.2.3)",
    "distro": "ROS 2 distribution of the message definitions: jazzy, kilted, iron (humble: wire=bridge only)",
    "domain_id": "ROS_DOMAIN_ID (0-232)",
    "namespace": "namespace the robot's topics are resolved in (relative names)",
    "node_name": "name of AnyUser's node on the ROS graph (ros2 node list)",
    "cmd_vel": "velocity command topic",
    "cmd_vel_type": "geometry_msgs/msg/Twist or geometry_msgs/msg/TwistStamped",
    "odom": "nav_msgs/msg/Odometry topic: the base's pose and the work plane's frame",
    "scan": "sensor_msgs/msg/LaserScan topic for obstacle_ahead ('' for none: the robot senses nothing)",
    "scan_x_m": "how far ahead of the base frame the scan's frame is (m)",
    "estop": "std_msgs/msg/Bool e-stop topic ('' for none); true while AnyUser's e-stop holds",
    "depth_image": "a depth camera as range source, sensor_msgs/msg/Image (32FC1 m, 16UC1 mm; '' for none): "
                   "obstacles above the floor and the free height under furniture",
    "depth_info": "its sensor_msgs/msg/CameraInfo topic",
    "depth_frame": "its optical frame, located by tf from odom_frame (a chain through base_link composed)",
    "depth_stale_s": "a depth picture older than this stops the robot (sensor_stale; cameras run slower)",
    "height_m": "the robot's height: what the depth camera sees lower than this in its lane blocks it (m)",
    "camera_image": "the user's camera, sensor_msgs/msg/Image ('' for none: jobs bring their own photo)",
    "camera_info": "its sensor_msgs/msg/CameraInfo topic",
    "camera_frame": "its optical frame, located by tf2_msgs/msg/TFMessage on /tf and /tf_static",
    "odom_frame": "the odometry (world) frame the camera's pose is looked up in",
    "base_frame": "the base's frame (TwistStamped's frame_id)",
    "v_max_mps": "linear velocity cap",
    "w_max_rps": "yaw-rate cap",
    "a_max_mps2": "linear acceleration cap",
    "alpha_max_rps2": "yaw acceleration cap",
    "rate_hz": "control rate (commands per second)",
    "watchdog_s": "a zero twist goes out when no command was sent for this long",
    "stale_s": "odometry or a scan older than this stops the robot (sensor_stale)",
    "start_timeout_s": "how long to wait for each topic's first message at start",
    "front_m": "how far the robot reaches ahead of its base frame (m)",
    "half_width_m": "half the robot's width: the lane the scan is checked in (m)",
    "time_scale": "a ROS 2 robot moves in real time: 1 (the only value)",
    "rear_m": "how far the robot reaches behind its base frame (m): the lane a backward step is checked in",
    "stop_distance_m": "the robot stops this far from what the scan sees ahead (m)",
}


@dataclass(frozen=True)
class Link:
    """Where the ROS 2 side is and how it speaks: the options every ROS 2 robot here shares
    (what :func:`~anyuser_robot_ros2.node.open_node` opens the node with; :func:`connection` reads
    them)."""

    connect: tuple[str, ...] = ("tcp/localhost:7447",)
    mode: str = "peer"
    wire: Wire = "rmw_zenoh"
    attachment: str = "positional"
    distro: str = "jazzy"
    domain_id: int = 0
    namespace: str = "/"
    node_name: str = "anyuser"


@dataclass(frozen=True)
class Ros2Config(Link):
    """Resolved options of the ``ros2`` base (topic names fully qualified)."""

    cmd_vel_topic: str = "/cmd_vel"
    cmd_vel_type: str = "geometry_msgs/msg/Twist"
    odom_topic: str = "/odom"
    scan_topic: str = "/scan"
    scan_x_m: float = 0.0
    estop_topic: str = ""
    depth_image_topic: str = ""
    depth_info_topic: str = ""
    depth_frame: str = "depth_optical"
    height_m: float = 0.5
    depth_stale_s: float = 1.0
    camera_image_topic: str = ""
    camera_info_topic: str = ""
    camera_frame: str = "camera_optical"
    odom_frame: str = "odom"
    base_frame: str = "base_link"
    v_max_mps: float = 0.30
    w_max_rps: float = 1.0
    a_max_mps2: float = 0.8
    alpha_max_rps2: float = 3.0
    rate_hz: float = 50.0
    watchdog_s: float = 0.2
    stale_s: float = 0.5
    start_timeout_s: float = 5.0
    front_m: float = 0.20
    half_width_m: float = 0.20
    stop_distance_m: float = 0.05
    rear_m: float = 0.20

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> Ros2Config:
        """The config from ``--option`` values (strings or JSON values), checked.

        Raises:
            ValidationError: ``invalid_option`` naming the option.
        """
        o = dict(options)
        base = cls()
        kw = connection(o, base)
        ns = kw["namespace"]
        kw["cmd_vel_type"] = _choice(
            o,
            "cmd_vel_type",
            ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"),
            base.cmd_vel_type,
        )
        for opt, fld, default in (
            ("cmd_vel", "cmd_vel_topic", "cmd_vel"),
            ("odom", "odom_topic", "odom"),
            ("scan", "scan_topic", "scan"),
            ("estop", "estop_topic", ""),
            ("depth_image", "depth_image_topic", ""),
            ("depth_info", "depth_info_topic", ""),
            ("camera_image", "camera_image_topic", ""),
            ("camera_info", "camera_info_topic", ""),
        ):
            value = str(o.get(opt, default))
            kw[fld] = names.resolve(value, ns, f"options.{opt}") if value else ""
        for opt in ("cmd_vel", "odom"):
            if not kw[f"{opt}_topic"]:
                raise ValidationError(
                    f"option {opt} may not be empty", code="invalid_option", field=f"options.{opt}"
                )
        if bool(kw["camera_image_topic"]) != bool(kw["camera_info_topic"]):
            raise ValidationError(
                "camera_image and camera_info go together (the photo is grounded by its camera info)",
                code="invalid_option",
                field="options.camera_info",
            )
        if bool(kw["depth_image_topic"]) != bool(kw["depth_info_topic"]):
            raise ValidationError("depth_image and depth_info go together (the picture is placed by its "
                                  "camera info)", code="invalid_option", field="options.depth_info")
        for opt in ("camera_frame", "depth_frame", "odom_frame", "base_frame"):
            value = str(o.get(opt, getattr(base, opt)))
            if not value or value.startswith("/") or " " in value:
                raise ValidationError(
                    f"{opt} {value!r} is not a tf frame id", code="invalid_option", field=f"options.{opt}"
                )
            kw[opt] = value
        for opt, lo, hi in (
            ("v_max_mps", 0.01, 3.0),
            ("w_max_rps", 0.05, 6.0),
            ("a_max_mps2", 0.05, 10.0),
            ("alpha_max_rps2", 0.1, 30.0),
            ("rate_hz", 5.0, 200.0),
            ("watchdog_s", 0.05, 2.0),
            ("stale_s", 0.05, 10.0),
            ("start_timeout_s", 0.1, 120.0),
            ("front_m", 0.0, 3.0),
            ("half_width_m", 0.05, 2.0),
            ("stop_distance_m", 0.0, 1.0),
            ("scan_x_m", -2.0, 2.0),
            ("height_m", 0.05, 3.0),
            ("rear_m", 0.0, 3.0),
            ("depth_stale_s", 0.05, 10.0),
        ):
            kw[opt] = _number(o, opt, getattr(base, opt), lo, hi)
        if kw["watchdog_s"] < 2.0 / kw["rate_hz"]:
            floor = 2.0 / kw["rate_hz"]
            raise ValidationError(f"watchdog_s {kw['watchdog_s']:g} must be at least two control periods "
                                  f"({floor:g} s at rate_hz {kw['rate_hz']:g}): else it trips between "
                                  "commands",
                                  code="invalid_option", field="options.watchdog_s")
        return dataclasses.replace(base, **kw)


def connection(o: Mapping[str, Any], base: Any) -> dict[str, Any]:
    """The options every ROS 2 robot here shares (where the ROS 2 side is, which wire, which
    distribution, the node's name and namespace), checked; ``base`` holds their defaults."""
    if _number(o, "time_scale", 1.0, 0.0, 1e9) != 1.0:
        raise ValidationError("a ROS 2 robot moves in real time: time_scale can only be 1",
                              code="invalid_option", field="options.time_scale")
    ns = names.namespace(str(o.get("namespace", "/")))
    kw: dict[str, Any] = {"namespace": ns}
    connect = o.get("connect", base.connect)
    kw["connect"] = (
        tuple(v.strip() for v in connect.split(",") if v.strip())
        if isinstance(connect, str)
        else tuple(str(v) for v in connect)
    )
    kw["mode"] = _choice(o, "mode", ("peer", "client"), base.mode)
    kw["wire"] = _choice(o, "wire", ("rmw_zenoh", "bridge"), base.wire)
    kw["attachment"] = _choice(o, "attachment", ("positional", "labelled"), base.attachment)
    kw["distro"] = _choice(o, "distro", DISTROS, base.distro)
    if kw["distro"] == "humble" and kw["wire"] == "rmw_zenoh":
        # Humble's rmw_zenoh (0.1) writes no type hashes in its keys (TypeHashNotSupported)
        # and has its own attachment: not verified here, so not offered
        raise ValidationError("ROS 2 Humble's rmw_zenoh is not supported (its keys carry no type hash); "
                              "reach a Humble robot through zenoh-bridge-ros2dds: wire=bridge",
                              code="invalid_option", field="options.distro")
    domain = _number(o, "domain_id", base.domain_id, 0, 232)
    if domain != int(domain):
        raise ValidationError(
            "domain_id must be a whole number", code="invalid_option", field="options.domain_id"
        )
    kw["domain_id"] = int(domain)
    kw["node_name"] = names.node_name(str(o.get("node_name", base.node_name)))
    return kw


def _choice(o: Mapping[str, Any], key: str, allowed: tuple[str, ...], default: str) -> Any:
    value = str(o.get(key, default))
    if value not in allowed:
        raise ValidationError(
            f"option {key} is {value!r}; one of: {', '.join(allowed)}",
            code="invalid_option",
            field=f"options.{key}",
        )
    return value


def _number(o: Mapping[str, Any], key: str, default: float, lo: float, hi: float) -> float:
    raw = o.get(key, default)
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise ValidationError(
            f"option {key} is {raw!r}, not a number", code="invalid_option", field=f"options.{key}"
        ) from None
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValidationError(
            f"option {key} is {value:g}; it must lie in [{lo:g}, {hi:g}]",
            code="invalid_option",
            field=f"options.{key}",
        )
    return value
