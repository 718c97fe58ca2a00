"""The default prompt L_0: the decision rules in the project's own words.

This module is the one source of the rules' wording: the rules policy cites these
rule ids in its decisions, ``anyuser prompt`` prints the text, and the learned model
reads it as the system text of its language channel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from anyuser.policy.base import DecisionContext
from anyuser.policy.vocab import TURN_BIG_DEG, TURN_SMALL_DEG, VOCABULARY


@dataclass(frozen=True)
class Rule:
    """One decision rule: a stable id and its wording."""

    id: str
    text: str


RULES: tuple[Rule, ...] = (
    Rule("R1", "If the segment is an area or a closed loop, answer cover_area: the user "
               "wants that region cleaned, not its outline followed."),
    Rule("R2", f"Otherwise the segment is a path. Look at its signed heading change dpsi "
               f"(positive = to the left). If |dpsi| is {TURN_BIG_DEG} degrees or more, answer "
               f"turn_p90 for a left turn or turn_n90 for a right turn. If |dpsi| is at least "
               f"{TURN_SMALL_DEG} but under {TURN_BIG_DEG} degrees, answer turn_p45 or turn_n45 "
               f"by the same sign. Otherwise answer forward. A turn rotates by its angle and "
               f"then follows the segment to its end."),
    Rule("R3", "If live perception is off (eta = 0), ignore every obstacle and clearance "
               "field and decide by rules R1 and R2 alone."),
    Rule("R4", "If live perception is on (eta = 1) and an obstacle is ahead: when its "
               "clearance is unknown, answer check_under; when the clearance is below "
               "h_clearance, never answer forward: answer the best turn by rule R2 (the "
               "45-degree turn toward the segment's side when R2 would go straight); when "
               "the clearance is h_clearance or more, moving forward is allowed and R2 decides."),
    Rule("R5", "Answer exactly one macro for each segment."),
    Rule("R6", "Answer only tokens of the vocabulary. When rules conflict, choose the safest "
               "action that still makes progress along the sketch."),
    # (the wording the shipped network's default prompt L_0 was trained with; "straight" itself
    # has one definition, anyuser.sketch.sweep.is_straight)
    Rule("R7", "If the segment belongs to a straight arrow (a path that ends in an arrowhead and "
               "whose every segment heads within 30 degrees of its tail-to-tip line) drawn on a "
               "raised work plane such as a table top, answer cover_area: the user wants the "
               "band the arrow spans wiped, along the arrow."),
)
RULE_TEXT = {r.id: r.text for r in RULES}

_HEADER = (
    "You control a household robot from a sketch a person drew on a photo of the scene. "
    "The sketch was cut into segments. For the segment you are given, choose the one "
    "macro-action the robot should run next.\n"
    f"Vocabulary: {', '.join(VOCABULARY)}.\n"
    "Inputs: the segment's statistics (is_area, is_closed, dpsi in degrees, length, "
    "corners), the perception flag eta, and, when eta = 1, whether an obstacle is ahead "
    "and its clearance in metres against h_clearance.\n"
    "Rules:\n"
)

_EXAMPLE = (
    "Example.\n"
    "Segment: is_area=false, is_closed=false, dpsi=-84.0, length_m=0.46, corners=1; "
    "eta=1, obstacle_ahead=false.\n"
    "Answer: turn_n90\n"
)


def build_prompt(variant: Literal["zero_shot", "one_shot"] = "zero_shot") -> str:
    """The full L_0 text, zero-shot or with one worked example."""
    body = _HEADER + "\n".join(f"{r.id}. {r.text}" for r in RULES) + "\n"
    if variant == "one_shot":
        body += "\n" + _EXAMPLE
    elif variant != "zero_shot":
        raise ValueError(f"unknown prompt variant {variant!r}")
    return body


def describe_input(is_area: bool, is_closed: bool, dpsi_deg: float, length_m: float | None,
                   corners: int, context: DecisionContext) -> str:
    """One segment and its observation in the wording of the prompt (for the language channel)."""
    length = "unknown" if length_m is None else f"{length_m:.2f}"
    text = (f"Segment: is_area={str(is_area).lower()}, is_closed={str(is_closed).lower()}, "
            f"dpsi={dpsi_deg:.1f}, length_m={length}, corners={corners}; "
            f"eta={int(context.perception)}")
    if context.perception:
        clearance = "unknown" if context.clearance_m is None else f"{context.clearance_m:.2f}"
        text += (f", obstacle_ahead={str(context.obstacle_ahead).lower()}, "
                 f"clearance_m={clearance}, h_clearance_m={context.h_clearance_m:.2f}")
    return text + "."
