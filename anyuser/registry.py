"""A name → item registry that is loud about mistakes."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Generic, TypeVar

from anyuser.errors import DuplicateNameError, UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    """Items by unique name.

    Adding a name twice raises :class:`DuplicateNameError`; looking up an unknown
    name raises :class:`UnknownNameError` that lists the known names.

    Args:
        family: What the items are ("robot", "macro", ...), used in messages.
    """

    def __init__(self, family: str):
        self.family = family
        self._items: dict[str, T] = {}

    def add(self, name: str, item: T, *, origin: str = "") -> None:
        """Register ``item`` under ``name``."""
        if not name or not isinstance(name, str):
            raise DuplicateNameError(f"{self.family} name must be a non-empty string, got {name!r}",
                                     field=self.family)
        if name in self._items:
            extra = f" (again by {origin})" if origin else ""
            raise DuplicateNameError(f"{self.family} {name!r} is registered twice{extra}",
                                     field=self.family)
        self._items[name] = item

    def get(self, name: str) -> T:
        """The item registered as ``name``."""
        try:
            return self._items[name]
        except KeyError:
            known = sorted(self._items)
            raise UnknownNameError(
                f"unknown {self.family} {name!r}; known: {', '.join(known) or '(none)'}",
                known=known,
                code=f"unknown_{self.family}",
                field=self.family,
            ) from None

    def names(self) -> list[str]:
        """Registered names, sorted."""
        return sorted(self._items)

    def items(self) -> list[tuple[str, T]]:
        """(name, item) pairs sorted by name."""
        return sorted(self._items.items())

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())
