"""``anyuser sim-ros2``: parse, build a :class:`SimRos2Config`, serve, say what it served."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from typing import Any

from anyuser.errors import ValidationError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot", required=True,
        help="registered robot with velocity control (realman_aidal, kinematic: a ROS 2 base) or joint "
             "control (kuka_iiwa: a ROS 2 arm)"
    )
    p.add_argument("--scene", help="household scene category of the robot (its 'category' option)")
    p.add_argument(
        "--option", action="append", default=[], metavar="KEY=VALUE", help="robot option (JSON value)"
    )
    p.add_argument("--domain-id", type=int, default=0)
    p.add_argument("--namespace", default="/")
    p.add_argument("--node-name", default="anyuser_sim")
    p.add_argument("--distro", default="jazzy")
    p.add_argument("--attachment", default="positional", choices=("positional", "labelled"))
    p.add_argument("--wire", default="rmw_zenoh", choices=("rmw_zenoh", "bridge"),
                   help="bridge: zenoh-bridge-ros2dds' keys, as a robot behind a bridge shows them")
    p.add_argument("--rate-hz", type=float, default=50.0, help="control, odometry and tf rate")
    p.add_argument("--scan-hz", type=float, default=10.0)
    p.add_argument("--camera-hz", type=float, default=1.0, help="user camera rate (0: none)")
    p.add_argument("--depth-camera", default="", help="one of the robot's depth cameras to publish (front)")
    p.add_argument("--depth-hz", type=float, default=5.0)
    p.add_argument("--cmd-timeout-s", type=float, default=0.2, help="the base stops when cmd_vel is older")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--duration-s", type=float, default=0.0, help="stop after this long (0: until Ctrl-C)")


def run(args: Any) -> int:
    from anyuser_robot_ros2 import names
    from anyuser_robot_ros2.messages import typestore
    from anyuser_robot_ros2.simserve import SimRos2, SimRos2Config

    options = _options(args.option)
    args.namespace = names.namespace(args.namespace, field="namespace")
    names.node_name(args.node_name, field="node_name")
    if args.distro == "humble":
        raise ValidationError("sim-ros2 speaks rmw_zenoh, whose Humble release writes no type hashes: "
                              "not supported", code="invalid_value", field="distro")
    typestore(args.distro)  # an unknown distribution is named here
    if args.scene:
        options["category"] = args.scene
    for name, lo, hi in (
        ("rate_hz", 5, 500),
        ("scan_hz", 0, 50),
        ("camera_hz", 0, 30), ("depth_hz", 0.1, 30),
        ("cmd_timeout_s", 0.02, 5),
    ):
        if not lo <= getattr(args, name) <= hi:
            raise ValidationError(
                f"--{name.replace('_', '-')} must lie in [{lo}, {hi}]", code="invalid_value", field=name
            )
    cfg = SimRos2Config(
        args.robot,
        options,
        domain_id=args.domain_id,
        namespace=args.namespace,
        node_name=args.node_name,
        distro=args.distro,
        attachment=args.attachment,
        rate_hz=args.rate_hz,
        camera_hz=args.camera_hz,
        depth_camera=args.depth_camera,
        wire=args.wire,
        depth_hz=args.depth_hz,
        scan_hz=args.scan_hz,
        cmd_timeout_s=args.cmd_timeout_s,
        listen=tuple(args.listen),
        connect=tuple(args.connect),
        duration_s=args.duration_s,
    )
    sim = SimRos2(cfg)
    signal.signal(signal.SIGTERM, lambda *_: sim.stop())  # a terminate ends the loop, figures said
    try:
        said: dict[str, Any] = {"serving": args.robot, "node": sim.node.token_key, "zid": sim.node.zid,
                                "topics": sorted(k for k in sim.topics())}
        if sim.arm is not None:  # what ros2_arm needs told: its URDF and where the tool may go
            from anyuser.robot import HasWorkspace
            from anyuser_robot_ros2.armconfig import workspace_rings

            said |= {"action": sim.arm.action, "urdf": sim.robot.urdf_path}
            if isinstance(sim.robot, HasWorkspace):
                said["workspace"] = workspace_rings(sim.robot.workspace())
        print(json.dumps(said), flush=True)
        sim.run()
    except KeyboardInterrupt:
        pass
    finally:
        sim.close()
        lat = sorted(sim.cmd_latency_s())
        figures = {"ticks": sim.ticks, "refused": sim.refusals[-5:], "cmd_vel_received": len(lat)}
        if lat:
            figures |= {"cmd_vel_latency_p50_ms": round(1e3 * lat[len(lat) // 2], 3),
                        "cmd_vel_latency_p99_ms": round(1e3 * lat[int(0.99 * (len(lat) - 1))], 3)}
        print(json.dumps(figures), file=sys.stderr, flush=True)
    return 0


def _options(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` robot options, as ``anyuser serve --option`` reads them (JSON, else text)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValidationError(f"--option takes KEY=VALUE, got {item!r}", code="bad_option",
                                  field="option")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out
