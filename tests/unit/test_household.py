from __future__ import annotations

import pytest

from anyuser.sim.household import CATEGORIES, plan_household


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_plans_deterministically(category):
    a, b = plan_household(category, 7), plan_household(category, 7)
    assert a == b
    assert a.furniture, "a room with nothing in it"
    c = plan_household(category, 8)
    assert c != a
    room = a.room.buffer(1e-6)
    for f in a.furniture:
        assert room.contains(f.footprint)
    solid = [f.footprint for f in a.obstacles()]
    for i, p in enumerate(solid):
        for q in solid[i + 1:]:
            assert not p.intersects(q)
    from shapely import Point

    assert not any(f.footprint.intersects(Point(a.robot_start[:2]).buffer(0.3)) for f in a.obstacles())


def test_clearances_span_the_papers_range():
    clearances = sorted({round(f.clearance_m, 2) for cat in CATEGORIES for s in range(6)
                         for f in plan_household(cat, s).furniture if f.clearance_m > 0})
    assert clearances[0] <= 0.2 and clearances[-1] >= 1.0
    kinds = {f.kind for cat in CATEGORIES for s in range(6) for f in plan_household(cat, s).furniture}
    assert {"table", "bed", "cabinet", "chair", "sofa", "rug", "plant", "pet_bed", "power_strip",
            "stairs", "counter", "desk"} <= kinds
    ambients = [plan_household(c, s).ambient for c in CATEGORIES for s in range(6)]
    assert min(ambients) < 0.25 and max(ambients) > 0.55


def test_clearance_lookup():
    scene = next(plan_household("living_room", s) for s in range(50)
                 if any(f.kind == "table" for f in plan_household("living_room", s).furniture))
    table = next(f for f in scene.furniture if f.kind == "table")
    assert scene.clearance_at(table.center_xy) == pytest.approx(table.clearance_m)
    assert scene.clearance_at(scene.robot_start[:2]) is None
    with pytest.raises(ValueError, match="known"):
        plan_household("garage", 0)
