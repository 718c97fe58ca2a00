"""The AnyUser network without a dataset: checkpoints, their checks, the learned policy in a plan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.conftest import densify

torch = pytest.importorskip("torch")
pytest.importorskip("anyuser_encoders_standard")

from anyuser.errors import ValidationError  # noqa: E402
from anyuser.model import checkpoint as ckpt  # noqa: E402
from anyuser.model.net import AnyUserNet, NetConfig  # noqa: E402
from anyuser.model.runtime import build_encoders  # noqa: E402
from anyuser.plugins import get_catalog  # noqa: E402

EX = Path(__file__).resolve().parents[2] / "anyuser" / "demos" / "living_room"
SPEC = {"sketch": {"name": "sketch_conv", "options": {}},
        "vision": {"name": "household_cnn", "options": {"pretrained": False, "frozen": True}},
        "text": {"name": "minilm", "options": {}}}


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A checkpoint of an untrained network (the shapes and records are what matter here)."""
    torch.manual_seed(0)
    enc = build_encoders(SPEC)
    vocab = tuple(get_catalog().macros.names())
    cfg = NetConfig(vocab, vision_dim=enc["vision"].output_dim, text_dim=2 * enc["text"].output_dim)
    net = AnyUserNet(cfg, enc["sketch"])
    records = {k: ckpt.encoder_record(k, v["name"], v["options"]) for k, v in SPEC.items()}
    path = tmp_path_factory.mktemp("ck") / "net.pt"
    ckpt.save(path, net_config=cfg.to_dict(), state_dict=net.state_dict(), encoders=records)
    return path


def test_a_checkpoint_round_trips_with_its_records(saved):
    ck = ckpt.load(saved)
    assert ck["format"] == "anyuser.checkpoint/1"
    assert ck["encoders"]["text"]["distribution"] == "anyuser-encoders-standard"
    assert ck["net_config"]["vocab"] == list(get_catalog().macros.names())


def test_a_corrupt_or_foreign_file_is_checkpoint_invalid(tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint at all")
    for bad in (junk, tmp_path / "missing.pt"):
        with pytest.raises(ValidationError) as e:
            ckpt.load(bad)
        assert e.value.code == "checkpoint_invalid" and e.value.field == "checkpoint"
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(ValidationError) as e:
        ckpt.load(other)
    assert e.value.code == "checkpoint_invalid"


@pytest.mark.parametrize("what", ["encoder_missing", "encoder_version", "vocab"])
def test_a_checkpoint_that_does_not_match_the_installed_plugins_is_refused(saved, tmp_path, what):
    ck = ckpt.load(saved, check=False)
    if what == "encoder_missing":
        ck["encoders"]["vision"]["name"] = "resnet_from_mars"
    elif what == "encoder_version":
        ck["encoders"]["text"]["version"] = "99.0"
    else:
        ck["net_config"]["vocab"] = [*ck["net_config"]["vocab"], "moonwalk"]
    bad = tmp_path / f"{what}.pt"
    torch.save(ck, bad)
    with pytest.raises(ValidationError) as e:
        ckpt.load(bad)
    assert e.value.code == "checkpoint_mismatch"


def test_the_learned_policy_plans_a_job_with_its_checkpoint(saved):
    from anyuser.pipeline import plan
    from anyuser.wire import parse_camera, parse_sketch

    sketch = parse_sketch((EX / "sketch.json").read_text())
    camera = parse_camera((EX / "camera.json").read_text())
    p = plan(sketch, grounding=camera, text="mop around the table, not the rug", policy="learned",
             policy_options={"checkpoint": str(saved)})
    assert len(p.decisions) == len(p.segmentation.segments)
    assert all(d.macro in get_catalog().macros for d in p.decisions)
    assert all(d.rule == "learned" and 0 < d.confidence <= 1 for d in p.decisions)


def test_export_drops_the_training_state(saved, tmp_path):
    ck = ckpt.load(saved, check=False)
    ck["optimizer"] = {"state": {}, "param_groups": []}
    full = tmp_path / "full.pt"
    torch.save(ck, full)
    out, size = ckpt.export(full, tmp_path / "shipped.pt")
    assert "optimizer" not in ckpt.load(out) and size == out.stat().st_size


def test_a_grounded_constraint_becomes_work_plane_keepouts(saved):
    from anyuser.model.net import CONSTRAINTS
    from anyuser.pipeline import Plan, plan
    from anyuser.wire import parse_camera, parse_sketch

    sketch = parse_sketch((EX / "sketch.json").read_text())
    camera = parse_camera((EX / "camera.json").read_text())
    p = plan(sketch, grounding=camera, text="avoid the rug", policy="learned",
             policy_options={"checkpoint": str(saved)})
    c = p.to_dict()["constraint"]
    assert c["class"] in CONSTRAINTS and 0 < c["confidence"] <= 1

    class Avoids:  # a task policy that grounded "avoid the rug" as one square of the photo
        def decide(self, segment, context):
            raise AssertionError("not used")

        def constraint(self):
            return {"class": "avoid", "confidence": 1.0,
                    "keepouts_px": [[[300, 380], [340, 380], [340, 420], [300, 420]]]}

    (k,) = Plan(p.segmentation, p.decisions, task_policy=Avoids()).constraint_keepouts(camera)
    corners = camera.pixel_to_plane([[300, 380], [340, 380], [340, 420], [300, 420]])
    assert abs(k.area - __import__("shapely").Polygon(corners).area) < 1e-9


def test_the_turn_reaches_the_network_as_rule_r2_reads_it():
    from anyuser.model.inputs import GEOMETRY_DIM, geometry

    def band(dpsi):
        g = geometry(dpsi, False, 0, 3, 1.0)
        assert len(g) == GEOMETRY_DIM
        return g[10], g[11], g[12]

    assert band(10.0) == (1.0, 0.0, 0.0)
    assert band(30.0) == (0.0, 1.0, 0.0) and band(-30.0) == (0.0, -1.0, 0.0)
    assert band(80.0) == (0.0, 0.0, 1.0) and band(-80.0) == (0.0, 0.0, -1.0)
    # the margin to the 22.5° edge changes sign across it
    assert geometry(20.0, False, 0, 1, None)[13] < 0 < geometry(25.0, False, 0, 1, None)[13]


def test_what_rule_r7_reads_reaches_the_network_alike_from_a_job_and_a_dataset_sample():
    """The stroke's arrowhead, its straightness and a raised work plane: from a live
    segmentation (a user's job) and from the stored segments of a dataset sample."""
    from types import SimpleNamespace

    from anyuser.grounding.camera import CameraModel
    from anyuser.model.inputs import live_segments, sample_segments, segment_arrays
    from anyuser.sketch import segment_sketch
    from tests.unit.test_sweep import table_arrow

    cam = CameraModel.look_at((0.0, 0.0, 1.72), (0.0, 0.0, 0.72), width=640, height=480, hfov_deg=60.0,
                              plane_z_m=0.72)
    seg = segment_sketch(table_arrow(), grounding=cam)
    _, geo, _ = segment_arrays(live_segments(seg), 640, 480, cam.plane_z_m)
    arrow = [g[17] for g in geo]
    straight = [g[18] for g in geo]
    strokes = [s.stroke for s in seg.segments]
    assert all(a == (k == 1) for a, k in zip(arrow, strokes, strict=True))  # the arrow, not the route
    assert all(st == (k == 1) for st, k in zip(straight, strokes, strict=True))  # the route turns 90°
    assert set(geo[:, 19]) == {1.0}
    _, floor, _ = segment_arrays(live_segments(seg), 640, 480, 0.0)
    assert set(floor[:, 19]) == {0.0}
    # the same sketch as a dataset sample stores it (its arrowhead read, on its last path stroke)
    stored = [SimpleNamespace(stroke=s.stroke, point_range=[s.start, s.stop], points=s.normalized,
                              dpsi_deg=s.dpsi_deg, is_area=s.is_area, length_m=s.length_m)
              for s in seg.segments]
    sample = SimpleNamespace(sketch={"strokes": [st.tolist() for st in table_arrow().strokes]},
                             segments=stored, arrowhead_read=True)
    _, geo2, _ = segment_arrays(sample_segments(sample), 640, 480, 0.72)
    np.testing.assert_array_equal(geo[:, 17:], geo2[:, 17:])


def test_the_drawn_area_is_given_on_the_patch_grid():
    from anyuser.model.inputs import area_grid

    box = [[0, 0], [320, 0], [320, 240], [0, 240]]  # the top-left quarter of a 640×480 photo
    g = area_grid([{"area_px": box}, {"area_px": None}], 640, 480, 14).reshape(14, 14)
    assert g[:7, :7].min() == pytest.approx(1.0) and g[7:, :].max() == 0.0 and g[:, 7:].max() == 0.0
    assert g.sum() == pytest.approx(49.0)
    assert area_grid([{"area_px": None}], 640, 480, 14).sum() == 0.0


def test_the_trajectory_loss_is_zero_for_the_intended_macros_and_grows_with_a_wrong_turn():
    import math

    from anyuser.training.train import trajectory_loss

    vocab = ("forward", "turn_p90", "turn_n90")
    turn_rad = torch.tensor([0.0, math.pi / 2, -math.pi / 2])
    labels = torch.tensor([[0, 1, 0, -100]])
    geo = torch.zeros(1, 4, 17)
    geo[..., 8], geo[..., 9] = math.log1p(1.0), 1.0  # 1 m each, grounded
    b = {"labels": labels, "geometry": geo}

    def logits(tokens):
        out = torch.full((1, 4, len(vocab)), -30.0)
        for j, t in enumerate(tokens):
            out[0, j, t] = 30.0
        return out

    assert float(trajectory_loss(logits([0, 1, 0, 0]), b, turn_rad)) < 1e-6
    right_instead = float(trajectory_loss(logits([0, 2, 0, 0]), b, turn_rad))
    straight = float(trajectory_loss(logits([0, 0, 0, 0]), b, turn_rad))
    assert right_instead > straight > 0.1  # the wrong way round is farther off than not turning
    lg = logits([0, 0, 0, 0]).requires_grad_()
    trajectory_loss(lg, b, turn_rad).backward()
    assert lg.grad[0, 1].abs().sum() > 0 and lg.grad[0, 3].abs().sum() == 0  # padding gets none


def test_the_learned_policy_reads_either_prompt_and_refuses_another(saved):
    from anyuser.policy.learned import LearnedPolicy

    assert LearnedPolicy(str(saved), prompt="one").prompt == "one_shot"
    with pytest.raises(ValidationError) as e:
        LearnedPolicy(str(saved), prompt="two")
    assert e.value.code == "invalid_value" and e.value.field == "prompt"


def test_the_learned_policys_ablations_change_what_it_reads(saved):
    from anyuser.pipeline import plan
    from anyuser.policy.learned import LearnedPolicy
    from anyuser.wire import parse_camera, parse_sketch

    with pytest.raises(ValidationError) as e:
        LearnedPolicy(str(saved), ablate="everything")
    assert e.value.field == "ablate"
    sketch = parse_sketch((EX / "sketch.json").read_text())
    camera = parse_camera((EX / "camera.json").read_text())
    bound = {}
    for ablate in (None, "sketch"):
        opts = {"checkpoint": str(saved), **({"ablate": ablate} if ablate else {})}
        p = plan(sketch, grounding=camera, text="avoid the rug", policy="learned", policy_options=opts)
        bound[ablate] = p.task_policy
    assert bound[None].points.any() and not bound["sketch"].points.any()
    assert not bound["sketch"].geometry.any() and not bound["sketch"].area.any()


def test_with_an_obstacle_ahead_the_network_decides_with_p_t(saved):
    # the paper's gated late fusion: P_t reaches the decision while an obstacle is handled, and
    # the decision is the network's (rule R4 is the rules policy's, never laid over it)
    from anyuser.pipeline import plan
    from anyuser.policy.base import DecisionContext

    sketch = parse_sketch_ex()
    p = plan(sketch, grounding=camera_ex(), policy="learned", policy_options={"checkpoint": str(saved)})
    seg = next(s for s in p.segmentation.segments if s.is_path)
    clear = p.task_policy.decide(seg, DecisionContext(True, False, None, 1.0))
    unknown = p.task_policy.decide(seg, DecisionContext(True, True, None, 1.0))
    low = p.task_policy.decide(seg, DecisionContext(True, True, 0.3, 1.0))
    assert {clear.rule, unknown.rule, low.rule} == {"learned"}
    assert (unknown.macro, unknown.confidence) != (clear.macro, clear.confidence)
    assert (low.macro, low.confidence) != (unknown.macro, unknown.confidence)


@pytest.mark.parametrize("checkpoint", ["untrained", "shipped"])
def test_an_area_is_decided_without_what_the_robot_saw_beside_it(saved, checkpoint):
    # P_t is the network's while a route meets an obstacle; asked with it for a drawn area, the
    # shipped network answered check_under on 5 of 200 SAPIEN tasks: an area's obstacles are
    # its coverage plan's, so its decision is the one without P_t
    from anyuser.pipeline import plan
    from anyuser.policy.base import DecisionContext
    from anyuser.policy.learned import DEFAULT_CHECKPOINT
    from anyuser.sketch import Sketch

    path = str(saved) if checkpoint == "untrained" else str(DEFAULT_CHECKPOINT)
    cam = camera_ex()
    cx, cy = cam.width / 2, cam.height * 0.6
    square = [(cx - 60, cy - 40), (cx + 60, cy - 40), (cx + 60, cy + 40), (cx - 60, cy + 40),
              (cx - 60, cy - 40)]
    sk = Sketch.from_points(cam.width, cam.height, [densify(square, 4.0)])
    p = plan(sk, grounding=cam, policy="learned", policy_options={"checkpoint": path})
    seg = next(s for s in p.segmentation.segments if s.is_area)
    clear = p.task_policy.decide(seg, DecisionContext(True, False, None, 1.0))
    for ctx in (DecisionContext(True, True, None, 1.0), DecisionContext(True, True, 0.3, 1.0)):
        seen = p.task_policy.decide(seg, ctx)
        assert (seen.macro, seen.confidence) == (clear.macro, clear.confidence)
    if checkpoint == "shipped":
        assert clear.macro == "cover_area"


@pytest.mark.parametrize("checkpoint", ["untrained", "shipped"])
def test_the_photo_reaches_every_decision(saved, checkpoint):
    # the photo's features are in what the network decides from: another photo of the same
    # sketch moves the path segments' decisions (with the features zeroed, none moves; the
    # shipped network is sure enough of one of them that its confidence stays at 1.0)
    from anyuser.pipeline import decode_image, plan
    from anyuser.policy.base import DecisionContext
    from anyuser.policy.learned import DEFAULT_CHECKPOINT

    path = str(saved if checkpoint == "untrained" else DEFAULT_CHECKPOINT)
    photo = decode_image((EX / "photo.png").read_bytes())
    other = np.ascontiguousarray(photo[::-1, ::-1])  # the same colours, another room
    decided = {}
    for name, image in (("photo", photo), ("other", other)):
        p = plan(parse_sketch_ex(), grounding=camera_ex(), image=image, policy="learned",
                 policy_options={"checkpoint": path})
        segs = [s for s in p.segmentation.segments if s.is_path]
        decided[name] = [p.task_policy.decide(s, DecisionContext(True, False, None, 1.0)) for s in segs]
    moved = [a.confidence != b.confidence or a.macro != b.macro
             for a, b in zip(decided["photo"], decided["other"], strict=True)]
    assert len(moved) >= 5 and sum(moved) >= (len(moved) if checkpoint == "untrained" else len(moved) - 2)


def parse_sketch_ex():
    from anyuser.wire import parse_sketch

    return parse_sketch((EX / "sketch.json").read_text())


def camera_ex():
    from anyuser.wire import parse_camera

    return parse_camera((EX / "camera.json").read_text())
