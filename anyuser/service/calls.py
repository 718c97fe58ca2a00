"""Requests that need the robot (a photo, the state) answered from the robot thread.

Zenoh's threads never touch the robot: a request is handed to the robot thread as a call,
served between motion primitives (or while idle; a cheap one, the state, within a control
tick), and answered on a helper thread; at most
:data:`MAX_PENDING_CALLS` wait at once (one more is ``busy``).
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

from anyuser.errors import AnyuserError
from anyuser.service import transport as tp
from anyuser.wire.messages import ErrorMsg

log = logging.getLogger(__name__)
MAX_PENDING_CALLS = 16  # state/photo/register requests waiting at once


class RobotCalls:
    """The calls waiting for the robot thread.

    Args:
        wake: The worker's condition (its lock): the robot thread waits on it, a new call wakes it.
    """

    def __init__(self, wake: threading.Condition):
        self._wake = wake
        self._calls: collections.deque[tuple[Callable[[], Any], Future]] = collections.deque()
        self._tick_calls: collections.deque[tuple[Callable[[], Any], Future]] = collections.deque()
        self.pending = threading.BoundedSemaphore(MAX_PENDING_CALLS)

    def __bool__(self) -> bool:
        return bool(self._calls) or bool(self._tick_calls)

    def later(self, query: Any, key: str, fn: Callable[[], Any], *, per_tick: bool = False) -> None:
        """Answer ``query`` with ``fn()`` run on the robot thread, from a helper thread.

        ``per_tick``: ``fn`` is cheap (no rendering, no motion), so it may run inside a control
        tick of a motion (a state request answered in a tick, not after the primitive)."""
        if not self.pending.acquire(blocking=False):
            with query:
                tp.reply_json(query, key, ErrorMsg("busy", "too many requests waiting for the robot", None))
            return
        threading.Thread(target=self._answer, args=(query, key, fn, per_tick), daemon=True).start()

    def _answer(self, query: Any, key: str, fn: Callable[[], Any], per_tick: bool) -> None:
        try:
            with query:
                try:
                    reply = self.call(fn, per_tick=per_tick).result(timeout=30)
                except AnyuserError as exc:
                    reply = ErrorMsg(exc.code, exc.message, exc.field)
                except Exception as exc:
                    reply = ErrorMsg("worker_error", f"{type(exc).__name__}: {exc}", None)
                tp.reply_json(query, key, reply)
        except Exception as exc:  # the session closed meanwhile
            log.debug("late reply dropped: %s", exc)
        finally:
            self.pending.release()

    def call(self, fn: Callable[[], Any], *, per_tick: bool = False) -> Future:
        """``fn`` for the robot thread; its result (or exception) in the future."""
        fut: Future = Future()
        with self._wake:
            (self._tick_calls if per_tick else self._calls).append((fn, fut))
            self._wake.notify_all()
        return fut

    def serve(self) -> None:
        """On the robot thread, between primitives or idle: run every waiting call."""
        self.serve_tick()
        while self._calls:
            _run(*self._calls.popleft())

    def serve_tick(self) -> None:
        """On the robot thread, inside a control tick: run the cheap calls waiting."""
        while self._tick_calls:
            _run(*self._tick_calls.popleft())

    def fail_all(self) -> None:
        """The worker stops: every waiting call fails."""
        for calls in (self._calls, self._tick_calls):
            while calls:
                _, fut = calls.popleft()
                fut.set_exception(AnyuserError("the worker is stopping", code="stopping"))


def _run(fn: Callable[[], Any], fut: Future) -> None:
    try:
        fut.set_result(fn())
    except BaseException as exc:
        fut.set_exception(exc)
