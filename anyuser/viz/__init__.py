"""Pictures users look at: plan overlays on the photo (:mod:`~anyuser.viz.plots`),
top-down sketched-vs-executed plots, and rerun recordings (:mod:`~anyuser.viz.recording`).

Names resolve lazily: matplotlib and rerun load only when a picture is drawn.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {"plan_overlay": "anyuser.viz.plots", "topdown_plot": "anyuser.viz.plots",
         "macro_color": "anyuser.viz.plots", "write_recording": "anyuser.viz.recording"}
__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'anyuser.viz' has no attribute {name!r}")
