"""pytest plugin (entry point ``pytest11``): fixtures for testing AnyUser and its plugins."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from anyuser.plugins import Catalog, reset_catalog


@pytest.fixture
def anyuser_catalog() -> Iterator[Catalog]:
    """A fresh catalog from a fresh plugin manager over the installed entry points."""
    reset_catalog()
    yield Catalog.load()
    reset_catalog()


@pytest.fixture
def make_catalog() -> Callable[..., Catalog]:
    """Build catalogs from given plugin objects: ``make_catalog(("name", module), ...)``."""

    def make(*plugins: tuple[str, Any], entry_points: bool = False) -> Catalog:
        return Catalog.load(entry_points=entry_points, plugins=plugins)

    return make


@pytest.fixture(scope="session")
def sim_world() -> Any:
    """One SAPIEN world, so one rendering scene, for the whole test run. Robots and scenes
    are built in it at places of their own (``origin_xy``)."""
    from anyuser.sim.world import SimWorld

    world = SimWorld(timestep_s=1 / 240)
    world.add_ground()
    return world
