"""clip_text (φ_L): the encoder contract, both checkpoint layouts, tokenisation, refusals.

No real CLIP weights can be downloaded here, so a randomly initialised text tower of CLIP
ViT-B/16's size (width 512, 12 layers, 8 heads, context 77) is saved once per session in the
Hugging Face layout, with a tiny byte-level BPE (the 512 byte symbols and a few merges) in
place of CLIP's 49 408-token vocabulary. The OpenAI layout is the same tensors renamed.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

import pytest
import torch

from anyuser.errors import ValidationError
from anyuser.testing.encoders import EncoderContract

W, LAYERS, CTX, FF = 512, 12, 77, 2048
MERGES = [("m", "o"), ("mo", "p</w>"), ("a", "l"), ("o", "n"), ("on", "g</w>"), ("t", "h"), ("th", "e</w>"),
          ("th", "e"), ("the", "n</w>"), ("r", "u"), ("ru", "g</w>"), ("a", "v"), ("av", "o"), ("avo", "i"),
          ("avoi", "d</w>"), ("c", "h")]


def _byte_symbols() -> list[str]:
    """GPT-2/CLIP's printable stand-ins for the 256 bytes, in vocabulary order."""
    keep = [*range(33, 127), *range(161, 173), *range(174, 256)]
    rest = [b for b in range(256) if b not in keep]
    return [chr(b) for b in keep] + [chr(256 + i) for i in range(len(rest))]


def _vocab() -> list[str]:
    # OpenAI's SimpleTokenizer: bytes, bytes + "</w>", one token per merge, then the markers.
    base = _byte_symbols()
    return [*base, *(b + "</w>" for b in base), *("".join(m) for m in MERGES),
            "<|startoftext|>", "<|endoftext|>"]


VOCAB = _vocab()
SOT, EOT = len(VOCAB) - 2, len(VOCAB) - 1


def _random_hf_state(seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)

    def mat(o: int, i: int) -> torch.Tensor:
        return torch.randn(o, i, generator=g) / i ** 0.5

    def vec(n: int, around: float = 0.0) -> torch.Tensor:
        return around + 0.1 * torch.randn(n, generator=g)

    t = "text_model."
    sd = {t + "embeddings.token_embedding.weight": torch.randn(len(VOCAB), W, generator=g) * 0.3,
          t + "embeddings.position_embedding.weight": torch.randn(CTX, W, generator=g) * 0.1,
          t + "final_layer_norm.weight": vec(W, 1.0), t + "final_layer_norm.bias": vec(W),
          "text_projection.weight": mat(W, W)}
    for n in range(LAYERS):
        p = f"{t}encoder.layers.{n}."
        for name in ("q_proj", "k_proj", "v_proj", "out_proj"):
            sd[f"{p}self_attn.{name}.weight"], sd[f"{p}self_attn.{name}.bias"] = mat(W, W), vec(W)
        for ln in ("layer_norm1", "layer_norm2"):
            sd[f"{p}{ln}.weight"], sd[f"{p}{ln}.bias"] = vec(W, 1.0), vec(W)
        sd[f"{p}mlp.fc1.weight"], sd[f"{p}mlp.fc1.bias"] = mat(FF, W), vec(FF)
        sd[f"{p}mlp.fc2.weight"], sd[f"{p}mlp.fc2.bias"] = mat(W, FF), vec(W)
    return sd


def _to_openai(hf: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    t = "text_model."
    sd = {"token_embedding.weight": hf[t + "embeddings.token_embedding.weight"],
          "positional_embedding": hf[t + "embeddings.position_embedding.weight"],
          "ln_final.weight": hf[t + "final_layer_norm.weight"],
          "ln_final.bias": hf[t + "final_layer_norm.bias"],
          "text_projection": hf["text_projection.weight"].t().contiguous(),
          "logit_scale": torch.tensor(4.6), "visual.proj": torch.zeros(768, 512)}  # ignored: not text
    for n in range(LAYERS):
        p, o = f"{t}encoder.layers.{n}.", f"transformer.resblocks.{n}."
        for x in ("weight", "bias"):
            sd[f"{o}attn.in_proj_{x}"] = torch.cat([hf[f"{p}self_attn.{q}_proj.{x}"] for q in "qkv"])
            for src, dst in [("self_attn.out_proj", "attn.out_proj"), ("layer_norm1", "ln_1"),
                             ("layer_norm2", "ln_2"), ("mlp.fc1", "mlp.c_fc"), ("mlp.fc2", "mlp.c_proj")]:
                sd[f"{o}{dst}.{x}"] = hf[f"{p}{src}.{x}"]
    return sd


def _write_tokenizer(d: Path) -> None:
    (d / "vocab.json").write_text(json.dumps({w: i for i, w in enumerate(VOCAB)}), "utf-8")
    (d / "merges.txt").write_text("#version: 0.2\n" + "".join(f"{a} {b}\n" for a, b in MERGES), "utf-8")


CONFIG = {"architectures": ["CLIPTextModelWithProjection"], "model_type": "clip_text_model",
          "vocab_size": len(VOCAB), "hidden_size": W, "intermediate_size": FF, "projection_dim": 512,
          "num_hidden_layers": LAYERS, "num_attention_heads": 8, "max_position_embeddings": CTX,
          "hidden_act": "quick_gelu", "layer_norm_eps": 1e-5, "bos_token_id": SOT, "eos_token_id": EOT,
          "pad_token_id": EOT}


@pytest.fixture(scope="session")
def hf_state() -> dict[str, torch.Tensor]:
    return _random_hf_state()


@pytest.fixture(scope="session")
def clip_files(tmp_path_factory, hf_state) -> dict[str, Path]:
    from safetensors.torch import save_file

    root = tmp_path_factory.mktemp("clip")
    hf = root / "hf"
    hf.mkdir()
    save_file(hf_state, str(hf / "model.safetensors"))
    (hf / "config.json").write_text(json.dumps(CONFIG), "utf-8")
    _write_tokenizer(hf)
    torch.save({"state_dict": _to_openai(hf_state)}, root / "openai.pt")
    bpe = "#version: 0.2\n" + "".join(f"{a} {b}\n" for a, b in MERGES)
    (root / "bpe.txt.gz").write_bytes(gzip.compress(bpe.encode("utf-8")))
    return {"hf": hf, "openai": root / "openai.pt", "bpe": root / "bpe.txt.gz", "root": root}


@pytest.fixture(scope="session")
def clip_hf(clip_files) -> Any:
    from anyuser_encoders_standard.clip_text import clip_text

    return clip_text(weights=str(clip_files["hf"]))


TEXTS = ["Mop along here, then this patch", "avoid the rug", "MOP  the\tlong  rug!"]


class TestClipTextContract(EncoderContract):
    kind = "text"
    name = "clip_text"

    @pytest.fixture(scope="class")
    @classmethod
    def encoder(cls, clip_hf) -> Any:  # loaded once: the contract tests only read it
        return clip_hf.eval()

    def test_attributes_and_normalised_features(self, encoder):
        assert (encoder.output_dim, encoder.frozen) == (512, True)
        encoder.train()
        assert not encoder.training
        out = encoder.encode(TEXTS)
        assert out.shape == (3, 512) and torch.allclose(out.norm(dim=-1), torch.ones(3), atol=1e-5)
        assert not torch.allclose(out[0], out[1])


def test_tokenisation_is_clips(clip_hf):
    ids = clip_hf.tokenize(["MOP  the\tlong  rug!", "x" * 500])
    v = {w: i for i, w in enumerate(VOCAB)}
    words = ["mop</w>", "the</w>", "l", "ong</w>", "rug</w>", "!</w>"]  # lower-cased, merged, split
    assert ids[0, :8].tolist() == [SOT, *(v[w] for w in words), EOT] and not ids[0, 8:].any()
    assert ids[1, 0] == SOT and ids[1, -1] == EOT and ids.shape == (2, CTX)  # truncated to the context


def test_openai_layout_gives_the_same_features(clip_files, clip_hf):
    from anyuser_encoders_standard.clip_text import clip_text

    oa = clip_text(weights=str(clip_files["openai"]), bpe=str(clip_files["bpe"]))
    assert torch.allclose(oa.encode(TEXTS), clip_hf.encode(TEXTS), atol=1e-6)
    # the weights file inside the HF directory, and an explicit tokenizer directory, load too
    direct = clip_text(weights=str(clip_files["hf"] / "model.safetensors"), bpe=str(clip_files["hf"]))
    assert torch.equal(direct.encode(TEXTS), clip_hf.encode(TEXTS))


def test_matches_transformers(clip_files, clip_hf, tmp_path):
    transformers = pytest.importorskip("transformers")
    from anyuser_encoders_standard.clip_text import clip_text

    ref = transformers.CLIPTextModelWithProjection.from_pretrained(str(clip_files["hf"])).eval()
    ids = clip_hf.tokenize(TEXTS)
    with torch.no_grad():
        expected = torch.nn.functional.normalize(ref(input_ids=ids).text_embeds, dim=-1)
    assert torch.allclose(clip_hf.encode(TEXTS), expected, atol=1e-4)
    # transformers' own CLIP tokenizer agrees on the ids, and its tokenizer.json loads as bpe=
    tok = transformers.CLIPTokenizer(vocab=str(clip_files["hf"] / "vocab.json"),
                                     merges=str(clip_files["hf"] / "merges.txt"))
    for text, row in zip(TEXTS, ids, strict=True):
        theirs = tok(text)["input_ids"]
        assert row[: len(theirs)].tolist() == theirs
    tok.save_pretrained(str(tmp_path))
    fast = clip_text(weights=str(clip_files["openai"]), bpe=str(tmp_path / "tokenizer.json"))
    assert torch.equal(fast.tokenize(TEXTS), ids)


def _refusal(field: str = "weights", **options: Any) -> ValidationError:
    from anyuser_encoders_standard.clip_text import clip_text

    with pytest.raises(ValidationError) as info:
        clip_text(**options)
    assert info.value.code == "checkpoint_invalid" and info.value.field == field
    return info.value


def test_broken_checkpoints_are_checkpoint_invalid(clip_files, hf_state, tmp_path):
    assert "no weights file" in _refusal(weights=str(tmp_path / "absent.pt")).message
    assert "model.safetensors" in _refusal(weights=str(tmp_path)).message  # a directory without weights
    (tmp_path / "garbage.bin").write_bytes(b"PK\x03\x04 definitely not torch" * 50)
    _refusal(weights=str(tmp_path / "garbage.bin"))

    def hf_dir(name: str, sd: dict[str, torch.Tensor], tokenizer: bool = True) -> str:
        # pytorch_model.bin of expanded zeros: every tensor shares a one-element storage, so
        # these checkpoints have the real names and shapes but take a few kB
        d = tmp_path / name
        d.mkdir()
        torch.save({k: torch.zeros(()).expand(v.shape) for k, v in sd.items()}, d / "pytorch_model.bin")
        (d / "config.json").write_text(json.dumps(CONFIG), "utf-8")
        if tokenizer:
            _write_tokenizer(d)
        return str(d)

    key = "text_model.encoder.layers.4.mlp.fc2.bias"
    missing = hf_dir("missing", {k: v for k, v in hf_state.items() if k != key})
    assert key.replace("text_model.encoder.layers", "transformer.resblocks").replace(
        "mlp.fc2", "mlp.c_proj") in _refusal(weights=missing).message
    q = "text_model.encoder.layers.2.self_attn.k_proj.weight"
    no_k = hf_dir("no_k", {k: v for k, v in hf_state.items() if k != q})
    assert "only q/v" in _refusal(weights=no_k).message
    bad = hf_dir("shape", {**hf_state, key: torch.zeros(511)})
    assert "(511,)" in _refusal(weights=bad).message
    wide = hf_dir("wide", {**hf_state, "text_projection.weight": torch.zeros(768, 512)})
    assert "512" in _refusal(weights=wide).message
    assert "tokenizer" in _refusal(weights=hf_dir("no_tok", hf_state, tokenizer=False)).message
    _refusal("bpe", weights=str(clip_files["openai"]), bpe=str(tmp_path / "nope.txt.gz"))
    (tmp_path / "bad.txt.gz").write_bytes(b"not gzip")
    _refusal("bpe", weights=str(clip_files["openai"]), bpe=str(tmp_path / "bad.txt.gz"))
    # a tokenizer with more tokens than the embedding has rows
    small = {**hf_state, "text_model.embeddings.token_embedding.weight": torch.zeros(100, W)}
    assert "100-token" in _refusal(weights=hf_dir("small_vocab", small)).message
