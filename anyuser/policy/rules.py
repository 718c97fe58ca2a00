"""The rules policy: the decision rules of the default prompt L_0, exactly.

Each decision cites the rule (``R1``..``R6`` of :mod:`anyuser.policy.prompt`) that made
it. Confidence reflects the margin to the nearest decision boundary: a dpsi of 66° is
a far less certain ``turn_p45`` than one of 45°.
"""

from __future__ import annotations

from anyuser.policy.base import Decision, DecisionContext
from anyuser.policy.prompt import RULE_TEXT, TURN_BIG_DEG, TURN_SMALL_DEG
from anyuser.sketch import Segment


def _margin_confidence(margin_deg: float, scale_deg: float = TURN_SMALL_DEG) -> float:
    return 0.5 + 0.5 * min(1.0, max(0.0, margin_deg) / scale_deg)


def turn_for(dpsi_deg: float) -> tuple[str, float]:
    """Rule R2: the macro for a path segment with heading change dpsi, and its confidence."""
    a = abs(dpsi_deg)
    sign = "p" if dpsi_deg >= 0 else "n"
    if a >= TURN_BIG_DEG:
        return f"turn_{sign}90", _margin_confidence(a - TURN_BIG_DEG)
    if a >= TURN_SMALL_DEG:
        return f"turn_{sign}45", _margin_confidence(min(a - TURN_SMALL_DEG, TURN_BIG_DEG - a))
    return "forward", _margin_confidence(TURN_SMALL_DEG - a)


class RulesPolicy:
    """Deterministic policy implementing rules R1–R6."""

    name = "rules"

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
