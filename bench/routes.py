"""Routes, not tangles: how often intended paths cross themselves, per length class, the route
sampler (``intents.sample_path``) beside the random walk it replaced (kept below as
``old_sample_path``), on the same scenes, viewpoints and seeds. Prints figures; asserts nothing.

    .venv/bin/python bench/routes.py [--scenes 60] [--seed 0] [--per 2]

Each scene is built and photographed as the generator does (SAPIEN, the same viewpoints as
``make_task``), so the free space is the visible, unoccluded floor (or table top) of a photo.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict

import numpy as np
import shapely

from anyuser.dataset import intents as it
from anyuser.dataset.generator import (
    SCENE_KINDS,
    TASKS_PER_SCENE,
    GenConfig,
    SceneRenderer,
    _free_space,
    _viewpoint,
    scene_seeds,
)

SEG_M = {"short": (0.4, 1.1), "medium": (0.35, 0.9), "long": (0.3, 0.6)}  # as generator._intent


def old_sample_path(
    space: it.Space,
    rng: np.random.Generator,
    corners: int,
    seg_m: tuple[float, float],
    start: np.ndarray | None = None,
    heading: float | None = None,
) -> np.ndarray | None:
    """The sampler before routes (commit 686d1e8): a random walk of free, visible legs."""
    for _ in range(30):
        p = start if start is not None else space.random_point(rng)
        if p is None:
            return None
        h = rng.uniform(-math.pi, math.pi) if heading is None else heading
        pts = [p]
        ok = True
        for i in range(corners + 1):
            placed = False
            for _ in range(10):
                hi = h + (it._turn(rng) if i > 0 else 0.0)
                q = pts[-1] + rng.uniform(*seg_m) * np.array([math.cos(hi), math.sin(hi)])
                if space.ok_segment(pts[-1], q):
                    pts.append(q)
                    h, placed = hi, True
                    break
            if not placed:
                ok = False
                break
        if ok:
            return it._curve_some_corners(np.asarray(pts), rng)
    return None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--per", type=int, default=2, help="paths per viewpoint and length class")
    a = ap.parse_args()
    renderer = SceneRenderer()
    cfg = GenConfig(seed=a.seed)
    # (sampler, length) -> made, asked, self-crossing, corners, metres, seconds
    st: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0, 0, 0, 0, 0.0, 0.0])
    seeds = scene_seeds(cfg, 0, 1)
    for _ in range(a.scenes):
        scene_seed = next(seeds)
        kind = SCENE_KINDS[scene_seed % len(SCENE_KINDS)]
        scene = renderer.build(kind, scene_seed)
        plane_z = scene.top_z_m if kind == "tabletop" else 0.0
        for t in range(TASKS_PER_SCENE):
            rng = np.random.default_rng([cfg.seed, scene_seed, t])
            eye, target, fovy = _viewpoint(kind, scene, rng)
            _, cam = renderer.render(eye, target, fovy, plane_z)
            space = it.Space(_free_space(kind, scene), cam, renderer.sees_plane)
            for li, length in enumerate(it.LENGTHS):
                lo, hi = it.LENGTHS[length]
                seg = SEG_M[length] if kind != "tabletop" else tuple(x / 5 for x in SEG_M[length])
                for r in range(a.per):
                    for name, fn in (("old", old_sample_path), ("new", it.sample_path)):
                        g = np.random.default_rng([cfg.seed, scene_seed, t, li, r])  # same for both
                        k = int(g.integers(lo, hi + 1))
                        t0 = time.perf_counter()
                        path = fn(space, g, k, seg)  # type: ignore[operator]
                        s = st[(name, length)]
                        s[5] += time.perf_counter() - t0
                        s[1] += 1
                        if path is None:
                            continue
                        s[0] += 1
                        s[2] += not shapely.LineString(path).is_simple
                        s[3] += it.count_corners(path)
                        s[4] += float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    print(f"{a.scenes} scenes × {TASKS_PER_SCENE} viewpoints × {a.per} paths per length class "
          f"(seed {a.seed})")
    print("| length | sampler | made | self-crossing | mean corners | mean length m | ms per call |")
    print("|---|---|---|---|---|---|---|")
    for length in it.LENGTHS:
        for name in ("old", "new"):
            made, asked, cross, corners, metres, secs = st[(name, length)]
            m = max(made, 1)
            print(f"| {length} | {name} | {made}/{asked} | {100 * cross / m:.1f} % | {corners / m:.2f} "
                  f"| {metres / m:.2f} | {1000 * secs / max(asked, 1):.1f} |")


if __name__ == "__main__":
    main()
