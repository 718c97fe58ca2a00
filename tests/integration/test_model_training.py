"""A short training run on a freshly generated set learns, and a killed run resumes."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytestmark = pytest.mark.sim
torch = pytest.importorskip("torch")
pytest.importorskip("anyuser_encoders_standard")

# a random frozen vision encoder: the run must learn from the sketch and the words alone here
ENCODERS = {"sketch": {"name": "sketch_conv", "options": {}},
            "vision": {"name": "household_cnn", "options": {"pretrained": False, "frozen": True}},
            "text": {"name": "minilm", "options": {}}}


@pytest.fixture(scope="module")
def hs(tmp_path_factory):
    from anyuser.dataset import generate

    root = tmp_path_factory.mktemp("hs") / "hs-140"
    generate(root, 140, seed=3, workers=2, image_size=64)
    return root


def test_a_100_task_run_learns_and_resumes(hs, tmp_path):
    from anyuser.dataset import load
    from anyuser.training.evaluate import evaluate_policy
    from anyuser.training.train import TrainConfig, train

    cfg = TrainConfig(str(hs), str(tmp_path / "run"), epochs=8, batch_size=16, lr=2e-3, encoders=ENCODERS,
                      limit=100)
    train(cfg)
    rows = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == list(range(8))
    assert rows[-1]["train_task"] < 0.6 * rows[0]["train_task"]  # the loss falls
    # accuracy well above always answering the commonest macro, on the tasks it trained on
    res = evaluate_policy(str(hs), "train", "learned", {"checkpoint": str(tmp_path / "run" / "last.pt")},
                          limit=100)
    labels = [seg.macro for s in load(hs, "train").samples[:100] for seg in s.segments]
    majority = max(np.unique(labels, return_counts=True)[1]) / len(labels)
    assert res["macro_accuracy"] > majority + 0.1, (res["macro_accuracy"], majority)
    # resume: a run asked for 10 epochs continues at epoch 8 from last.pt
    train(TrainConfig(**{**cfg.__dict__, "epochs": 10, "resume": True}))
    rows = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == list(range(10))
    assert (tmp_path / "run" / "curves.png").stat().st_size > 1000


def test_the_shipped_networks_figures_move_without_the_photo(hs):
    # the paper's image ablation (a blurred grey photo) on the shipped network moves its eval
    # figures: the photo is in what it decides from (a network that never saw the image
    # features would score the same; the small one trained above barely reads them yet)
    from anyuser.training.evaluate import evaluate_policy

    keys = ("macro_accuracy", "task_all_correct", "per_macro", "check_under")
    seen = evaluate_policy(str(hs), "train", "learned", {}, limit=40)
    blind = evaluate_policy(str(hs), "train", "learned", {}, ablate="image", limit=40)
    assert [blind[k] for k in keys] != [seen[k] for k in keys]


def test_the_same_training_runs_under_torchrun_with_two_processes(hs, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "ddp" / "full"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "-m", "anyuser", "model",
           "train", "--data", str(hs), "--out", str(out), "--epochs", "2", "--limit", "48",
           "--batch-size", "8",
           "--vision-option", "pretrained=false", "--vision-option", "frozen=true", "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [x["processes"] for x in rows] == [2, 2]  # one line per epoch: process 0 writes
    assert json.loads(r.stdout)["checkpoint"].endswith("last.pt")
