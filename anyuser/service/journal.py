"""The job journal: every accepted job, its state transitions and its result, in SQLite (WAL).

A job is written before its ack is sent, and every commit is synced to disk
(``synchronous=FULL``), so nothing acknowledged is lost when the worker dies or the power
goes. On open, jobs that were ``queued`` stay queued (the worker runs them again) and
jobs that were ``running`` become ``interrupted``. Resubmitting a job id with the same
payload returns the original record (idempotent); with a different payload it is a
conflict. The robot's own state that must survive a restart (an e-stop in force, the
numbering of events) is kept beside the jobs. A file that is not a sound journal is
refused (``journal_corrupt``) unless the worker was told to move it aside.
"""

from __future__ import annotations

import base64
import hashlib
import json
import logging
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from anyuser.errors import JournalCorrupt, JournalError, ValidationError
from anyuser.service.diskroom import DiskReserve, is_disk_full

log = logging.getLogger(__name__)

STATES = ("queued", "running", "completed", "partial", "cancelled", "failed", "interrupted")
FINAL = frozenset(STATES[2:])

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    job_id TEXT PRIMARY KEY,
    robot_id TEXT NOT NULL,
    digest TEXT NOT NULL,
    payload BLOB NOT NULL,
    state TEXT NOT NULL,
    accepted_ms INTEGER NOT NULL,
    updated_ms INTEGER NOT NULL,
    queue_position INTEGER NOT NULL,
    result TEXT,
    reason TEXT,
    image_digest TEXT,
    photo_id TEXT,
    owner TEXT
);
CREATE TABLE IF NOT EXISTS transitions (
    job_id TEXT NOT NULL REFERENCES jobs(job_id),
    state TEXT NOT NULL,
    t_ms INTEGER NOT NULL,
    detail TEXT
);
CREATE INDEX IF NOT EXISTS transitions_job ON transitions(job_id);
CREATE INDEX IF NOT EXISTS jobs_final ON jobs(robot_id, state, updated_ms);
CREATE TABLE IF NOT EXISTS images (
    digest TEXT PRIMARY KEY,
    data BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS photos (
    photo_id TEXT PRIMARY KEY,
    png BLOB NOT NULL,
    camera TEXT NOT NULL,
    mask BLOB,
    mask_shape TEXT
);
CREATE TABLE IF NOT EXISTS events (
    job_id TEXT NOT NULL,
    seq INTEGER NOT NULL,
    payload BLOB NOT NULL,
    PRIMARY KEY (job_id, seq)
);
CREATE TABLE IF NOT EXISTS robot_state (
    robot_id TEXT NOT NULL,
    key TEXT NOT NULL,
    value TEXT NOT NULL,
    t_ms INTEGER NOT NULL,
    PRIMARY KEY (robot_id, key)
);
-- a job's first transition is written by the statement that journals it (one synced statement
-- on the ack's path)
CREATE TRIGGER IF NOT EXISTS jobs_queued AFTER INSERT ON jobs BEGIN
    INSERT INTO transitions VALUES (NEW.job_id, NEW.state, NEW.accepted_ms, NULL);
END;
"""
_INSERT_JOB = ("INSERT INTO jobs (job_id, robot_id, digest, payload, state, accepted_ms, updated_ms, "
               "queue_position, image_digest, photo_id, owner) VALUES (?,?,?,?,?,?,?,?,?,?,?) "
               "ON CONFLICT (job_id) DO NOTHING")
# how close to the cap a journal's size is measured exactly before each new job (farther from it,
# the size measured when events were last written plus what was accepted since is enough)
MEASURE_MARGIN_BYTES = 1 << 20
SEQ_STRIDE = 1 << 32  # event numbers of one boot: each boot starts this far above the last


def now_ms() -> int:
    return int(time.time() * 1000)


DIGEST_VERSION = 3  # 3: of canonical JSON by msgspec (2: by the json module; 1: of the bytes as sent)


def digest(payload: bytes) -> str:
    """What makes two submissions the same job: the SHA-256 of the payload as canonical JSON
    (keys sorted, no spaces), so a retry formatted another way is recognised as the same job; a
    payload that is not JSON, of its bytes."""
    # msgspec both ways: this is on the ack's path, and the json module took ten times as long
    try:
        canon = msgspec.json.encode(msgspec.json.decode(payload), order="sorted")
    except (msgspec.DecodeError, RecursionError, OverflowError):
        canon = payload
    return hashlib.sha256(canon).hexdigest()


@dataclass(frozen=True)
class JobRecord:
    """One journaled job."""

    job_id: str
    robot_id: str
    digest: str
    state: str
    accepted_ms: int
    updated_ms: int
    queue_position: int
    reason: str | None = None
    result: dict[str, Any] | None = None
    owner: str | None = None

    def to_dict(self, *, with_result: bool = False) -> dict[str, Any]:
        d = {"job_id": self.job_id, "robot_id": self.robot_id, "state": self.state,
             "digest": self.digest, "accepted_at_ms": self.accepted_ms, "updated_at_ms": self.updated_ms,
             "queue_position": self.queue_position, "reason": self.reason, "owner": self.owner}
        if with_result:
            d["result"] = self.result
        return d


@dataclass(frozen=True)
class KeptPhoto:
    """A robot photo kept with the jobs drawn on it: PNG, the camera it was taken with
    (``anyuser.camera/1``), which pixels were the work plane (H×W bool, or None)."""

    png: bytes
    camera: dict[str, Any]
    plane_mask: np.ndarray | None = None

    def to_row(self) -> tuple[bytes, str, bytes | None, str | None]:
        if self.plane_mask is None:
            return self.png, json.dumps(self.camera), None, None
        m = np.asarray(self.plane_mask, bool)
        return self.png, json.dumps(self.camera), np.packbits(m).tobytes(), json.dumps(list(m.shape))

    @classmethod
    def from_row(cls, row: tuple[Any, ...]) -> KeptPhoto:
        png, camera, mask, shape = row
        plane = None
        if mask is not None and shape:
            dims = tuple(json.loads(shape))
            bits = np.unpackbits(np.frombuffer(bytes(mask), np.uint8))[: int(np.prod(dims))]
            plane = bits.reshape(dims) > 0
        return cls(bytes(png), json.loads(camera), plane)


class Journal:
    """SQLite journal of one worker (safe to use from several threads).

    Args:
        path: Database file (created with its folder); ``:memory:`` for a throwaway one.
        robot_id: The worker's robot id (recorded with each job).
        recover_corrupt: Move a file that is not a sound journal aside and start a new one.
        max_bytes: At most this much of the file in use: a new job that would pass it makes room
            by forgetting the oldest ended jobs, else is refused (``journal_full``); None: no cap.
    """

    def __init__(self, path: str | Path, robot_id: str, *, recover_corrupt: bool = False,
                 max_bytes: int | None = None):
        self.max_bytes = max_bytes
        if str(path) != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        self.path = str(path)
        self.robot_id = robot_id
        self.moved_aside: str | None = None
        self._lock = threading.Lock()
        # bytes in use at the last exact measure (None: not measured since the last forget),
        # and bytes of jobs accepted since
        self._used_base: int | None = None
        self._used_added = 0
        self.reserve = DiskReserve(self.path)
        try:
            self._db = self._open()
        except sqlite3.DatabaseError as exc:
            if not _is_corrupt(exc):  # locked, a full disk, no permission: the file is sound
                raise JournalError(f"the journal {self.path} could not be opened: {exc}",
                                   field="journal") from None
            if not recover_corrupt or self.path == ":memory:":
                raise JournalCorrupt(f"the journal {self.path} is not a sound SQLite journal ({exc}): "
                                     "move it aside (anyuser serve --journal-recover) or name another "
                                     "with --journal", field="journal") from None
            self.moved_aside = self._move_aside()
            log.warning("journal %s was corrupt (%s): moved to %s, starting a new one", self.path, exc,
                        self.moved_aside)
            try:
                self._db = self._open()
            except sqlite3.DatabaseError as again:
                raise JournalError(f"a new journal {self.path} could not be made: {again}",
                                   field="journal") from None
            # what the lost journal held is unknown (an e-stop in force?): start stopped
            self.set_state("estop", {"t_ms": now_ms(),
                                     "reason": f"journal recovered from {self.moved_aside}"})
        self._migrate_digests()

    def _migrate_digests(self) -> None:
        """A journal whose digests are of the bytes as sent (before canonical JSON): recomputed
        once, so a job retried after the upgrade with other formatting is still the same job."""
        if self.get_state("digest_version") == DIGEST_VERSION:
            return
        with self._lock:
            ids = [r[0] for r in self._db.execute("SELECT job_id FROM jobs WHERE robot_id=?",
                                                  (self.robot_id,)).fetchall()]
        for job_id in ids:
            payload = self.payload(job_id)
            if payload is not None:
                with self._lock, self._tx() as db:
                    db.execute("UPDATE jobs SET digest=? WHERE job_id=?", (digest(payload), job_id))
        self.set_state("digest_version", DIGEST_VERSION)

    def _open(self) -> sqlite3.Connection:
        db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        try:
            db.execute("PRAGMA journal_mode=WAL")
            # FULL: every commit reaches the disk before the call returns, so an ack survives a
            # power cut, not only a process kill (NORMAL's WAL may lose the last commits)
            db.execute("PRAGMA synchronous=FULL")
            db.executescript(_SCHEMA)
            cols = {r[1] for r in db.execute("PRAGMA table_info(jobs)")}
            if "image_digest" not in cols:  # a journal from before images were stored apart
                db.execute("ALTER TABLE jobs ADD COLUMN image_digest TEXT")
            if "photo_id" not in cols:  # a journal from before a job's robot photo was kept with it
                db.execute("ALTER TABLE jobs ADD COLUMN photo_id TEXT")
            if "owner" not in cols:  # ... before jobs had owners
                db.execute("ALTER TABLE jobs ADD COLUMN owner TEXT")
            db.execute("CREATE INDEX IF NOT EXISTS jobs_image ON jobs(image_digest)")
            ok = db.execute("PRAGMA quick_check").fetchone()
            if ok is None or ok[0] != "ok":
                raise _Corrupt(f"integrity check: {ok[0] if ok else 'no answer'}")
        except BaseException:
            db.close()
            raise
        return db

    def _move_aside(self) -> str:
        dest = f"{self.path}.corrupt-{now_ms()}"
        os.replace(self.path, dest)
        for ext in ("-wal", "-shm"):  # a stale WAL would be replayed into the new file
            if os.path.exists(self.path + ext):
                os.replace(self.path + ext, dest + ext)
        return dest

    # -- the robot's state (survives restarts) ---------------------------------------------
    def get_state(self, key: str) -> Any:
        """A value the robot kept (``estop``, ``seq_base``), None if none."""
        with self._lock:
            row = self._db.execute("SELECT value FROM robot_state WHERE robot_id=? AND key=?",
                                   (self.robot_id, key)).fetchone()
        return None if row is None else json.loads(row[0])

    def set_state(self, key: str, value: Any) -> None:
        """Keep (None: forget) a value, synced to disk before this returns."""
        def write(db: sqlite3.Connection) -> None:
            if value is None:
                db.execute("DELETE FROM robot_state WHERE robot_id=? AND key=?", (self.robot_id, key))
            else:
                db.execute("INSERT OR REPLACE INTO robot_state VALUES (?,?,?,?)",
                           (self.robot_id, key, json.dumps(value), now_ms()))

        self._write(write)

    def _write(self, fn: Callable[[sqlite3.Connection], None]) -> None:
        """One write transaction of what a job or the robot already has (a transition, an
        e-stop): on a full disk the reserve is given back and it is tried once more.

        Raises:
            JournalError: ``disk_full`` when there is no room even so.
        """
        for attempt in (0, 1):
            try:
                with self._lock, self._tx() as db:
                    fn(db)
                return
            except sqlite3.OperationalError as exc:
                if not is_disk_full(exc):
                    raise
                if attempt or not self.reserve.spend():
                    raise JournalError(f"the journal's disk is full ({exc})", code="disk_full",
                                       field="journal") from None

    def next_seq_base(self) -> int:
        """The first event number of this boot: above every number the last boot could have used,
        whatever the clock says (a robot without a clock may boot in 1970)."""
        last = self.get_state("seq_base")
        base = now_ms() * 1000 if last is None else int(last) + SEQ_STRIDE
        self.set_state("seq_base", base)
        return base

    def close(self) -> None:
        with self._lock:
            self._db.close()

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (call with the lock held); rolled back on any error, so a
        failed write never leaves the connection inside a transaction."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
            self._db.execute("COMMIT")  # (a COMMIT that fails, a full disk, leaves it open)
        except BaseException:
            if self._db.in_transaction:
                self._db.execute("ROLLBACK")
            raise

    def recover(self) -> tuple[list[JobRecord], list[JobRecord]]:
        """After a restart: mark running jobs interrupted. Returns (interrupted, still queued)."""
        with self._lock:
            rows = self._db.execute("SELECT job_id FROM jobs WHERE state='running' AND robot_id=?",
                                    (self.robot_id,)).fetchall()
        for (job_id,) in rows:
            self.transition(job_id, "interrupted", "the worker stopped while the job ran")
        return ([r for r in (self.get(j) for (j,) in rows) if r is not None],
                self.list(states=("queued",)))

    def accept(self, job_id: str, payload: bytes, queue_position: int,
               photo: tuple[str, KeptPhoto] | None = None, owner: str | None = None
               ) -> tuple[JobRecord, bool]:
        """Journal a new job (state ``queued``). Returns (record, created); an existing id
        with the same payload returns its record and False.

        ``photo``: (its id, the robot photo the sketch was drawn on), kept with the job (once
        for every job on it), so the job is grounded as that photo was taken whenever it runs,
        after a restart too (:meth:`photo`). ``owner``: who submitted it (``anyuser.job/1``'s).

        Raises:
            ValidationError: ``job_id_conflict`` when the id exists with another payload.
        """
        d = digest(payload)
        t = now_ms()
        stored, image = _split_image(payload)
        size = len(stored) + (len(image[1]) if image else 0) + (len(photo[1].png) if photo else 0)
        row = (job_id, self.robot_id, d, stored, "queued", t, t, queue_position,
               None if image is None else image[0], None if photo is None else photo[0], owner)
        # as few statements as can be under the lock: each gives the GIL away and waits to get it
        # back (a robot thread computing holds it), so an ack costs that wait per statement
        with self._lock:
            if not self.reserve.has_room(size):
                known = self._same_job(job_id, d)  # a retry of a job accepted before: its ack
                if known is not None:
                    return known, False
                raise _disk_full(self.reserve.free_bytes())
            with self._no_room_refused():
                self._make_room(size)
            with self._no_room_refused():
                if image is None and photo is None:  # one statement: its own synced transaction
                    created = self._db.execute(_INSERT_JOB, row).rowcount == 1
                else:
                    with self._tx() as db:
                        created = db.execute(_INSERT_JOB, row).rowcount == 1
                        if created and image is not None:  # the same photo sent with many jobs: once
                            db.execute("INSERT OR IGNORE INTO images VALUES (?,?)", image)
                        if created and photo is not None:
                            db.execute("INSERT OR IGNORE INTO photos VALUES (?,?,?,?,?)",
                                       (photo[0], *photo[1].to_row()))
            if not created:
                known = self._same_job(job_id, d)
                if known is None:  # (forgotten between the two statements: cannot happen under the lock)
                    raise JournalError(f"job {job_id!r} was neither journaled nor found", field="journal")
                return known, False
            self._used_added += size
        return JobRecord(job_id, self.robot_id, d, "queued", t, t, queue_position, owner=owner), True

    def _same_job(self, job_id: str, d: str) -> JobRecord | None:
        """Under the lock: the record of ``job_id`` if it was journaled with digest ``d``, None
        if there is none.

        Raises:
            ValidationError: ``job_id_conflict`` when the id exists with another payload.
        """
        row = self._db.execute(f"SELECT {_COLUMNS} FROM jobs WHERE job_id=?", (job_id,)).fetchone()
        if row is None:
            return None
        if row[2] != d:
            raise ValidationError(f"job id {job_id!r} was already used for another job",
                                  code="job_id_conflict", field="job_id")
        return _record(row)

    @contextmanager
    def _no_room_refused(self) -> Iterator[None]:
        """A new job that finds the disk full is refused (the reserve is given back for the
        jobs already accepted: it is not the new job's)."""
        try:
            yield
        except sqlite3.OperationalError as exc:
            if not is_disk_full(exc):
                raise
            self.reserve.spend()
            raise _disk_full(self.reserve.free_bytes()) from None

    def bytes_used(self) -> int:
        """Bytes of the journal file that hold data (its free pages not counted)."""
        with self._lock:
            return self._used()

    def _used(self) -> int:
        row = self._db.execute("SELECT (p.page_count - f.freelist_count) * s.page_size FROM "
                               "pragma_page_count() p, pragma_freelist_count() f, pragma_page_size() s"
                               ).fetchone()
        self._used_base, self._used_added = int(row[0]), 0
        return self._used_base

    def _make_room(self, size: int) -> None:
        """Under the lock, before a new job of ``size`` bytes: the oldest ended jobs forgotten
        until it fits under ``max_bytes`` (with a page's slack for each of its rows).

        Raises:
            ValidationError: ``journal_full`` when only queued and running jobs are left.
        """
        if self.max_bytes is None:
            return
        need = size + 4 * 4096
        if (self._used_base is not None
                and self._used_base + self._used_added + need + MEASURE_MARGIN_BYTES <= self.max_bytes):
            return
        while self._used() + need > self.max_bytes:
            final = tuple(FINAL)
            rows = self._db.execute(
                f"SELECT job_id FROM jobs WHERE robot_id=? AND state IN ({','.join('?' * len(final))}) "
                "ORDER BY updated_ms LIMIT 16", (self.robot_id, *final)).fetchall()
            if not rows:
                raise ValidationError(
                    f"the robot's journal is full ({self._used()} of {self.max_bytes} bytes, held by jobs "
                    "that have not ended): try again when the queue is shorter", code="journal_full",
                    field=None)
            with self._tx() as db:
                self._forget(db, [r[0] for r in rows])
            log.info("journal: %d ended jobs forgotten to stay under %d bytes", len(rows), self.max_bytes)

    def _forget(self, db: sqlite3.Connection, job_ids: list[str]) -> None:
        ids = [(j,) for j in job_ids]
        db.executemany("DELETE FROM transitions WHERE job_id=?", ids)
        db.executemany("DELETE FROM events WHERE job_id=?", ids)
        db.executemany("DELETE FROM jobs WHERE job_id=?", ids)
        db.execute("DELETE FROM images WHERE digest NOT IN "
                   "(SELECT image_digest FROM jobs WHERE image_digest IS NOT NULL)")
        db.execute("DELETE FROM photos WHERE photo_id NOT IN "
                   "(SELECT photo_id FROM jobs WHERE photo_id IS NOT NULL)")
        self._used_base = None  # (measured again before the next job)

    def transition(self, job_id: str, state: str, detail: str | None = None,
                   result: dict[str, Any] | None = None) -> None:
        if state not in STATES:
            raise ValueError(f"unknown job state {state!r}")
        t = now_ms()

        text = None if result is None else json.dumps(result)  # (encoded before the lock is taken)

        def write(db: sqlite3.Connection) -> None:
            if text is not None:
                db.execute("UPDATE jobs SET state=?, updated_ms=?, reason=?, result=? WHERE job_id=?",
                           (state, t, detail, text, job_id))
                self._used_added += len(text)
            else:
                db.execute("UPDATE jobs SET state=?, updated_ms=?, reason=? WHERE job_id=?",
                           (state, t, detail, job_id))
            db.execute("INSERT INTO transitions VALUES (?,?,?,?)", (job_id, state, t, detail))

        self._write(write)

    def payload(self, job_id: str) -> bytes | None:
        """The job message as it was accepted (its image put back in)."""
        with self._lock:
            row = self._db.execute("SELECT payload FROM jobs WHERE job_id=?", (job_id,)).fetchone()
            if row is None:
                return None
            stored = bytes(row[0])
            if not stored.startswith(_STORED):
                return stored
            obj = json.loads(stored[len(_STORED):])
            ref = obj["image"].pop("stored_sha256")
            img = self._db.execute("SELECT data FROM images WHERE digest=?", (ref,)).fetchone()
        data = img[0] if img else ""
        # stored as the image's bytes (a journal from before: as its base64 text)
        obj["image"]["data_b64"] = data if isinstance(data, str) else base64.b64encode(data).decode()
        return json.dumps(obj).encode()

    def photo(self, job_id: str) -> KeptPhoto | None:
        """The robot photo kept with a job at accept (None: it names none, or was accepted by a
        worker from before photos were kept)."""
        with self._lock:
            row = self._db.execute("SELECT p.png, p.camera, p.mask, p.mask_shape FROM jobs j JOIN photos p "
                                   "ON p.photo_id = j.photo_id WHERE j.job_id=?", (job_id,)).fetchone()
        return None if row is None else KeptPhoto.from_row(row)

    def finish(self, job_id: str, state: str, detail: str | None, result: dict[str, Any] | None,
               *, attempts: int = 3, pause_s: float = 0.2) -> str | None:
        """A job's end state with its result. A result that cannot be written (a full disk) is
        tried again, then the state is written without it, with why, so a job whose motion
        finished keeps its outcome. Returns that note, or None when everything was written.

        Raises:
            JournalError: Not even the state could be written (the job stays ``running`` in the
                journal and becomes ``interrupted`` at the next start: never run again).
        """
        last: Exception | None = None
        for k in range(attempts):
            try:
                self.transition(job_id, state, detail, result=result)
                return None
            except (sqlite3.Error, JournalError) as exc:
                last = exc
                log.warning("journal: the end of %s not written (attempt %d): %s", job_id, k + 1, exc)
                time.sleep(pause_s)
        note = f"the result could not be journaled ({last}); the state is what is known"
        try:
            self.transition(job_id, state, f"{detail}; {note}" if detail else note)
        except (sqlite3.Error, JournalError) as exc:
            raise JournalError(f"job {job_id}: its end state ({state}) could not be journaled: {exc}",
                               field="journal") from exc
        return note

    def prune(self, *, keep: int | None = None, keep_days: float | None = None) -> int:
        """Forget ended jobs beyond the newest ``keep`` and older than ``keep_days`` (never a
        queued or running one), with their transitions and images no job uses. Returns how many."""
        final = tuple(FINAL)
        marks = ",".join("?" * len(final))
        doomed: set[str] = set()
        with self._lock:
            if keep is not None:
                rows = self._db.execute(
                    f"SELECT job_id FROM jobs WHERE robot_id=? AND state IN ({marks}) "
                    "ORDER BY updated_ms DESC LIMIT -1 OFFSET ?", (self.robot_id, *final, keep)).fetchall()
                doomed |= {r[0] for r in rows}
            if keep_days is not None:
                cut = now_ms() - int(keep_days * 86_400_000)
                rows = self._db.execute(
                    f"SELECT job_id FROM jobs WHERE robot_id=? AND state IN ({marks}) AND updated_ms < ?",
                    (self.robot_id, *final, cut)).fetchall()
                doomed |= {r[0] for r in rows}
            if doomed:
                with self._tx() as db:
                    self._forget(db, sorted(doomed))
        return len(doomed)

    def get(self, job_id: str) -> JobRecord | None:
        with self._lock:
            row = self._db.execute(f"SELECT {_COLUMNS} FROM jobs WHERE job_id=?", (job_id,)).fetchone()
        return None if row is None else _record(row)

    def add_events(self, rows: list[tuple[str, int, bytes]]) -> None:
        """Keep published events (job id, seq, the message), for a watcher that missed some.

        Not synced on their own (the next job transition's commit syncs them): an event lost in
        a power cut is one a watcher also reads from the job's record."""
        if not rows:
            return
        if self.reserve.spent:  # the room left is for the accepted jobs' transitions
            raise JournalError("the journal's disk is full: events not kept", code="disk_full",
                               field="journal")
        # one statement for the whole batch, built before the lock is taken: row by row, each
        # row's statement would give the GIL away and wait for it back while a job's ack waits
        # for the lock
        batch = msgspec.json.encode([(j, s, p.decode()) for j, s, p in rows]).decode()
        with self._lock:
            self._db.execute("PRAGMA synchronous=NORMAL")
            try:
                self._db.execute("INSERT OR IGNORE INTO events SELECT value->>0, value->>1, "
                                 "CAST(value->>2 AS BLOB) FROM json_each(?)", (batch,))
            finally:
                self._db.execute("PRAGMA synchronous=2")  # (2: FULL, for every other commit)
            if self.max_bytes is not None:
                self._used()  # (the size measured here, off the ack's path)

    def events(self, job_id: str, after_seq: int = -1, limit: int = 10_000) -> list[bytes]:
        """The kept events of a job numbered above ``after_seq``, in order."""
        with self._lock:
            rows = self._db.execute("SELECT payload FROM events WHERE job_id=? AND seq>? ORDER BY seq "
                                    "LIMIT ?", (job_id, after_seq, limit)).fetchall()
        return [bytes(r[0]) for r in rows]

    def transitions(self, job_id: str) -> list[tuple[str, int, str | None]]:
        with self._lock:
            return [tuple(r) for r in self._db.execute(
                "SELECT state, t_ms, detail FROM transitions WHERE job_id=? ORDER BY rowid", (job_id,))]

    def list(self, *, states: tuple[str, ...] | None = None, limit: int = 200) -> list[JobRecord]:
        """Jobs of this robot, oldest first (the last ``limit``)."""
        q = ("SELECT job_id, robot_id, digest, state, accepted_ms, updated_ms, queue_position, reason, "
             "NULL, owner FROM jobs WHERE robot_id=?")
        args: list[Any] = [self.robot_id]
        if states:
            q += f" AND state IN ({','.join('?' * len(states))})"
            args += list(states)
        q += " ORDER BY rowid DESC LIMIT ?"
        args.append(limit)
        with self._lock:
            rows = self._db.execute(q, args).fetchall()
        return [_record(r) for r in reversed(rows)]


class _Corrupt(sqlite3.DatabaseError):
    """The file opened but failed its integrity check."""


def _is_corrupt(exc: sqlite3.DatabaseError) -> bool:
    """Corruption (not a database, malformed, failed check), not a locked or full disk."""
    return isinstance(exc, _Corrupt) or getattr(exc, "sqlite_errorname", None) in ("SQLITE_CORRUPT",
                                                                                   "SQLITE_NOTADB")


_STORED = b"anyuser-journal-image-ref:"  # a stored payload whose image lives in the images table


def _split_image(payload: bytes) -> tuple[bytes, tuple[str, bytes] | None]:
    """A payload to store, and its image (digest, bytes) to store apart, once, if it has one."""
    if b'"data_b64"' not in payload:  # (most jobs: no second parse on the ack's path)
        return payload, None
    try:
        obj = msgspec.json.decode(payload)
        b64 = obj["image"]["data_b64"]
    except (msgspec.DecodeError, RecursionError, KeyError, TypeError):
        return payload, None
    if not isinstance(b64, str) or len(b64) < 4096:  # small images: not worth a row of their own
        return payload, None
    try:
        data = base64.b64decode(b64, validate=True)
    except ValueError:  # (a checked job's image is sound base64: kept as it came otherwise)
        return payload, None
    dg = hashlib.sha256(data).hexdigest()  # the image's own bytes: however its base64 was written
    obj["image"] = {**{k: v for k, v in obj["image"].items() if k != "data_b64"}, "stored_sha256": dg}
    return _STORED + json.dumps(obj).encode(), (dg, data)


_COLUMNS = "job_id, robot_id, digest, state, accepted_ms, updated_ms, queue_position, reason, result, owner"


def _record(row: tuple[Any, ...]) -> JobRecord:
    job_id, robot_id, dg, state, acc, upd, qpos, reason, result, owner = row
    return JobRecord(job_id, robot_id, dg, state, acc, upd, qpos, reason,
                     json.loads(result) if result else None, owner)


def _disk_full(free: int) -> ValidationError:
    return ValidationError(f"the robot's disk is full ({free >> 20} MB free): new jobs are refused until "
                           "there is room; the jobs already accepted still run", code="disk_full",
                           field=None)
