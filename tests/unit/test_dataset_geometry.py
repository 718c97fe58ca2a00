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


def _spaces(n: int):
    """Photographed free floors of planned rooms (no simulator: no occlusion mask)."""
    import math

    from anyuser.dataset.generator import _free_space, _viewpoint
    from anyuser.dataset.intents import Space
    from anyuser.grounding.camera import CameraModel
    from anyuser.sim.household import CATEGORIES, plan_household

    out = []
    for seed in range(n):
        kind = CATEGORIES[seed % len(CATEGORIES)]
        scene = plan_household(kind, seed)
        eye, target, fovy = _viewpoint(kind, scene, np.random.default_rng(seed))
        hfov = math.degrees(2 * math.atan(math.tan(math.radians(fovy) / 2) * 640 / 480))
        cam = CameraModel.look_at(eye, target, width=640, height=480, hfov_deg=hfov)
        out.append(Space(_free_space(kind, scene), cam))
    return out


def test_sampled_paths_are_routes_through_the_free_floor_not_tangles():
    import shapely

    from anyuser.dataset.intents import LENGTHS, count_corners, sample_path

    made = crossing = 0
    corner_gap = []
    for i, space in enumerate(_spaces(24)):
        for length, seg in (("medium", (0.35, 0.9)), ("long", (0.3, 0.6))):
            lo, hi = LENGTHS[length]
            rng = np.random.default_rng([i, lo])
            k = int(rng.integers(lo, hi + 1))
            path = sample_path(space, rng, k, seg)
            if path is None:
                continue
            made += 1
            line = shapely.LineString(path)
            crossing += not line.is_simple
            assert space.free.buffer(0.05).contains(line), (i, length)  # curves cut corners only
            assert space.visible(path, occlusion=False).all()
            corner_gap.append(k - count_corners(path))
    assert made >= 30
    assert crossing / made <= 0.1, (crossing, made)  # a deliberate loop now and then, no tangles
    # the corners asked for are the corners drawn (a turn under 30° or two merged in a curve
    # count once less, now and then)
    assert np.mean(corner_gap) < 0.6 and min(corner_gap) >= 0


def test_a_route_keeps_clear_of_the_line_it_must_avoid_and_is_seeded():
    import shapely

    from anyuser.dataset.intents import sample_path

    space = next(s for s in _spaces(8) if s.free.area > 4)
    start = space.random_point(np.random.default_rng(0))
    assert start is not None
    avoid = shapely.LineString([start, start + np.array([0.8, 0.0])])
    for seed in range(6):
        a = sample_path(space, np.random.default_rng(seed), 4, (0.35, 0.9), start=start, heading=np.pi,
                        avoid=avoid)
        b = sample_path(space, np.random.default_rng(seed), 4, (0.35, 0.9), start=start, heading=np.pi,
                        avoid=avoid)
        if a is None:
            continue
        assert np.array_equal(a, b)
        assert np.allclose(a[0], start)
        assert shapely.LineString(a[1:]).distance(avoid) > 0.1  # past its first leg
