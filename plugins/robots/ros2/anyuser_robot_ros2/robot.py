"""A ROS 2 mobile base driven over Zenoh: ``cmd_vel`` out, odometry and a laser scan in.

The translator (the Robot protocol's primitives) closes the loop on the robot's own odometry:
a step is driven until odometry says it is done, under the velocity and acceleration caps; the
scan is checked every tick and refuses motion into what it sees; odometry or a scan older than
``stale_s`` stops the base with :class:`SensorStale`. Commands go out through
:class:`~anyuser_robot_ros2.base.TwistLine` (watchdog, e-stop latch).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from anyuser.polyline import wrap_rad
from anyuser.robot import ManeuverResult, MotionResult, Pose2D
from anyuser_robot_ros2.base import Latest, TwistLine
from anyuser_robot_ros2.config import Ros2Config
from anyuser_robot_ros2.depth import DepthSource, clearance, lane
from anyuser_robot_ros2.errors import SensorStale, TopicError
from anyuser_robot_ros2.messages import yaw_of
from anyuser_robot_ros2.tf import TfBuffer

log = logging.getLogger(__name__)

# a step ends this close to its goal; the braking curve counts the tick a command is driven for
# before the next odometry shows it, and never crawls slower than the floor speeds
_TOL_M = 0.0015
_TOL_RAD = math.radians(0.15)
_V_MIN_MPS = 0.02
_W_MIN_RPS = 0.05


class Ros2Robot:
    """A ROS 2 base (TurtleBot, a vacuum-robot base, the AIDAL's chassis) as an AnyUser robot.

    Args:
        config: Interfaces and limits (:class:`Ros2Config`, from the ``--option`` values).
    """

    name = "ros2"

    def __init__(self, config: Ros2Config):
        from anyuser_robot_ros2.node import open_node

        self.config = c = config
        self.halt_requested: Callable[[], bool] | None = None
        self.node = open_node(c)
        try:
            self.odom, self.scan = Latest(), Latest()
            self.node.subscribe(c.odom_topic, "nav_msgs/msg/Odometry", self.odom.put)
            if c.scan_topic:
                self.node.subscribe(c.scan_topic, "sensor_msgs/msg/LaserScan", self.scan.put)
            stamped = c.cmd_vel_type.endswith("TwistStamped")
            self._cmd = self.node.publisher(c.cmd_vel_topic, c.cmd_vel_type)
            self._estop_pub = (
                self.node.publisher(c.estop_topic, "std_msgs/msg/Bool") if c.estop_topic else None
            )
            m = self.node.msgs

            def twist(v: float, w: float) -> None:
                t = m.twist(v, w)
                self._cmd.publish(
                    m.new(
                        "geometry_msgs/msg/TwistStamped", header=m.header(time.time(), c.base_frame), twist=t
                    )
                    if stamped
                    else t
                )

            estop = None
            if self._estop_pub is not None:
                pub = self._estop_pub

                def estop(on: bool) -> None:
                    pub.publish(m.new("std_msgs/msg/Bool", data=bool(on)))

            self.line = TwistLine(twist, estop, watchdog_s=c.watchdog_s)
            self._wait_for(self.odom, c.odom_topic, "nav_msgs/msg/Odometry", "options.odom")
            if c.scan_topic:
                self._wait_for(self.scan, c.scan_topic, "sensor_msgs/msg/LaserScan", "options.scan")
            self.tf = TfBuffer()
            if c.depth_image_topic or c.camera_image_topic:  # a camera is placed by tf
                for topic in ("/tf", "/tf_static"):
                    self.node.subscribe(topic, "tf2_msgs/msg/TFMessage", self.tf.on_tf)
            self.depth = DepthSource(self.node, c, self.tf) if c.depth_image_topic else None
            if self.depth is not None:
                d = self.depth
                self._wait_for(d.info, c.depth_info_topic, "sensor_msgs/msg/CameraInfo", "options.depth_info")
                self._wait_for(d.image, c.depth_image_topic, "sensor_msgs/msg/Image", "options.depth_image")
                self._wait_for_tf(c.depth_frame, "options.depth_frame")
        except BaseException:
            self.close()
            raise
        self.max_v_cmd = self.max_w_cmd = 0.0

    # -- start -----------------------------------------------------------------------
    def _wait_for(self, latest: Latest, topic: str, type_name: str, field: str) -> None:
        wait_for(self, latest, topic, type_name, field)

    def _wait_for_tf(self, frame: str, field: str) -> None:
        wait_for_tf(self, frame, field)

    # -- what it measures ----------------------------------------------------------------
    def _fresh(self, latest: Latest, topic: str, limit_s: float | None = None) -> Any:
        msg, age = latest.get()
        limit = self.config.stale_s if limit_s is None else limit_s
        if age > limit:
            self.line.stop()
            raise SensorStale(f"{topic} was last heard {age:.2f} s ago (limit {limit:g} s): the base was "
                              "stopped", field=topic)
        return msg

    def pose(self) -> Pose2D:
        """The base's pose in the odometry frame (the work plane's world), from the last odometry."""
        msg, _ = self.odom.get()
        p = msg.pose.pose
        return Pose2D(float(p.position.x), float(p.position.y), yaw_of(p.orientation))

    def _pose_fresh(self) -> Pose2D:
        self._fresh(self.odom, self.config.odom_topic)
        return self.pose()

    def scan_points(self) -> np.ndarray:
        """The last scan's returns as base-frame points (N×2; the scan's frame at ``scan_x_m``
        ahead of the base)."""
        if not self.config.scan_topic:
            return np.zeros((0, 2))
        s = self._fresh(self.scan, self.config.scan_topic)
        r = np.asarray(s.ranges, float)
        a = s.angle_min + s.angle_increment * np.arange(len(r))
        ok = np.isfinite(r) & (r >= s.range_min) & (r <= s.range_max)
        return np.column_stack([r[ok] * np.cos(a[ok]) + self.config.scan_x_m, r[ok] * np.sin(a[ok])])

    def depth_points(self) -> np.ndarray:
        """The depth camera's last picture as base-frame points (N×3; none without a camera)."""
        if self.depth is None:
            return np.zeros((0, 3))
        p = self.pose()
        T = np.eye(4)
        T[:2, :2] = [[math.cos(p.yaw_rad), -math.sin(p.yaw_rad)], [math.sin(p.yaw_rad), math.cos(p.yaw_rad)]]
        T[:2, 3] = p.xy
        return self.depth.points_base(T, self._fresh)

    def range_ahead(self) -> float | None:
        """From the robot's front to the nearest return in its lane, of the scan's and the depth
        camera's (below the robot's height), None: clear."""
        c = self.config
        pts = self.scan_points()
        near = pts[(np.abs(pts[:, 1]) <= c.half_width_m) & (pts[:, 0] >= c.front_m - 0.02)][:, 0]
        seen = lane(self.depth_points(), c.front_m, c.half_width_m, c.height_m)[:, 0]
        xs = np.concatenate([near, seen])
        return None if len(xs) == 0 else float(xs.min() - c.front_m)

    def range_behind(self) -> float | None:
        """From the robot's back (``rear_m`` behind the base frame) to the nearest return in the
        lane behind it, None: clear (the scan's; a forward depth camera sees nothing there)."""
        c = self.config
        pts = self.scan_points()
        near = pts[(np.abs(pts[:, 1]) <= c.half_width_m) & (pts[:, 0] <= -(c.rear_m - 0.02))][:, 0]
        return None if len(near) == 0 else float(-near.max() - c.rear_m)

    def obstacle_ahead(self, d_m: float) -> bool:
        r = self.range_ahead()
        return r is not None and r <= d_m

    def clearance_under(self, region: Any = None) -> float | None:
        """The free height under what is ahead, from the depth camera (:func:`depth.clearance`);
        unknown (None) without one: a planar scan measures no heights."""
        if self.depth is None:
            return None
        c = self.config
        return clearance(self.depth_points(), c.front_m, c.half_width_m)

    def under_obstacle_maneuver(self) -> ManeuverResult:
        return ManeuverResult(False, 0.0, "a ROS 2 base has no tool to reach under furniture with")

    # -- motion ----------------------------------------------------------------------
    def _tick(self, k: int, t0: float) -> None:
        time.sleep(max(0.0, t0 + k / self.config.rate_hz - time.monotonic()))

    def _halted(self) -> bool:
        if self.line.estopped or (self.halt_requested is not None and self.halt_requested()):
            self.line.stop()
            return True
        return False

    def move_step(self, d_m: float) -> MotionResult:
        """Drive ``d_m`` along the heading at the start (backwards when negative), on odometry,
        braking to stop on it (within 1.5 mm: a step shorter than that is done where the base
        stands). What the sensors see in the lane it drives into shortens the braking curve, and
        the base stops once it could no longer stop ``stop_distance_m`` short of it. Any error
        inside the step stops the base before it goes up."""
        if abs(float(d_m)) <= _TOL_M:
            return MotionResult(float(d_m), float(d_m))
        try:
            return self._move(float(d_m))
        except BaseException:
            self.line.stop()
            raise

    def _room(self, d: float) -> float | None:
        """How far the base may still go in the direction of ``d`` and stop ``stop_distance_m``
        short of what it senses (None: nothing sensed)."""
        r = self.range_ahead() if d > 0 else self.range_behind()
        return None if r is None else r - self.config.stop_distance_m

    def _move(self, d: float) -> MotionResult:
        c = self.config
        p0 = self._pose_fresh()
        ux, uy = math.cos(p0.yaw_rad), math.sin(p0.yaw_rad)
        where = "ahead" if d > 0 else "behind"
        if (room := self._room(d)) is not None and room <= _TOL_M:
            seen = room + c.stop_distance_m
            return MotionResult(0.0, d, refused=True,
                                reason=f"obstacle: the sensors see something {seen:.2f} m {where}")
        v = done = w = 0.0
        dt = 1.0 / c.rate_hz
        t0 = time.monotonic()
        give_up_s = 3.0 + 3.0 * abs(d) / c.v_max_mps
        for k in range(1, 10**9):
            self._tick(k, t0)
            if self._halted():
                return MotionResult(self._along(p0, ux, uy), d, refused=True,
                                    reason="halted: e-stop or cancel")
            p = self._pose_fresh()
            done = (p.x_m - p0.x_m) * ux + (p.y_m - p0.y_m) * uy
            rem = d - done
            if abs(rem) <= _TOL_M or rem * d < 0:
                break
            room = self._room(d)
            # the distance it needs to stop: braking, a tick, and how old the sensing is
            stopping = v * v / (2 * c.a_max_mps2) + abs(v) * (dt + self._sensing_age_s())
            if room is not None and room <= stopping:
                self.line.stop()
                seen = room + c.stop_distance_m
                return MotionResult(done, d, refused=True,
                                    reason=f"obstacle: the sensors see something {seen:.2f} m {where}")
            if time.monotonic() - t0 > give_up_s:
                self.line.stop()
                return MotionResult(done, d, refused=True, reason="the base did not follow cmd_vel (odometry "
                                    f"did not reach {d:.3f} m in {give_up_s:.1f} s)")
            to_go = abs(rem) if room is None else min(abs(rem), room)
            brake = math.sqrt(2 * c.a_max_mps2 * max(0.0, to_go - abs(v) * dt))
            v_goal = math.copysign(max(_V_MIN_MPS, min(c.v_max_mps, brake)), rem)
            v += max(-c.a_max_mps2 * dt, min(c.a_max_mps2 * dt, v_goal - v))
            # hold the heading; the correction too is ramped under the yaw acceleration cap
            w_goal = max(-c.w_max_rps / 2, min(c.w_max_rps / 2, 2.0 * wrap_rad(p0.yaw_rad - p.yaw_rad)))
            w += max(-c.alpha_max_rps2 * dt, min(c.alpha_max_rps2 * dt, w_goal - w))
            self._send(v, w)
        self._settle(t0, k)
        return MotionResult(self._along(p0, ux, uy), d)

    def _sensing_age_s(self) -> float:
        """How old the newest range data is (the scan's; the depth picture's when there is no scan)."""
        ages = []
        if self.config.scan_topic:
            ages.append(self.scan.get()[1])
        if self.depth is not None:
            ages.append(self.depth.image.get()[1])
        return min(ages) if ages else 0.0

    def rotate(self, dtheta_rad: float) -> MotionResult:
        """Turn in place by ``dtheta_rad`` on odometry's heading, braking to stop on it (within
        0.15°: a smaller turn is done as the base stands)."""
        if abs(float(dtheta_rad)) <= _TOL_RAD:
            return MotionResult(float(dtheta_rad), float(dtheta_rad))
        try:
            return self._turn(float(dtheta_rad))
        except BaseException:
            self.line.stop()
            raise

    def _turn(self, d: float) -> MotionResult:
        c = self.config
        yaw_prev = self._pose_fresh().yaw_rad
        turned = w = 0.0
        dt = 1.0 / c.rate_hz
        t0 = time.monotonic()
        give_up_s = 3.0 + 3.0 * abs(d) / c.w_max_rps
        for k in range(1, 10**9):
            self._tick(k, t0)
            if self._halted():
                return MotionResult(turned, d, refused=True, reason="halted: e-stop or cancel")
            yaw = self._pose_fresh().yaw_rad
            turned += wrap_rad(yaw - yaw_prev)
            yaw_prev = yaw
            rem = d - turned
            if abs(rem) <= _TOL_RAD or rem * d < 0:
                break
            if time.monotonic() - t0 > give_up_s:
                self.line.stop()
                return MotionResult(
                    turned,
                    d,
                    refused=True,
                    reason="the base did not follow cmd_vel (odometry did "
                    f"not turn {math.degrees(d):.1f}° in {give_up_s:.1f} s)",
                )
            brake = math.sqrt(2 * c.alpha_max_rps2 * max(0.0, abs(rem) - abs(w) * dt))
            w_goal = math.copysign(max(_W_MIN_RPS, min(c.w_max_rps, brake)), rem)
            w += max(-c.alpha_max_rps2 * dt, min(c.alpha_max_rps2 * dt, w_goal - w))
            self._send(0.0, w)
        self._settle(t0, k)
        turned += wrap_rad(self.pose().yaw_rad - yaw_prev)
        return MotionResult(turned, d)

    def _send(self, v: float, w: float) -> None:
        c = self.config
        v = max(-c.v_max_mps, min(c.v_max_mps, v))  # the caps, whatever the loop computed
        w = max(-c.w_max_rps, min(c.w_max_rps, w))
        self.max_v_cmd, self.max_w_cmd = max(self.max_v_cmd, abs(v)), max(self.max_w_cmd, abs(w))
        self.line.send(v, w)

    def _settle(self, t0: float, k: int) -> None:
        """Zero twist, then a few ticks for odometry to report the stop."""
        self.line.stop()
        for j in range(1, 4):
            self._tick(k + j, t0)

    def _along(self, p0: Pose2D, ux: float, uy: float) -> float:
        p = self.pose()
        return (p.x_m - p0.x_m) * ux + (p.y_m - p0.y_m) * uy

    def halt(self) -> None:
        self.line.stop()

    def estop(self, on: bool) -> None:
        """The worker's e-stop (:class:`anyuser.robot.HasEstopSignal`): zero twist and the e-stop
        topic ``true`` now, latched until released."""
        self.line.estop(on)

    # -- per-job figures (anyuser.robot.HasJobMetrics) ------------------------------------
    def start_metrics(self) -> None:
        self.max_v_cmd = self.max_w_cmd = 0.0
        self._trips0 = self.line.trips

    def job_metrics(self) -> dict[str, float]:
        """The largest commands sent, how often the watchdog zeroed the base, and how old odometry
        was when it arrived (the attachment's source time against this clock: same host only)."""
        lat = [
            s.latency_s
            for s in self.node._parts
            if getattr(s, "topic", "") == self.config.odom_topic and hasattr(s, "latency_s")
        ]
        out = {
            "max_v_cmd_mps": self.max_v_cmd,
            "max_w_cmd_rps": self.max_w_cmd,
            "watchdog_trips": float(self.line.trips - getattr(self, "_trips0", 0)),
        }
        if lat and lat[0]:
            out["odom_age_p50_ms"] = float(np.median(lat[0]) * 1e3)
        return out

    # -- teardown ----------------------------------------------------------------------
    def close(self) -> None:
        """Zero the base, withdraw the node from the graph, close the session."""
        line = getattr(self, "line", None)
        if line is not None:
            line.close()
        self.node.close()


def wait_for(robot: Any, latest: Latest, topic: str, type_name: str, field: str) -> None:
    """The first message of ``topic`` within ``robot``'s start timeout, else a :class:`TopicError`
    that says what the ROS graph has on that topic instead."""
    if latest.wait(robot.config.start_timeout_s):
        return
    graph = [t for t in robot.node.graph()
             if t.kind == "MP" and t.topic == topic and t.zid != robot.node.zid]
    seen = {t.ros_type for t in graph}
    if seen and type_name not in seen:
        raise TopicError(f"{topic} is published as {', '.join(sorted(seen))}, not {type_name}",
                         code="topic_type", field=field)
    ours = robot.node.msgs.type(type_name).hash
    if seen and all(t.type_hash != ours for t in graph if t.ros_type == type_name):
        theirs = sorted({t.type_hash for t in graph if t.ros_type == type_name})
        raise TopicError(f"{topic} is published as {type_name} with type hash {', '.join(theirs)}, not "
                         f"{robot.config.distro}'s {ours}: another ROS 2 distribution? (option distro)",
                         code="topic_type", field=field)
    where = f"domain {robot.config.domain_id}, wire {robot.config.wire}"
    if robot.config.wire == "bridge":
        said = "the bridge wire shows no ROS graph to say more"
    elif seen:
        said = f"a publisher of {type_name} is on the graph but sent nothing"
    else:
        said = "no node publishes it"
    raise TopicError(f"no {type_name} on {topic} within {robot.config.start_timeout_s:g} s ({where}): "
                     f"{said}; is the robot's driver running, on this domain, reachable at "
                     f"{', '.join(robot.config.connect) or 'the configured endpoints'}?", field=field)


def wait_for_tf(robot: Any, frame: str, field: str) -> None:
    """The tf chain from the odometry frame to ``frame`` within the start timeout, else a
    :class:`TopicError` (``tf_missing``) naming both frames."""
    deadline = time.monotonic() + robot.config.start_timeout_s
    while robot.tf.lookup(robot.config.odom_frame, frame) is None:
        if time.monotonic() > deadline:
            raise TopicError(f"tf has no chain {robot.config.odom_frame} -> {frame} within "
                             f"{robot.config.start_timeout_s:g} s (on /tf or /tf_static)",
                             code="tf_missing", field=field)
        time.sleep(0.02)
