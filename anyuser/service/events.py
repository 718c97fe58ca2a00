"""A worker's job events: numbered, published on Zenoh, the latest per job cached for late
joiners, every one kept in the journal (written in batches off the robot's thread) so a
watcher that missed some (a router restarted, a link lost) asks for them by number, and the
final event of older jobs rebuilt from the journal."""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Callable
from typing import Any

from anyuser.service import transport as tp
from anyuser.service.journal import FINAL, Journal, now_ms
from anyuser.wire import encode
from anyuser.wire.messages import EventMsg

log = logging.getLogger(__name__)
MAX_CACHED_JOBS = 1000  # jobs whose latest event is kept in memory (older: from the journal)
FLUSH_S = 0.2  # events are written to the journal in batches this often
MAX_KEPT_EVENTS = 5000  # per job and boot: a job's later events are published, not kept


class EventLog:
    """Numbers, caches and publishes the ``anyuser.event/1`` messages of one robot.

    Args:
        robot_id: The robot's id on the network.
        journal: Its journal (final events of jobs no longer cached).
        session: Returns the open Zenoh session, or None while there is none.
    """

    def __init__(self, robot_id: str, journal: Journal, session: Callable[[], Any]):
        self.robot_id = robot_id
        self.journal = journal
        self._session = session
        self._lock = threading.Lock()
        self._seq: collections.OrderedDict[str, int] = collections.OrderedDict()
        self._latest: collections.OrderedDict[str, tuple[int, bytes]] = collections.OrderedDict()
        # seq numbers grow across restarts too: each boot starts above the last one's, counted in
        # the journal (not read off the wall clock, which a robot without one may set back)
        self.seq_base = journal.next_seq_base()
        self._unwritten: list[tuple[str, int, bytes]] = []
        self._write_lock = threading.Lock()
        self._closing = threading.Event()
        self._writer = threading.Thread(target=self._write_loop, name=f"events-{robot_id}", daemon=True)
        self._writer.start()

    def close(self) -> None:
        """Write what is left and stop the writer (before the journal closes)."""
        self._closing.set()
        self._writer.join(timeout=10)
        self.flush()

    def _write_loop(self) -> None:
        while not self._closing.wait(FLUSH_S):
            self.flush()

    def flush(self) -> None:
        """Write the events published since the last flush to the journal."""
        with self._write_lock:  # (a replay reads the journal and what is not in it yet at once)
            with self._lock:
                rows, self._unwritten = self._unwritten, []
            if rows:
                try:
                    self.journal.add_events(rows)
                except Exception as exc:  # a full disk: the events are still published, not kept
                    log.warning("%d events not kept in the journal: %s", len(rows), exc)

    def emit(self, job_id: str, kind: str, **data: Any) -> None:
        """Publish an event of ``job_id``; never raises for a closing session."""
        # One lock over numbering, caching and publishing: events leave in seq order.
        with self._lock:
            seq = self._seq.get(job_id, self.seq_base)
            self._seq[job_id] = seq + 1
            payload = encode(EventMsg(job_id, seq, kind, now_ms(), data))
            self._latest[job_id] = (seq, payload)
            if seq - self.seq_base < MAX_KEPT_EVENTS:
                self._unwritten.append((job_id, seq, payload))
            self._latest.move_to_end(job_id)
            self._seq.move_to_end(job_id)
            while len(self._latest) > MAX_CACHED_JOBS:  # memory stays bounded on long runs
                old, _ = self._latest.popitem(last=False)
                self._seq.pop(old, None)
            session = self._session()
            if session is not None:
                try:
                    session.put(tp.event_key(self.robot_id, job_id), payload)
                except Exception as exc:  # a closing session must not kill the job
                    log.warning("event %s of %s not published: %s", kind, job_id, exc)

    def on_query(self, query: Any) -> None:
        """The ``job/<id>/event`` queryable: the latest event of one job, or of all (``*``);
        with ``?after=<seq>``, every kept event of the job numbered above it, in order."""
        with query:
            job_id = str(query.key_expr).split("/")[-2]
            after = _after(query)
            if after is not None and job_id != "*":
                for kept in self.since(job_id, after):
                    query.reply(tp.event_key(self.robot_id, job_id), kept)
                return
            with self._lock:
                cached = dict(self._latest)
            ids = list(cached) if job_id == "*" else [job_id]
            for j in ids:
                payload = cached[j][1] if j in cached else self.final_from_journal(j)
                if payload is not None:
                    query.reply(tp.event_key(self.robot_id, j), payload)

    def since(self, job_id: str, after_seq: int) -> list[bytes]:
        """The events of ``job_id`` numbered above ``after_seq``: the journal's, then those not
        written yet, then the latest one if it lies past the :data:`MAX_KEPT_EVENTS` kept (so a
        replay of a long job still ends with its final event); or the final one rebuilt, for a
        job from before events were kept."""
        with self._write_lock:
            try:
                kept = self.journal.events(job_id, after_seq)
            except Exception as exc:
                log.warning("events of %s not read: %s", job_id, exc)
                kept = []
            with self._lock:
                kept += [p for j, seq, p in self._unwritten if j == job_id and seq > after_seq]
                latest = self._latest.get(job_id)
        if latest is not None and latest[0] > after_seq and latest[0] - self.seq_base >= MAX_KEPT_EVENTS:
            kept.append(latest[1])  # past what is kept, published only: the latest (a final) too
        if not kept:
            final = self.final_from_journal(job_id)
            kept = [final] if final is not None and after_seq < self.seq_base else []
        return kept

    def final_from_journal(self, job_id: str) -> bytes | None:
        """A job that ended before this boot (or fell out of the cache): its final event."""
        try:
            rec = self.journal.get(job_id)
        except Exception:
            return None
        if rec is None or rec.state not in FINAL:
            return None
        kind = "finished" if rec.state in ("completed", "partial") else rec.state
        data = {"state": rec.state} if kind == "finished" else {"reason": rec.reason or rec.state}
        return encode(EventMsg(job_id, self.seq_base, kind, rec.updated_ms, {**data, "from_journal": True}))


def _after(query: Any) -> int | None:
    """The ``after`` parameter of a query's selector (None: absent or not an integer)."""
    try:
        v = query.parameters.get("after")
    except Exception:
        return None
    if v is None:
        return None
    try:
        return int(str(v))
    except ValueError:
        return None
