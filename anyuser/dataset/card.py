"""The dataset card: DATASET.md with counts, per-patch target statistics, stroke statistics
against human drawings, and a grid of example photos with their sketches (segments coloured by
label)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.dataset.storage import FREE_CAP_M, PATCH_GRID, SEMANTIC_CLASSES, HouseholdSketch
from anyuser.dataset.strokes import HUMAN_STROKES, corner_radius, stroke_stats

HUMAN = HUMAN_STROKES


def _table(title: str, counts: Counter, total: int | None = None) -> str:
    total = total or sum(counts.values()) or 1
    rows = "".join(
        f"| {k} | {v} | {100 * v / total:.1f} % |\n" for k, v in sorted(counts.items(), key=lambda x: -x[1])
    )
    return f"\n### {title}\n\n| value | count | share |\n|---|---|---|\n{rows}"


def human_stats(path: Path = HUMAN) -> dict[str, float] | None:
    if not path.is_file():
        return None
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    pick = [d for d in rows if d["category"] in ("line", "square", "zigzag", "triangle")]
    drawings = [[np.column_stack(s[:2]).astype(float) for s in d["strokes"]] for d in pick]
    st = stroke_stats(drawings)
    st["corner_radius_median"] = float(np.median([r for d in drawings if len(d) for r in corner_radius(d)]))
    return st


def synthetic_stats(ds: HouseholdSketch, limit: int = 400) -> dict[str, float]:
    drawings = [[np.asarray(s, float) for s in x.sketch["strokes"]] for x in ds.samples[:limit]]
    st = stroke_stats(drawings)
    radii = [r for d in drawings for r in corner_radius(d)]
    st["corner_radius_median"] = float(np.median(radii)) if radii else float("nan")
    return st


def example_grid(ds: HouseholdSketch, path: Path, n: int = 12, cols: int = 4) -> None:
    from PIL import Image, ImageDraw

    from anyuser.viz import macro_color

    tile = 256
    picks = [ds.samples[i] for i in np.linspace(0, len(ds) - 1, min(n, len(ds))).astype(int)]
    grid = Image.new("RGB", (cols * tile, ((len(picks) + cols - 1) // cols) * tile), (30, 30, 30))
    for k, s in enumerate(picks):
        im = Image.fromarray(ds.image(s)).resize((tile, tile))
        d = ImageDraw.Draw(im)
        sx, sy = tile / s.sketch["width"], tile / s.sketch["height"]
        strokes = [np.asarray(st, float) for st in s.sketch["strokes"]]
        d.text(
            (4, 4), f"{s.scene['category']} / {s.instruction_class} / {s.length_category}", fill=(255, 255, 0)
        )
        for st in strokes:
            d.line([(x * sx, y * sy) for x, y in st], fill=(255, 255, 255), width=5)
        for seg in s.segments:  # each segment over its stroke, in its label's colour
            a, b = seg.point_range
            pts = strokes[seg.stroke][max(0, a - 1) : b + 1]
            if len(pts) > 1:
                d.line([(x * sx, y * sy) for x, y in pts], fill=macro_color(seg.macro), width=3)
        grid.paste(im, ((k % cols) * tile, (k // cols) * tile))
    grid.save(path)


def patch_section(ds: HouseholdSketch) -> str:
    """Counts of the per-patch targets (none in a format-1 dataset)."""
    tg = [t for t in (ds.patch_targets(s) for s in ds.samples) if t is not None]
    if not tg:
        return ""
    cls = np.concatenate([t["patch_class"].ravel() for t in tg])
    free = np.concatenate([t["patch_free_m"].ravel() for t in tg]).astype(np.float32)
    depth = np.concatenate([t["patch_depth_m"].ravel() for t in tg]).astype(np.float32)
    g = ds.meta.get("patch_grid", PATCH_GRID)
    out = [
        f"\n## Per-patch targets\n\nA {g} × {g} grid over every image: `patch_class` (majority "
        "semantic class), `patch_free_m` (median free height: what stands over the floor point, "
        f"{FREE_CAP_M} m where nothing does, 0 on solid furniture and walls), `patch_depth_m` "
        "(median optical-axis depth). `ds.patch_targets(sample)`; in batches `patch_class`, "
        "`patch_free_m`, `patch_depth_m`.\n",
        _table("Patch class (share of all patches)", Counter(SEMANTIC_CLASSES[c] for c in cls)),
        "\n| free height | share of patches |\n|---|---|\n"
        f"| 0 (solid, wall, void) | {100 * np.mean(free == 0):.1f} % |\n"
        f"| under something (0 < h < {FREE_CAP_M} m) | "
        f"{100 * np.mean((free > 0) & (free < FREE_CAP_M)):.1f} % |\n"
        f"| open ({FREE_CAP_M} m) | {100 * np.mean(free >= FREE_CAP_M):.1f} % |\n",
        f"\nDepth of the patches that hit something: median {np.median(depth[depth > 0]):.2f} m, "
        f"95th percentile {np.percentile(depth[depth > 0], 95):.2f} m.\n",
    ]
    return "".join(out)


def write_card(root: Path, meta: dict[str, Any]) -> Path:
    ds = HouseholdSketch(root)
    S = ds.samples
    segs = [seg for s in S for seg in s.segments]
    card = [
        f"# HouseholdSketch-Sim ({len(S)} tasks)\n\n",
        "Synthetic counterpart of the AnyUser paper's HouseholdSketch: procedural SAPIEN scenes "
        "(eight household categories and tabletops), photos from a person's viewpoint, human-like "
        "strokes, words for two thirds of the tasks, and exact ground truth (intended world path or "
        "region, per-segment macro labels, keypoints, camera, per-patch class / free height / depth). "
        "Intended paths are routes toward a goal around the furniture, not random tangles.\n\n",
        f"Generated with `anyuser dataset generate --n {meta['n']} --seed {meta['seed']}` "
        f"(format `{meta['format']}`, images {meta['image_size']}×{meta['image_size']}, "
        f"{len(meta['shards'])} shards, per-patch targets on a {meta.get('patch_grid', PATCH_GRID)}² "
        "grid). Format: `anyuser/dataset/storage.py`; load with "
        "`anyuser.dataset.load(DIR)`.\n\n",
        "![examples](examples.png)\n\n",
        "## Counts\n",
    ]
    card.append(_table("Split (by scene seed: no test scene is in train)", Counter(s.split for s in S)))
    card.append(_table("Scene category", Counter(s.scene["category"] for s in S)))
    card.append(_table("Instruction class", Counter(s.instruction_class for s in S)))
    card.append(
        _table(
            "Length category (corners: short ≤ 2, medium 3–5, long ≥ 6)",
            Counter(s.length_category for s in S),
        )
    )
    card.append(_table("Macro (per segment)", Counter(seg.macro for seg in segs)))
    card.append(_table("Language constraint", Counter(s.constraint or "none" for s in S)))
    card.append(_table("Arrowhead at the path's end (style; read: the segmenter recognised it)",
                       Counter(f"{s.arrowhead}, {'read' if s.arrowhead_read else 'not read'}" if s.arrowhead
                               else "none" for s in S)))
    with_text = sum(s.text is not None for s in S)
    from anyuser.dataset.language import held_out

    held = sum(1 for s in S if s.text_template and any(held_out(t) for t in s.text_template.split("+")))
    card.append(
        f"\nWith words: {with_text} ({100 * with_text / max(len(S), 1):.0f} %); phrasings held out "
        f"for the test split appear in {held} test tasks and in no train or val task.\n"
    )
    card.append(patch_section(ds))
    syn, hum = synthetic_stats(ds), human_stats()
    card.append(
        "\n## Strokes against real human drawings\n\nLengths relative to each drawing's "
        "diagonal (Quick, Draw! lines, squares, zigzags, triangles, CC BY 4.0).\n\n"
        "| statistic | synthetic | human |\n|---|---|---|\n"
    )
    for k in syn:
        h = "n/a" if hum is None else f"{hum[k]:.4f}"
        card.append(f"| {k} | {syn[k]:.4f} | {h} |\n")
    (root / "DATASET.md").write_text("".join(card))
    example_grid(ds, root / "examples.png")
    return root / "DATASET.md"
