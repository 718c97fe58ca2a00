"""What the executor learns as a job runs: the rest of a segment from where the robot stands,
the clearances it measured (no prior map), and where its tool already worked under an obstacle."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from anyuser.macro import MacroOutcome, RecordingRobot, require_ground
from anyuser.polyline import arclength, project, split_at
from anyuser.robot import Pose2D
from anyuser.sketch import Segment, wrap_deg


def remainder(seg: Segment, pose: Pose2D) -> Segment:
    """What is left of a grounded path segment from the robot's pose: the part after the
    pose's projection, with dpsi measured from the robot's current heading."""
    ground = require_ground(seg)
    if seg.is_area or len(ground) < 2:
        return seg
    cum = arclength(ground)
    s = project(ground, np.array(pose.xy), cum)
    rest = split_at(ground, s, cum)
    chord = math.degrees(math.atan2(rest[-1, 1] - rest[0, 1], rest[-1, 0] - rest[0, 0]))
    return replace(seg, ground=rest, length_m=float(cum[-1] - s),
                   dpsi_deg=wrap_deg(chord - math.degrees(pose.yaw_rad)))


class ClearanceMemory:
    """Clearances measured so far, by where the robot looked (no prior map)."""

    def __init__(self, radius_m: float = 0.5):
        self.radius_m = radius_m
        self._seen: list[tuple[np.ndarray, float | None]] = []

    def remember(self, at_xy: np.ndarray, clearance_m: float | None) -> None:
        self._seen.append((np.asarray(at_xy, float), clearance_m))

    def lookup(self, at_xy: np.ndarray) -> float | None:
        for xy, c in reversed(self._seen):
            if c is not None and float(np.hypot(*(xy - at_xy))) <= self.radius_m:
                return c
        return None


def ahead_of(robot: RecordingRobot, d: float) -> np.ndarray:
    """The point ``d`` metres ahead of the robot."""
    p = robot.pose()
    return np.array([p.x_m + d * math.cos(p.yaw_rad), p.y_m + d * math.sin(p.yaw_rad)])


class WorkedUnder:
    """Where the tool last worked under an obstacle the base cannot pass, and the clearance
    measured under it first. A ``check_under`` from that very pose (the next drawn piece under the
    same table) looks again: nothing in the way, or room to pass, and the macro runs; else it
    reports the first clearance and does not send the tool under a second time. The robot has not
    moved, and what its cameras see from the pose the tool's work left it in is not that
    obstacle's underside (on the AIDAL, turned to reach under: a leg, 0.03 m, where the table top
    was measured 0.72 m). (What it cannot tell: a second obstacle nearer than the first now, one
    moved into view in the moments between two segments.)"""

    def __init__(self) -> None:
        self._at: tuple[Pose2D, int, float | None] | None = None

    def remember(self, pose: Pose2D, segment_index: int, clearance_m: float | None) -> None:
        self._at = (pose, segment_index, clearance_m)

    def again_here(self, robot: RecordingRobot, h_clearance_m: float) -> MacroOutcome | None:
        """The outcome of a ``check_under`` here, or None when the robot has moved since (or the
        clearance it measured lets it pass, or it measured none): then the macro runs."""
        if self._at is None:
            return None
        was, k, c = self._at
        now = robot.pose()
        if math.dist(was.xy, now.xy) > 0.01 or abs(wrap_deg(math.degrees(was.yaw_rad - now.yaw_rad))) > 2.0:
            return None
        if c is None or c >= h_clearance_m:
            return None
        # a fresh look still says whether something is in the way (nothing, or room to pass: the
        # macro runs, as it would anywhere); only its height is the first look's
        now_c = robot.clearance_under(None)
        if now_c is None or now_c >= h_clearance_m:
            return None
        return MacroOutcome("completed", f"clearance {c:.2f} m < h_clearance {h_clearance_m:.2f} m (measured "
                            f"before the tool worked under it from here already, segment {k})", c, False,
                            blocks_stroke=True)
