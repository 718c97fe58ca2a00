"""The example jobs that ship with the package (``anyuser demo``): one folder per example,
found through :mod:`importlib.resources` so they work from an installed wheel. Light to
import (the CLI lists them in its help)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from anyuser.errors import ValidationError

DEFAULT_EXAMPLES = ("aidal_living_room", "table_wipe", "aidal_table_sweep")


def example_names() -> list[str]:
    """The examples shipped with the package."""
    root = resources.files("anyuser") / "demos"
    return sorted(p.name for p in root.iterdir() if (p / "scene.json").is_file())


def example_dir(name: str) -> Path:
    """A shipped example's folder, or ``name`` itself when it is a folder.

    Raises:
        ValidationError: No such example (code ``unknown_example``, lists the shipped ones).
    """
    if Path(name).is_dir():
        return Path(name)
    root = resources.files("anyuser") / "demos" / name
    if not (root / "scene.json").is_file():
        raise ValidationError(f"unknown example {name!r}; shipped: {', '.join(example_names())}",
                              code="unknown_example", field="example")
    return Path(str(root))
