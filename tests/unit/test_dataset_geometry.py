"""Dataset geometry without a simulator: corner counting, chord labels, split-aware sharding."""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np

from anyuser.dataset.generator import GenConfig, scene_seeds, split_of
from anyuser.dataset.intents import Intent, chord_labels, count_corners


def test_a_curve_is_one_corner_and_a_sharp_turn_is_one():
    t = np.linspace(0, np.pi / 2, 12)
    arc = np.column_stack([np.sin(t), 1 - np.cos(t)])
    assert count_corners(arc) == 1
    assert count_corners(np.array([[0, 0], [1, 0], [1, 1], [2, 1]])) == 2
    assert count_corners(np.array([[0, 0], [1, 0], [2, 0.1]])) == 0


def test_chord_labels_keep_the_turn_after_a_degenerate_segment():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    seg = lambda a, b: SimpleNamespace(is_area=False, stroke=0, ground=np.array([a, b]))  # noqa: E731
    segments = [seg([0, 0], [1, 0]), seg([1.02, -0.02], [1.03, -0.01]), seg([1, 0], [1, 1])]
    labels, dpsi = chord_labels(segments, Intent("path", path=path))
    assert labels == ["forward", "forward", "turn_p90"] and dpsi[2] == 90.0
    labels, _ = chord_labels(segments, Intent("interaction", path=path))
    assert labels[-1] == "check_under"
    labels, _ = chord_labels(segments, Intent("interaction", path=path, constraint="no_under"))
    assert labels[-1] == "turn_p90"


def test_every_shard_gets_seeds_of_a_requested_split():
    for k in (20, 25, 40):
        for split in ("val", "test"):
            cfg = GenConfig(seed=1, split=split)
            for shard in (0, k - 1):
                got = list(itertools.islice(scene_seeds(cfg, shard, k), 3))
                assert len(got) == 3 and all(split_of(s) == split for s in got)
