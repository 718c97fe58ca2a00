"""The base's command line: twists out at the control rate, with a watchdog and an e-stop latch.

A ROS 2 base keeps the last ``cmd_vel`` it got; a planner that stalls (a long state request, a
stuck thread) would leave it driving. The watchdog publishes a zero twist once nothing was sent
for ``watchdog_s``; while the e-stop is latched nothing but zero twists leaves, and the e-stop
topic repeats ``true`` until it is released.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)


class Latest:
    """The newest message of a subscription and when it came (monotonic seconds)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.msg: Any = None
        self.t_s = -1e18
        self.count = 0
        self._event = threading.Event()

    def put(self, msg: Any) -> None:
        with self._lock:
            self.msg, self.t_s = msg, time.monotonic()
            self.count += 1
        self._event.set()

    def get(self) -> tuple[Any, float]:
        """The message and its age (s; huge before the first)."""
        with self._lock:
            return self.msg, time.monotonic() - self.t_s

    def wait(self, timeout_s: float) -> bool:
        """Whether a message came within ``timeout_s``."""
        return self._event.wait(timeout_s)


class TwistLine:
    """Publishes twists (``send``), zeroes the base when sending stops, and latches the e-stop.

    Args:
        publish_twist: ``publish_twist(v_mps, w_rps)``.
        publish_estop: ``publish_estop(on)``, or None without an e-stop topic.
        watchdog_s: A zero twist goes out once no command was sent for this long.
        period_s: How often the watchdog looks (and the latched e-stop repeats, every 10th).
    """

    def __init__(
        self,
        publish_twist: Callable[[float, float], None],
        publish_estop: Callable[[bool], None] | None,
        *,
        watchdog_s: float = 0.2,
        period_s: float = 0.02,
    ):
        self._twist = publish_twist
        self._estop_out = publish_estop
        self.watchdog_s = float(watchdog_s)
        self._period_s = float(period_s)
        self._lock = threading.Lock()
        self._last_s = time.monotonic()
        self._moving = False
        self.estopped = False
        self.closed = False
        self._zero_until = 0.0  # zeros are repeated until then after a stop (one may be lost)
        self.trips = 0  # how often the watchdog stopped the base
        self.last_trip_s: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="ros2-watchdog", daemon=True)
        self._thread.start()

    def send(self, v_mps: float, w_rps: float) -> bool:
        """One command (the caller clamps it); refused (a zero twist sent instead, False) while the
        e-stop is latched."""
        with self._lock:
            if self.closed:  # its last zero went out at close; the publisher is gone
                return False
            if self.estopped:
                v_mps = w_rps = 0.0
            self._twist(v_mps, w_rps)
            self._last_s = time.monotonic()
            moving = v_mps != 0.0 or w_rps != 0.0
            if self._moving and not moving:
                self._zero_until = self._last_s + 0.5
            self._moving = moving
            return not (self.estopped or self.closed)

    def stop(self) -> None:
        """A zero twist now."""
        self.send(0.0, 0.0)

    def estop(self, on: bool) -> None:
        """Latch (``on``) or release the e-stop: the base gets a zero twist and the e-stop topic
        ``true`` at once, repeated while latched."""
        with self._lock:
            self.estopped = on
            if on:
                self._twist(0.0, 0.0)
                self._moving = False
            if self._estop_out is not None:
                self._estop_out(on)

    def _watch(self) -> None:
        n = 0
        while not self._stop.wait(self._period_s):
            n += 1
            try:
                with self._lock:
                    now = time.monotonic()
                    if self._moving and now - self._last_s > self.watchdog_s:
                        self._twist(0.0, 0.0)
                        self._moving = False
                        self._zero_until = now + 0.5
                        self.trips += 1
                        self.last_trip_s = now
                        log.warning("no command for %.2f s: the base was sent a zero twist", self.watchdog_s)
                    elif not self._moving and n % 10 == 0 and (self.estopped or now < self._zero_until):
                        self._twist(0.0, 0.0)  # a stop is one sample: repeated, in case it was lost
                    if self.estopped and self._estop_out is not None and n % 10 == 0:
                        self._estop_out(True)
            except Exception:  # a closed session at shutdown: nothing left to stop
                log.debug("watchdog publish failed", exc_info=True)

    def close(self) -> None:
        """Zero the base (nothing is sent after this) and stop watching."""
        with self._lock:  # the last zero and the end together: no command can slip in between
            try:
                self._twist(0.0, 0.0)
            except Exception:
                log.debug("final zero twist failed", exc_info=True)
            self.closed = True
            self._moving = False
        self._stop.set()
        self._thread.join(timeout=1.0)


class EstopLatch:
    """An e-stop topic latched: ``true`` at once and every ``repeat_s`` while on (a driver that
    starts late, or a lost sample, still learns it), ``false`` once released.

    Args:
        publish: ``publish(on)``.
    """

    def __init__(self, publish: Callable[[bool], None], repeat_s: float = 0.2):
        self._publish, self._repeat_s = publish, repeat_s
        self.on = False
        self._wake = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="ros2-estop", daemon=True)
        self._thread.start()

    def set(self, on: bool) -> None:
        self.on = bool(on)
        self._publish(self.on)
        self._wake.set()

    def _run(self) -> None:
        while not self._closed:
            self._wake.wait(self._repeat_s)
            self._wake.clear()
            if self.on and not self._closed:
                try:
                    self._publish(True)
                except Exception:  # a closed session at shutdown
                    log.debug("e-stop repeat failed", exc_info=True)

    def close(self) -> None:
        self._closed = True
        self._wake.set()
        self._thread.join(timeout=1.0)
