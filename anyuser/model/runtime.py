"""Building the encoders a configuration names, and their feature cache for a dataset."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from anyuser.model.encoders import create_encoder


def build_encoders(spec: dict[str, dict[str, Any]], device: str = "cpu") -> dict[str, Any]:
    """``{"sketch": …, "vision": …, "text": …}`` from ``{kind: {"name", "options"}}``."""
    out = {}
    for kind in ("sketch", "vision", "text"):
        s = spec[kind]
        opts = dict(s.get("options", {}))
        if kind != "sketch":
            opts.setdefault("device", device)
        out[kind] = create_encoder(kind, s["name"], **opts)
    return out


def feature_cache(root: Path, data: str, spec: dict[str, dict[str, Any]], enc: dict[str, Any],
                  progress: Callable[[str, int, int], None] | None = None) -> Any:
    """The frozen features of every sample of the dataset at ``data`` (computed once)."""
    from anyuser.dataset.storage import load
    from anyuser.model import features
    from anyuser.model.checkpoint import encoder_record

    ds = load(data)
    records = {k: encoder_record(k, v["name"], v.get("options", {}), encoder=enc[k])
               for k, v in spec.items() if k != "sketch"}
    key = features.cache_key({**ds.meta, "root": str(Path(data).resolve())}, records)
    done = [0]

    def step(n: int) -> None:
        done[0] += n
        if progress:
            progress("encoding photos", done[0], len(ds))

    cache = features.build(Path(root) / key, ds, enc["vision"], enc["text"], progress=step)
    (Path(root) / key / "encoders.json").write_text(json.dumps(records, indent=1))
    return cache
