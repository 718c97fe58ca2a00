"""The rules policy: the decision rules of the default prompt L_0, exactly.

Each decision cites the rule (``R1``..``R7`` of :mod:`anyuser.policy.prompt`) that made
it; rule R7 (a straight arrow on a raised plane is a sweep) reads the whole stroke, so the
strokes it holds for are found once per task, in ``begin``. Rule R2 and its confidence are
:func:`anyuser.policy.vocab.turn_for`. In another action
resolution (the job's ``action_set``: ``coarse``, ``fine``, ``continuous``) rule R2 answers
the set's nearest turn (:meth:`anyuser.specs.ActionSet.nearest`, the same bands' rule: the
midpoints between admissible angles) and rule R4's small turn is the set's smallest.
"""

from __future__ import annotations

from anyuser.policy.base import Decision, DecisionContext, Task, TaskPolicy
from anyuser.policy.prompt import RULE_TEXT
from anyuser.policy.vocab import BASE_ACTIONS, TURN_SMALL_DEG, turn_for
from anyuser.sketch import Segment
from anyuser.sketch.sweep import RAISED_PLANE_M, straight_arrows
from anyuser.specs import ActionSet


class RulesPolicy:
    """Deterministic policy implementing rules R1–R7."""

    name = "rules"

    def begin(self, task: Task) -> TaskPolicy:
        """The rules read one segment at a time (the photo and the words do not change them),
        except R7, which reads each stroke once here."""
        actions = None if task.actions is None or task.actions.name == "base" else task.actions
        sweeps = _r7_strokes(task)
        if actions is None and not sweeps:
            return self
        return _RulesIn(actions, sweeps)

    def decide(self, segment: Segment, context: DecisionContext) -> Decision:
        """One macro for one segment (R5), always a vocabulary token (R6)."""
        return _decide(segment, context, None)


def _r7_strokes(task: Task) -> frozenset[int]:
    """The strokes rule R7 holds for: straight arrows on a raised plane, where the job leaves
    sweeps to the policy (``arrow_sweeps`` unset)."""
    if task.arrow_sweeps is not None or task.grounding is None:
        return frozenset()
    if float(getattr(task.grounding, "plane_z_m", 0.0)) < RAISED_PLANE_M:
        return frozenset()
    return frozenset(straight_arrows(task.segmentation))


class _RulesIn:
    """The rules in an action resolution other than the paper's, or with sweeps (R7)."""

    def __init__(self, actions: ActionSet | None, sweeps: frozenset[int] = frozenset()):
        self.actions, self.sweeps = actions, sweeps

    def decide(self, segment: Segment, context: DecisionContext) -> Decision:
        if segment.stroke in self.sweeps and segment.is_path:
            return Decision("cover_area", 0.85, "R7", RULE_TEXT["R7"])
        return _decide(segment, context, self.actions)


def _r2(dpsi_deg: float, actions: ActionSet | None) -> tuple[str, float, float | None]:
    """Rule R2 in the job's action set: (token, confidence, regressed yaw or None)."""
    if actions is None:
        macro, conf = turn_for(dpsi_deg)
        return macro, conf, None
    macro, deg = actions.nearest(dpsi_deg)
    return macro, actions.confidence(dpsi_deg), deg if macro == actions.regressed else None


def _decide(segment: Segment, context: DecisionContext, actions: ActionSet | None) -> Decision:
    if segment.is_area or segment.is_closed:
        return Decision("cover_area", 1.0 if segment.is_area else 0.8, "R1", RULE_TEXT["R1"])
    macro, conf, yaw = _r2(segment.dpsi_deg, actions)
    if not context.perception:
        rule = "R3" if context.obstacle_ahead or context.clearance_m is not None else "R2"
        return Decision(macro, conf, rule, RULE_TEXT[rule], yaw)
    if context.obstacle_ahead:
        if context.clearance_m is None:
            return Decision("check_under", 0.9, "R4", RULE_TEXT["R4"])
        if context.clearance_m < context.h_clearance_m:
            # a regressed yaw inside the paper's forward band (< 22.5°) drives on into it too
            if macro == "forward" or (yaw is not None and abs(yaw) < TURN_SMALL_DEG):
                # R6: the safest action that still progresses is the small turn to
                # the side the sketch leans toward.
                sign = 1.0 if segment.dpsi_deg >= 0 else -1.0
                acts = actions if actions is not None else BASE_ACTIONS
                macro, deg = acts.small_turn(sign)
                yaw = deg if macro == acts.regressed else None
                conf = 0.6
            return Decision(macro, conf, "R4", RULE_TEXT["R4"], yaw)
    return Decision(macro, conf, "R2", RULE_TEXT["R2"], yaw)
