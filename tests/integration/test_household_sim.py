"""Household scenes in SAPIEN: what is built is what was planned (no rendering here)."""

from __future__ import annotations

import numpy as np
import pytest

from anyuser.sim.household import CATEGORIES, plan_household

pytestmark = pytest.mark.sim


ORIGIN = np.array([0.0, 10.0])  # north of the robots' rooms in the run's one SAPIEN world


@pytest.fixture(scope="module")
def living_room(sim_world):
    scene = next(s for s in (plan_household("living_room", k) for k in range(50))
                 if any(f.kind == "table" for f in s.furniture))
    scene.build(sim_world, origin_xy=tuple(ORIGIN))
    return sim_world, scene


def test_raycast_clearance_under_furniture_matches_the_plan(living_room):
    world, scene = living_room
    for f in scene.obstacles():
        hit = world.raycast((*(ORIGIN + f.center_xy), 0.001), (0, 0, 1), 3.0)
        assert hit is not None, f.name
        expected = f.clearance_m if f.clearance_m > 0 else 0.0
        assert hit[0] + 0.001 == pytest.approx(expected, abs=0.03), f.name


def test_rugs_are_traversable_and_walls_bound_the_room(living_room):
    world, scene = living_room
    rug = next(f for f in scene.furniture if f.kind == "rug")
    hit = world.raycast((*(ORIGIN + rug.center_xy), 2.4), (0, 0, -1), 3.0)
    assert hit is not None and hit[1].name != rug.name  # no collision shape: the floor or furniture
    W, D = scene.room_xy
    hit = world.raycast((*(ORIGIN + np.array([W / 2, D / 2])), 0.5), (1, 0, 0), 20.0)
    assert hit is not None and hit[0] <= W / 2 + 0.01  # the east wall (or furniture before it)


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_builds(sim_world, category):
    k = CATEGORIES.index(category)
    scene = plan_household(category, 3)
    origin = (10.0 * k, 20.0)
    scene.build(sim_world, origin_xy=origin)
    sim_world.step(2)
    # the first obstacle stands where the plan put it, in the room's place in the world
    for f in scene.obstacles()[:1]:
        top = (origin[0] + f.center_xy[0], origin[1] + f.center_xy[1], 3.0)
        hit = sim_world.raycast(top, (0, 0, -1), 3.5)
        assert hit is not None and hit[1].name.startswith(f.name.split("_")[0]), f.name
