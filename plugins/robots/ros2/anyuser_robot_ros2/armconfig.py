"""The ``ros2_arm`` robot's options: the controller, the arm's URDF, the table it works on."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from anyuser.errors import ValidationError
from anyuser_robot_ros2 import names
from anyuser_robot_ros2.config import OPTIONS as BASE_OPTIONS
from anyuser_robot_ros2.config import Link, _number, connection

_SHARED = ("connect", "mode", "wire", "attachment", "distro", "domain_id", "namespace", "node_name", "estop",
           "camera_image", "camera_info", "camera_frame", "start_timeout_s", "time_scale")
OPTIONS: dict[str, str] = {k: BASE_OPTIONS[k] for k in _SHARED} | {
    "action": "the arm controller's control_msgs/action/FollowJointTrajectory action "
              "(default /joint_trajectory_controller/follow_joint_trajectory)",
    "joint_states": "sensor_msgs/msg/JointState topic (default /joint_states)",
    "urdf": "path of the arm's URDF (its kinematics: placo solves the tool's joint targets)",
    "tool_frame": "the URDF frame of the tool's contact point (default tool_tip)",
    "world_frame": "the frame the table, the workspace and the camera are in; tf places the URDF's "
                   "root in it (default world)",
    "workspace": "where the tool may go on the table, in world_frame (m): a polygon [[x, y], ...], or "
                 "[outline, hole, ...] of them (keep-outs around what stands on the table)",
    "table_z_m": "the table top's height in world_frame (default: the tool's height at start)",
    "press_m": "how far below the table top the tool is commanded (contact; default 0.002 m)",
    "tool_speed_mps": "the tool's speed cap on the table (default 0.08)",
    "joint_speed_scale": "the fraction of each joint's URDF velocity limit a trajectory may use "
                         "(default 0.5)",
    "waypoint_m": "spacing of a step's trajectory points along the tool's path (default 0.005 m)",
    "ik_tol_m": "a point farther than this from where IK puts the tool is out of reach (default 0.002 m)",
    "stale_s": "joint states older than this stop the arm (sensor_stale)",
}


@dataclass(frozen=True)
class ArmConfig(Link):
    """Resolved ``ros2_arm`` options (topics fully qualified)."""

    action: str = "/joint_trajectory_controller/follow_joint_trajectory"
    joint_states_topic: str = "/joint_states"
    estop_topic: str = ""
    camera_image_topic: str = ""
    camera_info_topic: str = ""
    camera_frame: str = "camera_optical"
    urdf: str = ""
    tool_frame: str = "tool_tip"
    world_frame: str = "world"
    workspace: tuple[tuple[tuple[float, float], ...], ...] = ()  # the outline, then any holes
    table_z_m: float | None = None
    press_m: float = 0.002
    tool_speed_mps: float = 0.08
    joint_speed_scale: float = 0.5
    waypoint_m: float = 0.005
    ik_tol_m: float = 0.002
    stale_s: float = 0.5
    start_timeout_s: float = 5.0

    @property
    def odom_frame(self) -> str:  # what the camera's pose is looked up from (the base robot's name)
        return self.world_frame

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> ArmConfig:
        """The config from ``--option`` values, checked.

        Raises:
            ValidationError: ``invalid_option`` naming the option.
        """
        o = dict(options)
        base = cls()
        unknown = sorted(set(o) - set(OPTIONS))
        if unknown:
            raise ValidationError(f"ros2_arm has no option {unknown[0]!r}; known: {', '.join(OPTIONS)}",
                                  code="invalid_option", field=f"options.{unknown[0]}")
        kw = connection(o, base)
        ns = kw["namespace"]
        for opt, fld, default in (
            ("action", "action", base.action),
            ("joint_states", "joint_states_topic", base.joint_states_topic),
            ("estop", "estop_topic", ""), ("camera_image", "camera_image_topic", ""),
            ("camera_info", "camera_info_topic", ""),
        ):
            value = str(o.get(opt, default))
            kw[fld] = names.resolve(value, ns, f"options.{opt}") if value else ""
        if not kw["action"] or not kw["joint_states_topic"]:
            raise ValidationError("options action and joint_states may not be empty", code="invalid_option",
                                  field="options.action" if not kw["action"] else "options.joint_states")
        if bool(kw["camera_image_topic"]) != bool(kw["camera_info_topic"]):
            raise ValidationError("camera_image and camera_info go together (the photo is grounded by its "
                                  "camera info)", code="invalid_option", field="options.camera_info")
        urdf = str(o.get("urdf", ""))
        if not urdf or not Path(urdf).is_file():
            raise ValidationError(f"option urdf must name the arm's URDF file ({urdf!r} is none)",
                                  code="invalid_option", field="options.urdf")
        kw["urdf"] = urdf
        for opt in ("tool_frame", "world_frame", "camera_frame"):
            value = str(o.get(opt, getattr(base, opt)))
            if not value or value.startswith("/") or " " in value:
                raise ValidationError(f"{opt} {value!r} is not a frame id", code="invalid_option",
                                      field=f"options.{opt}")
            kw[opt] = value
        kw["workspace"] = _polygon(o.get("workspace"))
        if o.get("table_z_m") is not None:
            kw["table_z_m"] = _number(o, "table_z_m", 0.0, -5.0, 5.0)
        for opt, lo, hi in (
            ("press_m", 0.0, 0.02), ("tool_speed_mps", 0.005, 0.5), ("joint_speed_scale", 0.05, 1.0),
            ("waypoint_m", 0.001, 0.05), ("ik_tol_m", 0.0002, 0.02), ("stale_s", 0.05, 10.0),
            ("start_timeout_s", 0.1, 120.0),
        ):
            kw[opt] = _number(o, opt, getattr(base, opt), lo, hi)
        return dataclasses.replace(base, **kw)


def _polygon(raw: Any) -> tuple[tuple[tuple[float, float], ...], ...]:
    import shapely

    try:
        rings = json.loads(raw) if isinstance(raw, str) else raw
        if rings and not isinstance(rings[0][0], (list, tuple)):
            rings = [rings]  # one ring: the outline alone
        out = tuple(tuple((float(x), float(y)) for x, y in ring) for ring in rings)
        poly = shapely.Polygon(out[0], out[1:])
        ok = all(len(r) >= 3 for r in out) and poly.is_valid and poly.area > 0
    except (TypeError, ValueError, IndexError):
        ok = False
    if not ok:
        raise ValidationError("option workspace must be a polygon [[x, y], ...] of three or more points in "
                              "world_frame (m), or [outline, hole, ...]: where the tool may go on the table",
                              code="invalid_option", field="options.workspace")
    return out


def workspace_rings(region: Any, simplify_m: float = 0.005) -> list[list[list[float]]]:
    """A region (a shapely polygon or multipolygon) as the ``workspace`` option writes it: the
    largest part's outline, then its holes (what ``anyuser sim-ros2`` prints for an arm)."""
    part = max(getattr(region, "geoms", [region]), key=lambda g: g.area).simplify(simplify_m)
    rings = [part.exterior, *part.interiors]
    return [[[round(x, 4), round(y, 4)] for x, y in list(r.coords)[:-1]] for r in rings]
