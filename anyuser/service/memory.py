"""Freed memory given back to the system now and then: glibc keeps what a burst freed (a flood
of large messages Zenoh gathered and dropped) in its arenas, so a worker's resident size would
stay tens of megabytes up for good after one."""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import time

log = logging.getLogger(__name__)
TRIM_EVERY_S = 2.0


class Trimmer:
    """Calls glibc's ``malloc_trim(0)`` at most every :data:`TRIM_EVERY_S` (a no-op elsewhere)."""

    def __init__(self) -> None:
        self._trim = None
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            self._trim = libc.malloc_trim
            self._trim.argtypes, self._trim.restype = [ctypes.c_size_t], ctypes.c_int
        except (OSError, AttributeError):  # not glibc: nothing to give back this way
            log.debug("malloc_trim is not available")
        self._last = time.monotonic()

    def maybe_trim(self) -> None:
        now = time.monotonic()
        if self._trim is None or now - self._last < TRIM_EVERY_S:
            return
        self._last = now
        self._trim(0)  # (ctypes lets go of the GIL meanwhile)
