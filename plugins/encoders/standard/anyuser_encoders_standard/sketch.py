"""φ_S: the paper's 1-D convolutional keypoint detector over a segment's ordered points.

Input: B×P×2, a segment's points in drawing order, normalised to [-1, 1]² (the dataset's
``points``, resampled to P). Each point gets a feature from a stack of 1-D convolutions over
the sequence (positions and their differences: where the pen is and where it goes). Two
heads read those features per point: the keypoint type (none / start / end / corner) and an
offset regressing the keypoint's exact location from that point. The segment feature
aggregates per-keypoint embeddings — the point features pooled with the softmax weights of
each keypoint type — with the mean and max over the sequence, through an MLP.
"""

from __future__ import annotations

import torch
from torch import nn

from anyuser.model.encoders import KP_TYPES


class _Block(nn.Module):
    def __init__(self, c_in: int, c_out: int, dilation: int):
        super().__init__()
        self.conv = nn.Conv1d(c_in, c_out, 5, padding=2 * dilation, dilation=dilation)
        self.norm = nn.GroupNorm(8, c_out)
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.gelu(self.norm(self.conv(x))) + self.skip(x)


class SketchKeypointEncoder(nn.Module):
    """φ_S (D_S = 256 as in the paper).

    Args:
        dim: Output feature size.
        hidden: Channels of the convolution stack.
        points: Points per segment it expects (the input is resampled to this by the caller).
        frozen: Never train (a pre-trained φ_S used as a fixed feature).
    """

    def __init__(self, dim: int = 256, hidden: int = 128, points: int = 32, frozen: bool = False):
        super().__init__()
        self.output_dim, self.points, self.frozen = dim, points, frozen
        # dilations 1, 2, 4, 1: a receptive field of ~30 points, a whole resampled segment
        self.blocks = nn.Sequential(_Block(5, hidden, 1), _Block(hidden, hidden, 2),
                                    _Block(hidden, hidden, 4),
                                    _Block(hidden, hidden, 1))
        self.kp_type = nn.Conv1d(hidden, len(KP_TYPES), 1)
        self.kp_offset = nn.Conv1d(hidden, 2, 1)
        self.embed = nn.Linear(hidden, hidden)
        n_kp = len(KP_TYPES) - 1  # start, end, corner
        self.aggregate = nn.Sequential(nn.Linear(hidden * n_kp + 2 * hidden, 2 * dim), nn.GELU(),
                                       nn.Linear(2 * dim, dim))
        if frozen:
            self.requires_grad_(False)

    def forward(self, points: torch.Tensor) -> dict[str, torch.Tensor]:
        """``feature`` B×D, ``kp_logits`` B×P×4, ``kp_offset`` B×P×2."""
        with torch.set_grad_enabled(torch.is_grad_enabled() and not self.frozen):
            d = torch.diff(points, dim=1, prepend=points[:, :1])
            # where along the stroke a point is (0 → 1): start and end are positions in order
            t = torch.linspace(0, 1, points.shape[1], device=points.device).expand(points.shape[0], -1)
            x = torch.cat([points, d * points.shape[1] / 2, t[..., None]], dim=-1).transpose(1, 2)
            h = self.blocks(x)  # B×C×P
            logits = self.kp_type(h).transpose(1, 2)
            offset = self.kp_offset(h).transpose(1, 2)
            e = self.embed(h.transpose(1, 2))  # B×P×C
            w = torch.softmax(logits[..., 1:], dim=1)  # per keypoint type, a distribution over points
            per_kp = torch.einsum("bpk,bpc->bkc", w, e).flatten(1)
            feat = self.aggregate(torch.cat([per_kp, e.mean(dim=1), e.amax(dim=1)], dim=-1))
        return {"feature": feat, "kp_logits": logits, "kp_offset": offset}
