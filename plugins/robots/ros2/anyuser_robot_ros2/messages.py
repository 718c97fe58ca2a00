"""ROS 2 messages from rosbags' type store: CDR bytes, type names and RIHS01 hashes.

No message code is written here: ``rosbags`` holds the standard message definitions of each
ROS 2 distribution, serialises them to CDR (with the 4-byte encapsulation header rmw_zenoh
sends) and computes their RIHS01 type hashes (REP 2011), which rmw_zenoh puts in every key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

from anyuser.errors import ValidationError

DISTROS = ("humble", "iron", "jazzy", "kilted")


@cache
def typestore(distro: str = "jazzy") -> Any:
    """rosbags' type store of a ROS 2 distribution (``jazzy``, ``kilted``, ``humble``, ``iron``)."""
    from rosbags.typesys import Stores, get_typestore

    if distro not in DISTROS:
        raise ValidationError(
            f"unknown ROS 2 distribution {distro!r}; known: {', '.join(DISTROS)}",
            code="invalid_option",
            field="options.distro",
        )
    return get_typestore(getattr(Stores, f"ROS2_{distro.upper()}"))


@dataclass(frozen=True)
class MsgType:
    """One message type as the wire names it.

    Attributes:
        name: ``geometry_msgs/msg/Twist`` (a service's or an action service's own type too:
            ``action_msgs/srv/CancelGoal``, ``control_msgs/action/FollowJointTrajectory_SendGoal``).
        dds_name: ``geometry_msgs::msg::dds_::Twist_`` (what rmw_zenoh puts in keys and tokens).
        hash: ``RIHS01_<64 hex>`` (REP 2011).
    """

    name: str
    dds_name: str
    hash: str


def dds_type_name(name: str) -> str:
    """``pkg/msg/Type`` → ``pkg::msg::dds_::Type_`` (rosidl's DDS mangling, which rmw_zenoh keeps)."""
    pkg, kind, typ = name.split("/")
    return f"{pkg}::{kind}::dds_::{typ}_"


class Messages:
    """The messages of one distribution: build, encode and decode by ROS type name.

    Args:
        distro: ROS 2 distribution whose definitions (and so type hashes) to use.
    """

    def __init__(self, distro: str = "jazzy"):
        from anyuser_robot_ros2 import interfaces

        self.distro = distro
        self.store = typestore(distro)
        interfaces.install(self.store)  # services, actions, control_msgs (once per store)

    def type(self, name: str) -> MsgType:
        """The wire names of message type ``name``.

        Raises:
            ValidationError: ``unknown_type`` when the distribution has no such message.
        """
        if name not in self.store.types:
            raise ValidationError(
                f"ROS 2 {self.distro} has no message type {name!r}", code="unknown_type", field=name
            )
        return MsgType(name, dds_type_name(name), self.store.hash_rihs01(name))

    def new(self, type_name: str, /, **fields: Any) -> Any:
        """A message of type ``type_name`` (rosbags' dataclass)."""
        return self.store.types[type_name](**fields)

    def encode(self, msg: Any) -> bytes:
        """CDR, little-endian, with its encapsulation header."""
        return bytes(self.store.serialize_cdr(msg, msg.__msgtype__))

    def decode(self, data: bytes, name: str) -> Any:
        """A message of type ``name`` from CDR bytes."""
        return self.store.deserialize_cdr(bytes(data), name)

    # -- the few messages a base needs, built here so callers stay plain numbers ----------------
    def stamp(self, t_s: float) -> Any:
        sec = math.floor(t_s)
        return self.new("builtin_interfaces/msg/Time", sec=int(sec), nanosec=int((t_s - sec) * 1e9))

    def header(self, t_s: float, frame_id: str) -> Any:
        return self.new("std_msgs/msg/Header", stamp=self.stamp(t_s), frame_id=frame_id)

    def vector3(self, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
        return self.new("geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))

    def twist(self, v_mps: float, w_rps: float) -> Any:
        return self.new("geometry_msgs/msg/Twist", linear=self.vector3(v_mps), angular=self.vector3(z=w_rps))

    def quaternion_yaw(self, yaw_rad: float) -> Any:
        return self.new(
            "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2)
        )


def yaw_of(q: Any) -> float:
    """Heading (rad) of a quaternion message (``x, y, z, w``)."""
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


_NUMPY = {"bool": "bool", "byte": "uint8", "char": "uint8", **{t: t for t in (
    "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32", "float64")}}


def zero(msgs: Messages, type_name: str, /, **fields: Any) -> Any:
    """A message of type ``type_name`` with every field not given at its zero (empty sequences, empty
    strings, nested messages zeroed): the big messages (a trajectory goal) are then built from the
    few fields that matter."""
    import numpy as np
    from rosbags.typesys.base import Nodetype

    def value(spec: Any) -> Any:
        kind, rest = spec
        if kind == Nodetype.NAME:
            return zero(msgs, rest)
        if kind == Nodetype.BASE:
            typ = rest[0]
            if typ == "string":
                return ""
            return False if typ == "bool" else 0.0 if typ.startswith("float") else 0
        inner, count = rest
        n = count if kind == Nodetype.ARRAY else 0
        if inner[0] == Nodetype.BASE and inner[1][0] in _NUMPY:
            return np.zeros(n, _NUMPY[inner[1][0]])
        return [value(inner) for _ in range(n)]

    name = type_name
    _, defs = msgs.store.fielddefs[name]
    kw = {f: fields[f] if f in fields else value(spec) for f, spec in defs}
    unknown = set(fields) - {f for f, _ in defs}
    if unknown:
        raise TypeError(f"{name} has no field(s) {', '.join(sorted(unknown))}")
    return msgs.new(name, **kw)
