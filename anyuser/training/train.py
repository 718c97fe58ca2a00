"""Training the AnyUser network: ``anyuser model train``.

Two stages, as the paper: ``sketch`` pre-trains φ_S on keypoints alone; ``full`` trains φ_S
(from the sketch stage when there is one), ψ_fuse and π_HL end to end on the frozen φ_V and
φ_L features (cached once, :mod:`anyuser.training.features`). Loss: L_task (cross-entropy over
the vocabulary, classes weighted by 1/√frequency: ``check_under`` is rare) + 0.1·L_kp (type
cross-entropy + Smooth-L1 offset at the keypoints) + 0.05·L_traj (a soft planar rollout of the
predicted macros against the intended ones, :func:`trajectory_loss`) + the grounding loss
(constraint class cross-entropy + region BCE and Dice on the patch grid). AdamW (weight decay
1e-2), cosine schedule with
5 % warm-up; augmentation: point jitter, small rotation and scale of the segment points,
L_0 zero-shot or one-shot at random,
perception P_t switched on (η = 1) for a share of segments with the observation its label
implies. A checkpoint per epoch and ``last.pt``; ``metrics.jsonl``; a PNG of the curves;
``--resume`` continues a killed run from ``last.pt``. Under ``torchrun --nproc-per-node N``
the same command trains with DistributedDataParallel (gloo on CPU, nccl on GPU): process 0
computes the feature cache, writes checkpoints and metrics.
"""

from __future__ import annotations

import functools
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.training.batches import torch_batch
from anyuser.training.tasks import IGNORE

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Attributes:
        data: Dataset folder.
        out: Run folder (checkpoints, metrics, features cache).
        stage: ``sketch`` or ``full``.
        epochs: Passes over the training split.
        batch_size: Tasks per step.
        lr: Peak learning rate.
        weight_decay: AdamW weight decay.
        warmup: Share of the steps spent warming up.
        seed: Shuffling, initialisation and augmentation seed.
        device: ``cpu`` or ``cuda``.
        resume: Continue from ``out/last.pt``.
        encoders: Encoder name and options per kind.
        d: Fusion width.
        limit: Use only the first N training samples (tests).
    """

    data: str
    out: str
    stage: str = "full"
    epochs: int = 30
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 1e-2
    warmup: float = 0.05
    seed: int = 0
    device: str = "cpu"
    resume: bool = False
    encoders: dict[str, dict[str, Any]] = field(default_factory=lambda: {
        "sketch": {"name": "sketch_conv", "options": {}}, "vision": {"name": "household_cnn", "options": {}},
        "text": {"name": "minilm", "options": {}}})
    d: int = 256
    limit: int | None = None


def trajectory_loss(logits: Any, b: dict[str, Any], turn_rad: Any) -> Any:
    """L_traj: the planar SE(2) rollout of the predicted macros against the rollout of the
    intended ones, both from the same start, each segment driven for its length after its
    turn. Differentiable through the expected turn angle under the predicted distribution
    (a soft rollout); the mean position error over the segments, in units of the task's
    mean segment length (scale-free: a table task and a room task weigh alike)."""
    import torch

    valid = (b["labels"] != IGNORE).float()
    geo = b["geometry"]
    # metres on the plane when the sketch is grounded, else one unit per segment; areas do not move
    length = torch.where(geo[..., 9] > 0, torch.expm1(geo[..., 8]), torch.ones_like(geo[..., 8]))
    length = length * (1 - geo[..., 4]) * valid
    p = torch.softmax(logits, dim=-1)
    psi_pred = torch.cumsum((p * turn_rad).sum(-1) * valid, dim=1)
    psi_true = torch.cumsum(turn_rad[b["labels"].clamp(min=0)] * valid, dim=1)

    def roll(psi: Any) -> Any:
        return torch.cumsum(torch.stack([length * torch.cos(psi), length * torch.sin(psi)], -1), dim=1)

    err = (roll(psi_pred) - roll(psi_true)).norm(dim=-1)
    unit = (length.sum(1) / valid.sum(1).clamp(min=1)).clamp(min=1e-3)[:, None]
    return ((err / unit) * valid).sum() / valid.sum().clamp(min=1)


def losses(out: dict[str, Any], b: dict[str, Any], class_weight: Any, stage: str,
           turn_rad: Any = None) -> dict[str, Any]:
    """L_task, L_kp, L_traj and the grounding loss of one batch (and their weighted sum
    ``total``); ``turn_rad``: the turn angle of each vocabulary token (0 for those that do
    not turn), None for no L_traj."""
    import torch
    from torch.nn import functional as F

    m = b["seg_mask"]
    kp_w = torch.tensor([0.2, 1.0, 1.0, 1.0], device=m.device)  # "none" is most points
    l_kp_cls = F.cross_entropy(out["kp_logits"][m].reshape(-1, 4), b["kp_cls"][m].reshape(-1), weight=kp_w)
    at_kp = (b["kp_cls"] > 0) & m[..., None]
    l_kp_off = F.smooth_l1_loss(out["kp_offset"][at_kp], b["kp_off"][at_kp], beta=0.05) if at_kp.any() \
        else out["kp_offset"].sum() * 0
    l_kp = l_kp_cls + l_kp_off
    if stage == "sketch":
        return {"total": l_kp, "kp": l_kp}
    l_task = F.cross_entropy(out["logits"].reshape(-1, out["logits"].shape[-1]), b["labels"].reshape(-1),
                             weight=class_weight, ignore_index=IGNORE)
    l_con = F.cross_entropy(out["constraint"], b["constraint"])
    hr = b["has_region"]
    if hr.any():
        # BCE plus a soft Dice term: a keep-out is a few patches of 196, BCE alone settles for none
        logit, target = out["mask"][hr], b["region"][hr]
        prob = torch.sigmoid(logit)
        dice = 1 - (2 * (prob * target).sum(1) + 1) / (prob.sum(1) + target.sum(1) + 1)
        l_mask = F.binary_cross_entropy_with_logits(logit, target) + dice.mean()
    else:
        l_mask = out["mask"].sum() * 0
    l_traj = trajectory_loss(out["logits"], b, turn_rad) if turn_rad is not None else l_task * 0
    total = l_task + 0.1 * l_kp + 0.05 * l_traj + 0.5 * (l_con + l_mask)
    return {"total": total, "task": l_task, "kp": l_kp, "traj": l_traj, "constraint": l_con, "mask": l_mask}


def train(cfg: TrainConfig, progress: Callable[[str, int, int], None] | None = None) -> Path:
    """Run one stage; returns the path of the last checkpoint.

    Args:
        cfg: The run.
        progress: ``progress(what, done, total)`` for progress bars.
    """
    import torch

    from anyuser.dataset.storage import load as load_dataset
    from anyuser.model import checkpoint as ckpt
    from anyuser.model.runtime import build_encoders
    from anyuser.plugins import get_catalog
    from anyuser.training import tasks
    from anyuser.training.evaluate import accuracy_of
    from anyuser.training.features import feature_cache

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    dist = _Distributed(cfg.device)  # under torchrun: one process per core/GPU, DDP; else a no-op
    progress = progress if dist.rank == 0 else None
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    vocab = tuple(get_catalog().macros.names())
    train_set, val_set = load_dataset(cfg.data, "train"), load_dataset(cfg.data, "val")
    if cfg.limit:
        train_set.samples = train_set.samples[: cfg.limit]
    enc = build_encoders(cfg.encoders, cfg.device)
    # shared by the runs beside this one (the sketch and full stages): keyed by data and encoders
    if dist.rank == 0:  # one process computes the cache, the others then read it
        feats = feature_cache(out.parent / "features", cfg.data, cfg.encoders, enc, progress)
    dist.barrier()
    if dist.rank != 0:
        feats = feature_cache(out.parent / "features", cfg.data, cfg.encoders, enc)
    a_train, a_val = tasks.build(train_set.samples, vocab), tasks.build(val_set.samples, vocab)
    net_cfg, net = _network(cfg, vocab, enc, out.parent / "sketch" / "last.pt")
    class_weight = _class_weight(a_train.labels, len(vocab), cfg.device)
    turns = get_catalog().turns()
    turn_rad = torch.tensor([math.radians(turns.get(v, 0.0)) for v in vocab], device=cfg.device)
    opt, sched = _optimiser(net, cfg, max(1, math.ceil(len(a_train) / (cfg.batch_size * dist.world))))
    last = out / "last.pt"
    start_epoch, best = 0, -1.0
    if cfg.resume and last.is_file():
        start_epoch, best = _resume(last, net, opt, sched)
        rng = np.random.default_rng([cfg.seed, start_epoch])
    model = dist.wrap(net, find_unused=cfg.stage == "sketch")
    records = {k: ckpt.encoder_record(k, v["name"], v.get("options", {}), encoder=enc[k])
               for k, v in cfg.encoders.items()}
    metrics_path = out / "metrics.jsonl"
    if dist.rank == 0:
        _keep_metrics_before(metrics_path, start_epoch)
    for epoch in range(start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        bar = None if progress is None else functools.partial(progress, f"epoch {epoch + 1}/{cfg.epochs}")
        sums, n_seen = _epoch(model, opt, sched, a_train, feats, rng, dist, cfg,
                              lambda out_, b_: losses(out_, b_, class_weight, cfg.stage, turn_rad), bar)
        row: dict[str, Any] = {"epoch": epoch, "stage": cfg.stage, "s": round(time.perf_counter() - t0, 2),
                               "lr": sched.get_last_lr()[0], "processes": dist.world,
                               **{f"train_{k}": v / n_seen for k, v in sums.items()}}
        if dist.rank != 0:
            continue
        if cfg.stage == "full" and len(a_val):
            row.update(accuracy_of(net, a_val, feats, cfg.device))
        score = float(row.get("val_macro_accuracy", -row["train_total"]))
        best = max(best, score)
        state = {"optimizer": opt.state_dict(), "scheduler": sched.state_dict(), "epoch": epoch, "best": best,
                 "sketch_state_dict": net.sketch.state_dict(), "train_config": asdict(cfg)}
        for path in (out / f"epoch-{epoch:03d}.pt", last):
            ckpt.save(path, net_config=net_cfg.to_dict(), state_dict=net.state_dict(), encoders=records,
                      metrics=row, extra=state)
        with metrics_path.open("a") as f:  # after the checkpoint: a killed run never logs an unsaved epoch
            f.write(json.dumps(row) + "\n")
        log.info("epoch %d: %s", epoch, row)
    dist.close()
    if dist.rank == 0:
        _plot(metrics_path, out / "curves.png")
    return last


def _network(cfg: TrainConfig, vocab: tuple[str, ...], enc: dict[str, Any], sketch_stage: Path
             ) -> tuple[Any, Any]:
    """(its config, the network) for the encoders' sizes; the full stage starts its φ_S from
    the sketch stage's, when that ran beside it (not when resuming: the checkpoint has it)."""
    from anyuser.model import checkpoint as ckpt
    from anyuser.model.net import AnyUserNet, NetConfig

    net_cfg = NetConfig(vocab, sketch_dim=enc["sketch"].output_dim, vision_dim=enc["vision"].output_dim,
                        text_dim=2 * enc["text"].output_dim, d=cfg.d)
    net = AnyUserNet(net_cfg, enc["sketch"]).to(cfg.device)
    if cfg.stage == "full" and sketch_stage.is_file() and not cfg.resume:
        net.sketch.load_state_dict(ckpt.load(sketch_stage, check=False)["sketch_state_dict"])
        log.info("φ_S from the sketch stage %s", sketch_stage)
    return net_cfg, net


def _resume(last: Path, net: Any, opt: Any, sched: Any) -> tuple[int, float]:
    """The network, optimiser and schedule as ``last`` saved them: (the epoch to go on at, the
    best score so far)."""
    from anyuser.model import checkpoint as ckpt

    ck = ckpt.load(last, check=False)
    net.load_state_dict(ck["state_dict"])
    opt.load_state_dict(ck["optimizer"])
    sched.load_state_dict(ck["scheduler"])
    log.info("resumed at epoch %d", ck["epoch"] + 1)
    return ck["epoch"] + 1, ck.get("best", -1.0)


def _keep_metrics_before(path: Path, epoch: int) -> None:
    """A resumed run rewrites what it repeats: the metrics log keeps the epochs before ``epoch``."""
    if path.is_file():
        kept = [x for x in path.read_text().splitlines() if x and json.loads(x)["epoch"] < epoch]
        path.write_text("".join(x + "\n" for x in kept))


def _class_weight(labels: np.ndarray, n: int, device: str) -> Any:
    """Each macro's loss weight: 1/sqrt of how often it is labelled, normalised to mean 1 (a
    rare ``check_under`` is not drowned by ``forward``)."""
    import torch

    counts = np.bincount(labels[labels != IGNORE], minlength=n).astype(float)
    w = torch.tensor(1.0 / np.sqrt(np.maximum(counts, 1.0)), dtype=torch.float32, device=device)
    return w / w.mean()


def _optimiser(net: Any, cfg: TrainConfig, steps_per_epoch: int) -> tuple[Any, Any]:
    """AdamW over what the stage trains (φ_S alone in the sketch stage), with a linear warm-up
    then a cosine decay over the run's steps."""
    import torch

    params = net.sketch.parameters() if cfg.stage == "sketch" else net.parameters()
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    total = cfg.epochs * steps_per_epoch
    warm = max(1, int(cfg.warmup * total))
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: min(1.0, (s + 1) / warm) * 0.5 * (
        1 + math.cos(math.pi * min(1.0, max(0, s - warm) / max(1, total - warm)))))
    return opt, sched


def _epoch(model: Any, opt: Any, sched: Any, data: Any, feats: Any, rng: np.random.Generator, dist: Any,
           cfg: TrainConfig, loss_of: Callable[[Any, Any], dict[str, Any]],
           progress: Callable[[int, int], None] | None) -> tuple[dict[str, float], float]:
    """One pass over the training tasks: (each loss summed over the tasks, all processes
    together; how many tasks that is)."""
    import torch

    model.train()
    # every process draws the same permutation and takes its share of it
    order = dist.share(rng.permutation(len(data)), cfg.batch_size)
    sums: dict[str, float] = {}
    for k in range(0, len(order), cfg.batch_size):
        b = torch_batch(data, order[k:k + cfg.batch_size], feats, rng, cfg.device)
        ls = loss_of(model(b), b)
        opt.zero_grad(set_to_none=True)
        ls["total"].backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        sched.step()
        for name, v in ls.items():
            sums[name] = sums.get(name, 0.0) + float(v.detach()) * len(b["labels"])
        if progress:
            progress(min(k + cfg.batch_size, len(order)), len(order))
    return dist.sum(sums), dist.sum({"n": float(len(order))})["n"]


class _Distributed:
    """DistributedDataParallel when started by ``torchrun`` (``WORLD_SIZE`` > 1): gloo on CPU,
    nccl on GPUs; each process takes every ``world``-th batch of the same permutation."""

    def __init__(self, device: str):
        import os

        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.dist: Any = None
        if self.world > 1:
            import torch.distributed as dist

            dist.init_process_group("nccl" if device.startswith("cuda") else "gloo")
            self.dist = dist

    def wrap(self, net: Any, *, find_unused: bool) -> Any:
        if self.dist is None:
            return net
        from torch.nn.parallel import DistributedDataParallel

        return DistributedDataParallel(net, find_unused_parameters=find_unused)

    def share(self, order: np.ndarray, batch: int) -> np.ndarray:
        if self.dist is None:
            return order
        per = len(order) // (self.world * batch) * batch or len(order) // self.world  # equal steps for all
        return order[self.rank::self.world][:per]

    def barrier(self) -> None:
        if self.dist is not None:
            self.dist.barrier()

    def sum(self, values: dict[str, float]) -> dict[str, float]:
        if self.dist is None or not values:
            return values
        import torch

        keys = sorted(values)
        t = torch.tensor([values[k] for k in keys], dtype=torch.float64)
        self.dist.all_reduce(t)
        return dict(zip(keys, t.tolist(), strict=True))

    def close(self) -> None:
        if self.dist is not None:
            self.dist.destroy_process_group()


def _plot(metrics: Path, png: Path) -> None:
    """Loss and validation accuracy per epoch."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [json.loads(x) for x in metrics.read_text().splitlines() if x.strip()]
    if not rows:
        return
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    e = [r["epoch"] for r in rows]
    for k in sorted({k for r in rows for k in r if k.startswith("train_")}):
        ax[0].plot(e, [r.get(k) for r in rows], label=k[6:])
    ax[0].set_xlabel("epoch")
    ax[0].set_title("training loss")
    ax[0].legend(fontsize=7)
    if any("val_macro_accuracy" in r for r in rows):
        ax[1].plot(e, [r.get("val_macro_accuracy") for r in rows], label="macro accuracy")
        ax[1].plot(e, [r.get("val_task_all_correct") for r in rows], label="all segments right")
        ax[1].legend(fontsize=7)
    ax[1].set_title("validation")
    ax[1].set_xlabel("epoch")
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)
