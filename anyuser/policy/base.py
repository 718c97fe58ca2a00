"""Policy protocol, decision records and the policy registry.

A policy sees the whole task once per job (:class:`Task`: the photo, its grounding, all
segments, the words, the vocabulary) in :meth:`Policy.begin`, which returns the
:class:`TaskPolicy` that then decides segment by segment with the live perception P_t. Work
that depends only on the task (encoding the photo and the words) happens once, in ``begin``.
Policies are created once per process per (name, options) and cached (:func:`get_policy`).
"""

from __future__ import annotations

import importlib
import json
import threading
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from anyuser.errors import ValidationError
from anyuser.registry import Registry
from anyuser.sketch import Segment, Segmentation
from anyuser.specs import ActionSet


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
    frame: Any = field(default=None, compare=False, repr=False)  # H×W×3 live camera frame (η_t = 1)


@dataclass(frozen=True)
class Task:
    """What a policy reads once per job.

    Attributes:
        segmentation: All segments (and keep-outs, arrowheads) of the sketch.
        image: The photo the sketch was drawn on, H×W×3 uint8, or None.
        grounding: Its grounding (camera model or plane mapping), or None (pixel proxy);
            ``camera`` is its old name (deprecated, removed in 0.3).
        text: The user's words, or None (the policy still has the default prompt L_0).
        vocabulary: The macro tokens it may choose from (those of the job's action set).
        actions: The job's action resolution (its turns); None: the paper's base set.
        arrow_sweeps: The job's ``arrow_sweeps``: None, the policy decides which open strokes
            are sweeps (its ``cover_area`` answer; :mod:`anyuser.sketch.sweep`); true or false, the
            job has decided (straight arrows were made bands before the policy, or none is one).
    """

    segmentation: Segmentation
    image: Any = field(default=None, compare=False, repr=False)
    grounding: Any = None
    text: str | None = None
    vocabulary: tuple[str, ...] = ()
    actions: ActionSet | None = None
    arrow_sweeps: bool | None = None

    @property
    def camera(self) -> Any:
        """The old name of :attr:`grounding` (deprecated, removed in 0.3)."""
        import warnings

        warnings.warn("Task.camera is deprecated: read Task.grounding", DeprecationWarning, stacklevel=2)
        return self.grounding


@dataclass(frozen=True)
class Decision:
    """One macro for one segment.

    Attributes:
        macro: Vocabulary token.
        confidence: In [0, 1].
        rule: Id of the prompt rule that decided (rules policy), or the policy's name.
        reason: Human-readable why.
        yaw_deg: The regressed heading change of a regressed turn (the ``continuous`` action
            set), None otherwise.
    """

    macro: str
    confidence: float
    rule: str = ""
    reason: str = ""
    yaw_deg: float | None = None

    def to_dict(self) -> dict[str, object]:
        d: dict[str, object] = {"macro": self.macro, "confidence": round(self.confidence, 4),
                                "rule": self.rule, "reason": self.reason}
        if self.yaw_deg is not None:
            d["yaw_deg"] = round(self.yaw_deg, 3)
        return d


@runtime_checkable
class TaskPolicy(Protocol):
    """A policy bound to one task: decides segment by segment."""

    def decide(self, segment: Segment, context: DecisionContext) -> Decision:
        """The macro for ``segment`` given what the robot perceives now."""
        ...


@runtime_checkable
class GroundsConstraints(Protocol):
    """A task policy that also grounds the words' constraint (the learned policy): "avoid the
    rug" as keep-out polygons, "only the left half" as the region outside it, in image px."""

    def constraint(self) -> dict[str, Any]:
        """``{"class": none|avoid|half|no_under, "confidence", "keepouts_px": [[[u, v], ...], ...]}``."""
        ...


class Policy(Protocol):
    """Chooses one macro per segment, having seen the whole task."""

    name: str

    def begin(self, task: Task) -> TaskPolicy:
        """Read the task once (photo, words, all segments); the per-segment decider."""
        ...


# Policies live in the core; each entry is "module:Class" so heavy ones (the learned
# model, torch) import only when chosen.
_POLICIES: Registry[str] = Registry("policy")
_POLICIES.add("rules", "anyuser.policy.rules:RulesPolicy")
_POLICIES.add("learned", "anyuser.policy.learned:LearnedPolicy")


def policy_names() -> list[str]:
    """Names of the available policies."""
    return _POLICIES.names()


_CACHE: dict[tuple[str, str], Policy] = {}
_CACHE_LOCK = threading.Lock()


def get_policy(name: str, **options: object) -> Policy:
    """The policy called ``name`` with ``options`` (``checkpoint``, ``device``, ...), created
    once per process and cached (a learned policy loads its weights once).

    Raises:
        UnknownNameError: No such policy (code ``unknown_policy``).
        ValidationError: An option the policy does not take (code ``unknown_option``).
    """
    module, _, cls = _POLICIES.get(name).partition(":")
    key = (name, json.dumps(options, sort_keys=True, default=str))
    with _CACHE_LOCK:
        if key in _CACHE:
            return _CACHE[key]
        try:
            policy = getattr(importlib.import_module(module), cls)(**options)
        except TypeError as exc:
            if "argument" not in str(exc):  # an unknown option, not a TypeError inside the policy
                raise
            raise ValidationError(f"policy {name!r}: {exc}", code="unknown_option",
                                  field="policy_options") from None
        _CACHE[key] = policy
        return policy
