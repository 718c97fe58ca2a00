"""Building the encoders a configuration names (training and the learned policy)."""

from __future__ import annotations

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
