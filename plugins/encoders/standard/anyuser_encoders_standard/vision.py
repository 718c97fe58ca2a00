"""φ_V, the offline default: a compact convolutional encoder with a CLS vector and a patch grid.

No ImageNet or CLIP weights can be downloaded where AnyUser is built, so this encoder is
pre-trained on HouseholdSketch-Sim renders with dense targets the simulator knows for free
(per-patch semantic class, free height under the patch, depth: ``anyuser model pretrain-vision``)
and then frozen, as the paper freezes its ViT. Four stride-2 stages take a 224 × 224 photo to
a 14 × 14 grid of 192-dimensional patch features (the ViT-B/16 grid, smaller vectors); the CLS
vector is an attention-pooled summary of the grid.

The pre-trained weights ship with the package (``weights/household_cnn.pt``); without them
the factory refuses (``checkpoint_invalid``) unless ``pretrained=False`` asks for a fresh,
trainable encoder (what pre-training starts from).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from anyuser.errors import ValidationError

WEIGHTS = Path(__file__).resolve().parent / "weights" / "household_cnn.pt"
MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


def _stage(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class HouseholdCNN(nn.Module):
    """CLS B×D and patches B×196×D from B×3×S×S images in [0, 1] (resized to 224).

    Args:
        dim: Patch feature size.
        frozen: Parameters never train; eval mode always (BatchNorm uses its statistics).
    """

    grid = 14
    image_size = 224

    def __init__(self, dim: int = 192, frozen: bool = True):
        super().__init__()
        self.output_dim, self.frozen = dim, frozen
        self.features = nn.Sequential(_stage(3, 32), _stage(32, 64), _stage(64, 128), _stage(128, dim))
        self.mix = nn.Conv2d(dim, dim, 3, padding=1)  # each patch sees its neighbours
        self.pool_query = nn.Parameter(torch.zeros(dim))
        self.cls = nn.Linear(dim, dim)
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1))
        if frozen:
            self.requires_grad_(False)

    def train(self, mode: bool = True) -> HouseholdCNN:
        return super().train(mode and not self.frozen)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        with torch.set_grad_enabled(torch.is_grad_enabled() and not self.frozen):
            x = images
            if x.shape[-1] != self.image_size or x.shape[-2] != self.image_size:
                x = nn.functional.interpolate(x, size=(self.image_size, self.image_size), mode="bilinear",
                                              align_corners=False)
            f = self.features((x - self.mean) / self.std)
            f = f + self.mix(f)
            patches = f.flatten(2).transpose(1, 2)  # B×196×D, row-major
            w = torch.softmax(patches @ self.pool_query / patches.shape[-1] ** 0.5, dim=1)
            cls = self.cls((w[..., None] * patches).sum(dim=1))
        return cls, patches


def household_cnn(weights: str | None = None, pretrained: bool = True, frozen: bool | None = None,
                  device: str = "cpu") -> HouseholdCNN:
    """The encoder with its pre-trained weights (the packaged file, or ``weights``).

    Args:
        weights: A state dict file (``anyuser model pretrain-vision`` writes one).
        pretrained: False: a fresh encoder (trainable unless ``frozen``), for pre-training.
        frozen: Default: frozen when pre-trained.
        device: Where to put it.

    Raises:
        ValidationError: ``checkpoint_invalid``: no weights file, or not this encoder's.
    """
    frozen = pretrained if frozen is None else frozen
    enc = HouseholdCNN(frozen=frozen)
    enc.weights_digest = None  # which pre-trained weights (checkpoints record it: features depend on them)
    if pretrained:
        path = Path(weights) if weights else WEIGHTS
        if not path.is_file():
            raise ValidationError(f"no pre-trained household_cnn weights at {path}: run `anyuser model "
                                  "pretrain-vision` (or pass pretrained=False)", code="checkpoint_invalid",
                                  field="weights")
        try:
            import hashlib

            enc.weights_digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
            state = torch.load(path, map_location="cpu", weights_only=True)
            enc.load_state_dict(state.get("state_dict", state))
        except (RuntimeError, KeyError, AttributeError, ValueError) as exc:
            raise ValidationError(f"{path} is not a household_cnn state dict: {exc}"[:500],
                                  code="checkpoint_invalid", field="weights") from None
        if frozen:
            enc.requires_grad_(False)
    return enc.to(device).train(not frozen)
