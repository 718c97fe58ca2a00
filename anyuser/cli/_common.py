"""Helpers every command module shares: exit codes, reading input files, JSON output, KEY=VALUE."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

from anyuser.errors import ValidationError

EXIT_OK, EXIT_FAIL, EXIT_INVALID = 0, 1, 2


def read_input(path: str, field: str) -> bytes:
    """The bytes of ``path`` (``-``: stdin); a missing file is a structured error naming ``field``."""
    if path == "-":
        return sys.stdin.buffer.read()
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise ValidationError(f"cannot read {path}: {exc.strerror}", code="file_not_found",
                              field=field) from None


def print_json(obj: Any) -> None:
    """Write ``obj`` as indented JSON to stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, default=str) + "\n")


def parse_kv(items: list[str] | None, what: str) -> dict[str, Any]:
    """``KEY=VALUE`` options (VALUE parsed as JSON when it is JSON, else kept as text)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValidationError(f"--{what} takes KEY=VALUE, got {item!r}", code="bad_option", field=what)
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out


def state_dir() -> Path:
    """Where workers keep their journals (``$ANYUSER_STATE_DIR`` or ``$XDG_STATE_HOME/anyuser``)."""
    base = os.environ.get("ANYUSER_STATE_DIR") or os.path.join(
        os.environ.get("XDG_STATE_HOME") or os.path.expanduser("~/.local/state"), "anyuser")
    return Path(base)
