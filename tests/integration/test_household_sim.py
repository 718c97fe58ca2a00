"""Household scenes in SAPIEN: what is built is what was planned (no rendering here)."""

from __future__ import annotations

import pytest

from anyuser.sim.household import CATEGORIES, plan_household

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def living_room():
    from anyuser.sim.world import SimWorld

    scene = next(s for s in (plan_household("living_room", k) for k in range(50))
                 if any(f.kind == "table" for f in s.furniture))
    world = SimWorld()
    scene.build(world)
    return world, scene


def test_raycast_clearance_under_furniture_matches_the_plan(living_room):
    world, scene = living_room
    for f in scene.obstacles():
        hit = world.raycast((*f.center_xy, 0.001), (0, 0, 1), 3.0)
        assert hit is not None, f.name
        expected = f.clearance_m if f.clearance_m > 0 else 0.0
        assert hit[0] + 0.001 == pytest.approx(expected, abs=0.03), f.name


def test_rugs_are_traversable_and_walls_bound_the_room(living_room):
    world, scene = living_room
    rug = next(f for f in scene.furniture if f.kind == "rug")
    hit = world.raycast((*rug.center_xy, 2.4), (0, 0, -1), 3.0)
    assert hit is not None and hit[1].name != rug.name  # no collision shape: the floor or furniture
    W, D = scene.room_xy
    hit = world.raycast((W / 2, D / 2, 0.5), (1, 0, 0), 20.0)
    assert hit is not None


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_builds(category):
    from anyuser.sim.world import SimWorld

    world = SimWorld()
    plan_household(category, 3).build(world)
    world.step(2)
