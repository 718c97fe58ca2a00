"""Plan latency of the learned policy: one photo + words + a 30-segment sketch.

Prints p50/p90 of ``anyuser.pipeline.plan`` with the learned policy loaded (φ_V and φ_L run
once per job, in ``Policy.begin``), the same plan re-encoding the photo and the words for every
segment (what a per-segment policy would cost), their ratio, and the resident memory the
loaded policy adds. Asserts nothing.

    .venv/bin/python bench/plan.py [--checkpoint FILE] [--runs 30]

Without ``--checkpoint`` it uses the shipped one, or (if none) an untrained network of the
same size (latency does not depend on the weights).
"""

from __future__ import annotations

import argparse
import io
import math
import resource
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def zigzag(n_segments: int) -> dict:
    pts = [[40.0 + 560.0 * i / n_segments, 300.0 + (60.0 if i % 2 else -60.0)] for i in range(n_segments + 1)]
    return {"schema": "anyuser.sketch/1", "width": 640, "height": 480, "strokes": [pts]}


def untrained_checkpoint(path: Path) -> Path:
    import torch

    from anyuser.model import checkpoint as ckpt
    from anyuser.model.net import AnyUserNet, NetConfig
    from anyuser.model.runtime import build_encoders
    from anyuser.plugins import get_catalog

    spec = {"sketch": {"name": "sketch_conv", "options": {}},
            "vision": {"name": "household_cnn", "options": {"pretrained": False, "frozen": True}},
            "text": {"name": "minilm", "options": {}}}
    enc = build_encoders(spec)
    cfg = NetConfig(tuple(get_catalog().macros.names()), vision_dim=192, text_dim=768)
    torch.manual_seed(0)
    net = AnyUserNet(cfg, enc["sketch"])
    ckpt.save(path, net_config=cfg.to_dict(), state_dict=net.state_dict(),
              encoders={k: ckpt.encoder_record(k, v["name"], v["options"], encoder=enc[k])
                        for k, v in spec.items()})
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--segments", type=int, default=30)
    args = ap.parse_args()
    import json

    from PIL import Image

    from anyuser.grounding.camera import CameraModel
    from anyuser.pipeline import decode_image, plan
    from anyuser.policy.base import DecisionContext, Task, get_policy
    from anyuser.policy.learned import DEFAULT_CHECKPOINT
    from anyuser.wire import parse_sketch

    ck = args.checkpoint or (str(DEFAULT_CHECKPOINT) if DEFAULT_CHECKPOINT.is_file() else None)
    tmp = tempfile.TemporaryDirectory()
    if ck is None:
        ck = str(untrained_checkpoint(Path(tmp.name) / "untrained.pt"))
        print("(no checkpoint: an untrained network of the shipped size)")
    from anyuser.sketch import SegmentationConfig, segment_sketch

    camera = CameraModel.look_at((2.0, -1.5, 1.5), (2.0, 1.5, 0.0), width=640, height=480)
    for legs in range(args.segments, 0, -1):  # a zigzag whose legs stay under L_max: one segment each
        sketch = parse_sketch(json.dumps(zigzag(legs)))
        if len(segment_sketch(sketch, SegmentationConfig(), camera).segments) <= args.segments:
            break
    buf = io.BytesIO()
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (480, 640, 3), np.uint8)).save(buf, "PNG")
    image = decode_image(buf.getvalue())
    text = "mop along here but not over the rug"
    before = rss_mb()
    policy = get_policy("learned", checkpoint=ck)
    loaded = rss_mb()
    kw = {"grounding": camera, "text": text, "policy": "learned", "image": image,
          "policy_options": {"checkpoint": ck}}
    p = plan(sketch, **kw)  # warm-up
    n = len(p.segmentation.segments)
    once = []
    for _ in range(args.runs):
        t = time.perf_counter()
        plan(sketch, **kw)
        once.append(time.perf_counter() - t)
    # the same decisions, re-encoding the task for every segment
    per_segment = []
    ctx = DecisionContext()
    for _ in range(max(3, args.runs // 5)):
        t = time.perf_counter()
        for s in p.segmentation.segments:
            policy.begin(Task(p.segmentation, image, camera, text)).decide(s, ctx)
        per_segment.append(time.perf_counter() - t)
    p50, p90 = statistics.median(once), sorted(once)[math.ceil(0.9 * len(once)) - 1]
    slow = statistics.median(per_segment)
    print(f"plan with the learned policy, {n} segments, photo 640x480, words: "
          f"p50 {p50 * 1e3:.1f} ms, p90 {p90 * 1e3:.1f} ms ({args.runs} runs)")
    print(f"re-encoding photo and words per segment: p50 {slow * 1e3:.1f} ms -> {slow / p50:.1f}x slower")
    print(f"resident memory: {before:.0f} MB before loading the policy, {loaded:.0f} MB after "
          f"(+{loaded - before:.0f} MB)")


if __name__ == "__main__":
    main()
