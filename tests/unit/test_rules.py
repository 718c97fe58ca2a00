from __future__ import annotations

from dataclasses import replace

import pytest

from anyuser.policy import DecisionContext, get_policy
from anyuser.policy.prompt import RULES, build_prompt, describe_input
from anyuser.policy.rules import RulesPolicy
from anyuser.policy.vocab import VOCABULARY
from anyuser.sketch import Sketch, segment_sketch
from tests.conftest import densify

BASE = segment_sketch(Sketch.from_points(800, 600, [densify([(100, 300), (150, 300)])])).segments[0]


def path(dpsi: float):
    return replace(BASE, dpsi_deg=dpsi)


OFF = DecisionContext(perception=False)
ON = DecisionContext(perception=True)


def decide(seg, ctx=OFF):
    return RulesPolicy().decide(seg, ctx)


def test_rule1_area_or_closed_covers():
    area = replace(BASE, is_area=True, is_closed=True, is_path=False)
    assert decide(area).macro == "cover_area" and decide(area).rule == "R1"
    closed = replace(BASE, is_closed=True)
    assert decide(closed).macro == "cover_area"
    assert decide(area, DecisionContext(True, True, None)).macro == "cover_area"


@pytest.mark.parametrize(("dpsi", "macro"), [
    (0, "forward"), (22.4, "forward"), (-22.4, "forward"), (22.5, "turn_p45"), (-22.5, "turn_n45"),
    (45, "turn_p45"), (67.4, "turn_p45"), (67.5, "turn_p90"), (-67.5, "turn_n90"), (90, "turn_p90"),
    (-179, "turn_n90"), (120, "turn_p90"),
])
def test_rule2_turn_bands(dpsi, macro):
    d = decide(path(dpsi))
    assert d.macro == macro and d.rule == "R2"
    assert 0.5 <= d.confidence <= 1.0


def test_confidence_is_lower_near_a_boundary():
    assert decide(path(66.0)).confidence < decide(path(45.0)).confidence


def test_rule3_perception_off_ignores_obstacles():
    d = decide(path(0), DecisionContext(False, True, 0.1))
    assert d.macro == "forward" and d.rule == "R3"


def test_rule4_obstacle_cases():
    assert decide(path(0), DecisionContext(True, True, None)).macro == "check_under"
    low = DecisionContext(True, True, 0.4, 1.0)
    assert decide(path(0), low).macro in {"turn_p45", "turn_n45"}
    assert decide(path(-5), low).macro == "turn_n45"
    assert decide(path(80), low).macro == "turn_p90"
    high = DecisionContext(True, True, 1.2, 1.0)
    assert decide(path(0), high).macro == "forward"
    assert decide(path(30), high).macro == "turn_p45"
    assert decide(path(0), DecisionContext(True, False, None)).macro == "forward"


def test_rules_only_answer_vocabulary_tokens():
    for dpsi in range(-180, 181, 7):
        for ctx in (OFF, ON, DecisionContext(True, True, None), DecisionContext(True, True, 0.2)):
            assert decide(path(dpsi), ctx).macro in VOCABULARY


def test_prompt_variants_and_registry():
    zero, one = build_prompt("zero_shot"), build_prompt("one_shot")
    for r in RULES:
        assert f"{r.id}. {r.text}" in zero
    assert "Example." in one and "Example." not in zero
    assert all(tok in zero for tok in VOCABULARY)
    assert "eta=1" in describe_input(False, False, 10.0, 0.3, 0, ON)
    assert get_policy("rules").name == "rules"
