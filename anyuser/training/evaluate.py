"""``anyuser model eval``: macro decisions of a policy on a dataset split, no execution.

Figures (the JSON of ``anyuser model eval --json``): ``policy``, ``n_tasks``, ``n_segments``,
``macro_accuracy``, ``per_macro`` (accuracy per true token), ``per_constraint``,
``per_length``, ``phrasing`` (``seen`` / ``held_out`` templates), ``task_all_correct``,
``check_under`` (precision, recall), ``keepout_iou`` (the grounded keep-out against the
annotation, on the patch grid), and a confusion-matrix PNG. Ablations as the paper: ``image``
(a heavily blurred constant image), ``sketch`` (no sketch: points and geometry zeroed),
``language`` (L_0 only: no words).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.errors import ValidationError
from anyuser.training.batches import torch_batch
from anyuser.training.tasks import IGNORE, TaskArrays

ABLATIONS = ("image", "sketch", "language")


def predict(model: Any, a: TaskArrays, feats: Any, device: str, *, ablate: str | None = None,
            prompt: str = "zero_shot", batch_size: int = 64) -> dict[str, np.ndarray]:
    """Per-segment macro ids (N×M), constraint ids (N) and region probabilities (N×G²);
    ``prompt``: the L_0 variant the text channel reads."""
    import torch


    model.eval()
    macros, cons, masks = [], [], []
    with torch.inference_mode():
        for k in range(0, len(a), batch_size):
            idx = np.arange(k, min(k + batch_size, len(a)))
            b = torch_batch(a, idx, feats, None, device, prompt)
            if ablate == "image":
                b["cls"] = feats.blank_cls.expand_as(b["cls"]).to(device)
                b["patches"] = feats.blank_patches.expand_as(b["patches"]).to(device)
            elif ablate == "sketch":
                b["points"] = torch.zeros_like(b["points"])
                b["geometry"] = torch.zeros_like(b["geometry"])
                b["ends"] = torch.zeros_like(b["ends"])
                b["area"] = torch.zeros_like(b["area"])
            elif ablate == "language":
                half = b["text"].shape[1] // 2
                b["text"][:, half:] = 0
            out = model(b)
            macros.append(out["logits"].argmax(-1).cpu().numpy())
            cons.append(out["constraint"].argmax(-1).cpu().numpy())
            masks.append(torch.sigmoid(out["mask"]).cpu().numpy())
    return {"macro": np.concatenate(macros), "constraint": np.concatenate(cons),
            "mask": np.concatenate(masks)}


def accuracy_of(model: Any, a: TaskArrays, feats: Any, device: str) -> dict[str, float]:
    """Validation figures logged per epoch."""
    p = predict(model, a, feats, device)["macro"]
    valid = a.labels != IGNORE
    right = (p == a.labels) | ~valid
    return {"val_macro_accuracy": float((p == a.labels)[valid].mean()) if valid.any() else 0.0,
            "val_task_all_correct": float(right.all(axis=1).mean())}


def figures(pred: np.ndarray, a: TaskArrays, vocab: tuple[str, ...], policy: str,
            held_out: Any, mask: np.ndarray | None = None) -> dict[str, Any]:
    """The eval JSON from per-segment predictions (N×M vocabulary ids)."""
    valid = a.labels != IGNORE
    ok = (pred == a.labels) & valid
    out: dict[str, Any] = {"policy": policy, "n_tasks": len(a), "n_segments": int(valid.sum()),
                           "macro_accuracy": _share(ok.sum(), valid.sum()),
                           "task_all_correct": _share((ok | ~valid).all(axis=1).sum(), len(a))}
    out["per_macro"] = {m: _share(ok[a.labels == i].sum(), (a.labels == i).sum())
                        for i, m in enumerate(vocab) if (a.labels == i).any()}

    def by(key: Any) -> dict[str, float | None]:
        groups: dict[str, list[int]] = {}
        for i, m in enumerate(a.meta):
            groups.setdefault(str(key(m)), []).append(i)
        return {g: _share(ok[ix].sum(), valid[ix].sum()) for g, ix in sorted(groups.items())}

    out["per_constraint"] = by(lambda m: m["constraint"] or "none")
    out["per_length"] = by(lambda m: m["length"])
    out["per_instruction_class"] = by(lambda m: m.get("instruction_class"))
    phr = by(lambda m: "none" if not m["template"] else (
        "held_out" if any(held_out(t) for t in m["template"].split("+")) else "seen"))
    out["phrasing"] = {k: phr.get(k) for k in ("seen", "held_out")}
    cu = vocab.index("check_under")
    tp = int(((pred == cu) & (a.labels == cu)).sum())
    out["check_under"] = {"precision": _share(tp, ((pred == cu) & valid).sum()),
                          "recall": _share(tp, (a.labels == cu).sum()), "n": int((a.labels == cu).sum())}
    if mask is not None:
        sel = a.has_region & (np.array([m["constraint"] for m in a.meta]) == "avoid")
        if sel.any():
            p, t = mask[sel] > 0.5, a.region[sel] > 0.5
            inter, union = (p & t).sum(axis=1), (p | t).sum(axis=1)
            iou = np.where(union > 0, inter / np.maximum(union, 1), 1.0)
            out["keepout_iou"] = round(float(np.mean(iou)), 4)
        else:
            out["keepout_iou"] = None
    return out


def _share(num: Any, den: Any) -> float | None:
    return round(float(num) / float(den), 4) if den else None


def rules_predictions(samples: list[Any], a: TaskArrays, vocab: tuple[str, ...]) -> np.ndarray:
    """What the rules policy decides for each labelled segment (plan time, no perception)."""
    from types import SimpleNamespace

    from anyuser.policy.base import DecisionContext, get_policy

    rules: Any = get_policy("rules")  # R1–R6 read one segment at a time: no task needed
    ctx = DecisionContext()
    pred = np.full(a.labels.shape, IGNORE, np.int64)
    for i, s in enumerate(samples):
        r7 = _r7_strokes(s)
        for j, seg in enumerate(s.segments):
            if seg.stroke in r7:
                pred[i, j] = vocab.index("cover_area")
                continue
            view = SimpleNamespace(is_area=seg.is_area, is_closed=seg.is_area, dpsi_deg=seg.dpsi_deg)
            pred[i, j] = vocab.index(rules.decide(view, ctx).macro)
    return pred


def _r7_strokes(sample: Any) -> set[int]:
    """The strokes rule R7 holds for in a stored sample: straight arrows (what the network reads
    of them, :func:`anyuser.model.inputs.stroke_flags`) on a raised plane."""
    from anyuser.model.inputs import sample_segments, stroke_flags
    from anyuser.sketch.sweep import RAISED_PLANE_M

    if float(sample.camera.get("plane_z_m", 0.0)) < RAISED_PLANE_M:
        return set()
    return {k for k, (arrow, straight) in stroke_flags(sample_segments(sample)).items() if arrow and straight}


def confusion_png(pred: np.ndarray, a: TaskArrays, vocab: tuple[str, ...], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    valid = a.labels != IGNORE
    c = Counter(zip(a.labels[valid].tolist(), pred[valid].tolist(), strict=True))
    m = np.array([[c.get((i, j), 0) for j in range(len(vocab))] for i in range(len(vocab))], float)
    norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(vocab)), vocab, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(vocab)), vocab, fontsize=8)
    for i in range(len(vocab)):
        for j in range(len(vocab)):
            if m[i, j]:
                ax.text(j, i, str(int(m[i, j])), ha="center", va="center", fontsize=7,
                        color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def evaluate_policy(data: str, split: str = "test", policy: str = "learned",
                    options: dict[str, Any] | None = None, *, ablate: str | None = None,
                    prompt: str = "zero", out_dir: str | None = None, limit: int | None = None
                    ) -> dict[str, Any]:
    """The eval figures of a policy on a dataset split (see the module docstring).

    ``prompt``: ``zero`` or ``one``, the L_0 the learned policy's text channel reads (the
    rules do not read text: recorded, nothing else)."""
    import json

    from anyuser.dataset.language import held_out
    from anyuser.dataset.storage import load
    from anyuser.plugins import get_catalog
    from anyuser.training import tasks

    if prompt not in ("zero", "one"):
        raise ValidationError(f"prompt must be zero or one, not {prompt!r}", code="invalid_value",
                              field="prompt")
    variant = f"{prompt}_shot"
    ds = load(data, split)
    samples = ds.samples[:limit] if limit else ds.samples
    if not samples:
        raise ValidationError(f"{data} has no {split} tasks", code="empty_split", field="split")
    vocab = tuple(get_catalog().macros.names())
    mask = None
    if policy == "rules":
        if ablate:
            raise ValidationError("ablations apply to the learned policy", code="invalid_value",
                                  field="ablate")
        a = tasks.build(samples, vocab)
        pred = rules_predictions(samples, a, vocab)
    else:
        from anyuser.policy.base import get_policy
        from anyuser.training.features import MemoryFeatures

        pol: Any = get_policy(policy, **(options or {}))
        vocab = pol.cfg.vocab
        a = tasks.build(samples, vocab)
        feats = MemoryFeatures(ds, samples, pol.vision, pol.text)
        p = predict(pol.net, a, feats, pol.device, ablate=ablate, prompt=variant)
        pred, mask = p["macro"], p["mask"]
    res = figures(pred, a, vocab, policy, held_out, mask)
    res.update(split=split, ablate=ablate, prompt=variant)
    if out_dir:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        png = out / (f"confusion-{policy}{'-no-' + ablate if ablate else ''}"
                     f"{'-one-shot' if prompt == 'one' else ''}.png")
        confusion_png(pred, a, vocab, png, f"{policy} on {split} ({len(samples)} tasks)")
        res["confusion_png"] = str(png)
        (out / png.with_suffix(".json").name).write_text(json.dumps(res, indent=1))
    return res
