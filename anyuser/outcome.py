"""What an execution produced: one record per segment, the detours, the trajectory."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from anyuser.detour import Detour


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
