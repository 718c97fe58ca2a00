"""Angle wrapping has one definition (anyuser.polyline), the same for floats and arrays, used by
the segmenter, the executor, the macros, the dataset's labels and the scorer."""

from __future__ import annotations

import math

import numpy as np

from anyuser import macro, sketch
from anyuser.polyline import wrap_deg, wrap_rad


def test_wrapping_lands_in_the_half_open_interval_on_a_grid_with_its_boundaries():
    a = np.concatenate([np.linspace(-1080.0, 1080.0, 4321), [-540.0, -180.0, 180.0, 540.0, 0.0, -0.0]])
    w = wrap_deg(a)
    assert (w > -180.0).all() and (w <= 180.0).all()
    assert np.allclose(np.cos(np.radians(w)), np.cos(np.radians(a)), atol=1e-12)
    assert np.allclose(np.sin(np.radians(w)), np.sin(np.radians(a)), atol=1e-12)
    assert wrap_deg(180.0) == 180.0 and wrap_deg(-180.0) == 180.0 and wrap_deg(540.0) == 180.0
    # a float and an array give the same numbers
    assert [wrap_deg(float(x)) for x in a] == w.tolist()
    r = np.radians(a)
    wr = wrap_rad(r)
    assert (wr > -math.pi).all() and (wr <= math.pi).all()
    assert [wrap_rad(float(x)) for x in r] == wr.tolist()
    assert wrap_rad(math.pi) == math.pi and wrap_rad(-math.pi) == math.pi


def test_every_module_uses_the_one_definition():
    assert sketch.wrap_deg is wrap_deg and macro.wrap_rad is wrap_rad
    from anyuser.benchmark import metrics
    from anyuser.dataset import intents
    from anyuser.sketch import segment

    assert segment.wrap_deg is metrics.wrap_deg is wrap_deg
    assert intents.wrap_rad is wrap_rad
