"""Policy protocol, decision records and the policy registry."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Protocol

from anyuser.registry import Registry
from anyuser.sketch import Segment


@dataclass(frozen=True)
class DecisionContext:
    """What the robot perceives when the policy decides (the observation P_t).

    Attributes:
        perception: η_t: live perception is on.
        obstacle_ahead: An obstacle is within d_safety ahead.
        clearance_m: Known free height under that obstacle, None if unknown.
        h_clearance_m: Free height needed to drive under it.
    """

    perception: bool = False
    obstacle_ahead: bool = False
    clearance_m: float | None = None
    h_clearance_m: float = 1.0


@dataclass(frozen=True)
class Decision:
    """One macro for one segment.

    Attributes:
        macro: Vocabulary token.
        confidence: In [0, 1].
        rule: Id of the prompt rule that decided (rules policy), or the policy's name.
        reason: Human-readable why.
    """

    macro: str
    confidence: float
    rule: str = ""
    reason: str = ""

    def to_dict(self) -> dict[str, object]:
        return {"macro": self.macro, "confidence": round(self.confidence, 4), "rule": self.rule,
                "reason": self.reason}


class Policy(Protocol):
    """Chooses one macro per segment."""

    name: str

    def decide(self, segment: Segment, context: DecisionContext) -> Decision:
        """The macro for ``segment`` given what the robot perceives now."""
        ...


# Policies live in the core; each entry is "module:Class" so heavy ones (the learned
# model, torch) import only when chosen.
_POLICIES: Registry[str] = Registry("policy")
_POLICIES.add("rules", "anyuser.policy.rules:RulesPolicy")


def policy_names() -> list[str]:
    """Names of the available policies."""
    return _POLICIES.names()


def get_policy(name: str, **options: object) -> Policy:
    """Instantiate the policy called ``name``.

    Raises:
        UnknownNameError: No such policy (code ``unknown_policy``).
    """
    module, _, cls = _POLICIES.get(name).partition(":")
    return getattr(importlib.import_module(module), cls)(**options)
