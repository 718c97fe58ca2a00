"""vit_b16 (φ_V): the encoder contract, both checkpoint layouts, and refused checkpoints.

No real ImageNet weights can be downloaded here, so a randomly initialised ViT-B/16 is saved
once per session (timm layout, and the same tensors renamed to torchvision's layout).
"""

from __future__ import annotations

from typing import Any

import pytest
import torch

from anyuser.errors import ValidationError
from anyuser.model.encoders import create_encoder
from anyuser.testing.encoders import EncoderContract


def _to_torchvision(sd: dict[str, torch.Tensor], mlp: str = "mlp.0/mlp.3") -> dict[str, torch.Tensor]:
    """timm names → torchvision ``vit_b_16`` names, written out independently of the loader."""
    fc1, fc2 = mlp.split("/")
    out = {"class_token": sd["cls_token"], "encoder.pos_embedding": sd["pos_embed"],
           "conv_proj.weight": sd["patch_embed.proj.weight"], "conv_proj.bias": sd["patch_embed.proj.bias"],
           "encoder.ln.weight": sd["norm.weight"], "encoder.ln.bias": sd["norm.bias"],
           "heads.head.weight": torch.zeros(1000, 768), "heads.head.bias": torch.zeros(1000)}
    for i in range(12):
        b, t = f"blocks.{i}.", f"encoder.layers.encoder_layer_{i}."
        for src, dst in [("norm1", "ln_1"), ("norm2", "ln_2"), ("attn.proj", "self_attention.out_proj"),
                         ("mlp.fc1", fc1), ("mlp.fc2", fc2)]:
            for p in ("weight", "bias"):
                out[f"{t}{dst}.{p}"] = sd[f"{b}{src}.{p}"]
        out[f"{t}self_attention.in_proj_weight"] = sd[f"{b}attn.qkv.weight"]
        out[f"{t}self_attention.in_proj_bias"] = sd[f"{b}attn.qkv.bias"]
    return out


@pytest.fixture(scope="session")
def vit_state() -> dict[str, torch.Tensor]:
    from anyuser_encoders_standard.vit import ViTB16

    torch.manual_seed(0)
    return {k: v.clone() for k, v in ViTB16(frozen=False).state_dict().items()}


@pytest.fixture(scope="session")
def vit_files(tmp_path_factory, vit_state) -> dict[str, str]:
    d = tmp_path_factory.mktemp("vit")
    timm = {**vit_state, "head.weight": torch.zeros(1000, 768), "head.bias": torch.zeros(1000)}
    torch.save(timm, d / "timm.pth")
    # torchvision layout, nested the way training checkpoints nest it
    torch.save({"model": _to_torchvision(vit_state), "epoch": 3}, d / "torchvision.pth")
    return {"timm": str(d / "timm.pth"), "torchvision": str(d / "torchvision.pth"), "dir": str(d)}


class TestViTB16Contract(EncoderContract):
    kind = "vision"
    name = "vit_b16"

    @pytest.fixture(scope="class")
    @classmethod
    def encoder(cls, vit_files) -> Any:  # one 86 M-parameter build for all contract tests
        return create_encoder(cls.kind, cls.name, weights=vit_files["timm"]).eval()

    def test_attributes(self, encoder):
        assert (encoder.output_dim, encoder.grid, encoder.image_size, encoder.frozen) == (768, 14, 224, True)
        encoder.train()
        assert not encoder.training  # a frozen backbone stays in eval mode


def test_timm_and_torchvision_layouts_give_identical_features(vit_files, tmp_path, vit_state):
    from anyuser_encoders_standard.vit import vit_b16
    from safetensors.torch import save_file

    timm, tv = vit_b16(weights=vit_files["timm"]), vit_b16(weights=vit_files["torchvision"])
    x = torch.rand(1, 3, 224, 224, generator=torch.Generator().manual_seed(1))
    (a_cls, a_patches), (b_cls, b_patches) = timm(x), tv(x)
    assert torch.equal(a_cls, b_cls) and torch.equal(a_patches, b_patches)
    assert a_cls.shape == (1, 768) and a_patches.shape == (1, 196, 768)
    # the final norm is applied to the patches (its weight is 1 and bias 0 at initialisation)
    assert torch.allclose(a_patches.mean(-1), torch.zeros(1, 196), atol=1e-4)
    # older torchvision names its MLP linear_1/linear_2; a safetensors file loads the same way
    layout = _to_torchvision(vit_state, "mlp.linear_1/mlp.linear_2")
    save_file({k: v.contiguous() for k, v in layout.items()}, str(tmp_path / "tv.safetensors"))
    loaded = vit_b16(weights=str(tmp_path / "tv.safetensors")).state_dict()
    assert loaded.keys() == vit_state.keys()
    assert all(torch.equal(loaded[k], vit_state[k]) for k in vit_state)  # same tensors → same outputs


def test_other_sizes_are_resized_and_a_trainable_model_builds_a_graph(vit_files):
    from anyuser_encoders_standard.vit import vit_b16

    enc = vit_b16(weights=vit_files["timm"], frozen=False).train()
    assert enc.training and all(p.requires_grad for p in enc.parameters())
    cls, patches = enc(torch.rand(1, 3, 97, 130))
    assert cls.shape == (1, 768) and patches.shape == (1, 196, 768)
    assert cls.requires_grad and cls.grad_fn is not None


def _refusal(path: str) -> ValidationError:
    from anyuser_encoders_standard.vit import vit_b16

    with pytest.raises(ValidationError) as info:
        vit_b16(weights=path)
    assert info.value.code == "checkpoint_invalid" and info.value.field == "weights"
    return info.value


def test_missing_key_wrong_shape_and_garbage_are_checkpoint_invalid(vit_state, tmp_path):
    # Cheap stand-ins: zero tensors expanded to the right shapes share a one-element storage,
    # so these files are a few kB although they name every ViT-B/16 tensor.
    fake = {k: torch.zeros(()).expand(v.shape) for k, v in vit_state.items()}
    no_norm = {k: v for k, v in fake.items() if k != "blocks.3.norm2.weight"}
    torch.save(no_norm, tmp_path / "missing.pth")
    assert "blocks.3.norm2.weight" in _refusal(str(tmp_path / "missing.pth")).message
    torch.save({**fake, "pos_embed": torch.zeros(()).expand(1, 577, 768)}, tmp_path / "shape.pth")
    msg = _refusal(str(tmp_path / "shape.pth")).message
    assert "pos_embed" in msg and "577" in msg
    torch.save({**fake, "blocks.0.ls1.gamma": torch.zeros(768)}, tmp_path / "layerscale.pth")
    assert "blocks.0.ls1.gamma" in _refusal(str(tmp_path / "layerscale.pth")).message
    (tmp_path / "garbage.pth").write_bytes(b"\x00not a checkpoint" * 100)
    _refusal(str(tmp_path / "garbage.pth"))
    (tmp_path / "garbage.safetensors").write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{{{{")
    _refusal(str(tmp_path / "garbage.safetensors"))
    torch.save([1, 2, 3], tmp_path / "list.pt")
    assert "not a state dict" in _refusal(str(tmp_path / "list.pt")).message
    assert "no weights file" in _refusal(str(tmp_path / "absent.pth")).message


def test_weights_are_required():
    with pytest.raises(ValidationError) as info:
        create_encoder("vision", "vit_b16")
    assert info.value.code == "invalid_option"
