"""HouseholdSketch-Sim: labels agree with geometry, per-patch targets agree with the scenes,
determinism, loader round trip (formats 1 and 2), coverage."""

from __future__ import annotations

import json
import shutil
from collections import Counter

import numpy as np
import pytest
import shapely

from anyuser.dataset import generate, load
from anyuser.dataset.storage import FREE_CAP_M, LENGTH_CATEGORIES, MACROS, SEMANTIC_CLASSES
from anyuser.errors import ValidationError
from anyuser.grounding.camera import CameraModel
from anyuser.policy.vocab import turn_for
from anyuser.sim.household import CATEGORIES, plan_household

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def hs300(tmp_path_factory):
    root = tmp_path_factory.mktemp("hs") / "hs-300"
    generate(root, 300, seed=1, workers=2, image_size=64)
    return load(root)


def test_300_tasks_cover_every_category_macro_and_length(hs300):
    assert len(hs300) == 300
    cats = Counter(s.scene["category"] for s in hs300)
    assert set(CATEGORIES) <= set(cats) and "tabletop" in cats
    assert set(Counter(seg.macro for s in hs300 for seg in s.segments)) == set(MACROS)
    assert set(Counter(s.length_category for s in hs300)) == set(LENGTH_CATEGORIES)
    assert set(Counter(s.instruction_class for s in hs300)) == {"path", "area", "interaction", "sweep"}
    assert 0.2 < np.mean([s.text is None for s in hs300]) < 0.45  # about a third without words
    card = (hs300.root / "DATASET.md").read_text()
    assert "| check_under |" in card and "human" in card and (hs300.root / "examples.png").is_file()
    assert "Arrowhead at the path's end" in card and any(s.arrowhead for s in hs300)


def test_the_intended_path_lies_on_the_drawn_stroke_within_the_noise_bound(hs300):
    for s in hs300:
        cam = CameraModel.from_dict(s.camera)
        drawn = shapely.MultiLineString([np.asarray(st, float) for st in s.sketch["strokes"]])
        ring = s.intended["path"] or s.intended.get("arrow") or s.intended["drawn_region"]
        px = cam.plane_to_pixel(np.asarray(ring, float))
        if s.intended["path"] and s.constraint == "no_under":
            px = px[:-1]  # the words moved the intended end back from where the stroke went
        far = max(drawn.distance(shapely.Point(p)) for p in px)
        assert far <= s.noise_bound_px + 1.0, (s.id, far, s.noise_bound_px)
        assert s.noise_bound_px < 0.08 * np.hypot(640, 480)


def _paper_band(dpsi_deg: float) -> str:
    """The paper's base action set, written out here (not the generator's own function):
    forward below 22.5°, ±45° up to 67.5°, ±90° beyond; left positive."""
    a, sign = abs(dpsi_deg), "p" if dpsi_deg >= 0 else "n"
    return "forward" if a < 22.5 else f"turn_{sign}45" if a < 67.5 else f"turn_{sign}90"


def test_labels_follow_the_rules_on_the_intended_geometry(hs300):
    agree = total = 0
    for s in hs300:
        for seg in s.segments:
            if seg.is_area or s.instruction_class == "sweep":
                assert seg.macro == "cover_area"
                continue
            if seg.macro == "check_under":
                continue
            assert seg.macro == _paper_band(seg.intended_dpsi_deg)
            # where the drawing is clear (its turn near the intended one, far from a band edge),
            # the rules on the drawn segment decide the same
            a = abs(seg.intended_dpsi_deg)
            if abs(seg.dpsi_deg - seg.intended_dpsi_deg) < 10 and min(abs(a - 22.5), abs(a - 67.5)) > 8:
                total += 1
                agree += turn_for(seg.dpsi_deg)[0] == seg.macro
    assert total > 180 and agree / total >= 0.97


def test_a_sweep_is_a_straight_arrow_on_a_table_and_its_region_the_band_on_the_free_top(hs300):
    from anyuser.benchmark.tasks import _tabletop_plan  # the table the dataset built for a seed
    from anyuser.dataset.generator import _free_top

    sweeps = [s for s in hs300 if s.instruction_class == "sweep"]
    assert len(sweeps) >= 5
    for s in sweeps:
        assert s.arrowhead_read and s.intended["path"] is None
        assert all(seg.macro == "cover_area" and not seg.is_area for seg in s.segments)
        arrow = np.asarray(s.intended["arrow"], float)
        band = shapely.Polygon(s.intended["drawn_region"])
        region = shapely.geometry.shape(s.intended["region"])
        if s.scene["category"] == "tabletop":
            top = _free_top(_tabletop_plan(s.scene["seed"]))
            assert region.difference(top).area < 1e-4  # stored rounded
        assert region.difference(band).area < 1e-4
        assert region.area >= 0.5 * band.area
        # the band runs along the arrow and is half its length wide (at least the pad)
        length = float(np.hypot(*(arrow[-1] - arrow[0])))
        sides = sorted(np.hypot(*np.diff(np.asarray(band.exterior.coords)[:3], axis=0).T))
        assert sides[1] == pytest.approx(length, abs=1e-3) and sides[0] == pytest.approx(
            max(0.1, length / 2), abs=1e-3)
    # sweeps on tables in household rooms too: that top is the plane the photo is grounded on
    rooms = [s for s in sweeps if s.scene.get("top")]
    assert rooms and any(not s.scene.get("top") for s in sweeps)
    for s in rooms:
        assert s.scene["category"] != "tabletop"
        top = next(f for f in plan_household(s.scene["category"], s.scene["seed"]).furniture
                   if f.name == s.scene["top"])
        assert top.kind in ("table", "desk") and s.camera["plane_z_m"] == pytest.approx(top.height_m)
        assert shapely.geometry.shape(s.intended["region"]).difference(top.footprint).area < 1e-4
    # on a table, a straight arrow is never a path (the rule the labels teach)
    for s in hs300:
        if s.scene["category"] == "tabletop" and s.instruction_class == "path":
            assert not (s.intended_corners == 0 and s.arrowhead), s.id


def test_check_under_only_where_furniture_of_that_clearance_stands_under_the_end(hs300):
    n = 0
    for s in hs300:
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
    assert n >= 12


def test_splits_never_share_a_scene_and_held_out_phrasings_stay_in_test(hs300):
    from anyuser.dataset.language import held_out

    scenes = {sp: {(s.scene["category"], s.scene["seed"]) for s in hs300 if s.split == sp}
              for sp in ("train", "val", "test")}
    assert not (scenes["train"] & scenes["test"]) and not (scenes["train"] & scenes["val"])
    for s in hs300:
        if s.text_template and s.split != "test":
            assert not any(held_out(t) for t in s.text_template.split("+")), s.id


def test_generation_is_deterministic_and_the_loader_round_trips(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    generate(a, 6, seed=3, workers=1, image_size=32)
    generate(b, 6, seed=3, workers=2, image_size=32)  # the worker count does not change the dataset
    for shard in ("shard-000-of-006", "shard-005-of-006"):
        sa, sb = a / shard, b / shard
        assert (sa / "samples.jsonl").read_bytes() == (sb / "samples.jsonl").read_bytes()
        for f in ("images.npy", "patch_class.npy", "patch_free_m.npy", "patch_depth_m.npy"):
            assert np.array_equal(np.load(sa / f), np.load(sb / f)), f
    ds = load(a)
    assert len(ds) == 6 and ds.image(ds[0]).shape == (32, 32, 3)
    batch = next(ds.batches(4, shuffle=False))
    assert tuple(batch["image"].shape) == (4, 3, 32, 32) and batch["image"].dtype.is_floating_point
    assert batch["labels"].shape[0] == 4 and (batch["labels"][batch["seg_mask"]] >= 0).all()
    assert batch["ids"] == [s.id for s in ds.samples[:4]]


CLS = {c: i for i, c in enumerate(SEMANTIC_CLASSES)}


def test_patch_targets_have_their_shapes_types_and_ranges(hs300):
    assert hs300.meta["format"] == "anyuser.dataset/2" and hs300.meta["patch_grid"] == 14
    assert hs300.meta["semantic_classes"] == list(SEMANTIC_CLASSES)
    seen: Counter[str] = Counter()
    lower_wall, wall_free, clutter_free = [], [], []
    for s in hs300:
        t = hs300.patch_targets(s)
        assert {k: (v.shape, v.dtype.name) for k, v in t.items()} == {
            "patch_class": ((14, 14), "uint8"), "patch_free_m": ((14, 14), "float16"),
            "patch_depth_m": ((14, 14), "float16")}
        c, free, depth = t["patch_class"], t["patch_free_m"].astype(float), t["patch_depth_m"].astype(float)
        assert c.max() < len(SEMANTIC_CLASSES) and (0 <= free).all() and (free <= FREE_CAP_M).all()
        assert (depth >= 0).all() and (depth < 20).all()
        assert (depth[c != CLS["void"]] > 0).all()
        wall_free.extend(free[c == CLS["wall"]])  # the class is a plurality, the median may differ
        lower_wall.append(np.isin(c[7:], [CLS["void"], CLS["wall"]]).mean())
        seen.update(SEMANTIC_CLASSES[k] for k in c.ravel())
        if s.scene["category"] == "tabletop":
            assert not np.isin(c, [CLS["wall"], CLS["bed"], CLS["sofa"]]).any()
            clutter_free.extend(free[c == CLS["clutter"]])
    assert {"floor", "wall", "table", "rug", "clutter", "void", "cabinet", "bed", "stairs"} <= set(seen)
    assert np.mean(np.array(wall_free) == 0) > 0.97 and np.mean(np.array(clutter_free) == 0) > 0.8
    # photos of the floor: their lower halves show what one stands on, rarely a wall
    assert np.median(lower_wall) < 0.1 and np.mean(np.array(lower_wall) < 0.5) > 0.95
    batch = next(hs300.batches(8, shuffle=False))
    assert tuple(batch["patch_class"].shape) == (8, 14, 14)
    assert str(batch["patch_class"].dtype) == "torch.int64"
    assert str(batch["patch_free_m"].dtype) == str(batch["patch_depth_m"].dtype) == "torch.float32"
    assert np.array_equal(batch["patch_class"][0].numpy(), hs300.patch_targets(hs300[0])["patch_class"])


def test_floor_patches_under_furniture_have_its_clearance_and_open_floor_the_cap(hs300):
    under, open_floor = [], []
    uv = (np.stack(np.meshgrid(np.arange(14), np.arange(14)), -1).reshape(-1, 2) + 0.5) * [640 / 14, 480 / 14]
    for s in hs300:
        if s.scene["category"] == "tabletop":
            continue
        scene = plan_household(s.scene["category"], s.scene["seed"])
        t = hs300.patch_targets(s)
        cam = CameraModel.from_dict(s.camera)
        floor = t["patch_class"].ravel() == CLS["floor"]
        xy = cam.pixel_to_plane(uv[floor])  # floor patches: their centres' rays meet the floor
        free = t["patch_free_m"].ravel()[floor].astype(float)
        for p, f in zip(xy, free, strict=True):
            pt = shapely.Point(p)
            over = [o for o in scene.obstacles() if o.footprint.buffer(-0.2).contains(pt)]
            if over and over[0].clearance_m > 0:  # the floor seen under a table, a bed, a desk …
                under.append((f, over[0].clearance_m, over[0].kind))
            elif all(o.footprint.distance(pt) > 0.4 for o in scene.obstacles()):
                open_floor.append(f)
    got = np.array([u[0] for u in under])
    want = np.array([u[1] for u in under])
    assert len(under) >= 30 and {"table"} <= {u[2] for u in under}
    assert np.mean(np.abs(got - want) < 0.02) >= 0.85, list(zip(got, want, strict=True))
    assert len(open_floor) > 1000 and np.mean(np.array(open_floor) == FREE_CAP_M) >= 0.98


def test_a_format_1_dataset_still_loads_and_other_formats_are_refused(hs300, tmp_path):
    old = tmp_path / "v1"
    shard = hs300.meta["shards"][0]
    (old / shard).mkdir(parents=True)
    for f in ("images.npy", "samples.jsonl"):  # what a format-1 shard held; no patch files
        shutil.copy(hs300.root / shard / f, old / shard / f)
    meta = {k: hs300.meta[k] for k in ("n", "seed", "split", "image_size", "photo_size")}
    (old / "meta.json").write_text(json.dumps({**meta, "format": "anyuser.dataset/1", "shards": [shard]}))
    ds = load(old)
    assert len(ds) > 10 and ds.patch_targets(ds[0]) is None
    assert np.array_equal(ds.image(ds[0]), hs300.image(hs300[0]))
    batch = next(ds.batches(4, shuffle=False))
    assert tuple(batch["image"].shape) == (4, 3, 64, 64) and not any(k.startswith("patch") for k in batch)
    for bad in ("anyuser.dataset/3", None):
        (old / "meta.json").write_text(json.dumps({**meta, "format": bad, "shards": [shard]}))
        with pytest.raises(ValidationError) as e:
            load(old)
        assert e.value.code == "unsupported_schema"


def test_every_part_a_scene_builder_adds_has_a_class():
    from anyuser.dataset.generator import SCENE_KINDS
    from anyuser.dataset.render import SceneRenderer

    r = SceneRenderer()
    for kind in SCENE_KINDS:
        for seed in range(2):
            r.build(kind, seed)
            assert not r.unlabelled, (kind, seed, r.unlabelled)
