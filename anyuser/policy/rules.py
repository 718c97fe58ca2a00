"""The rules policy: the decision rules of the default prompt L_0, exactly.

Each decision cites the rule (``R1``..``R6`` of :mod:`anyuser.policy.prompt`) that made
it; rule R2 and its confidence are :func:`anyuser.policy.vocab.turn_for`.
"""

from __future__ import annotations

from anyuser.policy.base import Decision, DecisionContext, Task, TaskPolicy
from anyuser.policy.prompt import RULE_TEXT
from anyuser.policy.vocab import turn_for
from anyuser.sketch import Segment


class RulesPolicy:
    """Deterministic policy implementing rules R1–R6."""

    name = "rules"

    def begin(self, task: Task) -> TaskPolicy:
        """The rules read one segment at a time: the photo and the words do not change them."""
        return self

    def decide(self, segment: Segment, context: DecisionContext) -> Decision:
        """One macro for one segment (R5), always a vocabulary token (R6)."""
        if segment.is_area or segment.is_closed:
            return Decision("cover_area", 1.0 if segment.is_area else 0.8, "R1", RULE_TEXT["R1"])
        macro, conf = turn_for(segment.dpsi_deg)
        if not context.perception:
            rule = "R3" if context.obstacle_ahead or context.clearance_m is not None else "R2"
            return Decision(macro, conf, rule, RULE_TEXT[rule])
        if context.obstacle_ahead:
            if context.clearance_m is None:
                return Decision("check_under", 0.9, "R4", RULE_TEXT["R4"])
            if context.clearance_m < context.h_clearance_m:
                if macro == "forward":
                    # R6: the safest action that still progresses is the small turn to
                    # the side the sketch leans toward.
                    macro = "turn_p45" if segment.dpsi_deg >= 0 else "turn_n45"
                    conf = 0.6
                return Decision(macro, conf, "R4", RULE_TEXT["R4"])
        return Decision(macro, conf, "R2", RULE_TEXT["R2"])
