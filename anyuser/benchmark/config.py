"""A benchmark run's settings (:class:`BenchConfig`) and what makes two run folders one run."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from anyuser.errors import ValidationError

# The step of each resolution of the paper's study relative to the robot's own (base: 5 cm on
# the floor; coarse 10 cm; fine 2.5 cm); a resolution a plugin adds keeps the robot's step.
ACTION_STEP_SCALE: dict[str, float] = {"base": 1.0, "coarse": 2.0, "fine": 0.5, "continuous": 1.0}


@dataclass(frozen=True)
class BenchConfig:
    """One benchmark run.

    Attributes:
        data: A HouseholdSketch-Sim folder.
        out: Run folder.
        split: Dataset split.
        n: At most this many tasks (the first of the split, in order), None for all.
        policy: Policy name; ``policy_options`` its options.
        robot: ``auto`` (SAPIEN: AIDAL on floors, iiwa on tables) or ``kinematic``.
        mode: Executor mode, ``paper`` (also: no detours, the paper's Algorithm 1) or
            ``closed_loop`` (with detours).
        params: Further execution parameter overrides (the job's ``params``).
        shard: (i, n): this run takes every n-th task starting at i.
        ablate: The paper's ablations: ``perception`` (η = 0 while executing), or ``image``,
            ``sketch``, ``language`` (the learned policy's ``ablate`` option; the rules read
            neither photo nor words, and cannot decide without the sketch).
        actions: The action resolution (the job's ``action_set``): ``base``, ``coarse``,
            ``fine``, ``continuous`` or one a macro plugin adds; its step is the robot's
            ``d_step_m`` times :data:`ACTION_STEP_SCALE` (the study's 5 / 10 / 2.5 cm on the floor).
    """

    data: str
    out: str
    split: str = "test"
    n: int | None = None
    policy: str = "rules"
    policy_options: dict[str, Any] = field(default_factory=dict)
    robot: str = "auto"
    mode: str = "paper"
    params: dict[str, Any] = field(default_factory=dict)
    shard: tuple[int, int] = (0, 1)
    ablate: str | None = None
    workers: int = 1
    perturb: str | None = None
    actions: str = "base"

    def job_params(self, defaults: dict[str, Any] | None = None) -> dict[str, Any]:
        """The job's ``params``; ``defaults``: the robot's execution defaults (its step)."""
        step: dict[str, Any] = {}
        if self.actions != "base":
            scale = ACTION_STEP_SCALE.get(self.actions, 1.0)
            d_step = float((defaults or {}).get("d_step_m", 0.05))
            step = {"action_set": self.actions, "d_step_m": round(d_step * scale, 4)}
        return {
            "mode": self.mode,
            # paper mode is the paper's Algorithm 1: a blocked segment ends, the next one runs
            "detours": self.mode != "paper",
            **step,
            **self.params,
            **({"perception": False} if self.ablate == "perception" else {}),
        }

    def job_policy_options(self) -> dict[str, Any]:
        # the rules read neither the photo nor the words: their image/language ablation is the full run
        learned = self.ablate in ("image", "sketch", "language") and self.policy != "rules"
        return {**self.policy_options, **({"ablate": self.ablate} if learned else {})}

    def check(self) -> None:
        if self.ablate not in (None, "image", "sketch", "language", "perception"):
            raise ValidationError(
                f"ablate must be image, sketch, language or perception, not {self.ablate!r}",
                code="invalid_value",
                field="ablate",
            )
        if self.ablate == "sketch" and self.policy == "rules":
            raise ValidationError(
                "the rules policy decides from the sketch alone: it has no sketch ablation",
                code="invalid_value",
                field="ablate",
            )
        if self.robot not in ("auto", "kinematic"):
            raise ValidationError(
                f"robot must be auto or kinematic, not {self.robot!r}", code="invalid_value", field="robot"
            )
        if self.mode not in ("paper", "closed_loop"):
            raise ValidationError(
                f"mode must be paper or closed_loop, not {self.mode!r}", code="invalid_value", field="mode"
            )
        if self.perturb not in (None, "obstacles"):
            raise ValidationError(
                f"perturb must be obstacles, not {self.perturb!r}", code="invalid_value", field="perturb"
            )
        if self.workers < 1:
            raise ValidationError(
                f"workers must be at least 1, not {self.workers}", code="invalid_value", field="workers"
            )
        i, n = self.shard
        if not (n >= 1 and 0 <= i < n):
            raise ValidationError(
                f"shard must be i/n with 0 ≤ i < n, not {i}/{n}", code="invalid_value", field="shard"
            )


# what makes two run folders the same run (resume, merge); n, workers and shard do not
IDENTITY = (
    "data", "split", "policy", "policy_options", "robot", "mode", "params", "ablate", "perturb", "actions"
)
DEFAULTS = {"actions": "base"}
