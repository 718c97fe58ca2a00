"""The learned policy's words' constraint, from the network's mask to keep-out polygons."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from anyuser.policy.learned import _other_halves, cell_rectangles
from anyuser.policy.sides import kept_side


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


def test_the_side_the_words_name_is_kept_whatever_the_mask_favours():
    # the shipped network's mask covers the whole drawn area whichever side the words name
    # (12 of 14 dev tasks kept out the wrong half): the named side decides, the mask cannot
    square = [(200, 100), (440, 100), (440, 340), (200, 340)]
    mask = np.zeros((16, 16))
    mask[4:8, 5:8] = 0.9  # favours the left part
    for side, keeps_x in (("right", (319.0, 441.0)), ("bottom", None)):
        rings, grounded = _other_halves(_seg(square), mask, side)
        out = shapely.Polygon(rings[0])
        assert grounded and abs(out.area - shapely.Polygon(square).area / 2) < 1.0
        if keeps_x:  # "the right half": the left half is kept out
            assert out.bounds[2] <= 321.0
        else:  # "the lower half": the top half is kept out
            assert out.bounds[3] <= 221.0
    # a named side grounds even where the mask keeps nothing of the area
    rings, grounded = _other_halves(_seg(square), np.full((16, 16), 0.01), "left")
    assert grounded and shapely.Polygon(rings[0]).bounds[0] >= 319.0


@pytest.mark.parametrize("text, side", [
    ("mop this patch, keep to the right half", "right"),
    ("only do the left part", "left"),
    ("the left-hand side only", "left"),
    ("clean it, but not the left side", "right"),
    ("skip the right half", "left"),
    ("everything except the upper half", "bottom"),
    ("leave the top alone", "bottom"),
    ("just the near half", "bottom"),
    ("scrub right here, only the left half", "left"),
    ("go over it but only the right half", "right"),
    ("the left half, then the right half", None),  # two sides: the words do not say one
    ("mop right there", None),
    ("mop all of it", None),
    (None, None),
])
def test_the_side_the_words_keep(text, side):
    assert kept_side(text) == side
