"""Procedural textures: seeded, in physical units, never repeating a plank or a tile."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from anyuser.sim.textures import MAKERS, make


@pytest.mark.parametrize("kind", sorted(MAKERS))
def test_same_seed_same_texture_other_seed_other_texture(kind):
    a = make(kind, 1, (1.2, 0.8), (0.6, 0.5, 0.4))
    b = make(kind, 1, (1.2, 0.8), (0.6, 0.5, 0.4))
    c = make(kind, 2, (1.2, 0.8), (0.6, 0.5, 0.4))
    assert a.rgb.dtype == np.uint8 and a.rgb.shape[2] == 3 and not a.rgb.flags.writeable
    assert np.array_equal(a.rgb, b.rgb) and not np.array_equal(a.rgb, c.rgb)
    assert a.size_m == (1.2, 0.8)
    h, w = a.rgb.shape[:2]
    assert abs(w / h - 1.5) < 0.05  # the texture's aspect is the surface's
    assert a.rgb.std() > 2.0  # not a flat colour


def test_large_floors_are_capped_at_2048_px_a_side():
    t = make("concrete", 3, (12.0, 6.0), (0.6, 0.6, 0.6))
    assert max(t.rgb.shape[:2]) <= 2048


def test_no_two_planks_alike():
    t = make("wood", 4, (2.0, 2.0), (0.6, 0.45, 0.3), plank_m=(0.1, 0.1)).rgb.astype(float).mean(axis=2)
    rows = t.shape[0] // 20  # 20 planks of 0.1 m
    planks = [t[i * rows + 3:(i + 1) * rows - 3, :400] for i in range(19)]
    for a, b in itertools.pairwise(planks):
        assert np.abs(a[: b.shape[0]] - b[: a.shape[0]]).mean() > 2.0
