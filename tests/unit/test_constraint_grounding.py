"""The learned policy's words' constraint, from the network's mask to keep-out polygons."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from anyuser.policy.learned import _other_halves, cell_rectangles


@settings(max_examples=200, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_cell_rectangles_tile_exactly_the_true_cells(cells):
    back = np.zeros_like(cells)
    for i0, i1, j0, j1 in cell_rectangles(cells):
        assert i0 < i1 and j0 < j1 and not back[i0:i1, j0:j1].any()
        back[i0:i1, j0:j1] = True
    assert (back == cells).all()


def _seg(square):
    area = SimpleNamespace(is_area=True, points=np.asarray(square, float))
    return SimpleNamespace(width=640, height=480, segments=[area])


def test_only_the_left_half_keeps_out_the_right_half_of_the_drawn_area():
    square = [(200, 100), (440, 100), (440, 340), (200, 340)]
    g = 16
    mask = np.zeros((g, g))
    mask[4:8, 5:8] = 0.9  # the network favours a patch in the area's left part
    rings, grounded = _other_halves(_seg(square), mask)
    assert grounded and len(rings) == 1
    out = shapely.Polygon(rings[0])
    area = shapely.Polygon(square)
    # exactly the right half: the kept patch is not in it (a ring with the kept patch as its hole,
    # read as its exterior alone, kept out everything before)
    assert abs(out.area - area.area / 2) < 1.0 and out.bounds[0] >= 319.0


def test_a_mask_that_keeps_nothing_of_the_area_grounds_nothing():
    square = [(200, 100), (440, 100), (440, 340), (200, 340)]
    rings, grounded = _other_halves(_seg(square), np.full((16, 16), 0.01))
    assert rings == [] and not grounded
