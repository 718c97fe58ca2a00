"""A pen's noise is a pixel or so whatever the picture's size: on a picture smaller than
640 × 480 (a 300 px canvas) the sketch is measured as on a 640 × 480 one (the smoothing and the
turning angle's window never go below what that size has), so a dense pen's pixel of jitter
does not add corners there (issue 25)."""

from __future__ import annotations

import numpy as np

from anyuser.dataset.strokes import human_sketches
from anyuser.sketch import SegmentationConfig, Sketch, segment_sketch
from anyuser.sketch.segment import _Scales
from tests.unit.test_sampling_invariance import upsample


def _dense(P: np.ndarray, k: int, rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """``k`` times the points along the same lines, each with a pixel of jitter."""
    up = upsample(P, k)
    return np.clip(up + rng.normal(0.0, 1.0, up.shape), 0, size)


def _closed(r) -> bool:
    return any(s.is_closed for s in r.segments)


def test_a_dense_jittery_pen_on_a_small_picture_keeps_the_drawings_corners():
    rng = np.random.default_rng(11)
    held = n = 0
    for _, sk in human_sketches():
        if sk.diagonal_px >= 800:
            continue
        r0 = segment_sketch(sk)
        for _ in range(2):
            size = (sk.width, sk.height)
            dense = Sketch(*size, tuple(_dense(np.asarray(P, float), 8, rng, size) for P in sk.strokes))
            r1 = segment_sketch(dense)
            held += abs(r1.corners - r0.corners) <= 1 and _closed(r1) == _closed(r0)
            n += 1
    assert n >= 100
    assert held / n >= 0.97, f"{held}/{n}"  # (with the 2 px / 8 px floors: 141/154)


def test_from_640_by_480_up_the_scales_are_the_resolution_relative_ones():
    cfg = SegmentationConfig()
    for diag in (800.0, 1200.0, 2203.0):
        sc = _Scales.of(cfg, diag, metric=False)
        assert sc.sigma_px == cfg.smooth_frac * diag and sc.window_px == cfg.window_frac * diag
    small = _Scales.of(cfg, 400.0, metric=False)
    assert small.sigma_px == _Scales.of(cfg, 800.0, metric=False).sigma_px == cfg.min_smooth_px
    assert small.window_px == cfg.min_window_px
