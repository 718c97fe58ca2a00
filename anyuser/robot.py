"""The Robot protocol: the primitives every platform implements (DESIGN §4).

Macros are written only against these primitives. A robot plugin's translator
(g_translate) turns each call into platform commands and enforces the platform's
velocity caps and workspace limits on every command, whatever the caller asks:
a command outside limits is clamped or refused, and the returned
:class:`MotionResult` says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any, Literal, Protocol, runtime_checkable

from anyuser.errors import ValidationError

ExecutorMode = Literal["paper", "closed_loop"]


@dataclass(frozen=True)
class Pose2D:
    """Planar pose on the work plane: position in metres, heading in radians (CCW)."""

    x_m: float
    y_m: float
    yaw_rad: float

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x_m, self.y_m)

    def to_list(self) -> list[float]:
        return [round(self.x_m, 5), round(self.y_m, 5), round(self.yaw_rad, 6)]


@dataclass(frozen=True)
class MotionResult:
    """What a motion primitive actually did.

    Attributes:
        done: Amount executed (metres for move_step, radians for rotate).
        requested: Amount asked for.
        clamped: The translator reduced the command to stay within limits.
        refused: The translator refused the command (workspace, collision, e-stop).
        reason: Why it was clamped or refused.
    """

    done: float
    requested: float
    clamped: bool = False
    refused: bool = False
    reason: str = ""


@dataclass(frozen=True)
class ManeuverResult:
    """Outcome of the platform's under-obstacle maneuver.

    Attributes:
        ok: The maneuver ran to its end.
        reach_m: How far under the obstacle the tool reached.
        reason: Why it did not run (unsupported, too low, refused).
    """

    ok: bool
    reach_m: float = 0.0
    reason: str = ""


# Physical ranges (inclusive) of every execution parameter; jobs are validated
# against these before anything runs.
PARAM_RANGES: dict[str, tuple[float, float]] = {
    "d_step_m": (0.005, 0.5),
    "d_safety_m": (0.02, 3.0),
    "h_clearance_m": (0.02, 3.0),
    "l_max_m": (0.05, 5.0),
    "theta_turn_deg": (5.0, 90.0),
    "tool_width_m": (0.01, 2.0),
    "coverage_overlap": (0.0, 0.9),
    "adherence_band_m": (0.005, 2.0),
    "max_heading_residual_deg": (0.0, 45.0),
    "merge_short_m": (0.0, 2.0),
}


@dataclass(frozen=True)
class ExecutionParams:
    """Execution parameters (paper defaults; robots override some).

    Attributes:
        d_step_m: Forward step length.
        d_safety_m: Obstacle distance that stops forward motion.
        h_clearance_m: Free height needed to drive under an obstacle.
        l_max_m: Longest segment on the ground.
        theta_turn_deg: Turning angle that cuts a segment.
        perception: η_t: use live perception (obstacle and clearance checks).
        mode: ``paper`` (heading follows the discrete macros only) or ``closed_loop``
            (bounded heading residual toward the grounded segment).
        tool_width_m: Cleaning tool width; coverage lanes are this wide.
        coverage_overlap: Fraction by which coverage lanes overlap.
        adherence_band_m: A segment adheres when its executed path stays this close to
            the grounded segment (±25 cm floor, ±5 cm table in the paper).
        max_heading_residual_deg: Bound of the closed-loop heading correction per step.
        merge_short_m: Merge segments shorter than this (None: no merge pass).
    """

    d_step_m: float = 0.05
    d_safety_m: float = 0.30
    h_clearance_m: float = 1.00
    l_max_m: float = 0.5
    theta_turn_deg: float = 30.0
    perception: bool = True
    mode: ExecutorMode = "paper"
    tool_width_m: float = 0.30
    coverage_overlap: float = 0.10
    adherence_band_m: float = 0.25
    max_heading_residual_deg: float = 15.0
    merge_short_m: float | None = None

    def __post_init__(self) -> None:
        for name, (lo, hi) in PARAM_RANGES.items():
            value = getattr(self, name)
            if value is None:
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value) or \
                    not lo <= value <= hi:
                raise ValidationError(f"{name} must be within [{lo}, {hi}], got {value!r}",
                                      code="param_out_of_range", field=f"params.{name}")
        if self.mode not in ("paper", "closed_loop"):
            raise ValidationError(f"mode must be 'paper' or 'closed_loop', got {self.mode!r}",
                                  code="invalid_value", field="params.mode")

    def updated(self, **changes: Any) -> ExecutionParams:
        """A copy with some fields changed (validated)."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ValidationError(f"unknown parameter {unknown[0]!r}", code="unknown_field",
                                  field=f"params.{unknown[0]}")
        return replace(self, **changes)

    @property
    def look_ahead_m(self) -> float:
        """How far obstacle checks look: d_safety plus one step, so no step ends inside d_safety."""
        return self.d_safety_m + self.d_step_m

    @property
    def lane_spacing_m(self) -> float:
        return self.tool_width_m * (1.0 - self.coverage_overlap)


@runtime_checkable
class Robot(Protocol):
    """The primitives macros may call. Every robot plugin implements them.

    A robot whose tool translates without turning may also expose ``tool_footprint``: the
    tool's contact shape (a shapely polygon, world-aligned, centred on the pose point).
    Coverage is then measured as that shape's sweep; otherwise as a disc of
    ``tool_width_m``.
    """

    name: str

    def pose(self) -> Pose2D:
        """Planar pose on the work plane (base pose, or tool contact point and heading)."""
        ...

    def move_step(self, d_m: float) -> MotionResult:
        """Advance ``d_m`` along the current heading with the tool in working posture."""
        ...

    def rotate(self, dtheta_rad: float) -> MotionResult:
        """Rotate in place by ``dtheta_rad`` (CCW positive)."""
        ...

    def obstacle_ahead(self, d_m: float) -> bool:
        """Live perception: is anything within ``d_m`` ahead?"""
        ...

    def clearance_under(self, region: Any = None) -> float | None:
        """Free height (m) under the obstacle ahead (or under ``region``), None if unknown."""
        ...

    def under_obstacle_maneuver(self) -> ManeuverResult:
        """The platform's multi-DoF sequence to work under an obstacle."""
        ...

    def halt(self) -> None:
        """Stop now."""
        ...
