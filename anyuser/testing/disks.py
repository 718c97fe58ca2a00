"""A small real file system for disk-full trials: a tmpfs mounted for as long as a block runs
(root only), and a filler that takes whatever room is left on it."""

from __future__ import annotations

import contextlib
import errno
import subprocess
from collections.abc import Iterator
from pathlib import Path


class NoSmallDisk(RuntimeError):
    """No tmpfs could be mounted here (not root, or no mount command)."""


@contextlib.contextmanager
def small_disk(where: Path, size_mb: int) -> Iterator[Path]:
    """Mount a ``size_mb`` tmpfs at ``where`` (made if missing); unmounted after the block.

    Raises:
        NoSmallDisk: The mount was refused.
    """
    where.mkdir(parents=True, exist_ok=True)
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "tmpfs", str(where)],
                           capture_output=True, text=True)
    except OSError as exc:
        raise NoSmallDisk(f"no mount command: {exc}") from None
    if r.returncode != 0:
        raise NoSmallDisk(f"cannot mount a tmpfs (root needed): {r.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def fill(path: Path) -> int:
    """Write ``path`` until its file system has no room left; returns the bytes written."""
    n = 0
    block = b"\xff" * 2**16
    try:
        with path.open("wb") as f:
            while True:
                n += f.write(block)
                f.flush()
    except OSError as exc:  # (at the open too: the disk already full)
        if exc.errno != errno.ENOSPC:
            raise
    return n
