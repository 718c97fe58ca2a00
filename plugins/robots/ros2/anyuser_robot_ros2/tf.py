"""The tf tree as far as AnyUser needs it: the latest transform of each frame to its parent (from
``/tf`` and ``/tf_static``), and chains of them composed."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np


def matrix(t: Any) -> np.ndarray:
    """4×4 of a geometry_msgs/msg/Transform."""
    from scipy.spatial.transform import Rotation

    q = t.rotation
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    T[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
    return T


class TfBuffer:
    """Latest ``T_parent_child`` per child frame; :meth:`lookup` composes a chain."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._up: dict[str, tuple[str, Any]] = {}

    def on_tf(self, msg: Any) -> None:
        """A tf2_msgs/msg/TFMessage callback."""
        with self._lock:
            for t in msg.transforms:
                self._up[t.child_frame_id.lstrip("/")] = (t.header.frame_id.lstrip("/"), t.transform)

    def lookup(self, parent: str, child: str) -> np.ndarray | None:
        """``T_parent_child``, composed along the tree from ``child`` up to ``parent`` (None when
        ``child`` does not reach ``parent``)."""
        T = np.eye(4)
        frame = child
        with self._lock:
            for _ in range(64):  # deeper than any robot's tree: a cycle ends here
                if frame == parent:
                    return T
                if frame not in self._up:
                    return None
                frame, t = self._up[frame]
                T = matrix(t) @ T
        return None
