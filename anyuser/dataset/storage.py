"""The on-disk format of HouseholdSketch-Sim (``anyuser.dataset/1``) and its typed loader.

    DIR/meta.json                      format, seed, image size, shards, counts
    DIR/shard-000-of-002/images.npy    uint8 N×S×S×3 (numpy .npy, memory-mapped on load)
    DIR/shard-000-of-002/samples.jsonl one JSON object per sample, in image order
    DIR/DATASET.md, DIR/examples.png   the dataset card

Images are the user's photo resized to S×S (224 by default); ``camera`` is the model of
the full-resolution photo (640×480), so a stored pixel (u, v) is (u·640/S, v·480/S) there.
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

FORMAT = "anyuser.dataset/1"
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
    """Writes one shard: a preallocated image array and the annotation lines."""

    def __init__(self, root: Path, shard: int, n_shards: int, n: int, image_size: int):
        self.dir = root / f"shard-{shard:03d}-of-{n_shards:03d}"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.images = np.lib.format.open_memmap(
            self.dir / "images.npy", mode="w+", dtype=np.uint8, shape=(n, image_size, image_size, 3)
        )
        self.lines = (self.dir / "samples.jsonl").open("wb")
        self.size = image_size
        self.n = 0

    def add(self, sample: dict[str, Any], rgb: np.ndarray) -> None:
        from PIL import Image

        small = Image.fromarray(rgb).resize((self.size, self.size), Image.Resampling.BILINEAR)
        self.images[self.n] = np.asarray(small)
        self.lines.write(msgspec.json.encode({**sample, "image_index": self.n}) + b"\n")
        self.n += 1

    def close(self) -> None:
        self.images.flush()
        self.lines.close()


class HouseholdSketch(Sequence[Sample]):
    """A loaded dataset: typed samples, memory-mapped images, torch batches.

    Args:
        root: The dataset folder.
        split: Only samples of this split.
    """

    def __init__(self, root: str | Path, split: str | None = None):
        self.root = Path(root)
        meta_path = self.root / "meta.json"
        if not meta_path.is_file():
            raise ValidationError(
                f"{self.root} is not an AnyUser dataset (no meta.json)", code="file_not_found", field="dir"
            )
        self.meta = json.loads(meta_path.read_text())
        if self.meta.get("format") != FORMAT:
            raise ValidationError(
                f"unsupported dataset format {self.meta.get('format')!r}",
                code="unsupported_schema",
                field="format",
            )
        self._images: dict[str, np.ndarray] = {}
        self.samples: list[Sample] = []
        dec = msgspec.json.Decoder(Sample)
        for shard in self.meta["shards"]:
            d = self.root / shard
            self._images[shard] = np.load(d / "images.npy", mmap_mode="r")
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
        ``has_text`` B, and ``text`` (list of str or None)."""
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
            yield {
                "image": torch.from_numpy(img).permute(0, 3, 1, 2).contiguous(),
                "seg_points": torch.from_numpy(pts),
                "seg_mask": torch.from_numpy(mask),
                "labels": torch.from_numpy(labels),
                "length": torch.tensor([LENGTH_CATEGORIES.index(s.length_category) for s in batch]),
                "has_text": torch.tensor([s.text is not None for s in batch]),
                "text": [s.text for s in batch],
                "ids": [s.id for s in batch],
            }


def load(root: str | Path, split: str | None = None) -> HouseholdSketch:
    """Load a generated dataset (``anyuser dataset generate``)."""
    return HouseholdSketch(root, split)
