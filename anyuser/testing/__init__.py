"""Test support shipped with the core: a kinematic robot, fixtures and contract tests.

``anyuser.testing.kinematic`` has the kinematic planar robot (box obstacles, simulated
range sensing) used to test the executor and macros without a simulator.
``anyuser.testing.fixtures`` is a pytest plugin (auto-loaded) with fresh-catalog
fixtures; ``anyuser.testing.contracts`` has contract tests robot plugins reuse.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Box", "KinematicRobot"]


def __getattr__(name: str) -> Any:
    # Lazy, so the entry point anyuser.testing.plugin stays cheap to import.
    if name in __all__:
        from anyuser.testing import kinematic

        return getattr(kinematic, name)
    raise AttributeError(name)
