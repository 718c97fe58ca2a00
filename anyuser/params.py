"""Execution parameters: the paper's defaults, their physical ranges, one frozen dataclass.

The wire message ``ParamsMsg`` (:mod:`anyuser.wire.messages`) is derived from
:class:`ExecutionParams`, so the field list is written once, here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any, Literal

from anyuser.errors import ValidationError

ExecutorMode = Literal["paper", "closed_loop"]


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
    "coverage_min": (0.5, 1.0),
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
        coverage_min: An area swept to this share of its region is done, though an obstacle
            or the workspace cost some legs (the benchmark's area objective, 0.90).
        adherence_band_m: A segment adheres when its executed path stays this close to
            the grounded segment (±25 cm floor, ±5 cm table in the paper).
        max_heading_residual_deg: Bound of the closed-loop heading correction per step.
        merge_short_m: Merge segments shorter than this (None: no merge pass).
        arrow_sweeps: Which open strokes are sweeps (:mod:`anyuser.sketch.sweep`: wipe the band the
            stroke spans, lanes along it). None: the policy decides (the rules policy: a
            straight arrow on a raised plane, rule R7; the learned one: as it learnt); true:
            every straight arrow; false: only strokes marked ``sweep``.
        detours: When the base cannot go on along a stroke (an obstacle it cannot pass under, a
            keep-out on the way), drive a detour through free space to the first point of the
            stroke beyond it that it can reach (:mod:`anyuser.execution.detour`). False: that segment ends
            and the next one runs from where the robot is (the paper's Algorithm 1).
        action_set: The action resolution the policy answers in (``base``: the paper's
            0°/±45°/±90°; ``coarse``, ``fine``, ``continuous`` and any a macro plugin names;
            :meth:`anyuser.plugins.Catalog.action_set`).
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
    coverage_min: float = 0.90
    adherence_band_m: float = 0.25
    max_heading_residual_deg: float = 15.0
    merge_short_m: float | None = None
    action_set: str = "base"
    arrow_sweeps: bool | None = None
    detours: bool = True

    def __post_init__(self) -> None:
        for name, (lo, hi) in PARAM_RANGES.items():
            value = getattr(self, name)
            if value is None:
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value) or \
                    not lo <= value <= hi:
                raise ValidationError(f"{name} must be within [{lo}, {hi}], got {value!r}",
                                      code="param_out_of_range", field=f"params.{name}")
        if not isinstance(self.action_set, str) or not 0 < len(self.action_set) <= 64:
            raise ValidationError(f"action_set must be a name, got {self.action_set!r}",
                                  code="invalid_value", field="params.action_set")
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


# Safety parameters are the robot operator's (the robot's and its work plane's defaults): a job may
# make them stricter, never looser. A lower d_safety stops closer to things, a lower h_clearance
# drives under lower ones, perception off ignores obstacles altogether.
SAFETY_FLOORS = ("d_safety_m", "h_clearance_m")


def require_no_looser(job_params: Mapping[str, Any], safe: ExecutionParams) -> None:
    """Refuse a job's parameters that loosen the safety settings in ``safe`` (the defaults that
    apply to it without the job's own).

    Raises:
        ValidationError: ``safety_loosened``, with the field.
    """
    if job_params.get("perception") is False and safe.perception:
        raise ValidationError("a job may not turn live perception off: obstacle detection is the "
                              "robot operator's setting", code="safety_loosened", field="params.perception")
    for name in SAFETY_FLOORS:
        v = job_params.get(name)
        floor = getattr(safe, name)
        if isinstance(v, (int, float)) and v < floor:
            raise ValidationError(f"{name} {v:g} is below this robot's {floor:g}: a job may raise it, "
                                  "never lower it", code="safety_loosened", field=f"params.{name}")
