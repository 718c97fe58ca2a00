"""A worker's watchdog: a thread of its own that stops the robot when the worker can no longer
run it safely.

* **The robot thread died** (nothing left drives the robot, nothing serves its jobs): the robot is
  halted from here (:meth:`anyuser.robot.Robot.halt` must be callable from any thread) and
  e-stopped, recorded so that a restart comes up stopped too.
* **Dead-man** (``deadman_s``): while a job runs, a worker whose Zenoh session has had no link
  (no router, no peer) for that long can be stopped by no one: it e-stops itself. The robot halts
  at its next control tick (its halt hook, :class:`anyuser.robot.HasHaltHook`) and stays stopped
  until an operator resumes, once the links are back. Off by default: on one machine a worker
  often has no link at all while a job it was given runs.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

log = logging.getLogger(__name__)

PERIOD_S = 0.1


class Watchdog:
    """Watches one :class:`anyuser.service.worker.Worker`.

    Args:
        worker: The worker (its robot thread, session, controls and robot).
        deadman_s: Seconds without a link while a job runs before the robot stops (None: never).
        period_s: How often it looks.
    """

    def __init__(self, worker: Any, *, deadman_s: float | None = None, period_s: float = PERIOD_S):
        self.w = worker
        self.deadman_s = deadman_s
        self.period_s = period_s
        self.tripped: str | None = None  # why it stopped the robot (the last time), if it did
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"watchdog-{worker.id}", daemon=True)
        self._last_link = time.monotonic()
        self._thread_dead = False

    def start(self) -> None:
        self._last_link = time.monotonic()
        self._thread.start()

    def stop(self) -> None:
        self._done.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)

    def links(self) -> int:
        """The worker session's links now (routers and peers it is connected to)."""
        info = self.w.session.info
        return len(list(info.routers_zid())) + len(list(info.peers_zid()))

    def _run(self) -> None:
        from anyuser.service.memory import Trimmer

        trimmer = Trimmer()
        while not self._done.wait(self.period_s):
            try:
                self.check()
                trimmer.maybe_trim()
            except Exception:  # the watchdog must outlive whatever it watches
                log.exception("watchdog check failed")

    def check(self) -> None:
        """One look (the thread calls it every period)."""
        w = self.w
        if w.stopping:
            return
        if not self._thread_dead and not w.robot_thread_alive:
            self._thread_dead = True
            try:
                if w.robot is not None:
                    w.robot.halt()
            except Exception:
                log.exception("halting the robot after its thread died failed")
            self.trip("the robot thread died: nothing drives or serves the robot")
        if self.deadman_s is None:
            return
        now = time.monotonic()
        if self.links() > 0:
            self._last_link = now
        elif w.current_job is not None and not w.estopped and now - self._last_link > self.deadman_s:
            self.trip(f"dead-man: no link to any router or peer for {self.deadman_s:g} s while a job ran "
                      "(no one could have stopped it)")

    def trip(self, why: str) -> None:
        log.error("watchdog: %s: e-stopped", why)
        self.tripped = why
        self.w.controls.estop(reason=why)
