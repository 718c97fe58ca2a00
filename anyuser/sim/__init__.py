"""SAPIEN simulation: one world wrapper, cameras, seeded scene builders, and the planar tool
translator table robots share (:class:`PlanarToolTranslator`, and :class:`PlanarToolRobot`, the
robot whose primitives are its active translator's).

Importing this package does not import SAPIEN; :class:`SimWorld` does when created.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "CameraPhotos": "anyuser.sim.world",
    "SimCamera": "anyuser.sim.world",
    "SimWorld": "anyuser.sim.world",
    "PlanarToolLimits": "anyuser.sim.planar",
    "PlanarToolRobot": "anyuser.sim.planar",
    "PlanarToolTranslator": "anyuser.sim.planar",
    "Translator": "anyuser.sim.planar",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(name)
