"""Driving detours: the free space a job knows, what blocked it on the way, the way planned and
driven with the tool stowed, and the approach to a stroke's start around what is in its way.
The executor (:mod:`anyuser.execution.executor`) decides when; this drives.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import shapely

from anyuser.execution.detour import Detour, FreeSpace, rejoin_candidates, way_length
from anyuser.macro import (
    MacroContext,
    MacroOutcome,
    RecordingRobot,
    drive_straight,
    drive_to,
    require_ground,
    rotate_to,
    wrap_rad,
)
from anyuser.params import ExecutionParams
from anyuser.policy.base import Decision
from anyuser.polyline import arclength, point_at
from anyuser.robot import HasFreeSpace, HasToolAhead, HasToolStow, Pose2D, Robot
from anyuser.sketch import Segment

log = logging.getLogger(__name__)

MAX_TRIES = 8  # rejoin candidates planned to before the way counts as none
REPLANS = 6  # a way blocked on the drive is marked and planned again, this many times in all
BACK_OUT_M = 2.0  # how far a robot that stopped where it cannot travel stowed backs out the way it came
CONTACT_BACK_M = 0.15  # a robot stopped by touching something backs off at least this far first
BACK_STRAIGHT_RAD = math.radians(12)  # a step back this near the heading is backed without a turn
STARTS = 6  # places along a stroke's start a base with its tool ahead tries (approach)
BACK_IN_TURN_RAD = math.radians(20)  # arriving this far off the stroke's heading needs a turn there
BACK_IN_STEP_M = 0.1  # places ahead of a start where a robot may turn to back onto it, this far apart
BACK_IN_STEPS = 20  # ... up to 2 m ahead
BACK_IN_TOL_M = 0.03  # backed onto the start this near it: the approach is done


class Detours:
    """The detours of one job on one robot.

    Args:
        robot: The recording proxy the executor drives through.
        inner: The platform robot (its optional abilities: free space, a stowable tool).
        params: Execution parameters.
        ctx: Makes the macro context of a decision (the job's keep-outs and action set).
        emit: Receives every detour record as an event.
    """

    def __init__(self, robot: RecordingRobot, inner: Robot, params: ExecutionParams,
                 ctx: Callable[[Decision], MacroContext], emit: Callable[[dict[str, Any]], None]):
        self.robot, self.inner, self.params = robot, inner, params
        self._ctx, self._emit = ctx, emit
        self.records: list[Detour] = []
        self._free: FreeSpace | None = None
        self._extent: Any = None
        self._keepouts: Sequence[Any] = ()

    def begin(self, segs: Sequence[Segment], keepouts: Sequence[Any]) -> None:
        """A new job: where it may plan, its keep-outs; nothing known yet of what it meets."""
        self._extent = _extent(segs, self.robot.pose())
        self._keepouts = keepouts
        self._free = None

    def free_space(self) -> FreeSpace:
        """What this job knows is free for the base (made once per job, grown by what blocks it)."""
        if self._free is None:
            inner = self.inner
            known = inner.free_space() if isinstance(inner, HasFreeSpace) else None
            radius = inner.body_radius_m if isinstance(inner, HasFreeSpace) else self.params.tool_width_m / 2
            self._free = FreeSpace(known, self._keepouts, body_radius_m=radius, extent=self._extent)
        return self._free

    def mark_ahead(self, path: np.ndarray | None) -> None:
        """What stopped the robot goes into the free space: where the corridor along ``path``
        met it, or one look-ahead along the heading. Its size is unknown: a disc one and a half
        footprints across beyond that point (a detour blocked again marks more)."""
        free = self.free_space()
        pose = self.robot.pose()
        r = 1.5 * free.body_radius_m
        if path is not None and self.robot.senses_corridor and len(path) > 1:
            d = self.robot.clear_along_m(path)
            if d is not None:
                a = point_at(path, d)
                b = point_at(path, d + 0.01)
                t = (b - a) / max(1e-9, float(np.hypot(*(b - a))))
                free.add_obstacle(a + r * t, r)
                return
        h = np.array([math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)])
        free.add_obstacle(np.array(pose.xy) + (self.params.d_safety_m + r) * h, r)

    def drive(self, det: Detour, pieces: list[tuple[int, np.ndarray]]) -> int | None:
        """Plan and drive; a way blocked on the drive is marked and planned again (five times
        at most). Returns the segment it joined, or None."""
        free = self.free_space()
        r = free.body_radius_m
        touched = "contact with" in det.why
        if touched:  # what it touched goes into the free space, as what stopped it short would
            self.mark_ahead(None)
        if touched or not free.contains(np.array([self.robot.pose().xy]))[0]:
            # where it stopped, the robot as it travels (stowed) does not fit, or it touched
            # something its map does not show there (a turn there would rub on it): back out the
            # way it came until it fits (and, touched, at least CONTACT_BACK_M), plan from there
            det.driven_m = round(det.driven_m + self.back_out(
                free, at_least_m=CONTACT_BACK_M if touched else 0.0), 4)
        for _attempt in range(REPLANS):
            pose = self.robot.pose()
            cands = rejoin_candidates(pieces, free, beyond_m=self.params.look_ahead_m + 2 * r)
            found = None
            for j, xy, head in cands[:MAX_TRIES]:
                way = free.way(pose.xy, xy)
                if way is not None:
                    found = (j, way, head)
                    break
            if found is None:
                det.status = "no_way" if det.driven_m == 0 else "stopped"
                return None
            j, way, head = found
            det.waypoints = np.round(way, 4).tolist()
            det.length_m = round(det.driven_m + way_length(way), 4)
            out, driven, leg_end = self.drive_way(way, head)
            det.driven_m = round(det.driven_m + driven, 4)
            if out.status == "completed":
                det.status, det.rejoin_segment = "driven", j
                det.rejoin_xy = np.round(way[-1], 4).tolist()
                return j
            # blocked on the way: that goes into the free space too
            self.mark_ahead(np.array([self.robot.pose().xy, leg_end]))
        det.status = "stopped"
        return None

    def back_out(self, free: FreeSpace, max_m: float = BACK_OUT_M, *, at_least_m: float = 0.0) -> float:
        """Reverse the base along the way it came, as it stands (each step the reverse of one it
        drove: where it just was, so its footprint fitted), until it stands inside ``free``
        having backed ``at_least_m``, or has backed ``max_m``, or a step is refused. Returns the
        metres backed."""
        ahead = self.robot.ahead_m
        came = [np.asarray(p[:2], float) - ahead * np.array([math.cos(p[2]), math.sin(p[2])])
                for p in self.robot.trajectory[::-1]]
        # only as far as the nearest free point of the way it came: none within reach, no backing
        within = np.cumsum([0.0, *np.hypot(*np.diff(np.array(came), axis=0).T)]) <= max_m \
            if len(came) > 1 else np.array([True])
        if not free.contains(np.array(came)[within]).any() and at_least_m <= 0:
            return 0.0
        ctx = self._ctx(Decision("detour", 1.0, "back out"))
        backed = 0.0
        for b in came[1:]:
            here = np.array(self.robot.pose().xy)
            v = b - here
            d = float(np.hypot(*v))
            if d < 0.01:
                continue
            if backed + d > max_m or (backed >= at_least_m and free.contains(np.array([here]))[0]):
                break
            # face away from where it was (its heading when it drove here: a step of a path it
            # tracked is nearly along it, and is backed straight), then back up to it
            away = math.atan2(-v[1], -v[0])
            off = wrap_rad(away - self.robot.pose().yaw_rad)
            if abs(off) > BACK_STRAIGHT_RAD:
                if rotate_to(ctx, away) is not None:
                    break
                off = 0.0
            res = self.robot.move_step(-d * math.cos(off))
            log.debug("back out step %.3f: done %.3f refused %s %s", d, res.done, res.refused, res.reason)
            backed += abs(res.done)
            if res.refused:
                break
        if backed > 0:
            log.info("backed out %.2f m to plan a detour", backed)
        return backed

    def drive_way(self, way: np.ndarray, heading_rad: float, *, lower: bool = True
                  ) -> tuple[MacroOutcome, float, np.ndarray]:
        """Drive a planned way leg by leg with the tool stowed, then face the stroke (and, with
        ``lower``, lower the tool); (outcome, metres driven, the end of the leg it stopped on)."""
        ctx = self._ctx(Decision("detour", 1.0, "detour"))
        driven = 0.0
        self.stow(True)  # a robot that can travel with its tool stowed does
        try:
            for wp in way[1:]:
                before = np.array(self.robot.pose().xy)
                out = drive_to(ctx, wp)
                driven += float(np.hypot(*(np.array(self.robot.pose().xy) - before)))
                if out.status != "completed":
                    return out, driven, np.asarray(wp, float)
            bad = rotate_to(ctx, heading_rad)
            return (bad or MacroOutcome()), driven, np.asarray(way[-1], float)
        finally:
            if lower:
                self.stow(False)

    def stow(self, stowed: bool) -> None:
        if isinstance(self.inner, HasToolStow):
            self.robot.check_stop()  # a cancel stops it before the arms move
            if (why := self.inner.stow_tool(stowed)) is not None:
                self.robot.event("stow", stowed=stowed, refused=True, reason=why)
                log.info("tool %s refused: %s", "stow" if stowed else "lowering", why)

    def approach(self, seg: Segment, stroke: np.ndarray | None = None) -> None:
        """To the stroke's start (driven, not scored); around what is in the way, with the tool
        stowed, when the straight way is blocked and detours are on. ``stroke``: the polyline of
        the stroke from ``seg`` on (where a tool ahead of the base may start further on)."""
        ground = require_ground(seg)
        heading = math.radians(seg.heading_in_deg)
        starts = self._starts(ground if stroke is None else stroke, heading)
        # straight there as it stands (a robot that started stowed stays so on the way); stowed
        # only around what blocks that
        try:
            ctx = self._ctx(Decision("approach", 1.0))
            for start, head in starts:
                if self.params.detours and self._cannot_turn_at(start, head):
                    # it would arrive facing the wrong way where it cannot turn (a stroke that
                    # leaves a wall): turned further on, it backs onto the start instead
                    if self._back_in(seg, start, head):
                        return
                out = self._back_onto(start, head) or self._at(ctx, start, head) or \
                    drive_to(ctx, start, heading_rad=head)
                if out.status != "refused":  # refused (its turn there sweeps a wall): the next
                    break
            if out.status != "completed":
                log.info("approach to segment %d: %s %s", seg.index, out.status, out.detail)
                if self.params.detours:
                    self._around_to(seg, start, head, out)
        finally:
            self.stow(False)  # (a robot that started stowed lowers it here too)

    def _starts(self, ground: np.ndarray, heading: float) -> list[tuple[np.ndarray, float]]:
        """Where the base may stand to start a stroke (pose point, heading). A tool at the pose
        point: the stroke's start. A tool ahead of the base: behind the start by the tool's
        distance, then, where that does not fit (a stroke that leaves a wall: the base would be in
        it), with the tool further on along the stroke, up to 1.5 tool distances (the piece before
        it is not mopped: the base's body cannot be nearer the wall): those where the robot says it
        fits (:meth:`anyuser.robot.HasToolAhead.fits_at`), in order."""
        ahead = self.robot.ahead_m
        if ahead <= 0:
            return [(np.asarray(ground[0], float), heading)]
        cum = arclength(ground)
        u = np.array([math.cos(heading), math.sin(heading)])
        out = []
        for k in range(STARTS + 1):
            at = min(float(cum[-1]), 1.5 * ahead * k / STARTS)
            tool = point_at(ground, at, cum)
            # the base a tool's distance back along the stroke (behind its start: on its line)
            base = point_at(ground, at - ahead, cum) if at >= ahead else ground[0] - (ahead - at) * u
            d = tool - base
            out.append((base, math.atan2(d[1], d[0]) if np.any(d) else heading))
            if at >= float(cum[-1]):
                break
        # where the robot says it fits, tool down (none: the start, met as it comes)
        inner = self.inner
        if not isinstance(inner, HasToolAhead):  # (a tool ahead of the pose point says it is one)
            return out[:1]
        fits = [(b, h) for b, h in out if inner.fits_at(Pose2D(float(b[0]), float(b[1]), h))]
        return fits or out[:1]

    def _back_onto(self, start: np.ndarray, heading: float) -> MacroOutcome | None:
        """A start straight behind the robot on its own line, the robot facing the stroke's
        heading (a robot put down at a stroke's start whose tool, ahead of it, fits only further
        on): backed onto straight, as a person would, not reached by a half turn (which the
        space that made it start there rarely has room for). None: not such a start."""
        pose = self.robot.pose()
        h = np.array([math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)])
        v = np.asarray(start, float) - np.array(pose.xy)
        along, side = float(v @ h), float(v[0] * -h[1] + v[1] * h[0])
        if along >= -BACK_IN_TOL_M or along < -BACK_IN_STEP_M * BACK_IN_STEPS \
                or abs(side) > BACK_IN_TOL_M or abs(wrap_rad(heading - pose.yaw_rad)) > BACK_STRAIGHT_RAD:
            return None
        self._straight(along)
        if math.dist(self.robot.pose().xy, start) > BACK_IN_TOL_M:
            return MacroOutcome("refused", "backing onto the start was refused")
        return rotate_to(self._ctx(Decision("approach", 1.0)), heading) or MacroOutcome()

    def _at(self, ctx: MacroContext, start: np.ndarray, heading: float) -> MacroOutcome | None:
        """A robot within the approach's tolerance of a start is at it: turned to the heading
        there, not to face a point a centimetre beside its base (no direction: a quarter turn,
        refused where the stroke leaves a wall). None: not that near."""
        if math.dist(self.robot.pose().xy, start) > BACK_IN_TOL_M:
            return None
        return rotate_to(ctx, heading) or MacroOutcome()

    def _cannot_turn_at(self, start: np.ndarray, heading: float) -> bool:
        """Driven straight to ``start`` the robot would arrive more than a small turn off
        ``heading`` where its stowed footprint does not fit (so it could not turn there)."""
        free = self.free_space()
        if free.contains(np.array([start]))[0]:
            return False
        pose = self.robot.pose()
        v = np.asarray(start, float) - np.array(pose.xy)
        # (within the approach's tolerance it is there already, as it stands: :meth:`_at`)
        arrive = math.atan2(v[1], v[0]) if float(np.hypot(*v)) > BACK_IN_TOL_M else pose.yaw_rad
        return abs(wrap_rad(heading - arrive)) > BACK_IN_TURN_RAD

    def _back_in(self, seg: Segment, start: np.ndarray, heading: float) -> bool:
        """Onto a start where the robot cannot turn: to the nearest place ahead of it on the
        stroke's heading where it can (stowed), turned there to the heading, the tool lowered,
        then backed onto the start with the tool down (the footprint it mops with fits where the
        stowed one, its arms over the base, may not). False where there is no such place (nothing
        driven); else the approach is done (its detour record says how it went)."""
        inner = self.inner
        if not isinstance(inner, HasToolAhead):
            return False
        free = self.free_space()
        u = np.array([math.cos(heading), math.sin(heading)])
        start = np.asarray(start, float)
        line = [start + BACK_IN_STEP_M * k * u for k in range(1, BACK_IN_STEPS + 1)]
        turnable = free.contains(np.array(line))
        pose = self.robot.pose()
        if not free.contains(np.array([pose.xy]))[0]:
            # where it stands it cannot turn either: straight on or back first, as it stands
            for d in self._line_into(free):
                if self._straight(d) > 0:  # (refused before it moved: the other way)
                    break
            pose = self.robot.pose()
        for k, (q, ok) in enumerate(zip(line, turnable, strict=True)):
            # the tool-down footprint along the way back, every step of it
            if not inner.fits_at(Pose2D(float(q[0]), float(q[1]), heading)):
                return False  # further on the way back only gets longer
            if not ok:
                continue
            way = free.way(pose.xy, q)
            if way is None:
                continue
            det = Detour(len(self.records), seg.index - 1, "approach: no turn at the start, backed in",
                         "stopped", rejoin_segment=seg.index)
            t0 = len(self.robot.trajectory) - 1
            det.waypoints = np.round(np.vstack([way, start[None]]), 4).tolist()
            det.length_m = round(way_length(way) + BACK_IN_STEP_M * (k + 1), 4)
            res, driven, _ = self.drive_way(way, heading, lower=True)
            det.driven_m = round(det.driven_m + driven, 4)
            if res.status == "completed":
                # back along the heading it now faces, onto the start
                p = self.robot.pose()
                along = float((start - np.array(p.xy)) @ np.array([math.cos(p.yaw_rad), math.sin(p.yaw_rad)]))
                det.driven_m = round(det.driven_m + self._straight(min(0.0, along)), 4)
                if math.dist(self.robot.pose().xy, start) <= BACK_IN_TOL_M:
                    det.status = "approach"
            det.trajectory_range = (t0, len(self.robot.trajectory))
            self.records.append(det)
            self._emit({"type": "detour", **det.to_dict()})
            log.info("approach to segment %d backed in: %s", seg.index, det.status)
            return True
        return False

    def _line_into(self, free: FreeSpace) -> list[float]:
        """How far to drive straight as the robot stands (negative: backwards) to the nearest
        point of its own line where it can turn, each way that has one within 2 m, nearest first
        (whether its footprint fits on the way is the robot's to say when it drives)."""
        pose = self.robot.pose()
        h = np.array([math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)])
        out = []
        for sign in (-1.0, 1.0):
            d = sign * BACK_IN_STEP_M * np.arange(1, BACK_IN_STEPS + 1)
            ok = free.contains(np.array(pose.xy) + np.outer(d, h))
            if ok.any():
                out.append(float(d[int(np.argmax(ok))]))
        return sorted(out, key=abs)

    def _straight(self, d_m: float) -> float:
        """Drive ``d_m`` (negative: backwards) straight as the robot stands (:func:`drive_straight`)."""
        return drive_straight(self._ctx(Decision("detour", 1.0, "straight")), d_m)

    def _around_to(self, seg: Segment, start: np.ndarray, heading: float, out: MacroOutcome) -> None:
        """The way to a stroke's start around what blocked the straight one: planned to the
        nearest point on the stroke's line behind its start where the robot can turn (the start
        itself, or up to 0.8 m back), then straight on along the stroke's heading to it."""
        if out.status == "blocked":
            self.mark_ahead(None)
        det = Detour(len(self.records), seg.index - 1, f"approach {out.status}: {out.detail}", "no_way",
                     rejoin_segment=seg.index)
        t0 = len(self.robot.trajectory) - 1
        free = self.free_space()
        back = -np.array([math.cos(heading), math.sin(heading)])
        behind = [start + 0.1 * k * back for k in range(9)]
        goal = next((p for p, ok in zip(behind, free.contains(np.array(behind)), strict=True) if ok), None)
        way = free.way(self.robot.pose().xy, goal) if goal is not None else None
        if way is None and self._back_in(seg, start, heading):  # no way in from behind: from ahead
            return
        if way is not None:
            det.waypoints, det.length_m = np.round(way, 4).tolist(), round(way_length(way), 4)
            res, det.driven_m, _ = self.drive_way(way, heading, lower=False)
            if res.status == "completed" and math.dist(self.robot.pose().xy, start) > 1e-3:
                before = np.array(self.robot.pose().xy)
                res = drive_to(self._ctx(Decision("approach", 1.0)), tuple(start), heading_rad=heading)
                last = float(np.hypot(*(np.array(self.robot.pose().xy) - before)))
                det.driven_m = round(det.driven_m + last, 4)
            det.status = "approach" if res.status == "completed" else "stopped"
        det.trajectory_range = (t0, len(self.robot.trajectory))
        self.records.append(det)
        self._emit({"type": "detour", **det.to_dict()})


def _extent(segs: Sequence[Segment], pose: Pose2D) -> Any:
    """Where to plan when the robot knows no free space of its own: around the drawing."""
    pts = [np.asarray(s.ground, float) for s in segs if s.ground is not None]
    pts.append(np.array([pose.xy]))
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0) - 3.0, allp.max(axis=0) + 3.0
    return shapely.box(lo[0], lo[1], hi[0], hi[1])
