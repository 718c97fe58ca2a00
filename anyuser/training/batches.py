"""One training or evaluation batch as torch tensors, from the task arrays and the frozen
features: what the trainer and the evaluation both feed the network (their one definition)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from anyuser.model.inputs import PROMPTS
from anyuser.training.tasks import IGNORE, TaskArrays


def torch_batch(a: TaskArrays, idx: np.ndarray, feats: Any, rng: np.random.Generator | None, device: str,
                 prompt: str = "zero_shot") -> dict[str, Any]:
    import torch

    pts = a.points[idx].copy()
    if rng is not None:  # the paper's augmentation: jitter, rotation ±5°, scale ±10 %
        th = rng.uniform(-math.radians(5), math.radians(5), (len(idx), 1, 1))
        sc = rng.uniform(0.9, 1.1, (len(idx), 1, 1))
        c, s = np.cos(th), np.sin(th)
        x, y = pts[..., 0], pts[..., 1]
        pts = np.stack([sc * (c * x - s * y), sc * (s * x + c * y)], axis=-1).astype(np.float32)
        pts += rng.normal(0, 0.01, pts.shape).astype(np.float32)
    labels = a.labels[idx].copy()
    eta = np.zeros(labels.shape, np.float32)
    perc = np.zeros((*labels.shape, 4), np.float32)
    if rng is not None:
        # P_t as the executor sees it: an obstacle with unknown clearance ahead on the segments a
        # person drew under furniture (check_under), a clear way ahead on the others
        on = (rng.random(labels.shape) < 0.3) & (labels != IGNORE)
        eta[on] = 1.0
        under = on & (labels == a.check_under)
        perc[under, 0] = 1.0
        # ...and what execution meets on a route: an obstacle nobody drew (the unexpected-obstacle
        # trial). Its clearance unknown, the subtask becomes measuring it (L_0's R4: check_under);
        # once measured, a way high enough leaves the segment's own macro, and so does one too low
        # on a turn (the executor's detour goes around what the base cannot pass)
        route = on & ~under & (labels != a.cover_area)
        met = route & (rng.random(labels.shape) < 0.3)
        kind = rng.random(labels.shape)
        unknown = met & (kind < 0.6)
        perc[unknown, 0] = 1.0
        labels[unknown] = a.check_under
        known = met & (kind >= 0.6) & ((kind < 0.8) | (labels != a.forward))
        h = rng.uniform(0.2, 1.8, labels.shape).astype(np.float32)  # measured / h_clearance
        high = known & (kind < 0.8)
        h[high] = np.maximum(h[high], 1.0)
        h[known & ~high] = np.minimum(h[known & ~high], 0.95)
        perc[known, 0], perc[known, 1], perc[known, 2] = 1.0, 1.0, h[known]
        perc[known, 3] = (h[known] < 1.0).astype(np.float32)
    cls, patches = feats.vision([a.ids[i] for i in idx])
    # L_0 zero-shot or one-shot, half each while training: either works at plan time
    prompts = ([prompt] * len(idx) if rng is None
               else [PROMPTS[int(k)] for k in rng.integers(0, len(PROMPTS), len(idx))])
    t = {"cls": cls, "patches": patches, "text": feats.text_vectors([a.texts[i] for i in idx], prompts),
         "area": a.area[idx], "points": pts,
         "geometry": a.geometry[idx], "ends": a.ends[idx], "seg_mask": a.seg_mask[idx], "eta": eta,
         "perception": perc, "labels": labels, "kp_cls": a.kp_cls[idx], "kp_off": a.kp_off[idx],
         "constraint": a.constraint[idx], "region": a.region[idx], "has_region": a.has_region[idx]}
    return {k: torch.from_numpy(np.ascontiguousarray(v)).to(device) for k, v in t.items()}
