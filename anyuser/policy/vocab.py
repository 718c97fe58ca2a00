"""The policy vocabulary: the paper's macro tokens and the heading-change bands of rule R2.

The one source of both inside the core: the prompt text, the rules policy, the dataset
labels and the learned model's output order all read them from here. What a token
*does* (its discrete angle, its colour, its category) is declared by the macro plugin
that registers it (:class:`anyuser.specs.MacroSpec`); a test checks that every
registered turn's angle falls in the band that names it.
"""

from __future__ import annotations

VOCABULARY: tuple[str, ...] = (
    "forward", "turn_p45", "turn_n45", "turn_p90", "turn_n90", "check_under", "cover_area",
)
# Rule R2: |dpsi| ≥ 67.5° is a 90° turn, 22.5°–67.5° a 45° turn (the midpoints between
# the discrete angles 0°, 45° and 90°).
TURN_BIG_DEG = 67.5
TURN_SMALL_DEG = 22.5


def _margin_confidence(margin_deg: float, scale_deg: float = TURN_SMALL_DEG) -> float:
    return 0.5 + 0.5 * min(1.0, max(0.0, margin_deg) / scale_deg)


def turn_for(dpsi_deg: float) -> tuple[str, float]:
    """Rule R2: the token for a path segment with heading change dpsi, and a confidence that
    reflects the margin to the nearest band edge (66° is a far less certain ``turn_p45``
    than 45°)."""
    a = abs(dpsi_deg)
    sign = "p" if dpsi_deg >= 0 else "n"
    if a >= TURN_BIG_DEG:
        return f"turn_{sign}90", _margin_confidence(a - TURN_BIG_DEG)
    if a >= TURN_SMALL_DEG:
        return f"turn_{sign}45", _margin_confidence(min(a - TURN_SMALL_DEG, TURN_BIG_DEG - a))
    return "forward", _margin_confidence(TURN_SMALL_DEG - a)
