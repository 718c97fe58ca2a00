"""The Macro protocol, the context macros run in, and motion helpers built on primitives.

Macros are platform-agnostic: they call only the primitives of
:class:`anyuser.robot.Robot` through ``ctx.robot``, a recording proxy that logs every
pose and safety event and stops the macro when the job is cancelled. The helpers
here (:func:`follow_segment`, :func:`drive_to`) are public so third-party macros can
use them too.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np

from anyuser.errors import AnyuserError
from anyuser.errors import JobCancelled as JobCancelled  # (re-exported: macros catch it from here)
from anyuser.execution.proxy import RecordingRobot
from anyuser.params import ExecutionParams
from anyuser.policy.base import Decision
from anyuser.polyline import arclength, point_at, project, split_at, wrap_rad
from anyuser.robot import MotionResult, Pose2D
from anyuser.sketch import Segment
from anyuser.specs import ActionSet
from anyuser.tracking import aim, base_path, tool_xy

log = logging.getLogger(__name__)

OutcomeStatus = Literal["completed", "blocked", "refused", "not_traversable", "cancelled",
                        "failed"]

NEAR_M = 0.05  # drive_to: a goal this close on the robot's line is reached along it, never turned to
# …but backwards no further than a base overshoots (nothing senses behind it: farther back, it turns)
BACK_M = 0.02
FACE_TOL_RAD = math.radians(5)  # measure_clearance: a base this near the way's heading faces it already


@dataclass
class MacroOutcome:
    """What a macro reports back.

    Attributes:
        status: ``completed``, ``blocked`` (obstacle), ``refused`` (safety limit),
            ``not_traversable`` (check_under found too little room), ``cancelled``, ``failed``.
        detail: Human-readable detail.
        clearance_m: Clearance measured by check_under.
        traversable: Whether the measured clearance allows driving under.
        covered_fraction: Fraction of the area swept (cover_area).
        blocks_stroke: The base cannot go on along this stroke (an obstacle it cannot pass
            under): the executor skips the stroke's remaining path segments.
        extra: Macro-specific facts (coverage plan size, maneuver reach, ...).

    A measured ``clearance_m`` is remembered by the executor where the robot looked, so
    a later decision near the same obstacle knows it (no prior map).
    """

    status: OutcomeStatus = "completed"
    detail: str = ""
    clearance_m: float | None = None
    traversable: bool | None = None
    covered_fraction: float | None = None
    blocks_stroke: bool = False
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class MacroContext:
    """Everything a macro may use.

    Attributes:
        robot: The robot, through its recording proxy.
        params: Execution parameters in force.
        decision: The policy decision that chose this macro.
        keepouts: Work-plane polygons (shapely) the robot must not clean or enter.
        actions: The job's action resolution: its admissible heading changes
            (:attr:`turns`) and its regressed turn, if any.
    """

    robot: RecordingRobot
    params: ExecutionParams
    decision: Decision
    keepouts: Sequence[Any] = ()
    actions: ActionSet = field(default_factory=lambda: ActionSet("base", ("forward",), {"forward": 0.0}))

    @property
    def turns(self) -> Mapping[str, float]:
        """The admissible discrete heading changes: signed angle (deg) per macro of category
        ``path`` or ``turn`` in the job's action set (``forward``: 0)."""
        return self.actions.turns


class Macro(Protocol):
    """A macro-action: runs one segment against the robot primitives."""

    name: str

    def run(self, ctx: MacroContext, segment: Segment) -> MacroOutcome:
        """Execute ``segment``; return what happened."""
        ...


def nearest_turn(dpsi_deg: float, turns: Mapping[str, float] | ActionSet) -> tuple[str, float]:
    """The admissible heading change nearest to ``dpsi_deg``: (token, angle in degrees).

    A tie goes to the larger angle, so with the paper's 0°/±45°/±90° this is rule R2's
    bands exactly (67.5° is a 90° turn, 22.5° a 45° one). Given an action set with a
    regressed turn, that turn by ``dpsi_deg`` itself (:meth:`ActionSet.nearest`).
    """
    if isinstance(turns, ActionSet):
        return turns.nearest(dpsi_deg)
    return ActionSet("", tuple(turns), turns).nearest(dpsi_deg)


def _motion_failed(r: MotionResult) -> MacroOutcome | None:
    if r.refused:
        return MacroOutcome("refused", r.reason or "command refused by the translator")
    return None


def require_ground(segment: Segment) -> np.ndarray:
    """The segment's work-plane polyline; macros need grounded segments."""
    if segment.ground is None:
        raise AnyuserError("segment is not grounded on the work plane: sketch on the robot's snapshot, "
                           "send the photo's camera model, or give plane_points to execute",
                           code="not_grounded", field="camera")
    return segment.ground


def way_blocked(ctx: MacroContext, rest: np.ndarray, step_m: float) -> bool:
    """Is the way blocked within ``d_safety_m + step_m``? ``rest``: the path still to drive
    (N×2, from the robot). A robot that senses corridors is asked about the corridor the
    footprint sweeps along ``rest``; any other looks along its heading, no further than ``rest``
    goes (so a wall beyond a corner is not in the way of the segment that ends at it).
    A blocked way is recorded as an ``obstacle`` event."""
    robot, p = ctx.robot, ctx.params
    if not p.perception:
        return False
    rest = np.asarray(rest, float)
    look = p.d_safety_m + step_m
    if robot.senses_corridor:
        d = robot.clear_along_m(rest)
        if d is not None and d <= look:
            robot.event("obstacle", within_m=round(float(d), 4), corridor=True)
            return True
        return False
    length = float(arclength(rest)[-1]) if len(rest) > 1 else 0.0
    return robot.obstacle_ahead(min(look, length + 1e-3))


def drive_straight(ctx: MacroContext, d_m: float, *, check_obstacles: bool = False) -> float:
    """Drive ``d_m`` straight as the robot stands (negative: backwards) in steps of
    ``d_step_m``, until done or a step is refused (forwards with ``check_obstacles``: or the way
    ahead is blocked, as a segment's is checked); the metres driven."""
    robot = ctx.robot
    left, driven = float(d_m), 0.0
    while abs(left) > 1e-3:
        step = math.copysign(min(ctx.params.d_step_m, abs(left)), left)
        if check_obstacles and step > 0:
            p = robot.pose()
            ahead = np.array(p.xy) + left * np.array([math.cos(p.yaw_rad), math.sin(p.yaw_rad)])
            if way_blocked(ctx, np.array([p.xy, ahead]), step):
                break
        res = robot.move_step(step)
        left -= res.done
        driven += abs(res.done)
        if res.refused or abs(res.done) < 1e-6:
            log.info("straight drive stopped: %s", res.reason)
            break
    return driven


def measure_clearance(ctx: MacroContext, segment: Segment) -> float | None:
    """The free height under what blocks the rest of ``segment`` (``clearance_under``).

    A robot that senses corridors, in the closed loop, looks along the path: what it met may
    lie round the path's bend while the base (trailing a tool ahead of it through a corner)
    still faces the old way, at a wall. It first turns to the heading its way has where the
    footprint meets the thing, and measures straight ahead; where that turn is refused, it
    measures along the way as it stands (``clearance_under`` of the way as a LineString), and
    straight ahead where nothing it met lies ahead of the way. Any other robot measures
    straight ahead."""
    robot, p = ctx.robot, ctx.params
    if p.mode != "closed_loop" or not p.perception or not robot.senses_corridor or segment.ground is None:
        return robot.clearance_under(None)
    poly = np.asarray(segment.ground, float)
    rest = _rest_of(poly, arclength(poly), robot.tool_pose())
    ahead = robot.ahead_m
    way = base_path(robot.pose().xy, rest, ahead, p.d_step_m) if ahead > 0 else rest
    d = robot.clear_along_m(way) if len(way) >= 2 else None
    if d is None:
        return robot.clearance_under(None)
    wcum = arclength(way)
    at = min(float(wcum[-1]), float(d) + p.d_step_m)
    a, b = point_at(way, max(0.0, at - p.d_step_m), wcum), point_at(way, at, wcum)
    if float(np.hypot(*(b - a))) > 1e-6:
        want = math.atan2(b[1] - a[1], b[0] - a[0])
        if abs(wrap_rad(want - robot.pose().yaw_rad)) > FACE_TOL_RAD and rotate_to(ctx, want) is not None:
            import shapely

            along = robot.clearance_under(shapely.LineString(way))
            if along is not None:  # (None: what it met is not ahead of the way: beside the base)
                return along
    return robot.clearance_under(None)


def _rest_of(poly: np.ndarray, cum: np.ndarray, pose: Pose2D) -> np.ndarray:
    """The path still to drive: from the robot, along the part of ``poly`` past its projection."""
    at = project(poly, np.array(pose.xy), cum)
    return np.vstack([np.array(pose.xy), split_at(poly, at, cum)])


def follow_segment(ctx: MacroContext, segment: Segment, *, check_obstacles: bool = True,
                   ) -> MacroOutcome:
    """Drive along a grounded segment to its end in steps of ``d_step_m``.

    In ``paper`` mode the heading is left as it is (the macro's discrete turn already
    set it) and the robot advances the segment's ground length. In ``closed_loop``
    mode each step first corrects the heading toward a look-ahead point on the
    segment, by at most ``max_heading_residual_deg``, and the robot stops once it has
    reached the segment's end.
    """
    poly = require_ground(segment)
    p = ctx.params
    robot = ctx.robot
    length = float(segment.length_m or 0.0)
    if length <= 1e-9:
        return MacroOutcome()
    closed = p.mode == "closed_loop"
    if closed and robot.ahead_m > 0:
        return track_path(ctx, poly, check_obstacles=check_obstacles)
    cum = arclength(poly)
    travelled = 0.0
    max_steps = int(2 * length / p.d_step_m) + 20
    max_res = math.radians(p.max_heading_residual_deg)
    for _ in range(max_steps):
        pose = robot.pose()
        if closed:
            progress = project(poly, np.array(pose.xy), cum)
            remaining = length - progress
            if remaining <= p.d_step_m / 2:
                break
            target = point_at(poly, min(length, progress + max(2 * p.d_step_m, 0.15)), cum)
            want = math.atan2(target[1] - pose.y_m, target[0] - pose.x_m)
            res = max(-max_res, min(max_res, wrap_rad(want - pose.yaw_rad)))
            if abs(res) > 1e-4:
                if (bad := _motion_failed(robot.rotate(res))) is not None:
                    return bad
            step = min(p.d_step_m, remaining)
        else:
            remaining = length - travelled
            if remaining <= 1e-6:
                break
            step = min(p.d_step_m, remaining)
        # Look one step further than d_safety so the step never ends inside it; only along the
        # way this segment still goes (closed loop: its rest; paper mode: straight on)
        if check_obstacles and p.perception:
            if closed:
                rest = _rest_of(poly, cum, pose)
            else:
                ahead = length - travelled
                rest = np.array([pose.xy, (pose.x_m + ahead * math.cos(pose.yaw_rad),
                                           pose.y_m + ahead * math.sin(pose.yaw_rad))])
            if way_blocked(ctx, rest, step):
                robot.halt()
                return MacroOutcome("blocked", f"obstacle within {p.d_safety_m} m ahead")
        r = robot.move_step(step)
        if (bad := _motion_failed(r)) is not None:
            return bad
        travelled += r.done
        if r.done <= 1e-9:
            return MacroOutcome("refused", r.reason or "robot did not move")
    return MacroOutcome()


def track_path(ctx: MacroContext, poly: np.ndarray, *, check_obstacles: bool = True,
               back_ok: bool = False) -> MacroOutcome:
    """Take a tool that works ahead of the base (:class:`anyuser.robot.HasToolAhead`) along
    ``poly`` to its end in steps of ``d_step_m``: each step the base turns in place to face the
    tool's next point on the path and drives until the tool is on it (:mod:`anyuser.tracking`).

    The way is checked along the path the base will sweep (its footprint behind the tool's).
    Where the path doubles back inside the tool's reach (a hairpin) the base backs up, over where
    it has just been: on a route by at most the tool's distance in all (then it turns to face the
    point instead), as far as it takes with ``back_ok`` (a coverage lane the base has just driven
    beside).
    """
    p, robot = ctx.params, ctx.robot
    poly = np.asarray(poly, float)
    cum = arclength(poly)
    length = float(cum[-1]) if len(cum) else 0.0
    if length <= 1e-9:
        return MacroOutcome()
    backed = 0.0  # on a route: metres the base has backed up (at a hairpin, over where it came from)
    for _ in range(int(3 * length / p.d_step_m) + 20):
        pose = robot.pose()
        ahead = robot.ahead_m
        tool = tool_xy(pose.xy, pose.yaw_rad, ahead)
        progress = project(poly, tool, cum)
        remaining = length - progress
        if remaining <= p.d_step_m / 2:
            break
        target = point_at(poly, progress + min(p.d_step_m, remaining), cum)
        turn, step = aim(pose.xy, pose.yaw_rad, target, ahead)
        if step < -BACK_M and not back_ok:
            yaw = pose.yaw_rad + turn
            back = Pose2D(pose.x_m + step * math.cos(yaw), pose.y_m + step * math.sin(yaw), yaw)
            if backed - step <= ahead and robot.fits_at(back):  # a hairpin: the base backs up the
                backed -= step  # way it came, the tool on the path (at most a tool's distance)
            else:
                step = 0.0  # face it: the tool swings toward it, the next step goes on from there
        if abs(turn) <= 1e-4 and abs(step) <= 1e-6:
            # nothing would move, now or on any later step from this same pose: the point is straight
            # ahead and nearer than the tool (the path runs back under the base), and the base may
            # not back up onto it. Done if the tool is within the band of the path's end already;
            # else the rest of the path is left as it was: failed, not reported done. (Not refused:
            # nothing is in the base's way, there is nothing to detour around; the next segment
            # runs from here, as Algorithm 1 goes on)
            if remaining <= p.adherence_band_m and math.dist(tool, poly[-1]) <= p.adherence_band_m:
                break
            return MacroOutcome("failed", "the path runs back under the base, which cannot back up "
                                "onto it: the tool is past its next point")
        if abs(turn) > 1e-4 and (bad := _motion_failed(robot.rotate(turn))) is not None:
            return bad
        if check_obstacles and p.perception and step > 0:
            here = robot.pose()
            rest = np.vstack([tool_xy(here.xy, here.yaw_rad, ahead), split_at(poly, progress, cum)])
            if way_blocked(ctx, base_path(here.xy, rest, ahead, p.d_step_m), step):
                robot.halt()
                return MacroOutcome("blocked", f"obstacle within {p.d_safety_m} m ahead")
        if abs(step) > 1e-6:
            r = robot.move_step(step)
            if (bad := _motion_failed(r)) is not None:
                return bad
            if abs(r.done) <= 1e-9:
                return MacroOutcome("refused", r.reason or "robot did not move")
    return MacroOutcome()


def turn(ctx: MacroContext, dtheta_rad: float) -> MacroOutcome | None:
    """A macro's discrete turn before it follows its segment; a failure outcome or None.

    In place, as Algorithm 1 turns. A robot whose tool works ahead of its base (the closed loop)
    turns the *tool* along the segment instead (:func:`track_path` swings the base in behind it):
    a turn in place would swing the tool off the drawing by the tool's distance, so nothing
    moves here."""
    if ctx.robot.ahead_m > 0 and ctx.params.mode == "closed_loop":
        return None
    if abs(dtheta_rad) < 1e-9:
        return None
    return _motion_failed(ctx.robot.rotate(dtheta_rad))


def tool_to(ctx: MacroContext, xy: Sequence[float] | np.ndarray, *, heading_rad: float | None = None,
            along: bool = False) -> MacroOutcome:
    """Put the tool on ``xy`` (a coverage waypoint). A robot whose tool is at its pose point
    drives there (:func:`drive_to`, then faces ``heading_rad``). With the tool ahead: ``along``
    takes the tool along the straight line from where it is (:func:`track_path`, backing up
    where the line doubles back); else the base drives to where the tool is on ``xy`` facing
    ``heading_rad`` (the bearing from the tool to ``xy`` when None)."""
    robot = ctx.robot
    ahead = robot.ahead_m
    if ahead <= 0:
        return drive_to(ctx, xy, heading_rad=heading_rad)
    tool = robot.tool_pose()
    if along:
        return track_path(ctx, np.array([tool.xy, xy[:2]], float), back_ok=True)
    if heading_rad is None:
        heading_rad = math.atan2(xy[1] - tool.y_m, xy[0] - tool.x_m)
    base = tool_xy(xy, heading_rad, -ahead)
    return drive_to(ctx, base, heading_rad=heading_rad)


def rotate_to(ctx: MacroContext, heading_rad: float) -> MacroOutcome | None:
    """Rotate in place to an absolute heading; returns a failure outcome or None."""
    d = wrap_rad(heading_rad - ctx.robot.pose().yaw_rad)
    if abs(d) < 1e-6:
        return None
    return _motion_failed(ctx.robot.rotate(d))


def drive_to(ctx: MacroContext, xy: Sequence[float] | np.ndarray, *, heading_rad: float | None = None,
             check_obstacles: bool = True, tol_m: float = 1e-3) -> MacroOutcome:
    """Turn toward a point, drive to it in straight steps, optionally face a heading."""
    robot, p = ctx.robot, ctx.params
    for _ in range(3):  # re-aim once or twice if a clamp left the robot off the line
        pose = robot.pose()
        dx, dy = xy[0] - pose.x_m, xy[1] - pose.y_m
        dist = math.hypot(dx, dy)
        if dist <= tol_m:
            break
        along = dx * math.cos(pose.yaw_rad) + dy * math.sin(pose.yaw_rad)
        side = -dx * math.sin(pose.yaw_rad) + dy * math.cos(pose.yaw_rad)
        if dist <= NEAR_M and abs(side) <= max(2 * tol_m, 0.2 * abs(along)) and along >= -BACK_M:
            # a few millimetres past it on its line (a real base overshoots): a turn to face it
            # could be half a turn; step back or on along the heading (not for a goal beside the
            # robot: the next coverage lane is reached by turning to it)
            if abs(along) > tol_m:
                if check_obstacles and p.perception and along > 0 and \
                        way_blocked(ctx, np.array([pose.xy, xy[:2]], float), along):
                    robot.halt()
                    return MacroOutcome("blocked", "obstacle on the way")
                r = robot.move_step(along)
                if (bad := _motion_failed(r)) is not None:
                    return bad
            break
        if (bad := rotate_to(ctx, math.atan2(dy, dx))) is not None:
            return bad
        travelled = 0.0
        while dist - travelled > tol_m:
            if check_obstacles and p.perception:
                here = robot.pose()
                if way_blocked(ctx, np.array([here.xy, xy[:2]], float), min(p.d_step_m, dist - travelled)):
                    robot.halt()
                    return MacroOutcome("blocked", "obstacle on the way")
            r = robot.move_step(min(p.d_step_m, dist - travelled))
            if (bad := _motion_failed(r)) is not None:
                return bad
            if r.done <= 1e-9:
                return MacroOutcome("refused", r.reason or "robot did not move")
            travelled += r.done
    if heading_rad is not None and (bad := rotate_to(ctx, heading_rad)) is not None:
        return bad
    return MacroOutcome()
