"""Room on the journal's disk: a reserve file set aside when the journal opens and given back
when the disk fills, so the jobs already accepted can still record how they ended; while the
reserve is spent, new jobs are refused (``disk_full``) until there is room again."""

from __future__ import annotations

import errno
import logging
import os
import sqlite3
from pathlib import Path

log = logging.getLogger(__name__)
RESERVE_BYTES = 8 * 2**20  # what the accepted jobs' last transitions and results may need


def is_disk_full(exc: BaseException) -> bool:
    """An error that says the disk (or the file system's quota) has no room."""
    if isinstance(exc, OSError):
        return exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
    return isinstance(exc, sqlite3.OperationalError) and "full" in str(exc).lower()


class DiskReserve:
    """The reserve file beside a journal (none for an in-memory journal).

    Args:
        journal_path: The journal's file.
        reserve_bytes: How much to set aside.
    """

    def __init__(self, journal_path: str, reserve_bytes: int = RESERVE_BYTES):
        self.path = None if journal_path == ":memory:" else Path(f"{journal_path}.reserve")
        self.reserve_bytes = reserve_bytes
        self.spent = False
        if self.path is not None and not self._make():
            self.spent = True  # opened on a disk already full: new jobs wait for room
            log.warning("no room for the journal's %d MB reserve at %s: new jobs are refused until "
                        "there is", reserve_bytes >> 20, self.path)

    def _make(self) -> bool:
        assert self.path is not None
        try:
            if self.path.is_file() and self.path.stat().st_size >= self.reserve_bytes:
                return True
            with self.path.open("wb") as f:
                try:
                    os.posix_fallocate(f.fileno(), 0, self.reserve_bytes)
                except OSError as exc:  # (a full disk is answered below)
                    if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
                        raise
                    f.write(b"\0" * self.reserve_bytes)  # a file system without fallocate
                f.flush()
                os.fsync(f.fileno())
            return True
        except OSError as exc:
            if not is_disk_full(exc):
                raise
            self.path.unlink(missing_ok=True)
            return False

    def free_bytes(self) -> int:
        """Bytes free on the journal's file system (for an in-memory journal: plenty)."""
        if self.path is None:
            return 2**62
        st = os.statvfs(self.path.parent)
        return int(st.f_bavail * st.f_frsize)

    def spend(self) -> bool:
        """The disk filled: give the reserve back to the file system. False if it was spent."""
        if self.spent or self.path is None:
            return False
        self.path.unlink(missing_ok=True)
        self.spent = True
        log.warning("the journal's disk is full: its reserve given back so accepted jobs can end; new "
                    "jobs are refused until there is room")
        return True

    def has_room(self, need_bytes: int) -> bool:
        """Whether a new job of ``need_bytes`` may be accepted: the reserve is in place (made
        again once the disk has room for it and the job twice over)."""
        if self.path is None:
            return True
        if self.spent and self.free_bytes() >= 2 * (self.reserve_bytes + need_bytes) and self._make():
            self.spent = False
            log.info("the journal's disk has room again: its reserve is back, new jobs accepted")
        return not self.spent and self.free_bytes() >= need_bytes + self.reserve_bytes // 8
