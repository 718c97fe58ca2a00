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


def _arrow_sketch(turns_deg: list[float], last_leg_px: float = 160.0):
    """A path of straight legs (160 px, the last ``last_leg_px``) turning by ``turns_deg`` between
    them (image y down), with a caret arrowhead drawn after it."""
    import math

    from anyuser.sketch import Sketch
    from tests.conftest import densify

    vertices, h = [np.array([120.0, 400.0])], 0.0
    for i, t in enumerate([0.0, *turns_deg]):
        h += math.radians(t)
        leg_px = last_leg_px if i == len(turns_deg) else 160.0
        vertices.append(vertices[-1] + leg_px * np.array([math.cos(h), -math.sin(h)]))
    tip, back = vertices[-1], h + math.pi
    barbs = [tip + 40 * np.array([math.cos(back + s), -math.sin(back + s)]) for s in (0.5, -0.5)]
    strokes = [densify([tuple(v) for v in vertices], 4.0),
               densify([tuple(barbs[0]), tuple(tip), tuple(barbs[1])], 4.0)]
    return Sketch.from_points(1000, 800, strokes)


def test_r7_is_one_definition_for_the_rules_the_network_and_the_evaluation():
    # (issue 24) "straight arrow" was written twice: the executor's headings against the chord, the
    # network's inputs and `model eval --policy rules` cumulative turns against their mean
    import itertools

    from anyuser.model.inputs import live_segments, stroke_flags
    from anyuser.sketch import segment_sketch
    from anyuser.sketch.sweep import SWEEP_MAX_TURN_DEG, is_straight, is_straight_arrow, straight_arrows

    checked = 0
    grid = itertools.chain(([t] for t in range(-60, 61, 10)),
                           ([a, b] for a in range(-40, 41, 20) for b in range(-40, 41, 20)))
    for turns, last in itertools.product(list(grid), (60.0, 160.0)):
        seg = segment_sketch(_arrow_sketch([float(t) for t in turns], last))
        paths = [s for s in seg.segments if s.is_path]
        if not paths or paths[-1].arrowhead is None:
            continue  # (a sketch the reader took for no arrow: nothing to compare)
        checked += 1
        flags = stroke_flags(live_segments(seg))
        k = paths[-1].stroke
        segs = [s for s in seg.segments if s.stroke == k]
        arrow, straight = flags[k]
        assert arrow and straight == is_straight_arrow(segs) == (k in straight_arrows(seg)), turns
        assert straight == is_straight([s.dpsi_deg for s in segs[1:]]), turns
    assert checked >= 50
    assert is_straight([SWEEP_MAX_TURN_DEG * 2]) and not is_straight([SWEEP_MAX_TURN_DEG * 2 + 1])
    assert not is_straight([40.0, 40.0]) and is_straight([10.0, -10.0, 10.0])
