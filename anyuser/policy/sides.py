"""Which half of a drawn area the words keep: "only the left half", "skip the right side".

The learned policy's grounding head says *that* the words limit an area to one half (its
constraint class ``half``), but its mask does not say which: measured on the development
set, the mask's centre of mass lies within a few pixels of the drawn area's centre whatever
side the words name, so picking the half the mask favours chose the wrong one in 12 of 14
tasks. The side itself is a word the user said; this module reads it, as the user sees the
photo (left / right of the image, top / bottom, near = bottom, far = top), with the
negations people use ("not the left half", "skip the right side", "leave the top alone").
"""

from __future__ import annotations

import re

SIDES = {"left": "left", "right": "right", "top": "top", "upper": "top", "bottom": "bottom",
         "lower": "bottom", "near": "bottom", "nearer": "bottom", "front": "bottom", "far": "top",
         "farther": "top", "further": "top"}
OPPOSITE = {"left": "right", "right": "left", "top": "bottom", "bottom": "top"}
# words that, before the side in the same clause, turn "the left half" into the half not to do
_NOT = re.compile(r"\b(not|no|don'?t|do not|never|skip|skipping|leave|leaving|except|excluding|"
                  r"without|avoid|avoiding|ignore|ignoring|apart from|other than|all but)\b")
# a side word, not "right here", "right away", "all right"
_SIDE = re.compile(r"(?<!all )\b(" + "|".join(SIDES)
                   + r")(?:[- ]hand)?\b(?! (?:here|there|now|away|next|by))")
_CLAUSE = re.compile(r"[,;.!?]|\band\b|\bthen\b")


def kept_side(text: str | None) -> str | None:
    """The half of the drawn area the words keep (``left``, ``right``, ``top``, ``bottom``),
    or None if they name no side, or two that disagree.

    >>> kept_side("mop this patch, keep to the right half")
    'right'
    >>> kept_side("clean it, but not the left side")
    'right'
    """
    if not text:
        return None
    found: set[str] = set()
    for clause in _CLAUSE.split(text.lower()):
        for m in _SIDE.finditer(clause):
            side = SIDES[m.group(1)]
            negated = _NOT.search(clause[:m.start()]) is not None
            found.add(OPPOSITE[side] if negated else side)
    return found.pop() if len(found) == 1 else None
