"""Contract tests every encoder plugin's tests reuse (φ_S, φ_V, φ_L).

Subclass :class:`EncoderContract` and provide ``kind``, ``name`` (the registered name) and,
if the factory needs them, ``options``::

    class TestMyVision(EncoderContract):
        kind = "vision"
        name = "my_vit"
        options = {"weights": str(WEIGHTS)}

It checks what the core relies on (:mod:`anyuser.model.encoders`): the registered output
dimension, output shapes, determinism in eval mode, that a frozen encoder has no trainable
parameter and builds no graph, that a trainable one passes gradients, and that it moves
between devices.
"""

from __future__ import annotations

from typing import Any, ClassVar

import pytest

from anyuser.model.encoders import KP_TYPES, create_encoder


class EncoderContract:
    """Behaviour every registered encoder must show."""

    kind: ClassVar[str] = "vision"
    name: ClassVar[str] = ""
    options: ClassVar[dict[str, Any]] = {}
    batch: ClassVar[int] = 2

    @pytest.fixture
    def encoder(self) -> Any:
        return create_encoder(self.kind, self.name, **self.options).eval()

    def make_input(self, encoder: Any, seed: int = 0) -> Any:
        """A batch the encoder takes: points, images, or texts."""
        import torch

        g = torch.Generator().manual_seed(seed)
        if self.kind == "sketch":
            t = torch.linspace(-1, 1, getattr(encoder, "points", 32))
            line = torch.stack([t, 0.3 * torch.sin(3 * t)], dim=-1)
            return (line[None] + 0.01 * torch.randn(self.batch, len(t), 2, generator=g)).float()
        if self.kind == "vision":
            s = getattr(encoder, "image_size", 224)
            return torch.rand(self.batch, 3, s, s, generator=g)
        return ["mop along here, then this patch", "avoid the rug"][: self.batch]

    def run(self, encoder: Any, x: Any) -> Any:
        return encoder.encode(x) if self.kind == "text" else encoder(x)

    @staticmethod
    def primary(out: Any) -> Any:
        """The encoder's main feature: φ_S's ``feature``, φ_V's CLS, φ_L's sentence vector."""
        if isinstance(out, dict):
            return out["feature"]
        if isinstance(out, tuple):
            return out[0]
        return out

    def test_output_dimension_is_the_registered_one(self, encoder):
        from anyuser.plugins import get_catalog

        spec = get_catalog().encoders.get(self.name).spec
        assert spec.kind == self.kind and encoder.output_dim == spec.output_dim

    def test_output_shapes(self, encoder):
        import torch

        with torch.no_grad():
            out = self.run(encoder, self.make_input(encoder))
        d = encoder.output_dim
        assert tuple(self.primary(out).shape) == (self.batch, d)
        assert torch.isfinite(self.primary(out)).all()
        if self.kind == "vision":
            _, patches = out
            assert patches.ndim == 3 and patches.shape[0] == self.batch and patches.shape[2] == d
            assert patches.shape[1] == encoder.grid ** 2
        if self.kind == "sketch":
            p = self.make_input(encoder).shape[1]
            assert tuple(out["kp_logits"].shape) == (self.batch, p, len(KP_TYPES))
            assert tuple(out["kp_offset"].shape) == (self.batch, p, 2)

    def test_deterministic_in_eval_mode(self, encoder):
        import torch

        x = self.make_input(encoder)
        with torch.no_grad():
            a, b = self.primary(self.run(encoder, x)), self.primary(self.run(encoder, x))
        assert torch.equal(a, b)

    def test_frozen_means_no_gradients_and_trainable_means_gradients(self, encoder):
        import torch

        params = list(encoder.parameters())
        if encoder.frozen:
            assert not any(p.requires_grad for p in params)
            out = self.primary(self.run(encoder, self.make_input(encoder)))
            assert not out.requires_grad
            return
        encoder.train()
        x = self.make_input(encoder)
        if isinstance(x, torch.Tensor):
            x = x.requires_grad_(False)
        self.primary(self.run(encoder, x)).pow(2).mean().backward()
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in params)

    def test_moves_between_devices(self, encoder):
        import torch

        devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
        for dev in devices:
            enc = encoder.to(dev)
            x = self.make_input(enc)
            if isinstance(x, torch.Tensor):
                x = x.to(dev)
            with torch.no_grad():
                assert self.primary(self.run(enc, x)).device.type == dev
        encoder.to("cpu")
