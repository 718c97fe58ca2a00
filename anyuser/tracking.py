"""A tool ahead of a differential drive's axle, taken along a path (:class:`anyuser.robot.HasToolAhead`).

A point ``L`` ahead of the axle of a differential drive can be put anywhere: turn the base in
place to face the point's next target ``T``, then drive until the point is on it. After a turn
by ``φ`` and a step ``d`` the tool is at ``B + (L + d)·h(θ + φ)`` (``B`` the base, ``h`` the unit
heading), so ``φ`` = the bearing of ``T − B`` minus the heading and ``d = |T − B| − L`` land it
exactly on ``T``. On a straight path ``φ`` is nought; at a corner the base swings in behind the
tool (a tractrix) while the tool keeps to the path, so the base cuts the corner and its heading
follows the new direction within about two tool distances. A target closer to the base than
``L`` (a path doubling back) makes ``d`` negative: the base backs up.

Pure geometry: the macros (:func:`anyuser.macro.follow_segment`) run it on the primitives.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from anyuser.polyline import arclength, point_at, wrap_rad

XY = Sequence[float] | np.ndarray  # a point on the work plane (metres)


def tool_xy(pose_xy: XY, yaw_rad: float, ahead_m: float) -> np.ndarray:
    """Where the tool is: ``ahead_m`` along the heading from the pose point."""
    return np.array([pose_xy[0] + ahead_m * math.cos(yaw_rad), pose_xy[1] + ahead_m * math.sin(yaw_rad)])


def aim(pose_xy: XY, yaw_rad: float, target_xy: XY, ahead_m: float,
        ) -> tuple[float, float]:
    """The turn in place (rad, CCW) and the step along the new heading (m, negative: back) that
    put a tool ``ahead_m`` ahead of the pose point on ``target_xy``."""
    dx, dy = target_xy[0] - pose_xy[0], target_xy[1] - pose_xy[1]
    dist = math.hypot(dx, dy)
    if dist < 1e-9:  # the target under the base: no turn reaches it; back off along the heading
        return 0.0, -ahead_m
    turn = math.atan2(dy, dx) - yaw_rad
    return wrap_rad(turn), dist - ahead_m


def base_path(pose_xy: XY, tool_path: np.ndarray, ahead_m: float, step_m: float) -> np.ndarray:
    """The base's path while the tool goes along ``tool_path`` (N×2, from the tool), as
    :func:`aim` drives it step by step: each base point is ``ahead_m`` behind the tool's next
    target, on the line from the base before. What a corridor check sweeps the footprint along."""
    tool_path = np.asarray(tool_path, float)
    b = np.asarray(pose_xy, float)[:2].copy()
    out = [b.copy()]
    if len(tool_path) < 2:
        return np.array(out)
    cum = arclength(tool_path)
    n = max(1, math.ceil(float(cum[-1]) / max(step_m, 1e-3)))
    for k in range(1, n + 1):
        t = point_at(tool_path, float(cum[-1]) * k / n, cum)
        v = t - b
        dist = float(np.hypot(*v))
        if dist > 1e-9:
            b = t - ahead_m * v / dist
        out.append(b.copy())
    return np.array(out)


def set_back(path: np.ndarray, ahead_m: float) -> np.ndarray:
    """Where the base stands for the tool to be on each point of ``path`` heading along it: each
    point moved back along the path's direction there (a detour rejoins a stroke with its tool on it)."""
    path = np.asarray(path, float)
    if ahead_m <= 0 or len(path) < 2:
        return path
    d = np.diff(path, axis=0)
    d = np.vstack([d, d[-1:]])
    n = np.hypot(d[:, 0], d[:, 1])[:, None]
    return path - ahead_m * np.divide(d, n, out=np.zeros_like(d), where=n > 1e-12)
