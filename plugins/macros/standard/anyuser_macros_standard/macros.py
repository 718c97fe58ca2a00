"""The macros. Each uses only ``ctx.robot`` primitives and the core's helpers."""

from __future__ import annotations

import math

import numpy as np
import shapely

from anyuser.macro import (
    MacroContext,
    MacroOutcome,
    drive_straight,
    follow_segment,
    measure_clearance,
    require_ground,
    tool_to,
    turn,
)
from anyuser.sketch import Segment
from anyuser_macros_standard.coverage import OUTLINE_INSET, covered_fraction, plan_coverage


class Forward:
    """Follow the segment without turning first."""

    name = "forward"

    def run(self, ctx: MacroContext, segment: Segment) -> MacroOutcome:
        return follow_segment(ctx, segment)


class Turn:
    """Rotate by a discrete angle, then follow the segment to its end."""

    def __init__(self, name: str, angle_deg: float):
        self.name = name
        self.angle_deg = angle_deg

    def run(self, ctx: MacroContext, segment: Segment) -> MacroOutcome:
        if (bad := turn(ctx, math.radians(self.angle_deg))) is not None:
            return bad
        return follow_segment(ctx, segment)


class RegressedTurn:
    """Rotate by the policy's regressed heading change (``Decision.yaw_deg``; the segment's
    own if the decision carries none, as a user's override), then follow the segment."""

    name = "turn_yaw"

    def run(self, ctx: MacroContext, segment: Segment) -> MacroOutcome:
        yaw = ctx.decision.yaw_deg
        yaw = float(segment.dpsi_deg if yaw is None else yaw)
        if (bad := turn(ctx, math.radians(yaw))) is not None:
            return bad
        return follow_segment(ctx, segment)


class CheckUnder:
    """Measure the clearance under the obstacle ahead and act on it.

    Clearance ≥ h_clearance: the robot fits, so it turns as the segment asks and drives
    on. Lower: the base may not go, so the platform's under-obstacle maneuver works
    under the obstacle with the tool if the tool fits. Unknown: nothing moves (paper mode);
    in closed loop nothing straight ahead is not yet unknown: what the look along the
    segment's corridor saw may lie further along it or round its bend, so the robot first
    goes along the segment until something stops it short (d_safety), and measures there.
    """

    name = "check_under"

    def run(self, ctx: MacroContext, segment: Segment) -> MacroOutcome:
        clearance = measure_clearance(ctx, segment)  # (what the look along the path met)
        h = ctx.params.h_clearance_m
        approached = False
        if clearance is None and ctx.params.mode == "closed_loop" and ctx.params.perception:
            out = follow_segment(ctx, segment)
            if out.status != "blocked":
                return out  # along it to its end (or refused) without meeting what to measure
            approached = True
            clearance = measure_clearance(ctx, segment)
        if clearance is None:
            ctx.robot.halt()
            return MacroOutcome("blocked", "clearance under the obstacle could not be measured",
                                clearance_m=None, traversable=None)
        if clearance >= h:
            _, deg = ctx.actions.nearest(segment.dpsi_deg)
            # (after an approach along the segment the robot already heads along it)
            if not approached and (bad := turn(ctx, math.radians(deg))) is not None:
                bad.clearance_m, bad.traversable = clearance, True
                return bad
            out = follow_segment(ctx, segment, check_obstacles=False)
            out.clearance_m, out.traversable = clearance, True
            return out
        m = ctx.robot.under_obstacle_maneuver()
        status = "completed" if m.ok else "not_traversable"
        detail = (f"clearance {clearance:.2f} m < h_clearance {h:.2f} m; "
                  + (f"tool worked {m.reach_m:.2f} m under it" if m.ok else m.reason))
        return MacroOutcome(status, detail, clearance, False, blocks_stroke=True,
                            extra={"reach_m": m.reach_m})


BEYOND_REACH_SAID = 0.01  # a share of the drawn area out of reach that the outcome says
CARRIED_TOOL_INSET = 0.5  # tool widths inside the outline for a tool carried ahead of its base


class CoverArea:
    """Boustrophedon coverage of the grounded area, as forward runs and ±90° turns."""

    name = "cover_area"

    def run(self, ctx: MacroContext, segment: Segment) -> MacroOutcome:
        ground = require_ground(segment)
        p = ctx.params
        area = shapely.Polygon(ground).buffer(0)
        start = ctx.robot.tool_pose().xy  # where the tool is (HasToolAhead: ahead of the base)
        if segment.sweep_deg is not None:  # a sweep: lanes along the arrow, the first from its tail
            start = tuple((np.asarray(ground[0]) + np.asarray(ground[3])) / 2)
        # A tool carried ahead of a base keeps half its width inside the outline: the base trails
        # it where the drawing does not show, and an outline drawn along furniture then puts the
        # base against it (a quarter, the planner's default, left such areas a fifth mopped)
        inset = CARRIED_TOOL_INSET if ctx.robot.ahead_m > 0 else OUTLINE_INSET
        # what the tool can reach: the pad's centre stays inside the workspace
        plan = plan_coverage(area, tool_width_m=p.tool_width_m, spacing_m=p.lane_spacing_m,
                             keepouts=ctx.keepouts, start_xy=start, lane_deg=segment.sweep_deg,
                             within=ctx.robot.workspace, outline_inset=inset)
        if not len(plan.waypoints) and plan.drawn_area_m2 > 0:  # no lane where the tool can go
            why = "the area is out of the robot's reach" if plan.region.is_empty else (
                f"no lane of the area fits where the tool can go ({100 * plan.beyond_reach:.0f}% of it "
                "is beyond the robot's reach)")
            return MacroOutcome("refused", why, extra={"beyond_reach_fraction": round(plan.beyond_reach, 4)})
        first = len(ctx.robot.trajectory) - 1
        skipped: dict[str, int] = {}
        wp = plan.waypoints
        for i in range(len(wp)):
            # Leg i drives to waypoint i (leg 0 is the approach to the first lane).
            # (a tool ahead of the base is taken along each leg after the first: tool_to)
            out = tool_to(ctx, wp[i], heading_rad=_leg_heading(wp, i), along=i > 0)
            if out.status in ("blocked", "refused"):
                # An obstacle or a workspace limit costs that leg, not the whole area.
                skipped[out.status] = skipped.get(out.status, 0) + 1
                if out.status == "refused" and ctx.robot.ahead_m > 0:
                    _back_off(ctx)
            elif out.status != "completed":
                return _with_coverage(out, plan, ctx, first, skipped)
        status = "completed" if not skipped else ("blocked" if "blocked" in skipped else "refused")
        detail = "" if not skipped else f"skipped legs: {skipped}"
        out = _with_coverage(MacroOutcome(status, detail), plan, ctx, first, skipped)
        if skipped and out.covered_fraction is not None and out.covered_fraction >= p.coverage_min:
            # swept to the share asked for: the area is done, the legs an obstacle cost said
            out.status = "completed"
        return out


BACK_OFF_M = 0.15  # a base refused mid-lane backs up at most this far before the next leg


def _back_off(ctx: MacroContext) -> None:
    """Back the base straight up, step by step, until it has backed :data:`BACK_OFF_M` or a step
    is refused. Refused, a base with its tool ahead often stands where it meets what it could
    not pass: every turn toward the next leg would rub on it, and all the area's remaining legs
    would be refused from there (a pad against a plant's leaves). Where it cannot back at all
    (put down with a cabinet behind it), it goes on as far along its heading instead, while the
    way ahead is clear."""
    if drive_straight(ctx, -BACK_OFF_M) <= 1e-9:
        drive_straight(ctx, BACK_OFF_M, check_obstacles=True)


def _leg_heading(wp: np.ndarray, i: int) -> float | None:
    if i + 1 >= len(wp):
        return None
    d = wp[i + 1] - wp[i]
    return math.atan2(d[1], d[0])


def _with_coverage(out: MacroOutcome, plan, ctx: MacroContext, first: int,
                   skipped: dict[str, int]) -> MacroOutcome:
    path = np.asarray(ctx.robot.trajectory[first:], float)[:, :2]
    out.covered_fraction = covered_fraction(plan.region, path, ctx.params.tool_width_m,
                                            ctx.robot.tool_footprint)
    out.extra.update({"lanes": plan.n_lanes, "sweep_deg": round(plan.sweep_deg, 2),
                      "plan_length_m": round(plan.length_m, 3), "skipped_legs": skipped,
                      "beyond_reach_fraction": round(plan.beyond_reach, 4)})
    covered = f"covered {100 * out.covered_fraction:.1f}% in {plan.n_lanes} lanes"
    if plan.beyond_reach >= BEYOND_REACH_SAID:
        # the share covered is of what the tool reaches: the user is told how much of the drawing
        # that leaves out, not shown a full area done
        covered = (f"covered {100 * out.covered_fraction:.1f}% of the part within reach, in "
                   f"{plan.n_lanes} lanes; {100 * plan.beyond_reach:.0f}% of the area is beyond the "
                   "robot's reach")
    out.detail = f"{covered}; {out.detail}" if out.detail else covered
    return out
