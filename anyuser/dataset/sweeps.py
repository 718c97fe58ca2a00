"""Sweeping arrows on a table top: "wipe this part, this way", drawn as one straight arrow.

A sweep's intended region is the band the arrow spans (:func:`anyuser.sketch.sweep.sweep_region`,
docs/formats.md "Sweeping arrows"), clipped to the free top: the table minus what stands on it.
Every segment of the arrow is labelled ``cover_area``. A tabletop path the user meant with no
corner and drew with an arrowhead is the same drawing, so it is a sweep too: on a table, a
straight arrow means a sweep (the rules policy's rule R7, which the learned model learns from
these labels). Sweeps are drawn on the tabletop scenes and on tables and desks in the household
rooms, photographed from where one stands in the room (a robot's head camera sees them so too):
the photo of a room does not by itself say which plane the sketch is on; its grounding does.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from anyuser.dataset.intents import Intent, Space
from anyuser.sketch.sweep import sweep_region

SWEEP_LENGTH_M = (0.18, 0.45)  # the arrow's length on a table top
SWEEP_TOOL_M = 0.10  # the narrowest band (a pad's width); the band is half the arrow's length wide
MIN_ON_TOP = 0.5  # the band's share that must lie on the free top (else the arrow means little)
TOP_KINDS = ("table", "desk")  # household furniture whose top is a work plane for a sweep
ROOM_TOP_SHARE = 0.12  # household tasks that are a sweep on a table in the room, photographed there


def band_region(path: np.ndarray, free_top: Any) -> tuple[Any, Any] | None:
    """(the band's outline, the band clipped to the free top), or None where little is left."""
    band = shapely.Polygon(sweep_region(np.asarray(path, float), SWEEP_TOOL_M).outline)
    region = band.intersection(free_top)
    if region.is_empty or region.area < MIN_ON_TOP * band.area:
        return None
    return band, region


def sample_sweep(space: Space, rng: np.random.Generator, free_top: Any) -> Intent | None:
    """A straight arrow over the table top, in free visible space, and the band it sweeps."""
    for _ in range(40):
        c = space.random_point(rng)
        if c is None:
            return None
        a = rng.uniform(-math.pi, math.pi)
        half = rng.uniform(*SWEEP_LENGTH_M) / 2 * np.array([math.cos(a), math.sin(a)])
        p0, p1 = c - half, c + half
        if not space.ok_segment(p0, p1):
            continue
        path = np.array([p0, p1])
        got = band_region(path, free_top)
        if got is not None:
            return Intent("sweep", path=path, region=got[1], drawn_region=got[0], corners=0)
    return None


def as_sweep(intent: Intent, free_top: Any) -> Intent | None:
    """A cornerless tabletop path drawn with an arrowhead, as the sweep it reads as (None: its
    band hardly lies on the top; the drawing is then redrawn)."""
    assert intent.path is not None
    got = band_region(intent.path, free_top)
    if got is None:
        return None
    return Intent("sweep", path=intent.path, region=got[1], drawn_region=got[0], corners=0)


def room_top(kind: str, scene: Any, rng: np.random.Generator) -> Any:
    """A table or desk in a household room whose top this task's sweep is drawn on (a share of
    :data:`ROOM_TOP_SHARE` of the tasks of rooms that have one), else None."""
    if kind == "tabletop" or rng.random() >= ROOM_TOP_SHARE:
        return None
    tops = [f for f in scene.furniture if f.kind in TOP_KINDS and f.clearance_m > 0]
    return tops[int(rng.integers(len(tops)))] if tops else None


def top_viewpoint(top: Any, scene: Any, rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Someone (or a robot's head camera) in the room looking down at a table top: eye 1.1–1.7 m
    high, 0.7–1.6 m from its middle, where one can stand."""
    stand = scene.room.buffer(-0.3)
    for f in scene.obstacles():
        stand = stand.difference(f.footprint.buffer(0.2))
    c = top.footprint.centroid
    for _ in range(30):
        a, d = rng.uniform(-math.pi, math.pi), rng.uniform(0.7, 1.6)
        eye = np.array([c.x + d * math.cos(a), c.y + d * math.sin(a)])
        if stand.contains(shapely.Point(eye)):
            target = np.array([c.x, c.y, top.height_m]) + np.r_[rng.normal(0, 0.08, 2), 0]
            return np.array([*eye, rng.uniform(1.1, 1.7)]), target, rng.uniform(50, 70)
    return None
