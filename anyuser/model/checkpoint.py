"""Checkpoints of the AnyUser network: weights, sizes, vocabulary and the encoders it was
trained with (their registration: name, distribution, version, options).

Loading one that does not match what is installed (a missing encoder, another encoder
version, a vocabulary token no macro plugin registers) is ``checkpoint_mismatch``; a file
that is not a checkpoint is ``checkpoint_invalid``. Never a silent fallback.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from anyuser.errors import ValidationError

FORMAT = "anyuser.checkpoint/1"
KINDS = ("sketch", "vision", "text")


def encoder_record(kind: str, name: str, options: dict[str, Any], catalog: Any = None,
                   encoder: Any = None) -> dict[str, Any]:
    """How a checkpoint names one encoder: its registration, the options it was built with and,
    when the encoder says (``weights_digest``), which weights file it loaded."""
    from anyuser.plugins import get_catalog

    reg = (catalog or get_catalog()).encoders.get(name)
    return {"kind": kind, "name": name, "distribution": reg.distribution, "version": reg.version,
            "options": {k: v for k, v in options.items() if k != "device"},
            "weights_digest": getattr(encoder, "weights_digest", None)}


def check_weights(record: dict[str, Any], encoder: Any, path: Any) -> None:
    """The encoder loaded the weights the checkpoint was trained on (``checkpoint_mismatch``)."""
    want, have = record.get("weights_digest"), getattr(encoder, "weights_digest", None)
    if want is not None and want != have:
        raise ValidationError(f"{path} was trained on {record['name']} weights {want}; the installed encoder "
                              f"loads {have}: retrain, or install the weights it was trained with",
                              code="checkpoint_mismatch", field="checkpoint")


def save(path: str | Path, *, net_config: dict[str, Any], state_dict: dict[str, Any],
         encoders: dict[str, dict[str, Any]], metrics: dict[str, Any] | None = None,
         extra: dict[str, Any] | None = None) -> Path:
    """Write a checkpoint (atomically: a killed run never leaves half a file)."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({"format": FORMAT, "created_s": time.time(), "net_config": net_config,
                "state_dict": state_dict, "encoders": encoders, "metrics": metrics or {},
                **(extra or {})}, tmp)
    tmp.replace(path)
    return path


def load(path: str | Path, *, catalog: Any = None, check: bool = True) -> dict[str, Any]:
    """Read a checkpoint and check it against the installed plugins.

    Raises:
        ValidationError: ``checkpoint_invalid`` (unreadable, not a checkpoint) or
            ``checkpoint_mismatch`` (encoders or vocabulary not as installed).
    """
    import torch

    from anyuser.plugins import get_catalog

    p = Path(path)
    if not p.is_file():
        raise ValidationError(f"no checkpoint at {p}", code="checkpoint_invalid", field="checkpoint")
    try:
        ck = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # any unpickling/zip error: the file is not a checkpoint
        raise ValidationError(f"{p} is not a readable checkpoint: {type(exc).__name__}: {exc}"[:400],
                              code="checkpoint_invalid", field="checkpoint") from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT or not {"net_config", "state_dict",
                                                                       "encoders"} <= set(ck):
        raise ValidationError(f"{p} is not an {FORMAT} checkpoint", code="checkpoint_invalid",
                              field="checkpoint")
    if not check:
        return ck
    cat = catalog or get_catalog()
    for kind in KINDS:
        rec = ck["encoders"].get(kind)
        if rec is None:
            raise ValidationError(f"{p} names no {kind} encoder", code="checkpoint_invalid",
                                  field="checkpoint")
        if rec["name"] not in cat.encoders:
            raise ValidationError(f"{p} was trained with the {kind} encoder {rec['name']!r} "
                                  f"({rec['distribution']} {rec['version']}), which is not installed",
                                  code="checkpoint_mismatch", field="checkpoint")
        reg = cat.encoders.get(rec["name"])
        if (reg.distribution, reg.version) != (rec["distribution"], rec["version"]):
            raise ValidationError(f"{p} was trained with {rec['name']!r} from {rec['distribution']} "
                                  f"{rec['version']}; installed is {reg.distribution} {reg.version}",
                                  code="checkpoint_mismatch", field="checkpoint")
    missing = [m for m in ck["net_config"]["vocab"] if m not in cat.macros]
    if missing:
        raise ValidationError(f"{p} decides among macros no installed plugin registers: {', '.join(missing)}",
                              code="checkpoint_mismatch", field="checkpoint")
    return ck


TRAINING_ONLY = ("optimizer", "scheduler", "sketch_state_dict")


def export(src: str | Path, dst: str | Path) -> tuple[Path, int]:
    """A training checkpoint without its optimiser state and without the paths of the machine it
    was trained on (an encoder's ``weights`` file: the policy loads the installed weights and
    checks their ``weights_digest``): what ships."""
    import torch

    ck = load(src, check=False)
    for k in TRAINING_ONLY:
        ck.pop(k, None)
    for rec in ck["encoders"].values():
        rec.get("options", {}).pop("weights", None)
    ck["state_dict"] = {k: v.contiguous() for k, v in ck["state_dict"].items()}
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    torch.save(ck, dst)
    return dst, dst.stat().st_size
