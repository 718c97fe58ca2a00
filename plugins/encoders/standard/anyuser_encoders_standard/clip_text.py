"""φ_L: CLIP ViT-B/16's text transformer in plain torch, weights from local files (``clip_text``).

The paper embeds instructions with CLIP's text encoder. Nothing may be downloaded where
AnyUser runs, so ``weights`` points at files the user already has, in one of two layouts:

* Hugging Face (``openai/clip-vit-base-patch16``): a directory with ``config.json``,
  ``model.safetensors`` or ``pytorch_model.bin`` (``text_model.*`` and ``text_projection.weight``;
  the vision tower is ignored) and the tokenizer (``tokenizer.json``, or ``vocab.json`` +
  ``merges.txt``); ``weights`` may also name the weights file inside such a directory.
* OpenAI / open_clip: a state dict (``token_embedding.weight``, ``positional_embedding``,
  ``transformer.resblocks.N.*``, ``ln_final.*``, ``text_projection``) with ``bpe=PATH`` to
  OpenAI's ``bpe_simple_vocab_16e6.txt.gz`` (or a ``tokenizer.json``, or a directory of HF
  tokenizer files); without ``bpe`` the tokenizer files next to the weights are used.

The network is OpenAI's: token + learned position embeddings, pre-norm blocks under a causal
mask, a final LayerNorm, the hidden state at the first end-of-text token, then
``text_projection``. Sizes (vocabulary, width, depth, context) are read from the weights, so
only the projection must give CLIP ViT-B/16's 512 features. Tokenisation is CLIP's byte-level
BPE, built with the ``tokenizers`` library the way ``transformers`` builds it.
"""

from __future__ import annotations

import gzip
import json
import re
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from anyuser.errors import ValidationError
from anyuser_encoders_standard.vit import parse_device, read_state_dict

SOT, EOT = "<|startoftext|>", "<|endoftext|>"
OUTPUT_DIM = 512  # what `clip_text` is registered with: CLIP ViT-B/16's joint embedding
# CLIP's pre-tokenisation (as in transformers' CLIPTokenizer): contractions, letter runs,
# single digits, punctuation runs.
_PATTERN = r"<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+"
_WEIGHT_FILES = ("model.safetensors", "pytorch_model.bin", "open_clip_model.safetensors",
                 "open_clip_pytorch_model.bin")
_TEXT_KEYS = ("token_embedding.", "positional_embedding", "transformer.", "ln_final.", "text_projection")


def _invalid(message: str, field: str = "weights") -> ValidationError:
    return ValidationError(message if len(message) <= 600 else message[:597] + "...",
                           code="checkpoint_invalid", field=field)


class _QuickGELU(nn.Module):
    # OpenAI trained CLIP with this approximation; exact GELU would shift every feature.
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.sigmoid(1.702 * x)


class _Attention(nn.Module):
    def __init__(self, width: int, heads: int):
        super().__init__()
        self.heads = heads
        self.in_proj_weight = nn.Parameter(torch.empty(3 * width, width))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * width))
        self.out_proj = nn.Linear(width, width)
        nn.init.xavier_uniform_(self.in_proj_weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        qkv = F.linear(x, self.in_proj_weight, self.in_proj_bias)
        q, k, v = qkv.view(b, n, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(q, k, v, is_causal=True)  # a token sees only its left
        return self.out_proj(y.transpose(1, 2).reshape(b, n, d))


class _ResBlock(nn.Module):
    def __init__(self, width: int, heads: int, act: str, eps: float):
        super().__init__()
        self.ln_1, self.attn = nn.LayerNorm(width, eps=eps), _Attention(width, heads)
        self.ln_2 = nn.LayerNorm(width, eps=eps)
        self.mlp = nn.Module()
        self.mlp.c_fc, self.mlp.c_proj = nn.Linear(width, 4 * width), nn.Linear(4 * width, width)
        self.act = _QuickGELU() if act == "quick_gelu" else nn.GELU()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.ln_1(x))
        return x + self.mlp.c_proj(self.act(self.mlp.c_fc(self.ln_2(x))))


class CLIPTextEncoder(nn.Module):
    """CLIP's text tower: texts → L2-normalised B×512 features. Always frozen.

    Parameter names follow OpenAI's CLIP state dict (without the vision tower).

    Args:
        tokenizer: A ``tokenizers.Tokenizer`` doing CLIP's normalisation and byte-level BPE
            (no special tokens added: :meth:`tokenize` frames each text itself).
        vocab_size, width, layers, heads, context, proj_dim: The transformer's sizes.
        act: ``"quick_gelu"`` (OpenAI's weights) or ``"gelu"``.
        eps: LayerNorm epsilon.
    """

    frozen = True

    def __init__(self, tokenizer: Any, vocab_size: int, width: int = 512, layers: int = 12, heads: int = 8,
                 context: int = 77, proj_dim: int = OUTPUT_DIM, act: str = "quick_gelu", eps: float = 1e-5):
        super().__init__()
        self.tokenizer, self.context, self.output_dim = tokenizer, context, proj_dim
        self.sot, self.eot = tokenizer.token_to_id(SOT), tokenizer.token_to_id(EOT)
        self.token_embedding = nn.Embedding(vocab_size, width)
        self.positional_embedding = nn.Parameter(torch.randn(context, width) * 0.01)
        self.transformer = nn.Module()
        self.transformer.resblocks = nn.ModuleList(_ResBlock(width, heads, act, eps) for _ in range(layers))
        self.ln_final = nn.LayerNorm(width, eps=eps)
        self.text_projection = nn.Parameter(torch.randn(width, proj_dim) * width ** -0.5)
        self.requires_grad_(False)
        self.eval()

    def train(self, mode: bool = True) -> CLIPTextEncoder:
        return super().train(False)  # frozen: a policy's .train() leaves it in eval mode

    def tokenize(self, texts: list[str]) -> torch.Tensor:
        """B×context token ids: start, the text's BPE tokens (truncated to fit), end, zeros."""
        ids = torch.zeros(len(texts), self.context, dtype=torch.long)
        for i, enc in enumerate(self.tokenizer.encode_batch(list(texts), add_special_tokens=False)):
            row = [self.sot, *enc.ids[: self.context - 2], self.eot]  # OpenAI's truncate=True
            ids[i, : len(row)] = torch.tensor(row)
        return ids

    def encode(self, texts: list[str] | str) -> torch.Tensor:
        """L2-normalised CLIP text features, B×512, on the module's device; no graph."""
        if isinstance(texts, str):
            texts = [texts]
        ids = self.tokenize(texts)
        eot_at = (ids == self.eot).int().argmax(dim=-1)
        # Under the causal mask nothing after a text's end-of-text token reaches that token, so
        # the padding past the batch's longest text is never computed: same result, far fewer
        # FLOPs than the full context.
        n = int(eot_at.max()) + 1 if len(texts) else 1
        dev = self.positional_embedding.device
        ids, eot_at = ids[:, :n].to(dev), eot_at.to(dev)
        # no_grad rather than inference_mode: the features feed a trainable policy.
        with torch.no_grad():
            x = self.token_embedding(ids) + self.positional_embedding[:n]
            for block in self.transformer.resblocks:
                x = block(x)
            # The end-of-text token's state summarises the text (CLIP's pooling).
            x = self.ln_final(x[torch.arange(len(texts), device=x.device), eot_at])
            feats = x @ self.text_projection
            return F.normalize(feats, dim=-1)

    def forward(self, texts: list[str] | str) -> torch.Tensor:
        return self.encode(texts)


def _bytes_to_unicode() -> list[str]:
    """CLIP/GPT-2's byte → printable character table, in byte order of the vocabulary."""
    keep = [*range(ord("!"), ord("~") + 1), *range(ord("¡"), ord("¬") + 1), *range(ord("®"), ord("ÿ") + 1)]
    chars, extra = {b: chr(b) for b in keep}, 0
    for b in range(256):
        if b not in chars:
            chars[b], extra = chr(256 + extra), extra + 1
    return [chars[b] for b in keep] + [chars[b] for b in range(256) if b not in keep]


def _build_tokenizer(vocab: dict[str, int], merges: list[tuple[str, str]]) -> Any:
    from tokenizers import Regex, Tokenizer, normalizers, pre_tokenizers
    from tokenizers.models import BPE

    tok = Tokenizer(BPE(vocab=vocab, merges=merges, unk_token=EOT, end_of_word_suffix="</w>",
                        continuing_subword_prefix="", fuse_unk=False))
    tok.normalizer = normalizers.Sequence([normalizers.NFC(), normalizers.Replace(Regex(r"\s+"), " "),
                                           normalizers.Lowercase()])
    tok.pre_tokenizer = pre_tokenizers.Sequence([
        pre_tokenizers.Split(Regex(_PATTERN), behavior="removed", invert=True),
        pre_tokenizers.ByteLevel(add_prefix_space=False)])
    return tok


def _openai_bpe(path: Path) -> Any:
    """OpenAI's ``bpe_simple_vocab_16e6.txt(.gz)``: merges → the 49 408-token vocabulary."""
    raw = gzip.open(path).read() if path.suffix == ".gz" else path.read_bytes()
    lines = raw.decode("utf-8").split("\n")
    # OpenAI's SimpleTokenizer: skip the version line, use the first 48 894 merges only.
    merges = [tuple(m.split()) for m in lines[1: 49152 - 256 - 2 + 1] if m.strip()]
    if any(len(m) != 2 for m in merges):
        raise ValueError("a merge line is not two symbols")
    base = _bytes_to_unicode()
    words = [*base, *(b + "</w>" for b in base), *("".join(m) for m in merges), SOT, EOT]
    return _build_tokenizer({w: i for i, w in enumerate(words)}, merges)


def _load_tokenizer(path: Path) -> Any:
    """A CLIP tokenizer from a file (``.txt.gz``, ``tokenizer.json``) or an HF directory."""
    from tokenizers import Tokenizer

    if path.is_dir():
        for name in ("tokenizer.json", "vocab.json", "bpe_simple_vocab_16e6.txt.gz"):
            if (path / name).is_file():
                return _load_tokenizer(path / name)
        raise FileNotFoundError(f"no tokenizer.json, vocab.json + merges.txt or bpe_simple_vocab_16e6.txt.gz "
                                f"in {path}")
    if path.name.endswith((".txt.gz", ".txt")) and path.name != "merges.txt":
        return _openai_bpe(path)
    if path.name in ("vocab.json", "merges.txt"):
        vocab = json.loads((path.parent / "vocab.json").read_text("utf-8"))
        lines = (path.parent / "merges.txt").read_text("utf-8").splitlines()
        merges = [tuple(m.split()) for m in lines if m.strip() and not m.startswith("#version")]
        return _build_tokenizer(vocab, merges)
    tok = Tokenizer.from_file(str(path))
    tok.no_truncation()  # tokenize() frames, truncates and pads itself
    tok.no_padding()
    return tok


def _hf_to_openai(sd: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """HF ``CLIPTextModelWithProjection`` names → OpenAI names (q, k, v stacked)."""
    out: dict[str, torch.Tensor] = {}
    parts = {"self_attn.out_proj": "attn.out_proj", "layer_norm1": "ln_1", "layer_norm2": "ln_2",
             "mlp.fc1": "mlp.c_fc", "mlp.fc2": "mlp.c_proj"}
    qkv: dict[tuple[str, str], dict[str, torch.Tensor]] = {}
    for k, v in sd.items():
        if k == "text_projection.weight":
            out["text_projection"] = v.t()  # HF stores the Linear weight, OpenAI the matrix
        elif k == "text_model.embeddings.token_embedding.weight":
            out["token_embedding.weight"] = v
        elif k == "text_model.embeddings.position_embedding.weight":
            out["positional_embedding"] = v
        elif k.startswith("text_model.final_layer_norm."):
            out["ln_final." + k.rsplit(".", 1)[1]] = v
        elif m := re.fullmatch(r"text_model\.encoder\.layers\.(\d+)\.(.+)\.(weight|bias)", k):
            n, part, p = m.groups()
            if part in ("self_attn.q_proj", "self_attn.k_proj", "self_attn.v_proj"):
                qkv.setdefault((n, p), {})[part[-6]] = v
            else:
                out[f"transformer.resblocks.{n}.{parts.get(part, part)}.{p}"] = v
        elif k.startswith("text_model.") and not k.endswith("position_ids"):
            out[k] = v  # unknown: kept so the key check names it
    for (n, p), t in qkv.items():
        name = f"transformer.resblocks.{n}.attn.in_proj_{p}"
        if set(t) == {"q", "k", "v"}:
            out[name] = torch.cat([t["q"], t["k"], t["v"]])
        else:
            out[name + f" (only {'/'.join(sorted(t))} of q/k/v)"] = next(iter(t.values()))
    return out


def _text_config(directory: Path) -> dict[str, Any]:
    cfg_file = directory / "config.json"
    if not cfg_file.is_file():
        return {}
    cfg = json.loads(cfg_file.read_text("utf-8"))
    return cfg.get("text_config") or cfg  # a CLIPModel config nests the text tower's


def clip_text(weights: str, bpe: str | None = None, device: str = "cpu") -> CLIPTextEncoder:
    """CLIP ViT-B/16's text encoder from local Hugging Face or OpenAI/open_clip files.

    Args:
        weights: An HF model directory, or a weights file (``.safetensors``, ``.bin``, ``.pt``).
        bpe: The tokenizer: OpenAI's ``bpe_simple_vocab_16e6.txt.gz``, a ``tokenizer.json``
            or a directory of HF tokenizer files. Default: the files next to the weights.
        device: Where the module lives.

    Raises:
        ValidationError: ``checkpoint_invalid`` (field ``weights``, or ``bpe`` for the
            tokenizer): files missing or unreadable, keys missing, mis-shaped or foreign, a
            tokenizer that does not fit the embedding, or a projection that is not 512-wide.
    """
    if not weights:
        raise _invalid("clip_text needs weights=PATH to a local CLIP model (HF directory or state dict)")
    dev = parse_device("clip_text", device)
    path = Path(weights).expanduser()
    folder = path if path.is_dir() else path.parent
    if path.is_dir():
        found = [path / n for n in _WEIGHT_FILES if (path / n).is_file()]
        if not found:
            raise _invalid(f"no {' or '.join(_WEIGHT_FILES[:2])} in {path}")
        path = found[0]
    sd = read_state_dict(path)
    hf = any(k.startswith("text_model.") for k in sd)
    if hf:
        sd = _hf_to_openai(sd)
    else:
        sd = {k: v for k, v in sd.items() if k.startswith(_TEXT_KEYS)}  # drop visual.*, logit_scale
    if "token_embedding.weight" not in sd or "positional_embedding" not in sd:
        raise _invalid(f"{path} holds no CLIP text tower (expected HF text_model.* or OpenAI "
                       f"token_embedding/positional_embedding keys)")

    cfg = _text_config(folder) if hf else {}
    vocab, width = sd["token_embedding.weight"].shape
    context = sd["positional_embedding"].shape[0]
    depth = 1 + max((int(m.group(1)) for k in sd if (m := re.match(r"transformer\.resblocks\.(\d+)\.", k))),
                    default=-1)
    heads = int(cfg.get("num_attention_heads", width // 64))  # OpenAI: one head per 64 channels
    proj = sd.get("text_projection")
    if proj is None or proj.ndim != 2 or proj.shape[1] != OUTPUT_DIM:
        raise _invalid(f"{path}: text_projection is {None if proj is None else tuple(proj.shape)}; "
                       f"clip_text is CLIP ViT-B/16's text tower, projecting to {OUTPUT_DIM} features")
    act = str(cfg.get("hidden_act", "quick_gelu"))
    if act not in ("quick_gelu", "gelu"):
        raise _invalid(f"{folder / 'config.json'}: hidden_act {act!r} (clip_text runs quick_gelu or gelu)")
    if depth < 1 or width % heads:
        raise _invalid(f"{path}: {depth} transformer blocks of width {width} with {heads} heads")

    try:
        tokenizer = _load_tokenizer(Path(bpe).expanduser() if bpe else folder)
    except Exception as exc:  # any reader error: the user's tokenizer file is not usable
        where = f"bpe={bpe}" if bpe else f"next to the weights in {folder}; pass bpe=PATH"
        raise _invalid(f"no usable CLIP tokenizer ({where}): {type(exc).__name__}: {exc}",
                       field="bpe" if bpe else "weights") from None
    ids = [tokenizer.token_to_id(t) for t in (SOT, EOT)]
    if None in ids or tokenizer.get_vocab_size() > vocab:
        raise _invalid(f"the tokenizer ({tokenizer.get_vocab_size()} tokens, {SOT}/{EOT} "
                       f"{'missing' if None in ids else 'present'}) does not fit the {vocab}-token embedding",
                       field="bpe" if bpe else "weights")

    model = CLIPTextEncoder(tokenizer, vocab, width, depth, heads, context, OUTPUT_DIM, act=act,
                            eps=float(cfg.get("layer_norm_eps", 1e-5)))
    expected = {k: v.shape for k, v in model.state_dict().items()}
    missing = sorted(set(expected) - set(sd))
    unexpected = sorted(set(sd) - set(expected))
    wrong = [f"{k} {tuple(sd[k].shape)} (expected {tuple(s)})" for k, s in expected.items()
             if k in sd and sd[k].shape != s]
    if missing or unexpected or wrong:
        raise _invalid(f"{path} is not a CLIP text tower: " + "; ".join(
            f"{what}: {', '.join(keys[:8])}" + (f" (+{len(keys) - 8} more)" if len(keys) > 8 else "")
            for what, keys in (("missing keys", missing), ("mis-shaped keys", wrong),
                               ("unexpected keys", unexpected)) if keys))
    model.load_state_dict({k: v.float() for k, v in sd.items()})
    return model.to(dev)
