"""AnyUser: instruct household robots by drawing on a photo.

The public API. Names resolve lazily so that importing ``anyuser`` (and listing
plugins) stays instant.
"""

from __future__ import annotations

import importlib
from typing import Any

from anyuser.errors import AnyuserError, PluginError, ValidationError
from anyuser.hookspecs import hookimpl
from anyuser.specs import EncoderSpec, MacroSpec, RobotSpec

__version__ = "0.1.0"

_LAZY = {
    "Sketch": "anyuser.sketch",
    "Segment": "anyuser.sketch",
    "Segmentation": "anyuser.sketch",
    "SegmentationConfig": "anyuser.sketch",
    "segment_sketch": "anyuser.sketch",
    "CameraModel": "anyuser.camera",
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
    "ExecutionResult": "anyuser.executor",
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

__all__ = ["AnyuserError", "EncoderSpec", "MacroSpec", "PluginError", "RobotSpec",
           "ValidationError", "__version__", "hookimpl", *sorted(_LAZY)]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'anyuser' has no attribute {name!r}")
