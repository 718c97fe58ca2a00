"""AnyUser: instruct household robots by drawing on a photo.

The public API. Names resolve lazily so that importing ``anyuser`` (and listing
plugins) stays instant.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import warnings
from typing import Any

from anyuser.errors import AnyuserError, PluginError, ValidationError
from anyuser.hookspecs import hookimpl
from anyuser.specs import CommandSpec, EncoderSpec, MacroSpec, RobotSpec

__version__ = "0.1.0"

_LAZY = {
    "Sketch": "anyuser.sketch",
    "Segment": "anyuser.sketch",
    "Segmentation": "anyuser.sketch",
    "SegmentationConfig": "anyuser.sketch",
    "segment_sketch": "anyuser.sketch",
    "CameraModel": "anyuser.grounding.camera",
    "Job": "anyuser.wire",
    "parse_job": "anyuser.wire",
    "parse_sketch": "anyuser.wire",
    "ExecutionParams": "anyuser.params",
    "Pose2D": "anyuser.robot",
    "Robot": "anyuser.robot",
    "Macro": "anyuser.macro",
    "MacroContext": "anyuser.macro",
    "MacroOutcome": "anyuser.macro",
    "Executor": "anyuser.executor",
    "ExecutionResult": "anyuser.execution.executor",
    "get_policy": "anyuser.policy",
    "get_robots": "anyuser.plugins",
    "get_macros": "anyuser.plugins",
    "get_encoders": "anyuser.plugins",
    "plan": "anyuser.pipeline",
    "run_job": "anyuser.pipeline",
    "Client": "anyuser.service.client",
    "Worker": "anyuser.service.worker",
    "WorkerConfig": "anyuser.service.worker",
}

__all__ = ["AnyuserError", "CommandSpec", "EncoderSpec", "MacroSpec", "PluginError", "RobotSpec",
           "ValidationError", "__version__", "hookimpl", *sorted(_LAZY)]


# Modules that moved into packages (0.2): their old paths import the new module, with a
# DeprecationWarning, for one release (removed in 0.3). (anyuser.job: the wire messages' first home.)
MOVED = {
    "anyuser.segmenter": "anyuser.sketch.segment",
    "anyuser.pen": "anyuser.sketch.pen",
    "anyuser.arrowhead": "anyuser.sketch.arrowhead",
    "anyuser.sweep": "anyuser.sketch.sweep",
    "anyuser.camera": "anyuser.grounding.camera",
    "anyuser.homography": "anyuser.grounding.homography",
    "anyuser.registration": "anyuser.grounding.registration",
    "anyuser.executor": "anyuser.execution.executor",
    "anyuser.proxy": "anyuser.execution.proxy",
    "anyuser.detour": "anyuser.execution.detour",
    "anyuser.detouring": "anyuser.execution.detouring",
    "anyuser.observation": "anyuser.execution.observation",
    "anyuser.outcome": "anyuser.execution.outcome",
    "anyuser.job": "anyuser.wire",
}


class _Moved(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """``import anyuser.camera`` gives :mod:`anyuser.grounding.camera` itself (one module, not a
    copy: its classes are the same objects), saying where it lives now."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> Any:
        warnings.warn(f"{spec.name} is deprecated: import {MOVED[spec.name]}", DeprecationWarning,
                      stacklevel=3)
        return importlib.import_module(MOVED[spec.name])

    def exec_module(self, module: Any) -> None:
        # the module it stands for is imported already; the import system gave it the old
        # name's spec: give it back its own
        own = importlib.machinery.PathFinder.find_spec(module.__name__, _parent_path(module.__name__))
        if own is not None:
            module.__spec__ = own
            module.__loader__ = own.loader


def _parent_path(name: str) -> Any:
    return sys.modules[name.rpartition(".")[0]].__path__


if not any(isinstance(f, _Moved) for f in sys.meta_path):
    sys.meta_path.insert(0, _Moved())


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'anyuser' has no attribute {name!r}")
