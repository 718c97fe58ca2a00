"""φ_V: ViT-B/16 in plain torch, with ImageNet weights from a local file (``vit_b16``).

The paper freezes an ImageNet ViT-B/16 and reads its CLS vector and its 14 × 14 patch grid.
Nothing may be downloaded where AnyUser runs, so the user points ``weights`` at a state dict
they already have, in either of the two layouts such files come in:

* timm (``vit_base_patch16_224``): ``cls_token``, ``pos_embed``, ``patch_embed.proj.*``,
  ``blocks.N.{norm1,attn.qkv,attn.proj,norm2,mlp.fc1,mlp.fc2}.*``, ``norm.*``;
* torchvision (``vit_b_16``): ``class_token``, ``conv_proj.*``, ``encoder.pos_embedding``,
  ``encoder.layers.encoder_layer_N.{ln_1,self_attention.in_proj_*,self_attention.out_proj,
  ln_2,mlp.0,mlp.3}.*`` (or ``mlp.linear_1/linear_2``), ``encoder.ln.*``.

Both are the same network (pre-norm blocks, LayerNorm ε = 1e-6, exact GELU, q/k/v stacked in
one projection), so the torchvision names are mapped onto the timm ones this module uses.
Classifier heads (``head.*``, ``heads.*``) are ignored: φ_V needs only the features.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from anyuser.errors import ValidationError

MEAN = (0.485, 0.456, 0.406)  # ImageNet statistics: both layouts' ImageNet-1k weights expect them
STD = (0.229, 0.224, 0.225)
_IGNORED = ("head.", "heads.", "fc_norm.", "pre_logits.")  # classifier parts φ_V never runs


def _invalid(message: str, field: str = "weights") -> ValidationError:
    # Messages can list many keys; keep them readable in an anyuser.error/1 body.
    return ValidationError(message if len(message) <= 600 else message[:597] + "...",
                           code="checkpoint_invalid", field=field)


def parse_device(encoder: str, device: str) -> torch.device:
    """``device`` as a torch device, or ``invalid_option`` (field ``device``)."""
    try:
        return torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ValidationError(f"{encoder}: bad device {device!r}: {exc}", code="invalid_option",
                              field="device") from None


def read_state_dict(path: str | Path, field: str = "weights") -> dict[str, torch.Tensor]:
    """The tensors of a local ``.safetensors`` or ``torch.save`` file, unwrapped.

    A dict nested under ``"model"``, ``"state_dict"`` or ``"module"`` (training checkpoints)
    is unwrapped, and a ``module.`` prefix (DistributedDataParallel) dropped. Pickles are read
    with ``weights_only=True``: a weights file must never run code.

    Raises:
        ValidationError: ``checkpoint_invalid``: no such file, unreadable, or not a state dict.
    """
    p = Path(path).expanduser()
    if not p.is_file():
        raise _invalid(f"no weights file at {p}", field)
    try:
        if p.suffix == ".safetensors":
            from safetensors.torch import load_file

            sd: Any = load_file(str(p), device="cpu")
        else:
            sd = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # a truncated or foreign file: any reader error means the same to the user
        hint = ""
        if "TorchScript" in str(exc):
            hint = " (a TorchScript archive: save torch.jit.load(path).state_dict() with torch.save first)"
        raise _invalid(f"{p} is not a readable state dict{hint}: {type(exc).__name__}: {exc}",
                       field) from None
    for _ in range(3):  # checkpoints nest the weights at most a couple of levels deep
        if isinstance(sd, dict):
            inner = next((sd[k] for k in ("state_dict", "model", "module")
                          if isinstance(sd.get(k), dict)), None)
            if inner is not None:
                sd = inner
    if not isinstance(sd, dict) or not sd or not all(isinstance(v, torch.Tensor) for v in sd.values()):
        raise _invalid(f"{p} holds a {type(sd).__name__}, not a state dict of tensors", field)
    if all(k.startswith("module.") for k in sd):
        sd = {k[len("module."):]: v for k, v in sd.items()}
    return sd


def _torchvision_to_timm(sd: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """torchvision ``vit_b_16`` names → timm names (values untouched: the layouts agree)."""
    fixed = {"class_token": "cls_token", "encoder.pos_embedding": "pos_embed",
             "conv_proj.weight": "patch_embed.proj.weight", "conv_proj.bias": "patch_embed.proj.bias",
             "encoder.ln.weight": "norm.weight", "encoder.ln.bias": "norm.bias"}
    parts = {"ln_1": "norm1", "ln_2": "norm2", "self_attention.in_proj_weight": "attn.qkv.weight",
             "self_attention.in_proj_bias": "attn.qkv.bias", "self_attention.out_proj": "attn.proj",
             "mlp.0": "mlp.fc1", "mlp.3": "mlp.fc2", "mlp.linear_1": "mlp.fc1", "mlp.linear_2": "mlp.fc2"}
    layer = re.compile(r"encoder\.layers\.encoder_layer_(\d+)\.(.+)\.(weight|bias)$|"
                       r"encoder\.layers\.encoder_layer_(\d+)\.(self_attention\.in_proj_(?:weight|bias))$")
    out: dict[str, torch.Tensor] = {}
    for k, v in sd.items():
        if k in fixed:
            out[fixed[k]] = v
            continue
        m = layer.match(k)
        if m and m.group(5):
            out[f"blocks.{m.group(4)}.{parts[m.group(5)]}"] = v
        elif m and m.group(2) in parts:
            out[f"blocks.{m.group(1)}.{parts[m.group(2)]}.{m.group(3)}"] = v
        else:
            out[k] = v  # unknown: kept so the key check names it
    return out


class _Attention(nn.Module):
    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        q, k, v = self.qkv(x).view(b, n, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(q, k, v)  # fused kernels where the device has them
        return self.proj(y.transpose(1, 2).reshape(b, n, d))


class _Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1, self.act, self.fc2 = nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class _Block(nn.Module):
    def __init__(self, dim: int, heads: int, hidden: int):
        super().__init__()
        self.norm1, self.attn = nn.LayerNorm(dim, eps=1e-6), _Attention(dim, heads)
        self.norm2, self.mlp = nn.LayerNorm(dim, eps=1e-6), _Mlp(dim, hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.norm1(x))
        return x + self.mlp(self.norm2(x))


class ViTB16(nn.Module):
    """ViT-B/16: B×3×S×S images in [0, 1] → (CLS B×768, patches B×196×768).

    Parameter names follow timm's ``vit_base_patch16_224``, so its state dict loads as is.

    Args:
        frozen: Parameters never train, the module stays in eval mode and ``forward`` builds
            no autograd graph (the paper's frozen φ_V). False: a trainable backbone.
    """

    output_dim = 768
    grid = 14
    image_size = 224
    patch = 16
    depth = 12
    heads = 12
    mlp_dim = 3072

    def __init__(self, frozen: bool = True):
        super().__init__()
        d = self.output_dim
        self.frozen = frozen
        self.patch_embed = nn.Module()
        self.patch_embed.proj = nn.Conv2d(3, d, self.patch, stride=self.patch)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, d))
        self.pos_embed = nn.Parameter(torch.randn(1, self.grid ** 2 + 1, d) * 0.02)
        self.blocks = nn.ModuleList(_Block(d, self.heads, self.mlp_dim) for _ in range(self.depth))
        self.norm = nn.LayerNorm(d, eps=1e-6)
        # Not persistent: the state dict stays exactly timm's layout.
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1), persistent=False)
        if frozen:
            self.requires_grad_(False)
            self.eval()

    def train(self, mode: bool = True) -> ViTB16:
        # A policy's .train() must not flip a frozen backbone out of eval mode.
        return super().train(mode and not self.frozen)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """CLS and patch features of ``images`` (B×3×H×W in [0, 1]; resized to 224 × 224).

        Returns:
            ``(cls, patches)``: B×768 and B×196×768 (row-major 14 × 14 grid), both the last
            block's tokens after the final LayerNorm.
        """
        if self.frozen:
            # no_grad rather than inference_mode: the outputs feed a trainable policy, and
            # inference tensors could not be saved for its backward pass.
            with torch.no_grad():
                return self._features(images)
        return self._features(images)

    def _features(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValidationError(f"vit_b16 takes B×3×H×W images, got shape {tuple(images.shape)}",
                                  code="invalid_input", field="images")
        x = images.to(self.mean.device, self.mean.dtype)
        if x.shape[-2:] != (self.image_size, self.image_size):
            x = F.interpolate(x, size=(self.image_size, self.image_size), mode="bilinear",
                              align_corners=False, antialias=True)  # antialias: photos are downscaled
        x = self.patch_embed.proj((x - self.mean) / self.std).flatten(2).transpose(1, 2)
        x = torch.cat([self.cls_token.expand(x.shape[0], -1, -1), x], dim=1) + self.pos_embed
        for block in self.blocks:
            x = block(x)
        x = self.norm(x)
        return x[:, 0], x[:, 1:]


def _check_keys(sd: dict[str, torch.Tensor], expected: dict[str, torch.Size], source: str) -> None:
    missing = sorted(set(expected) - set(sd))
    unexpected = sorted(k for k in set(sd) - set(expected) if not k.startswith(_IGNORED))
    wrong = [f"{k} {tuple(sd[k].shape)} (expected {tuple(s)})" for k, s in expected.items()
             if k in sd and sd[k].shape != s]
    problems = []
    if missing:
        problems.append(f"missing keys: {', '.join(missing[:12])}" + (f" (+{len(missing) - 12} more)"
                                                                       if len(missing) > 12 else ""))
    if wrong:
        problems.append(f"mis-shaped keys: {', '.join(wrong[:8])}")
    if unexpected:
        problems.append(f"unexpected keys: {', '.join(unexpected[:8])}")
    if problems:
        raise _invalid(f"{source} is not a ViT-B/16 (patch 16, 224 px) state dict: " + "; ".join(problems))


def vit_b16(weights: str, frozen: bool = True, device: str = "cpu") -> ViTB16:
    """ViT-B/16 with the weights of a local timm or torchvision state dict.

    Args:
        weights: Path to a ``.safetensors`` or ``.pth``/``.pt`` state dict (timm or torchvision
            layout; nested under ``model``/``state_dict`` is fine).
        frozen: Keep the backbone frozen (the paper's setting).
        device: Where the module lives (``"cpu"``, ``"cuda"``, ``"cuda:1"``).

    Raises:
        ValidationError: ``checkpoint_invalid`` (field ``weights``): no file, not a state dict,
            or keys missing, mis-shaped or foreign (the message names them); ``invalid_option``
            (field ``device``): an unknown device.
    """
    if not weights:
        raise _invalid("vit_b16 needs weights=PATH to a local ViT-B/16 state dict (timm or torchvision)")
    dev = parse_device("vit_b16", device)
    sd = read_state_dict(weights)
    if any(k.startswith(("encoder.layers.", "conv_proj.")) or k == "class_token" for k in sd):
        sd = _torchvision_to_timm(sd)
    sd = {k: v for k, v in sd.items() if not k.startswith(_IGNORED)}
    model = ViTB16(frozen=frozen)
    _check_keys(sd, {k: v.shape for k, v in model.state_dict().items()}, str(weights))
    model.load_state_dict({k: v.float() for k, v in sd.items()})  # half-precision files become fp32
    return model.to(dev)
