"""Rule R2's bands, its confidence and R4's small turn have one definition: the base action set
(anyuser.specs.ActionSet), which the rules, the prompt, the dataset's labels and the catalog share."""

from __future__ import annotations

import numpy as np

from anyuser.policy import rules
from anyuser.policy.vocab import BASE_ACTIONS, TURN_BIG_DEG, TURN_SMALL_DEG, turn_for


def _r2_as_the_paper_writes_it(d: float) -> tuple[str, float]:
    """The paper's R2 in closed form (|dpsi| ≥ 67.5°: a 90° turn, ≥ 22.5°: 45°), with the margin
    to the nearest band edge over 22.5° as the confidence."""
    a, sign = abs(d), "p" if d >= 0 else "n"
    if a >= 67.5:
        return f"turn_{sign}90", 0.5 + 0.5 * min(1.0, (a - 67.5) / 22.5)
    if a >= 22.5:
        return f"turn_{sign}45", 0.5 + 0.5 * min(1.0, min(a - 22.5, 67.5 - a) / 22.5)
    return "forward", 0.5 + 0.5 * min(1.0, (22.5 - a) / 22.5)


def test_r2_is_the_base_action_sets_nearest_turn_on_a_grid(anyuser_catalog):
    grid = np.concatenate([np.arange(-180.0, 180.25, 0.25), [-67.5, -22.5, 22.5, 67.5]])
    catalog_base = anyuser_catalog.action_set("base")
    assert dict(catalog_base.turns) == dict(BASE_ACTIONS.turns)  # the plugins' turns are the paper's
    for d in grid.tolist():
        token, conf = turn_for(d)
        want_token, want_conf = _r2_as_the_paper_writes_it(d)
        assert token == want_token == catalog_base.nearest(d)[0], d
        assert abs(conf - want_conf) < 1e-12 and abs(conf - catalog_base.confidence(d)) < 1e-12, d
    assert (TURN_SMALL_DEG, TURN_BIG_DEG) == (22.5, 67.5)


def test_r4s_small_turn_is_the_action_sets(anyuser_catalog):
    for acts in (BASE_ACTIONS, anyuser_catalog.action_set("base")):
        assert acts.small_turn(1.0) == ("turn_p45", 45.0) and acts.small_turn(-1.0) == ("turn_n45", -45.0)
    assert rules.BASE_ACTIONS is BASE_ACTIONS


def test_angles_are_wrapped_by_polyline_alone():
    # (issue 24) angle wrapping was written five times with two boundary conventions
    # ([-π, π] by math.remainder, (-π, π] by polyline): every module of the core and of the
    # built-in plugins now calls polyline.wrap_deg / wrap_rad
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    wraps = re.compile(r"math\.remainder\(|%\s*\(?2\s*\*\s*(np|math)\.pi|%\s*math\.tau|%\s*360\b")
    sources = [*(root / "anyuser").rglob("*.py"),
               *(p for p in (root / "plugins").rglob("*.py") if "tests" not in p.parts)]
    found = [f"{p.relative_to(root)}:{i}" for p in sources if p.name != "polyline.py"
             for i, line in enumerate(p.read_text().splitlines(), 1) if wraps.search(line)]
    assert not found, found
