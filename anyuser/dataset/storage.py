"""The on-disk format of HouseholdSketch-Sim (``anyuser.dataset/2``) and its typed loader.

    DIR/meta.json                          format, seed, image size, shards, counts, patch grid
    DIR/shard-000-of-002/images.npy        uint8 N×S×S×3 (numpy .npy, memory-mapped on load)
    DIR/shard-000-of-002/patch_class.npy   uint8 N×14×14: majority class (SEMANTIC_CLASSES)
    DIR/shard-000-of-002/patch_free_m.npy  float16 N×14×14: median free height, m
    DIR/shard-000-of-002/patch_depth_m.npy float16 N×14×14: median optical-axis depth, m
    DIR/shard-000-of-002/samples.jsonl     one JSON object per sample, in image order
    DIR/DATASET.md, DIR/examples.png       the dataset card

Images are the user's photo resized to S×S (224 by default); ``camera`` is the model of
the full-resolution photo (640×480), so a stored pixel (u, v) is (u·640/S, v·480/S) there.

Patch (i, j) covers rows i·S/14 … (i+1)·S/14 and columns j·S/14 … (j+1)·S/14 of the stored
image, that is, the same region of the photo. Its targets, over the pixels of that region:

* ``patch_class``: the majority (most common) semantic class (void: nothing hit; tabletops:
  the table's top and legs are ``table``, what stands on it ``clutter``, the ground ``floor``).
* ``patch_free_m``: the median free height at the pixels' surface points: on the floor and
  rugs, the clearance of the lowest obstacle whose footprint covers the point (what stands
  over it), :data:`FREE_CAP_M` where nothing does; on a top on legs (table, bed, chair …) its
  clearance (the free height above the floor under it); 0 on legs, solid furniture, walls and
  void. Tabletops: the table top is the work plane, with nothing over it (the cap); clutter
  and legs 0; the ground as a floor (the table's underside over it, else the cap).
* ``patch_depth_m``: the median depth along the optical axis, 0 where nothing was hit.

Format 1 (``anyuser.dataset/1``) is the same without the three patch files; it still loads.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from anyuser.errors import ValidationError
from anyuser.policy.vocab import VOCABULARY
from anyuser.polyline import resample

FORMAT = "anyuser.dataset/2"
FORMATS = ("anyuser.dataset/1", FORMAT)  # what the loader reads; 1 has no patch targets
PATCH_GRID = 14
FREE_CAP_M = 2.5  # free height where nothing stands overhead (the rooms' walls are 2.5 m)
SEMANTIC_CLASSES = ("void", "floor", "wall", "rug", "table", "desk", "bed", "sofa", "chair", "cabinet",
                    "counter", "console", "vanity", "bathtub", "plant", "pet_bed", "power_strip",
                    "stairs", "clutter")
PATCH_TARGETS = {"patch_class": np.uint8, "patch_free_m": np.float16, "patch_depth_m": np.float16}
MACROS = VOCABULARY  # label ids index the policy vocabulary
KEYPOINT_TYPES = ("start", "end", "corner")
LENGTH_CATEGORIES = ("short", "medium", "long")


class Keypoint(msgspec.Struct):
    type: str
    xy: list[float]


class SegmentLabel(msgspec.Struct):
    """One drawn segment with its label (``points``: the segment normalised to [-1, 1]²)."""

    index: int
    stroke: int
    macro: str
    is_area: bool
    dpsi_deg: float
    intended_dpsi_deg: float | None
    length_m: float | None
    points: list[list[float]]
    keypoints: list[Keypoint]
    point_range: list[int]


class Sample(msgspec.Struct):
    """One annotated task (see DATASET.md for every field)."""

    id: str
    split: str
    scene: dict[str, Any]
    camera: dict[str, Any]
    sketch: dict[str, Any]
    text: str | None
    text_template: str | None
    instruction_class: str
    constraint: str | None
    length_category: str
    corners: int
    intended_corners: int
    noise_bound_px: float
    objects_in_view: list[str]
    target: dict[str, Any] | None
    intended: dict[str, Any]
    segments: list[SegmentLabel]
    image_index: int = -1
    shard: str = ""
    arrowhead: str | None = None  # the style the path's arrowhead was drawn in, if any
    arrowhead_read: bool = False  # the segmenter recognised an arrowhead on this sketch


class ShardWriter:
    """Writes one shard: preallocated image and patch-target arrays and the annotation lines."""

    def __init__(self, root: Path, shard: int, n_shards: int, n: int, image_size: int):
        self.dir = root / f"shard-{shard:03d}-of-{n_shards:03d}"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.images = np.lib.format.open_memmap(
            self.dir / "images.npy", mode="w+", dtype=np.uint8, shape=(n, image_size, image_size, 3)
        )
        g = (PATCH_GRID, PATCH_GRID)
        self.patches = {
            k: np.lib.format.open_memmap(self.dir / f"{k}.npy", mode="w+", dtype=t, shape=(n, *g))
            for k, t in PATCH_TARGETS.items()
        }
        self.lines = (self.dir / "samples.jsonl").open("wb")
        self.size = image_size
        self.n = 0

    def add(self, sample: dict[str, Any], rgb: np.ndarray, patches: dict[str, np.ndarray]) -> None:
        """Append one sample, its photo (resized to S×S) and its patch targets (14×14 each)."""
        from PIL import Image

        small = Image.fromarray(rgb).resize((self.size, self.size), Image.Resampling.BILINEAR)
        self.images[self.n] = np.asarray(small)
        for k, arr in self.patches.items():
            arr[self.n] = patches[k]
        self.lines.write(msgspec.json.encode({**sample, "image_index": self.n}) + b"\n")
        self.n += 1

    def close(self) -> None:
        self.images.flush()
        for arr in self.patches.values():
            arr.flush()
        self.lines.close()


class HouseholdSketch(Sequence[Sample]):
    """A loaded dataset: typed samples, memory-mapped images and patch targets, torch batches.

    Args:
        root: The dataset folder.
        split: Only samples of this split.
    """

    def __init__(self, root: str | Path, split: str | None = None):
        self.root = Path(root)
        meta_path = self.root / "meta.json"
        if not meta_path.is_file():
            have = sorted(p.name for p in self.root.glob("shard-*-of-*") if (p / "done.json").is_file()) \
                if self.root.is_dir() else []
            if have:
                total = int(have[0].rsplit("-", 1)[-1])
                raise ValidationError(
                    f"{self.root} holds {len(have)} of the {total} shards of a dataset ({', '.join(have)}): "
                    "generate the others into the same folder with the same --n and --seed "
                    f"(anyuser dataset generate --shard i/{total}); meta.json is written when the last "
                    "one finishes", code="dataset_incomplete", field="dir")
            raise ValidationError(
                f"{self.root} is not an AnyUser dataset (no meta.json)", code="file_not_found", field="dir"
            )
        self.meta = json.loads(meta_path.read_text())
        if self.meta.get("format") not in FORMATS:
            raise ValidationError(
                f"unsupported dataset format {self.meta.get('format')!r}",
                code="unsupported_schema",
                field="format",
            )
        self.has_patches = self.meta["format"] != FORMATS[0]
        self._images: dict[str, np.ndarray] = {}
        self._patches: dict[str, dict[str, np.ndarray]] = {}
        self.samples: list[Sample] = []
        dec = msgspec.json.Decoder(Sample)
        for shard in self.meta["shards"]:
            d = self.root / shard
            self._images[shard] = np.load(d / "images.npy", mmap_mode="r")
            if self.has_patches:
                self._patches[shard] = {k: _load_patches(d / f"{k}.npy") for k in PATCH_TARGETS}
            for line in (d / "samples.jsonl").read_bytes().splitlines():
                s = dec.decode(line)
                s.shard = shard
                if split is None or s.split == split:
                    self.samples.append(s)

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> Sample:  # type: ignore[override]
        return self.samples[i]

    def image(self, s: Sample) -> np.ndarray:
        """The stored photo of a sample, S×S×3 uint8."""
        return np.asarray(self._images[s.shard][s.image_index])

    def patch_targets(self, s: Sample) -> dict[str, np.ndarray] | None:
        """A sample's 14×14 patch targets (``patch_class`` uint8, ``patch_free_m`` and
        ``patch_depth_m`` float16; see the module docstring), or None in a format-1 dataset."""
        if not self.has_patches:
            return None
        return {k: np.asarray(a[s.image_index]) for k, a in self._patches[s.shard].items()}

    def batches(
        self,
        batch_size: int = 32,
        *,
        shuffle: bool = True,
        seed: int = 0,
        points_per_segment: int = 32,
        max_segments: int | None = None,
    ) -> Iterator[dict[str, Any]]:
        """Torch-ready batches: ``image`` B×3×S×S float in [0, 1], ``seg_points``
        B×M×P×2 (segments resampled to P points), ``seg_mask`` B×M, ``labels`` B×M (macro ids in
        :data:`MACROS`, −100 on padding), ``length`` B (index in :data:`LENGTH_CATEGORIES`),
        ``has_text`` B, and ``text`` (list of str or None); with patch targets (format 2) also
        ``patch_class`` B×14×14 int64 (index in :data:`SEMANTIC_CLASSES`), ``patch_free_m`` and
        ``patch_depth_m`` B×14×14 float32."""
        import torch

        # every segment fits (default: the most any sample has), so no label is ever dropped
        max_segments = max_segments or max((len(x.segments) for x in self.samples), default=1)

        order = np.arange(len(self))
        if shuffle:
            np.random.default_rng(seed).shuffle(order)
        for k in range(0, len(order), batch_size):
            idx = order[k : k + batch_size]
            batch = [self.samples[i] for i in idx]
            img = np.stack([self.image(s) for s in batch]).astype(np.float32) / 255.0
            pts = np.zeros((len(batch), max_segments, points_per_segment, 2), np.float32)
            mask = np.zeros((len(batch), max_segments), bool)
            labels = np.full((len(batch), max_segments), -100, np.int64)
            for b, s in enumerate(batch):
                for j, seg in enumerate(s.segments[:max_segments]):
                    pts[b, j] = resample(np.asarray(seg.points, np.float32), points_per_segment)
                    mask[b, j] = True
                    labels[b, j] = MACROS.index(seg.macro)
            out: dict[str, Any] = {
                "image": torch.from_numpy(img).permute(0, 3, 1, 2).contiguous(),
                "seg_points": torch.from_numpy(pts),
                "seg_mask": torch.from_numpy(mask),
                "labels": torch.from_numpy(labels),
                "length": torch.tensor([LENGTH_CATEGORIES.index(s.length_category) for s in batch]),
                "has_text": torch.tensor([s.text is not None for s in batch]),
                "text": [s.text for s in batch],
                "ids": [s.id for s in batch],
            }
            if self.has_patches:
                tg = [self.patch_targets(s) for s in batch]
                for name in PATCH_TARGETS:
                    dtype = np.int64 if name == "patch_class" else np.float32
                    arr = np.stack([t[name] for t in tg if t is not None]).astype(dtype)
                    out[name] = torch.from_numpy(arr)
            yield out


def _load_patches(path: Path) -> np.ndarray:
    if not path.is_file():
        raise ValidationError(
            f"{path} is missing: a {FORMAT} shard has per-patch targets", code="file_not_found", field="dir"
        )
    return np.load(path, mmap_mode="r")


def load(root: str | Path, split: str | None = None) -> HouseholdSketch:
    """Load a generated dataset (``anyuser dataset generate``)."""
    return HouseholdSketch(root, split)
