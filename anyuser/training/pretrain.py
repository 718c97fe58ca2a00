"""Pre-training the offline vision encoder on HouseholdSketch-Sim renders:
``anyuser model pretrain-vision``.

The simulator knows, for every photo, what each 14 × 14 patch shows (semantic class), how
much free height there is under it, and how far it is (``anyuser.dataset/2`` stores them).
A fresh ``household_cnn`` learns to predict all three from its patch grid (three 1 × 1
heads: class cross-entropy, Smooth-L1 on log(1 + free height) and on log depth); its weights
are then written for the encoder to load frozen. Photometric augmentation (brightness,
contrast, colour) keeps it from reading the renderer's exact shading.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class PretrainConfig:
    """One pre-training run (see :func:`pretrain_vision`)."""

    data: str
    out: str
    epochs: int = 8
    batch_size: int = 32
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    device: str = "cpu"
    limit: int | None = None


def _heads(dim: int, n_classes: int) -> Any:
    from torch import nn

    return nn.ModuleDict({"cls": nn.Conv2d(dim, n_classes, 1), "free": nn.Conv2d(dim, 1, 1),
                          "depth": nn.Conv2d(dim, 1, 1)})


def _augment(x: Any, rng: np.random.Generator) -> Any:
    import torch

    b = x.shape[0]
    bright = torch.from_numpy(rng.uniform(0.7, 1.3, (b, 1, 1, 1)).astype(np.float32))
    contrast = torch.from_numpy(rng.uniform(0.7, 1.3, (b, 1, 1, 1)).astype(np.float32))
    colour = torch.from_numpy(rng.uniform(0.9, 1.1, (b, 3, 1, 1)).astype(np.float32))
    m = x.mean(dim=(1, 2, 3), keepdim=True)
    return ((x - m) * contrast + m * bright) * colour


def pretrain_vision(cfg: PretrainConfig, progress: Callable[[str, int, int], None] | None = None
                    ) -> dict[str, Any]:
    """Train; writes ``out/household_cnn.pt`` (the encoder's state dict), ``metrics.jsonl``.

    Returns:
        The last epoch's figures (validation patch-class accuracy, free-height and depth
        errors in metres).

    Raises:
        ValidationError: The dataset has no per-patch targets (format 1).
    """
    import torch
    from torch.nn import functional as F

    from anyuser.dataset.storage import SEMANTIC_CLASSES, load
    from anyuser.errors import ValidationError
    from anyuser.model.encoders import create_encoder

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    tr, va = load(cfg.data, "train"), load(cfg.data, "val")
    if not tr.samples or tr.patch_targets(tr.samples[0]) is None:
        raise ValidationError(f"{cfg.data} has no per-patch targets (an anyuser.dataset/1 set): generate it "
                              "again with this version", code="unsupported_schema", field="data")
    if cfg.limit:
        tr.samples = tr.samples[: cfg.limit]
    enc = create_encoder("vision", "household_cnn", pretrained=False, frozen=False).to(cfg.device)
    heads = _heads(enc.output_dim, len(SEMANTIC_CLASSES)).to(cfg.device)
    params = [*enc.parameters(), *heads.parameters()]
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps = cfg.epochs * math.ceil(len(tr) / cfg.batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, cfg.lr, total_steps=max(steps, 1), pct_start=0.1)

    def batch(ds: Any, idx: np.ndarray, aug: bool) -> dict[str, Any]:
        ss = [ds.samples[i] for i in idx]
        img = torch.from_numpy(np.stack([ds.image(s) for s in ss]).astype(np.float32) / 255.0)
        img = img.permute(0, 3, 1, 2)
        if aug:
            img = _augment(img, rng).clamp(0, 1)
        t = [ds.patch_targets(s) for s in ss]
        def stack(key: str, dtype: Any) -> Any:
            return torch.from_numpy(np.stack([x[key] for x in t]).astype(dtype)).to(cfg.device)

        return {"image": img.to(cfg.device), "cls": stack("patch_class", np.int64),
                "free": stack("patch_free_m", np.float32), "depth": stack("patch_depth_m", np.float32)}

    def run(b: dict[str, Any]) -> dict[str, Any]:
        _, patches = enc(b["image"])
        g = round(patches.shape[1] ** 0.5)
        f = patches.transpose(1, 2).reshape(patches.shape[0], -1, g, g)
        return {"cls": heads["cls"](f), "free": heads["free"](f)[:, 0], "depth": heads["depth"](f)[:, 0]}

    def loss(o: dict[str, Any], b: dict[str, Any]) -> Any:
        hit = b["depth"] > 0
        l_cls = F.cross_entropy(o["cls"], b["cls"])
        l_free = F.smooth_l1_loss(o["free"], torch.log1p(b["free"]), beta=0.1)
        l_depth = F.smooth_l1_loss(o["depth"][hit], torch.log(b["depth"][hit]), beta=0.1) if hit.any() \
            else o["depth"].sum() * 0
        return l_cls + l_free + l_depth

    metrics_path = out / "metrics.jsonl"
    row: dict[str, Any] = {}
    for epoch in range(cfg.epochs):
        enc.train()
        heads.train()
        t0, total = time.perf_counter(), 0.0
        order = rng.permutation(len(tr))
        for k in range(0, len(order), cfg.batch_size):
            b = batch(tr, order[k:k + cfg.batch_size], True)
            ls = loss(run(b), b)
            opt.zero_grad(set_to_none=True)
            ls.backward()
            opt.step()
            sched.step()
            total += float(ls.detach()) * len(b["image"])
            if progress:
                progress(f"pre-training φ_V, epoch {epoch + 1}/{cfg.epochs}",
                         min(k + cfg.batch_size, len(order)), len(order))
        row = {"epoch": epoch, "s": round(time.perf_counter() - t0, 1), "train_loss": total / len(tr),
               **_validate(enc, heads, va, batch, run, cfg.batch_size)}
        with metrics_path.open("a") as f:
            f.write(json.dumps(row) + "\n")
        torch.save(enc.state_dict(), out / "household_cnn.pt")
    (out / "pretrain.json").write_text(json.dumps({"config": cfg.__dict__, "final": row,
                                                   "classes": list(SEMANTIC_CLASSES)}, indent=1))
    return row


def _validate(enc: Any, heads: Any, va: Any, batch: Any, run: Any, bs: int) -> dict[str, Any]:
    import torch

    if not len(va):
        return {}
    enc.eval()
    heads.eval()
    right = n = 0
    free_err, depth_err = [], []
    with torch.inference_mode():
        for k in range(0, len(va), bs):
            b = batch(va, np.arange(k, min(k + bs, len(va))), False)
            o = run(b)
            right += int((o["cls"].argmax(1) == b["cls"]).sum())
            n += b["cls"].numel()
            free_err.append((torch.expm1(o["free"]) - b["free"]).abs().flatten())
            hit = b["depth"] > 0
            depth_err.append((torch.exp(o["depth"][hit]) - b["depth"][hit]).abs())
    return {"val_patch_class_accuracy": round(right / max(n, 1), 4),
            "val_free_height_mae_m": round(float(torch.cat(free_err).mean()), 4),
            "val_depth_mae_m": round(float(torch.cat(depth_err).mean()), 4) if depth_err else None}
