"""SAPIEN simulation: one world wrapper, cameras, and seeded scene builders.

Importing this package does not import SAPIEN; :class:`SimWorld` does when created.
"""

from __future__ import annotations

from typing import Any

__all__ = ["SimCamera", "SimWorld"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from anyuser.sim import world

        return getattr(world, name)
    raise AttributeError(name)
