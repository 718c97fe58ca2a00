"""What an execution produced: one record per segment, the detours, the trajectory."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely

from anyuser.execution.detour import Detour


@dataclass
class SegmentOutcome:
    """The record of one executed segment.

    Attributes:
        index: Segment index.
        macro: Macro that ran (the last one, if the segment was re-decided).
        confidence: Policy confidence.
        rule: Rule or policy that decided.
        status: Macro outcome status.
        detail: Detail text.
        start_pose: Pose before the macro, [x, y, yaw].
        end_pose: Pose after it.
        obstacle_events: Obstacle detections during the segment.
        safety_events: Clamped or refused commands during the segment.
        clearance_m: Clearance measured (check_under).
        traversable: Whether that clearance allows driving under.
        covered_fraction: Area swept (cover_area).
        success: The macro completed.
        adherent: The executed path stayed within ``adherence_band_m`` of the segment
            (for areas: the swept path stayed inside the area, within the band).
        max_deviation_m: Largest distance of the executed path from the segment.
        end_error_m: Distance between where the robot ended and the segment's end.
        redecided: The segment was decided again after the first macro was blocked.
        trajectory_range: [first, last) indices of this segment in the trajectory.
        detour: The detour that passed this segment by (``detoured``), or that it went on after.
    """

    index: int
    macro: str
    confidence: float
    rule: str
    status: str
    detail: str
    start_pose: list[float]
    end_pose: list[float]
    obstacle_events: list[dict[str, Any]] = field(default_factory=list)
    safety_events: list[dict[str, Any]] = field(default_factory=list)
    clearance_m: float | None = None
    traversable: bool | None = None
    covered_fraction: float | None = None
    success: bool = False
    adherent: bool = False
    max_deviation_m: float | None = None
    end_error_m: float | None = None
    redecided: bool = False
    trajectory_range: tuple[int, int] = (0, 0)
    detour: int | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["trajectory_range"] = list(self.trajectory_range)
        return d


@dataclass
class ExecutionResult:
    """Everything one execution produced.

    Attributes:
        status: ``completed`` (every segment ran), ``partial`` (some failed),
            ``cancelled`` or ``failed``.
        segments: Per-segment outcomes.
        trajectory: Executed poses (N, 3): x, y, yaw.
        events: Every recorded event in order.
        detours: The detours driven (or found to have no way) around what blocked a stroke.
    """

    status: str
    segments: list[SegmentOutcome]
    trajectory: np.ndarray
    events: list[dict[str, Any]]
    detours: list[Detour] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        return float(np.mean([s.success for s in self.segments])) if self.segments else 0.0

    @property
    def adherence_rate(self) -> float:
        return float(np.mean([s.adherent for s in self.segments])) if self.segments else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "success_rate": round(self.success_rate, 4),
                "adherence_rate": round(self.adherence_rate, 4),
                "segments": [s.to_dict() for s in self.segments],
                "detours": [d.to_dict() for d in self.detours],
                "trajectory": np.round(self.trajectory, 5).tolist()}


def score_segment(rec: SegmentOutcome, ground: np.ndarray, is_area: bool, trajectory: Any,
                  band_m: float) -> None:
    """Adherence of one segment's record against its grounded geometry (docs/formats.md):
    ``max_deviation_m`` (an area's from the first point inside it: the drive in is its approach),
    ``end_error_m`` of a path; a path that ran to its macro's end but not to the segment's is no
    success (the base rightly stopped short of what it cannot pass under: only its path counts)."""
    a, b = rec.trajectory_range
    pts = np.asarray(trajectory[a:b], float)[:, :2]
    if is_area:
        area = shapely.Polygon(ground).buffer(0)
        dev = shapely.distance(area, shapely.points(pts))
        inside = np.flatnonzero(dev <= band_m)
        dev = dev[inside[0]:] if len(inside) else dev
        rec.max_deviation_m = float(np.max(dev))
        rec.adherent = rec.max_deviation_m <= band_m
        return
    line = shapely.LineString(ground) if len(ground) > 1 else shapely.Point(ground[0])
    dev = shapely.distance(line, shapely.points(pts))
    rec.max_deviation_m = float(np.max(dev))
    rec.end_error_m = float(np.hypot(*(pts[-1] - ground[-1])))
    if rec.traversable is False:
        rec.adherent = rec.max_deviation_m <= band_m
        return
    rec.adherent = rec.max_deviation_m <= band_m and rec.end_error_m <= band_m
    if rec.success and rec.end_error_m > band_m:
        rec.success = False
        rec.detail = (f"{rec.detail}; " if rec.detail else "") + \
            f"ended {rec.end_error_m:.2f} m from the segment's end (band {band_m:.2f} m)"
