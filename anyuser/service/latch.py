"""The e-stop's own record beside the journal: one preallocated block rewritten in place and synced.

The journal (SQLite) needs free disk space for every write; an e-stop must be recorded on a full
disk too, so it is also written here, where a write never allocates: the file is made full size
once, when the worker starts, and every write replaces its first block in place. A block that does
not read back as a record (torn by a crash mid-write) is an e-stop whose fate is unknown: the robot
starts e-stopped.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

BLOCK = 4096
_UNKNOWN = {"reason": "the last e-stop record could not be read back (a write cut short): held to be safe"}


class EstopLatch:
    """``path``: the latch file (``<journal>.estop``); None keeps nothing (an in-memory journal)."""

    def __init__(self, path: str | Path | None):
        self.path = None if path is None else Path(path)
        if self.path is None:
            return
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            if os.fstat(fd).st_size < BLOCK:  # made full size once: later writes never allocate
                os.pwrite(fd, b"\0" * BLOCK, 0)
                os.fsync(fd)
        finally:
            os.close(fd)

    def read(self) -> dict[str, Any] | None:
        """The e-stop in force (its record), or None; an unreadable block is one in force."""
        if self.path is None or not self.path.is_file():
            return None
        raw = self.path.read_bytes()[:BLOCK].rstrip(b"\0")
        if not raw:
            return None
        try:
            rec = json.loads(raw)
        except ValueError:
            return dict(_UNKNOWN)
        return rec if isinstance(rec, dict) and rec.get("estop") else None

    def write(self, rec: dict[str, Any] | None) -> None:
        """Record an e-stop (``rec``) or its end (None), synced before it returns.

        Raises:
            OSError: The block could not be written or synced.
        """
        if self.path is None:
            return
        data = json.dumps({"estop": rec is not None, **(rec or {})}).encode()[:BLOCK]
        fd = os.open(self.path, os.O_RDWR)
        try:
            os.pwrite(fd, data.ljust(BLOCK, b"\0"), 0)
            os.fsync(fd)
        finally:
            os.close(fd)
