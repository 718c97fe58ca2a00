"""The policy vocabulary: the paper's macro tokens and the heading-change bands of rule R2.

The one source of both inside the core: the prompt text, the rules policy, the dataset
labels and the learned model's output order all read them from here. What a token
*does* (its discrete angle, its colour, its category) is declared by the macro plugin
that registers it (:class:`anyuser.specs.MacroSpec`); a test checks that every
registered turn's angle falls in the band that names it.
"""

from __future__ import annotations

from anyuser.specs import ActionSet

VOCABULARY: tuple[str, ...] = (
    "forward", "turn_p45", "turn_n45", "turn_p90", "turn_n90", "check_under", "cover_area",
)
# The paper's base action set. Rule R2 is its nearest admissible angle (ties to the larger turn),
# so its bands are the midpoints between 0°, 45° and 90°: |dpsi| ≥ 67.5° is a 90° turn,
# 22.5°–67.5° a 45° turn; the confidence is ActionSet.confidence; rule R4's small turn is
# ActionSet.small_turn. One definition: the catalog's ``base`` set is the same one (a test
# compares them on a grid).
BASE_ACTIONS = ActionSet("base", VOCABULARY, {"forward": 0.0, "turn_p45": 45.0, "turn_n45": -45.0,
                                              "turn_p90": 90.0, "turn_n90": -90.0})
TURN_SMALL_DEG, TURN_BIG_DEG = (a for a in BASE_ACTIONS.band_edges_deg() if a > 0)


def turn_for(dpsi_deg: float) -> tuple[str, float]:
    """Rule R2: the token for a path segment with heading change dpsi, and a confidence that
    reflects the margin to the nearest band edge (66° is a far less certain ``turn_p45``
    than 45°)."""
    return BASE_ACTIONS.nearest(dpsi_deg)[0], BASE_ACTIONS.confidence(dpsi_deg)
