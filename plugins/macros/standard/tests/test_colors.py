"""The macro colours are told apart with the common colour-vision deficiencies: simulated with
Machado et al. (2009) at full severity (colorspacious), every two colours of one action
resolution, and the keep-out red, stay apart in CAM02-UCS."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from colorspacious import cspace_convert

from anyuser.plugins import Catalog
from anyuser.viz.plots import NO_GO

MIN_DELTA_E = 12.0  # CAM02-UCS: well above a just-noticeable difference (~1–2) on a thin line
VISION = [None, "deuteranomaly", "protanomaly", "tritanomaly"]


def _seen(rgb: tuple[int, int, int], cvd: str | None) -> np.ndarray:
    x = np.asarray(rgb, float) / 255
    if cvd is not None:
        x = np.clip(cspace_convert(x, {"name": "sRGB1+CVD", "cvd_type": cvd, "severity": 100}, "sRGB1"), 0, 1)
    return cspace_convert(x, "sRGB1", "CAM02-UCS")


@pytest.mark.parametrize("cvd", VISION)
def test_every_two_colours_of_an_action_set_are_apart_with_this_vision(cvd):
    cat = Catalog.load()
    for name in cat.action_set_names():
        colours = {r.spec.name: r.spec.color for _, r in cat.macros.items()
                   if name in r.spec.action_sets and r.spec.color is not None}
        colours["keep-out"] = NO_GO
        for (a, ca), (b, cb) in itertools.combinations(colours.items(), 2):
            d = float(np.linalg.norm(_seen(ca, cvd) - _seen(cb, cvd)))
            assert d >= MIN_DELTA_E, f"{a} and {b} ({name}) are {d:.1f} apart with {cvd or 'normal'} vision"


def test_the_old_palette_would_have_failed():
    """The check can fail: two blues of the old palette (turn_p45, turn_p90) for a deutan."""
    d = float(np.linalg.norm(_seen((155, 89, 182), "deuteranomaly") - _seen((41, 128, 185), "deuteranomaly")))
    assert d < MIN_DELTA_E
