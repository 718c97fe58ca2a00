"""Algorithm 1: the execution loop, the only place that loops over segments.

For each grounded segment: observe (obstacle ahead, known clearance), let the policy
choose one macro, run it against the robot primitives, and record an outcome. The
approach from the robot's pose to the start of each stroke is executed but not scored.

When the base cannot go on along a stroke (an obstacle it cannot pass under, a keep-out on the
way), it takes a detour through free space (:mod:`anyuser.execution.detour`) to the first point of the
stroke beyond it that it can reach, and goes on from there; the detour is its own record. With
``detours`` off (the paper's behaviour) that segment ends and the next one runs.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import shapely

from anyuser.errors import ExecutionError, JobCancelled
from anyuser.execution.detour import Detour, rejoin_candidates
from anyuser.execution.detouring import Detours
from anyuser.execution.observation import ClearanceMemory, WorkedUnder, ahead_of, remainder
from anyuser.execution.outcome import ExecutionResult, SegmentOutcome, score_segment
from anyuser.macro import (
    Macro,
    MacroContext,
    MacroOutcome,
    RecordingRobot,
    require_ground,
)
from anyuser.params import ExecutionParams
from anyuser.plugins import Catalog
from anyuser.policy.base import Decision, DecisionContext, TaskPolicy
from anyuser.robot import Robot
from anyuser.sketch import Segment, Segmentation, wrap_deg
from anyuser.tracking import base_path, set_back

__all__ = ["ClearanceMemory", "ExecutionResult", "Executor", "SegmentOutcome", "remainder"]

log = logging.getLogger(__name__)


class Executor:
    """Runs segmentations on one robot.

    Args:
        robot: The platform robot.
        policy: The policy bound to this job's task (:meth:`anyuser.policy.Policy.begin`): picks one
            macro per segment with what the robot perceives.
        catalog: Where macros come from (registered macro plugins).
        params: Execution parameters.
        keepouts: Work-plane polygons never to be cleaned or entered.
        should_stop: Polled before every motion; True cancels the job.
        on_event: Receives every event (segment started/finished, obstacle, detour, ...).
    """

    def __init__(self, robot: Robot, policy: TaskPolicy, catalog: Catalog,
                 params: ExecutionParams | None = None, *, keepouts: Sequence[Any] = (),
                 should_stop: Callable[[], bool] = lambda: False,
                 on_event: Callable[[dict[str, Any]], None] | None = None):
        self.params = params or ExecutionParams()
        # the closed loop takes a tool that works ahead of the base along the drawing; paper mode
        # moves the base as Algorithm 1 does (turns in place)
        self.robot = RecordingRobot(robot, should_stop, self._emit,
                                    tool_ahead=self.params.mode == "closed_loop")
        self._inner = robot
        self.policy = policy
        self.catalog = catalog
        self.keepouts = self._given_keepouts = tuple(keepouts)
        self._on_event = on_event
        self._macros: dict[str, Macro] = {}
        self.actions = catalog.action_set(self.params.action_set)  # once per job, not per segment
        smallest = self.actions.smallest_turn_deg
        # half the smallest turn (a regressed set has none: half the paper's 45°)
        self._facing_tol_deg = smallest / 2 if smallest else 22.5
        self.memory = ClearanceMemory()
        self._overrides: dict[int, str] = {}
        self.worked_under = WorkedUnder()
        self.ways = Detours(self.robot, robot, self.params, self._ctx, self._emit)
        self.detours = self.ways.records

    def _emit(self, event: dict[str, Any]) -> None:
        if self._on_event is not None:
            self._on_event(event)

    def _macro(self, name: str) -> Macro:
        # Instantiated once per job, not per segment.
        if name not in self._macros:
            self._macros[name] = self.catalog.macro(name).factory()
        return self._macros[name]

    def _ctx(self, decision: Decision) -> MacroContext:
        return MacroContext(self.robot, self.params, decision, self.keepouts, self.actions)

    def observe(self, seg: Segment | None = None, *, blocked: bool = False) -> DecisionContext:
        """The observation P_t: obstacle ahead and any clearance already measured there.

        A robot that senses corridors is asked about the corridor the rest of the segment
        sweeps (footprint + d_safety): a route that turns in front of furniture is clear up to
        its corner. Any other looks along its heading; when it does not face the segment it is
        about to run (the segment turns away by more than half the smallest admissible turn),
        what lies ahead is not on the segment's way, and the way is reported clear (an obstacle
        on it is met by the macro's own motion: ``blocked``, decided again with it in view)."""
        p = self.params
        if not p.perception:
            return DecisionContext(False, False, None, p.h_clearance_m)
        if seg is not None and seg.is_path and seg.ground is not None and self.robot.senses_corridor:
            rest = self._base_way(remainder(seg, self.robot.tool_pose()))
            d = self.robot.clear_along_m(rest)
            obstacle = d is not None and d <= p.look_ahead_m
            if d is not None and obstacle:
                self.robot.event("obstacle", within_m=round(float(d), 4), corridor=True)
        elif seg is not None and not blocked and not self._faces(seg):
            return DecisionContext(True, False, None, p.h_clearance_m)
        else:
            obstacle = self.robot.obstacle_ahead(p.look_ahead_m)
        clearance = self.memory.lookup(ahead_of(self.robot, p.look_ahead_m)) if obstacle else None
        return DecisionContext(True, obstacle, clearance, p.h_clearance_m)

    def _base_way(self, rest: Segment) -> np.ndarray:
        """The way the pose point drives for the tool to go along ``rest`` (from the robot): the
        same, from where it stands, for a tool at the pose point; else the base's path behind a
        tool ahead of it (:func:`anyuser.tracking.base_path`)."""
        pose = self.robot.pose()
        ground = require_ground(rest)
        ahead = self.robot.ahead_m
        if ahead <= 0:
            return np.vstack([np.array(pose.xy), ground])
        tool = np.array(self.robot.tool_pose().xy)
        return base_path(pose.xy, np.vstack([tool, ground]), ahead, self.params.d_step_m)

    def _faces(self, seg: Segment) -> bool:
        if seg.is_area or seg.ground is None or len(seg.ground) < 2:
            return True
        g = np.asarray(seg.ground, float)
        d = g[-1] - g[0]
        if not np.any(d):
            return True
        want = math.atan2(d[1], d[0])
        return abs(wrap_deg(math.degrees(want - self.robot.pose().yaw_rad))) < self._facing_tol_deg

    def run(self, segmentation: Segmentation,
            overrides: Mapping[int, str] | None = None) -> ExecutionResult:
        """Execute every segment in order.

        Args:
            segmentation: A grounded segmentation (made with a camera model).
            overrides: Macro per segment index chosen by the user instead of the policy.

        Raises:
            ExecutionError: The segmentation is not grounded or names an unknown macro.
        """
        overrides = self._overrides = dict(overrides or {})
        self.worked_under = WorkedUnder()
        outcomes: list[SegmentOutcome] = []
        segs = list(segmentation.segments)
        n = len(segs)
        status = "completed"
        # the user's keep-outs join the robot's: coverage never enters them, paths never cross
        drawn = [shapely.Polygon(k.ground).buffer(0) for k in segmentation.keepouts if k.ground is not None]
        self.keepouts = (*self._given_keepouts, *drawn)
        no_go = shapely.union_all(drawn) if drawn else None
        self.ways.begin(segs, self.keepouts)
        detours = self.params.detours
        rejoin: dict[int, Segment] = {}  # a segment to run from where a detour joined it again
        merge: dict[int, SegmentOutcome] = {}  # …continuing the record of the blocked segment
        i = 0
        stopped_at: SegmentOutcome | None = None  # a keep-out ended this stroke (detours off)
        try:
            while i < n:
                # a stop asked between segments ends the job here, whether or not the next one
                # moves (an area with nothing to sweep would otherwise end it "completed")
                self.robot.check_stop()
                seg = segs[i]
                require_ground(seg)
                first = i == 0 or segs[i - 1].stroke != seg.stroke
                rest = rejoin.pop(i, None)
                if first:
                    stopped_at = None
                if stopped_at is not None and seg.is_path:
                    why = f"past the keep-out segment {stopped_at.index} would enter"
                    outcomes.append(self._not_driven(seg, f"after {stopped_at.macro}", "skipped", why))
                    i += 1
                    continue
                if seg.is_path and no_go is not None and \
                        (k := self._crossed(rest or seg, no_go, first and rest is None)) is not None:
                    if detours and len(self.detours) < 3 * n + 10:  # a bound: each detour gets on
                        i = self._around(segs, i, outcomes, k.detail, None, rejoin, merge)
                    else:
                        # refused; the rest of the stroke lies beyond the keep-out, and nothing keeps
                        # a segment driven from here out of it: skipped (an obstacle, which the robot
                        # senses, ends only its segment: the paper's Algorithm 1)
                        outcomes.append(k)
                        stopped_at = k
                        i += 1
                    continue
                if seg.is_path and first and rest is None:
                    # the robot's first motion of a stroke: driving (or turning) to where it starts
                    self._emit({"type": "approach", "index": seg.index})
                    self.ways.approach(seg, _stroke_ground(segs, i))
                rec, blocks = self._run_segment(seg, overrides.get(seg.index), rest=rest,
                                                merge=merge.pop(i, None))
                outcomes.append(rec)
                self._emit({"type": "progress", "percent": round(100.0 * len(outcomes) / n, 1)})
                # (an interaction that ends its stroke, done under the obstacle, needs no way on)
                more = i + 1 < n and segs[i + 1].stroke == seg.stroke
                if detours and seg.is_path and (rec.status in _STOPPED or (blocks and more)) and \
                        len(self.detours) < 3 * n + 10:
                    i = self._around(segs, i, outcomes, f"{rec.status}: {rec.detail}", rec, rejoin, merge)
                    continue
                i += 1  # blocked with detours off: the segment ends, the next one runs (the paper)
        except JobCancelled:
            status = "cancelled"
            self.robot.halt()
        except BaseException:
            # any other failure (a macro's, a plugin's, an event that would not encode) leaves the
            # robot stopped before it propagates
            try:
                self.robot.halt()
            except Exception:
                log.exception("halting after a failed segment failed")
            raise
        if status == "completed" and not all(o.success for o in outcomes):
            status = "partial"
        return ExecutionResult(status, outcomes, np.asarray(self.robot.trajectory, float),
                               self.robot.events, list(self.detours))

    # -- detours --------------------------------------------------------------------
    def _around(self, segs: list[Segment], i: int, outcomes: list[SegmentOutcome], why: str,
                rec: SegmentOutcome | None, rejoin: dict[int, Segment],
                merge: dict[int, SegmentOutcome]) -> int:
        """A detour from where segment ``i`` stopped (``rec``; None: not started, a keep-out on its
        way) to the first reachable point of its stroke beyond; returns the segment to run next."""
        seg = segs[i]
        stroke = [j for j in range(i, len(segs)) if segs[j].stroke == seg.stroke and segs[j].is_path]
        here = remainder(seg, self.robot.tool_pose())
        # where the base stands on each piece (a tool ahead of it: set back, its tool on it; then,
        # where that does not fit, on the stroke itself, its tool further on)
        ahead = self.robot.ahead_m
        pieces = [(i, self._base_way(here))] + \
                 [(j, set_back(require_ground(segs[j]), ahead)) for j in stroke[1:]]
        if ahead > 0:
            pieces += [(j, np.asarray(segs[j].ground, float)) for j in stroke[1:]]
        if rec is not None and rec.status in ("blocked", "not_traversable"):
            self.ways.mark_ahead(pieces[0][1])
        if rec is not None and rec.status == "completed" and \
                not rejoin_candidates(pieces, self.ways.free_space(), beyond_m=0.0):
            # an interaction done under the obstacle, the rest of the stroke where the base cannot
            # be (under it, beyond it against a wall): nothing to detour to
            # Each is still decided, with the obstacle in view (Algorithm 1 decides every segment):
            # an interaction works from here and runs (looked at again, reporting the clearance
            # measured before the tool went under; the tool is not sent under a second time); a
            # motion cannot get there and is not driven
            for j in stroke[1:]:
                override = self._overrides.get(segs[j].index)
                decision = self._decide(segs[j], override)
                if decision.macro == "check_under":
                    outcomes.append(self._run_segment(segs[j], override, decision=decision)[0])
                    continue
                outcomes.append(self._not_driven(
                    segs[j], "detour", "unreachable",
                    f"past where segment {seg.index} worked under the obstacle, where the base cannot be "
                    f"({decision.macro} decided)"))
            return stroke[-1] + 1
        det = Detour(len(self.detours), seg.index, why)
        t0 = len(self.robot.trajectory) - 1
        joined = self.ways.drive(det, pieces)
        det.trajectory_range = (t0, len(self.robot.trajectory))
        self.detours.append(det)
        self._emit({"type": "detour", **det.to_dict()})
        if joined is None:
            # no way around it: this segment ends there and the next one runs from where the robot
            # stands (Algorithm 1 goes on with s_k+1): it may get on by itself; each that cannot
            # gets its own try at a way round, in turn
            if rec is None:  # (not started: a keep-out on its way)
                outcomes.append(self._not_driven(seg, "detour", "no_way",
                                                 f"no way around what stopped segment {seg.index} ({why})"))
            return i + 1
        for j in stroke:
            if j >= joined:
                break
            if j == i and rec is not None:
                continue
            outcomes.append(self._not_driven(segs[j], "detour", "detoured",
                                             f"passed by detour {det.index} ({why})", detour=det.index))
        rejoin[joined] = remainder(segs[joined], self.robot.tool_pose())
        if joined == i and rec is not None:  # the same segment goes on: one record for it
            outcomes.remove(rec)
            merge[i] = rec
        return joined

    def _not_driven(self, seg: Segment, rule: str, status: str, detail: str, *,
                    detour: int | None = None) -> SegmentOutcome:
        """The record of a segment the robot does not drive (macro ``none``, no motion): neither
        a success nor adherent (docs/metrics.md)."""
        pose = self.robot.tool_pose().to_list()
        n = len(self.robot.trajectory)
        rec = SegmentOutcome(
            index=seg.index, macro="none", confidence=1.0, rule=rule, status=status, detail=detail,
            start_pose=pose, end_pose=pose, success=False, adherent=False, trajectory_range=(n, n),
            detour=detour)
        self._emit({"type": "segment_finished", "index": seg.index, "status": rec.status,
                    "success": rec.success, "adherent": rec.adherent})
        return rec

    def _crossed(self, seg: Segment, no_go: Any, first: bool) -> SegmentOutcome | None:
        """A path segment that enters a keep-out the user drew is not driven straight: refused,
        with where it would have entered (for a stroke's first segment, the straight approach
        to its start counts too)."""
        ground = require_ground(seg)
        if first:
            ground = np.vstack([np.array(self.robot.tool_pose().xy), ground])
        line = shapely.LineString(ground)
        if not line.intersects(no_go):
            return None
        inside = line.intersection(no_go)
        at = shapely.get_coordinates(inside)[0].round(3).tolist() if not inside.is_empty else None
        detail = f"the path enters a keep-out the user drew at {at}; not driven"
        return self._not_driven(seg, "keepout", "keepout", detail)

    # -- one segment ----------------------------------------------------------------
    def _decide(self, seg: Segment, override: str | None, *, blocked: bool = False) -> Decision:
        if override is not None:
            return Decision(override, 1.0, "user", "chosen by the user")
        return self.policy.decide(seg, self.observe(seg, blocked=blocked))

    def _run_segment(self, seg: Segment, override: str | None, *, rest: Segment | None = None,
                     merge: SegmentOutcome | None = None,
                     decision: Decision | None = None) -> tuple[SegmentOutcome, bool]:
        """Decide, run and score one segment (``rest``: only its part from a detour's rejoin
        point; ``merge``: the record of its part before the detour, continued); also whether its
        macro blocked the stroke."""
        original = seg
        seg = rest or seg
        start_i = len(self.robot.trajectory) - 1
        ev0 = len(self.robot.events)
        start_pose = self.robot.tool_pose().to_list()
        if merge is not None:
            start_i, start_pose = merge.trajectory_range[0], merge.start_pose
        decision = decision or self._decide(seg, override)
        self._emit({"type": "segment_started", "index": seg.index, **decision.to_dict()})
        outcome = self._run_macro(decision, seg)
        redecided = False
        if outcome.status == "blocked" and override is None and self.params.perception:
            # One re-decision with the obstacle now in view (check_under, or a turn).
            redecided = True
            seg = remainder(seg, self.robot.tool_pose())
            decision = self._decide(seg, None, blocked=True)
            self._emit({"type": "segment_started", "index": seg.index, "redecided": True,
                        **decision.to_dict()})
            outcome = self._run_macro(decision, seg)
        events = self.robot.events[ev0:]
        detail = outcome.detail
        if merge is not None:  # the decision that ran first is the segment's macro
            decision = Decision(merge.macro, merge.confidence, merge.rule)
            detail = f"went on after detour {self.detours[-1].index}" + (f"; {detail}" if detail else "")
        rec = SegmentOutcome(
            index=original.index, macro=decision.macro, confidence=decision.confidence,
            rule=decision.rule, status=outcome.status, detail=detail,
            start_pose=start_pose, end_pose=self.robot.tool_pose().to_list(),
            obstacle_events=[*(merge.obstacle_events if merge else []),
                             *(e for e in events if e["type"] == "obstacle")],
            safety_events=[*(merge.safety_events if merge else []),
                           *(e for e in events if e["type"] == "safety")],
            clearance_m=outcome.clearance_m, traversable=outcome.traversable,
            covered_fraction=outcome.covered_fraction, success=outcome.status == "completed",
            redecided=redecided or merge is not None, trajectory_range=(start_i, len(self.robot.trajectory)),
            detour=self.detours[-1].index if (merge or rest) is not None and self.detours else None)
        score_segment(rec, require_ground(original), original.is_area, self.robot.trajectory,
                      self.params.adherence_band_m)
        self._emit({"type": "segment_finished", "index": seg.index, "status": rec.status,
                    "success": rec.success, "adherent": rec.adherent})
        return rec, outcome.blocks_stroke

    def _run_macro(self, decision: Decision, seg: Segment) -> MacroOutcome:
        try:
            macro = self._macro(decision.macro)
        except Exception as exc:
            raise ExecutionError(f"segment {seg.index}: {exc}", field="macro") from exc
        if decision.macro == "check_under" and \
                (done := self.worked_under.again_here(self.robot, self.params.h_clearance_m)) is not None:
            return done
        outcome = macro.run(self._ctx(decision), seg)
        if outcome.traversable is False and outcome.status == "completed":
            self.worked_under.remember(self.robot.pose(), seg.index, outcome.clearance_m)
        if outcome.clearance_m is not None:
            self.memory.remember(ahead_of(self.robot, self.params.look_ahead_m), outcome.clearance_m)
        return outcome


def _stroke_ground(segs: Sequence[Segment], i: int) -> np.ndarray:
    """The work-plane polyline of the path segments of segment ``i``'s stroke, from it on."""
    parts = [require_ground(s) for s in segs[i:] if s.stroke == segs[i].stroke and s.is_path]
    return np.vstack([parts[0], *(p[1:] for p in parts[1:])])


# a path segment that ended here did not get on along its stroke: a detour may
_STOPPED = ("blocked", "refused", "not_traversable")


