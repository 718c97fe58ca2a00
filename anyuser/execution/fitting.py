"""A drawn route moved within its band where the robot does not fit along it as drawn.

A person draws a route along a wall or past a plant without measuring the robot; the paper
scores the route within a band (minor departures do not fail it). A base whose tool works ahead
of it (the AIDAL's mop, 0.6 m in front) trails the tool along the route: beside furniture its
body or its pads would meet it where the tool itself is free. Before a job runs, each stroke's
route is tried, every 5 cm, with the base trailing the tool along it
(:meth:`anyuser.robot.HasToolAhead.fits_at`, what the robot's translator refuses); where it does not fit,
the route is moved sideways by the least offset that fits, at most a share of the band, tapered
in and out so the tool's path stays smooth. The moved route is kept only where it fits at more
places than the drawn one. Judged from the scene the robot was given, once per job.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from anyuser.polyline import arclength, point_at, sample
from anyuser.robot import Pose2D
from anyuser.sketch import Segment

STEP_M = 0.05  # the route is tried every 5 cm
OFFSET_STEP_M = 0.025  # sideways offsets tried in steps of 2.5 cm…
BAND_SHARE = 0.6  # …up to this share of the adherence band (the rest is the tracking's)
TAPER = 0.5  # the offset changes by at most this many metres per metre along the route

Fits = Callable[[Pose2D], bool]


def poses_along(path: np.ndarray, ahead_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc length, tool points and base headings every :data:`STEP_M`: the base trails the tool
    by ``ahead_m`` on the route (before its start: on the first piece's line), facing the tool."""
    path = np.asarray(path, float)
    cum = arclength(path)
    s, tools = sample(path, STEP_M)
    first = path[1] - path[0]
    u = first / max(float(np.hypot(*first)), 1e-12)
    bases = np.array([point_at(path, t - ahead_m, cum) if t >= ahead_m else path[0] - (ahead_m - t) * u
                      for t in s])
    d = tools - bases
    heads = np.arctan2(d[:, 1], d[:, 0])
    return s, tools, heads


def _fits(fits: Fits, tool: np.ndarray, head: float, ahead_m: float) -> bool:
    c, sn = math.cos(head), math.sin(head)
    return bool(fits(Pose2D(float(tool[0] - ahead_m * c), float(tool[1] - ahead_m * sn), float(head))))


def misfits(path: np.ndarray, fits: Fits, ahead_m: float) -> int:
    """How many of the route's 5 cm points the robot does not fit at, trailing its tool."""
    _, tools, heads = poses_along(path, ahead_m)
    return sum(not _fits(fits, p, h, ahead_m) for p, h in zip(tools, heads, strict=True))


def fit_route(path: np.ndarray, fits: Fits, *, ahead_m: float, band_m: float) -> np.ndarray | None:
    """The route moved sideways where the robot does not fit along it (module docstring); None
    when it fits everywhere as drawn or no move makes it fit at more places."""
    path = np.asarray(path, float)
    if len(path) < 2 or float(arclength(path)[-1]) < STEP_M:
        return None
    s, tools, heads = poses_along(path, ahead_m)
    normals = np.column_stack([-np.sin(heads), np.cos(heads)])
    ok = np.array([_fits(fits, p, h, ahead_m) for p, h in zip(tools, heads, strict=True)])
    if ok.all():
        return None
    limit = BAND_SHARE * band_m
    steps = np.arange(OFFSET_STEP_M, limit + 1e-9, OFFSET_STEP_M)
    tries = [x for d in steps for x in (d, -d)]
    want = np.zeros(len(s))
    for k in np.flatnonzero(~ok):
        want[k] = next((o for o in tries if _fits(fits, tools[k] + o * normals[k], heads[k], ahead_m)), 0.0)
    if not np.any(want):
        return None
    # the largest needed offset nearby, tapered: a need at a tool point holds over the tool's
    # distance behind it too (where the base trails, moved with the tool), then each point takes
    # the strongest of the needs around it less TAPER per metre away
    offset = np.zeros(len(s))
    for k in np.flatnonzero(want):
        away = np.maximum(0.0, np.maximum(s[k] - ahead_m - s, s - s[k]))
        reach = np.abs(want[k]) - TAPER * away
        stronger = reach > np.abs(offset)
        offset[stronger] = np.sign(want[k]) * reach[stronger]
    moved = tools + offset[:, None] * normals
    moved = np.vstack([moved, path[-1:] + offset[-1] * normals[-1]]) if s[-1] < arclength(path)[-1] - 1e-6 \
        else moved
    if misfits(moved, fits, ahead_m) >= int((~ok).sum()):
        return None
    return moved


def fit_strokes(segs: Sequence[Segment], fits: Fits, *, ahead_m: float, band_m: float) -> list[Segment]:
    """Every stroke's path segments with their ground moved as :func:`fit_route` moves the
    stroke's route (areas and strokes that fit as drawn unchanged); each segment keeps its own
    share of the moved route (its piece between the same arc lengths)."""
    out = list(segs)
    strokes: dict[int, list[int]] = {}
    for j, sg in enumerate(segs):
        if sg.is_path and sg.ground is not None and len(sg.ground) >= 2:
            strokes.setdefault(sg.stroke, []).append(j)
    for idx in strokes.values():
        parts = [np.asarray(segs[j].ground, float) for j in idx]
        route = np.vstack([parts[0], *(p[1:] for p in parts[1:])])
        moved = fit_route(route, fits, ahead_m=ahead_m, band_m=band_m)
        if moved is None:
            continue
        # each segment's piece: between the arc lengths its ends have on the drawn route
        ends = np.cumsum([0.0, *(float(arclength(p)[-1]) for p in parts)])
        total, mcum = ends[-1], arclength(moved)
        scale = float(mcum[-1]) / total if total > 0 else 1.0
        for j, a, b in zip(idx, ends[:-1], ends[1:], strict=True):
            lo, hi = a * scale, b * scale
            inner = moved[(mcum > lo) & (mcum < hi)]
            piece = np.vstack([point_at(moved, lo, mcum), *inner, point_at(moved, hi, mcum)])
            out[j] = replace(segs[j], ground=piece, length_m=float(arclength(piece)[-1]))
    return out
