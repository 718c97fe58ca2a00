"""HouseholdSketch-Sim: labels agree with geometry, determinism, loader round trip, coverage."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import shapely

from anyuser.camera import CameraModel
from anyuser.dataset import generate, load
from anyuser.dataset.storage import LENGTH_CATEGORIES, MACROS
from anyuser.policy.vocab import turn_for
from anyuser.sim.household import CATEGORIES, plan_household

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def hs500(tmp_path_factory):
    root = tmp_path_factory.mktemp("hs") / "hs-500"
    generate(root, 500, seed=1, workers=2, image_size=64)
    return load(root)


def test_500_tasks_cover_every_category_macro_and_length(hs500):
    assert len(hs500) == 500
    cats = Counter(s.scene["category"] for s in hs500)
    assert set(CATEGORIES) <= set(cats) and "tabletop" in cats
    assert set(Counter(seg.macro for s in hs500 for seg in s.segments)) == set(MACROS)
    assert set(Counter(s.length_category for s in hs500)) == set(LENGTH_CATEGORIES)
    assert set(Counter(s.instruction_class for s in hs500)) == {"path", "area", "interaction"}
    assert 0.2 < np.mean([s.text is None for s in hs500]) < 0.45  # about a third without words
    card = (hs500.root / "DATASET.md").read_text()
    assert "| check_under |" in card and "human" in card and (hs500.root / "examples.png").is_file()
    assert "Arrowhead at the path's end" in card and any(s.arrowhead for s in hs500)


def test_the_intended_path_lies_on_the_drawn_stroke_within_the_noise_bound(hs500):
    for s in hs500:
        cam = CameraModel.from_dict(s.camera)
        drawn = shapely.MultiLineString([np.asarray(st, float) for st in s.sketch["strokes"]])
        ring = s.intended["path"] or s.intended["drawn_region"]
        px = cam.plane_to_pixel(np.asarray(ring, float))
        if s.intended["path"] and s.constraint == "no_under":
            px = px[:-1]  # the words moved the intended end back from where the stroke went
        far = max(drawn.distance(shapely.Point(p)) for p in px)
        assert far <= s.noise_bound_px + 1.0, (s.id, far, s.noise_bound_px)
        assert s.noise_bound_px < 0.08 * np.hypot(640, 480)


def test_labels_follow_the_rules_on_the_intended_geometry(hs500):
    agree = total = 0
    for s in hs500:
        for seg in s.segments:
            if seg.is_area:
                assert seg.macro == "cover_area"
                continue
            if seg.macro == "check_under":
                continue
            assert seg.macro == turn_for(seg.intended_dpsi_deg)[0]
            # where the drawing is clear (its turn near the intended one, far from a band edge),
            # the rules on the drawn segment decide the same
            a = abs(seg.intended_dpsi_deg)
            if abs(seg.dpsi_deg - seg.intended_dpsi_deg) < 10 and min(abs(a - 22.5), abs(a - 67.5)) > 8:
                total += 1
                agree += turn_for(seg.dpsi_deg)[0] == seg.macro
    assert total > 300 and agree / total >= 0.97


def test_check_under_only_where_furniture_of_that_clearance_stands_under_the_end(hs500):
    n = 0
    for s in hs500:
        under = [seg for seg in s.segments if seg.macro == "check_under"]
        if s.instruction_class != "interaction" or s.constraint == "no_under":
            assert not under, s.id
            continue
        assert len(under) == 1 and under[0].index == max(g.index for g in s.segments)
        scene = plan_household(s.scene["category"], s.scene["seed"])
        f = next(f for f in scene.furniture if f.name == s.target["name"])
        end = shapely.Point(s.intended["path"][-1])
        assert f.footprint.contains(end) and 0 < f.clearance_m < 1.0
        assert f.clearance_m == pytest.approx(s.target["clearance_m"], abs=1e-3)
        n += 1
    assert n >= 20


def test_splits_never_share_a_scene_and_held_out_phrasings_stay_in_test(hs500):
    from anyuser.dataset.language import held_out

    scenes = {sp: {(s.scene["category"], s.scene["seed"]) for s in hs500 if s.split == sp}
              for sp in ("train", "val", "test")}
    assert not (scenes["train"] & scenes["test"]) and not (scenes["train"] & scenes["val"])
    for s in hs500:
        if s.text_template and s.split != "test":
            assert not any(held_out(t) for t in s.text_template.split("+")), s.id


def test_generation_is_deterministic_and_the_loader_round_trips(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    generate(a, 6, seed=3, workers=1, image_size=32)
    generate(b, 6, seed=3, workers=2, image_size=32)  # the worker count does not change the dataset
    for shard in ("shard-000-of-006", "shard-005-of-006"):
        sa, sb = a / shard, b / shard
        assert (sa / "samples.jsonl").read_bytes() == (sb / "samples.jsonl").read_bytes()
        assert np.array_equal(np.load(sa / "images.npy"), np.load(sb / "images.npy"))
    ds = load(a)
    assert len(ds) == 6 and ds.image(ds[0]).shape == (32, 32, 3)
    batch = next(ds.batches(4, shuffle=False))
    assert tuple(batch["image"].shape) == (4, 3, 32, 32) and batch["image"].dtype.is_floating_point
    assert batch["labels"].shape[0] == 4 and (batch["labels"][batch["seg_mask"]] >= 0).all()
    assert batch["ids"] == [s.id for s in ds.samples[:4]]
