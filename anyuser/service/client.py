"""``anyuser.Client``: find robots, fetch photos, submit sketch jobs and watch them, over Zenoh.

    from anyuser import Client
    with Client() as c:                      # loopback hub; Client(connect="tcp/host:7447")
        robot = c.robots()[0]
        photo = c.photo(robot)               # PNG, camera model, snapshot id
        ack = c.submit(robot, sketch, snapshot=photo)
        result = c.wait(robot, ack["job_id"])
"""

from __future__ import annotations

import base64
import json
import logging
import queue
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from anyuser.errors import RemoteError
from anyuser.grounding.camera import CameraModel
from anyuser.service import transport as tp
from anyuser.service.journal import FINAL
from anyuser.wire.messages import MAX_JOB_BYTES

FINAL_EVENTS = frozenset({"finished", "failed", "cancelled", "interrupted"})
FRESH_SESSION_S = 1.5  # an e-stop on a fresh session is asked again on it for this long
# fresh sessions an e-stop has trying at once: opening one can hang past its connect timeout
# while the link is down (1.1-1.8 s measured for a 0.5 s timeout), and eight such blocked every
# new try for 0.3 s after the link came back; at one new try per 0.1 s this is never reached
# in a blackout of several seconds
FRESH_TRIES = 64
log = logging.getLogger(__name__)


def new_job_id() -> str:
    """A fresh job id (16 hex digits), made by the client so a retried submission keeps it."""
    return uuid.uuid4().hex[:16]


def _encode(obj: dict[str, Any]) -> bytes:
    """JSON bytes of a message, by msgspec (on the ack's path: ten times the json module's
    speed); numpy values as lists and numbers. msgspec writes NaN as null: a message with a null
    is written by the json module instead, so NaN reaches the robot as NaN and is refused as
    ``non_finite`` with its field."""
    from anyuser.wire.validate import enc_hook

    out = msgspec.json.encode(obj, enc_hook=enc_hook)
    return json.dumps(msgspec.to_builtins(obj, enc_hook=enc_hook)).encode() if b"null" in out else out


def _with_job_id(job: dict[str, Any] | bytes) -> tuple[bytes, str | None]:
    """The submission's bytes, with a job id of the client's own when it had none, and that id
    (a payload that is not a JSON object goes as it is, with no id: the robot answers why it is
    malformed)."""
    if isinstance(job, bytes):
        try:
            obj = msgspec.json.decode(job)
        except msgspec.DecodeError:
            try:  # (NaN and the like: the json module reads them, the robot refuses them)
                obj = json.loads(job)
            except (ValueError, RecursionError):
                return job, None
        except RecursionError:
            return job, None
        if not isinstance(obj, dict):
            return job, None
        if obj.get("job_id"):
            return job, obj["job_id"]
        obj = {**obj, "job_id": new_job_id()}
        return _encode(obj), obj["job_id"]
    if not job.get("job_id"):
        job = {**job, "job_id": new_job_id()}
    return _encode(job), job["job_id"]


@dataclass(frozen=True)
class Photo:
    """A photo a robot served: the image users sketch on."""

    robot_id: str
    id: str
    camera_name: str
    png: bytes
    camera: CameraModel


class Client:
    """A client session on the AnyUser key space.

    Args:
        connect: Zenoh endpoints (comma-separated); default the loopback hub.
        zenoh_config: A Zenoh JSON5 config file (routers, TLS, credentials).
        timeout_s: How long a request waits for its reply.
    """

    def __init__(self, connect: str | None = None, zenoh_config: str | Path | None = None,
                 timeout_s: float = 10.0):
        self.session = tp.open_client(connect, zenoh_config)
        self._where = (connect, zenoh_config)  # (an e-stop's fresh sessions go the same way)
        self.timeout_s = timeout_s
        self._zids: dict[str, str] = {}  # robot id → the Zenoh id of the session serving it

    def close(self) -> None:
        self.session.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- requests --------------------------------------------------------------------
    def _serving(self, robot_id: str | None = None) -> dict[str, set[str]]:
        """Robot id → the Zenoh ids of the sessions whose presence tokens claim it."""
        out: dict[str, set[str]] = {}
        key = tp.presence_key(robot_id or "*")
        for r in self.session.liveliness().get(key, timeout=self.timeout_s):
            if r.ok is not None:
                rid, zid = str(r.ok.key_expr).rsplit("/", 2)[-2:]
                out.setdefault(rid, set()).add(zid)
        return out

    def robot_session(self, robot_id: str, *, fresh: bool = False) -> str:
        """The Zenoh id of the session serving ``robot_id`` (from its presence token; cached).

        Raises:
            TransportError: ``no_reply`` (no such robot serving), ``robot_ambiguous`` (two
                sessions claim it: the network lets anyone declare a robot's token, see
                examples/zenoh/router.json5).
        """
        tp.require_id(robot_id)
        if not fresh and robot_id in self._zids:
            return self._zids[robot_id]
        zids = self._serving(robot_id).get(robot_id, set())
        if not zids:
            raise tp.TransportError(f"robot {robot_id!r} is not serving (no presence token), or access "
                                    "was denied", code="no_reply", field="robot")
        if len(zids) > 1:
            raise tp.TransportError(f"{len(zids)} sessions claim robot {robot_id!r}: one is not its worker "
                                    "(run the router with access control: examples/zenoh/router.json5)",
                                    code="robot_ambiguous", field="robot")
        self._zids[robot_id] = zid = next(iter(zids))
        return zid

    def _replies(self, robot_id: str, key: str, payload: bytes | None = None, *, urgent: bool = False,
                 timeout_s: float | None = None, first: bool = False) -> list[Any]:
        """The replies to a query from the robot's own session only: asked of every matching
        queryable (an impostor that declares itself ``complete`` cannot take the query away from
        the robot), every reply kept (none consolidated away), those from any other session
        dropped (logged). ``first``: a key the robot answers once: its answer is returned as it
        comes, not when the query's end reaches this side."""
        import zenoh

        for fresh in (False, True):  # (a robot restarted since: its new session, asked once)
            zid = self.robot_session(robot_id, fresh=fresh)
            # every reply, unconsolidated: consolidation keeps the newest-stamped one per key, and
            # an impostor stamps its reply as it likes
            # control (an e-stop) at real-time priority, sent at once: it overtakes bulk data
            # (a 25 MB job) queued on the same link
            qos = {"priority": zenoh.Priority.REAL_TIME, "express": True} if urgent else {}
            replies = []
            for r in self.session.get(key, payload=payload, target=zenoh.QueryTarget.ALL,
                                      consolidation=zenoh.ConsolidationMode.NONE,
                                      timeout=timeout_s or self.timeout_s, **qos):
                if first and r.ok is not None and r.replier_id is not None and str(r.replier_id.zid) == zid:
                    return [r]
                replies.append(r)
            mine = [r for r in replies if r.replier_id is not None and str(r.replier_id.zid) == zid]
            # (an error reply from this session itself: a timeout, no route, the router gone)
            own = {zid, str(self.session.info.zid())}
            foreign = [r for r in replies if r.replier_id is not None and str(r.replier_id.zid) not in own]
            if foreign:
                log.warning("%d replies to %s from sessions other than robot %s's dropped",
                            len(foreign), key, robot_id)
            if mine or not foreign:
                return mine
        return []

    def _get(self, key: str, payload: bytes | None = None, *, what: str, robot_id: str,
             urgent: bool = False, timeout_s: float | None = None) -> dict[str, Any]:
        for r in self._replies(robot_id, key, payload, urgent=urgent, timeout_s=timeout_s, first=True):
            if r.ok is not None:
                msg = json.loads(bytes(r.ok.payload.to_bytes()))
                if msg.get("schema") == "anyuser.error/1":
                    raise RemoteError(msg["message"], code=msg["code"], field=msg.get("field"),
                                      details=msg.get("details"))
                return msg
        raise tp.TransportError(f"no reply to {what} ({key}): the robot is absent, or access was "
                                "denied", code="no_reply", field="robot")

    def robots(self) -> list[str]:
        """Ids of the robots serving now (their liveliness tokens)."""
        return sorted(self._serving())

    def state(self, robot_id: str) -> dict[str, Any]:
        return self._get(tp.state_key(robot_id), what="state", robot_id=robot_id)

    def photo(self, robot_id: str, camera: str | None = None) -> Photo:
        """A fresh photo from the robot's camera (its first, if not named)."""
        name = camera or self.state(robot_id)["cameras"][0]
        msg = self._get(tp.camera_key(robot_id, tp.require_id(name, "camera")), what="photo",
                        robot_id=robot_id)
        return Photo(robot_id, msg["id"], name, base64.b64decode(msg["image"]["data_b64"]),
                     CameraModel.from_dict({**msg["camera"], "schema": "anyuser.camera/1"}))

    def submit(self, robot_id: str, job: dict[str, Any] | bytes | None = None, *,
               sketch: dict[str, Any] | None = None, snapshot: Photo | None = None,
               image_png: bytes | None = None, camera: CameraModel | None = None,
               text: str | None = None, job_id: str | None = None,
               params: dict[str, Any] | None = None,
               plane_points: list[dict[str, Any]] | None = None, policy: str | None = None,
               policy_options: dict[str, Any] | None = None, retries: int = 2) -> dict[str, Any]:
        """Submit a job: a complete ``anyuser.job/1`` message, or its parts. Returns the ack.

        The job id is made here when the job has none, and a submission that got no reply is
        sent again, up to ``retries`` times, with the same id: the robot accepts a job id once,
        so a reply lost on the way back never makes a second job.

        Raises:
            RemoteError: The robot refused it (``busy``, a validation error, ...).
            TransportError: No reply after the retries (``no_reply``).
        """
        if job is None:
            job = {"schema": "anyuser.job/1", "sketch": sketch}
            if snapshot is not None:
                job["snapshot"] = {"camera": snapshot.camera_name, "id": snapshot.id}
            if image_png is not None:
                job["image"] = {"data_b64": base64.b64encode(image_png).decode(), "media_type": "image/png"}
            if camera is not None:
                job["camera"] = camera.to_dict()
            extra = (("text", text), ("job_id", job_id), ("params", params), ("plane_points", plane_points),
                     ("policy", policy), ("policy_options", policy_options))
            for k, v in extra:
                if v is not None:
                    job[k] = v
        payload, job_id = _with_job_id(job)
        self._fits(payload, "job")
        lost = False  # a try got no reply: that one may have been accepted all the same
        for attempt in range(retries + 1):
            try:
                return self._get(tp.job_key(robot_id), payload, what="job submission", robot_id=robot_id)
            except RemoteError as exc:
                # "busy" after a lost reply may be the first try still being checked, or the queue
                # it filled: the journal says whether this id was accepted
                if lost and exc.code == "busy" and job_id:
                    rec = self.jobs(robot_id, job_id)
                    if rec:
                        return {"schema": "anyuser.ack/1", "job_id": job_id,
                                "queue_position": rec[0]["queue_position"],
                                "accepted_at_ms": rec[0]["accepted_at_ms"]}
                raise
            except tp.TransportError as exc:
                if exc.code != "no_reply" or attempt == retries:
                    raise
                lost = True
                log.info("no reply to job submission (attempt %d): sending it again", attempt + 1)
        raise AssertionError("unreachable")  # the loop returns or raises

    def register(self, robot_id: str, image_png: bytes, snapshot: Photo | tuple[str, str]) -> dict[str, Any]:
        """Register your own photo to a robot photo: the ``anyuser.registration/1`` reply
        (figures, mappings, the robot's view outlined in your photo). A job with the same
        ``image_png`` and ``snapshot`` is grounded through this mapping.

        Args:
            robot_id: The robot.
            image_png: Your photo (PNG or JPEG bytes).
            snapshot: The robot photo to register to: a :class:`Photo`, or (camera name, id).

        Raises:
            RemoteError: ``registration_failed`` (its figures in ``details``), ``unknown_snapshot``.
        """
        camera_name, photo_id = ((snapshot.camera_name, snapshot.id) if isinstance(snapshot, Photo)
                                 else snapshot)
        media = "image/jpeg" if image_png[:3] == b"\xff\xd8\xff" else "image/png"
        body = {"schema": "anyuser.register/1",
                "image": {"data_b64": base64.b64encode(image_png).decode(), "media_type": media},
                "snapshot": {"camera": camera_name, "id": photo_id}}
        data = json.dumps(body).encode()
        self._fits(data, "registration")
        return self._get(tp.register_key(robot_id), data, what="registration",
                         robot_id=robot_id)

    @staticmethod
    def _fits(payload: bytes, what: str) -> None:
        """Refused here, as the robot would: past the largest message a worker's link takes
        (:data:`anyuser.service.transport.MAX_MESSAGE_BYTES`) it would not even answer."""
        if len(payload) > MAX_JOB_BYTES:
            raise RemoteError(f"the {what} is {len(payload)} bytes; the limit is {MAX_JOB_BYTES}",
                              code="payload_too_large", field="$")

    def control(self, robot_id: str, command: str, job_id: str | None = None) -> dict[str, Any]:
        body = {"schema": "anyuser.control/1", "command": command}
        if job_id is not None:
            body["job_id"] = job_id
        # resume is an operator command, on a key of its own (access rules may restrict it)
        key = tp.operator_key(robot_id) if command == "resume" else tp.control_key(robot_id)
        return self._get(key, json.dumps(body).encode(), what=command, robot_id=robot_id, urgent=True)

    def cancel(self, robot_id: str, job_id: str | None = None) -> dict[str, Any]:
        return self.control(robot_id, "cancel", job_id)

    def estop(self, robot_id: str, *, keep_trying_s: float | None = None) -> dict[str, Any]:
        """E-stop the robot, asking again every 0.1 s (each try waiting at most 0.25 s) until
        it answers or ``keep_trying_s`` (default: the client's timeout) has passed. After half
        a second without an answer it is also sent on fresh sessions (a new one at each try, at
        most :data:`FRESH_TRIES` at once): a link that lost packets backs off for seconds (TCP's
        retransmission and SYN timers), a new connection goes out at once, so an e-stop sent
        while the link is down gets through as soon as it is back (an e-stop is the same however
        often it arrives).

        Raises:
            RemoteError: The robot refused it (its answer, at once).
            TransportError: No answer within ``keep_trying_s``.
        """
        body = json.dumps({"schema": "anyuser.control/1", "command": "estop"}).encode()
        t0 = time.monotonic()
        give_up = t0 + (self.timeout_s if keep_trying_s is None else keep_trying_s)
        zid = self.robot_session(robot_id)
        answer: list[dict[str, Any]] = []
        done = threading.Event()
        tries: list[threading.Thread] = []
        try:
            while True:
                left = give_up - time.monotonic()
                try:
                    return self._get(tp.control_key(robot_id), body, what="estop", robot_id=robot_id,
                                     urgent=True, timeout_s=max(0.05, min(0.25, left)))
                except tp.TransportError:
                    if answer:
                        return answer[0]
                    if time.monotonic() + 0.1 >= give_up:
                        raise
                    # a fresh session at each try, a few at once: opening one waits for its SYN,
                    # which the kernel sends again only after 1 s, then 3 s (each gives up after
                    # 0.5 s: when the link comes back, the next one's SYN goes out within a try)
                    tries = [t for t in tries if t.is_alive()]
                    if time.monotonic() - t0 > 0.5 and len(tries) < FRESH_TRIES:
                        tries.append(threading.Thread(target=self._estop_on_a_fresh_session, daemon=True,
                                                      args=(robot_id, zid, body, done, answer)))
                        tries[-1].start()
                    if done.wait(0.1) and answer:
                        return answer[0]
        finally:
            done.set()

    def _estop_on_a_fresh_session(self, robot_id: str, zid: str, body: bytes, done: threading.Event,
                                  answer: list[dict[str, Any]]) -> None:
        import zenoh

        try:
            with tp.open_client(*self._where, connect_timeout_ms=500) as s:
                # once open, asked again on it for a while: a query sent before the robot's
                # queryable was declared to the new session has no one to go to and ends at once
                until = time.monotonic() + FRESH_SESSION_S
                while not done.is_set() and time.monotonic() < until:
                    for r in s.get(tp.control_key(robot_id), payload=body, target=zenoh.QueryTarget.ALL,
                                   consolidation=zenoh.ConsolidationMode.NONE, timeout=0.25,
                                   priority=zenoh.Priority.REAL_TIME, express=True):
                        if r.ok is not None and r.replier_id is not None and str(r.replier_id.zid) == zid:
                            msg = json.loads(bytes(r.ok.payload.to_bytes()))
                            if msg.get("schema") != "anyuser.error/1":
                                answer.append(msg)
                                done.set()
                                return
                    done.wait(0.02)
        except Exception as exc:  # (no link yet: another fresh session tries)
            log.debug("e-stop on a fresh session: %s", exc)

    def resume(self, robot_id: str) -> dict[str, Any]:
        return self.control(robot_id, "resume")

    def jobs(self, robot_id: str, job_id: str | None = None) -> list[dict[str, Any]]:
        key = tp.jobs_key(robot_id) + (f"?job_id={tp.require_id(job_id, 'job_id')}" if job_id else "")
        return self._get(key, what="jobs", robot_id=robot_id)["jobs"]

    # -- events ----------------------------------------------------------------------
    def events(self, robot_id: str, job_id: str, timeout_s: float | None = None,
               idle_s: float | None = None, poll_s: float = 1.0,
               after_seq: int | None = None) -> Iterator[dict[str, Any] | None]:
        """Every event of a job from now on, starting with the latest one already published (or,
        with ``after_seq``, with the kept ones numbered above it), until its final event
        (``finished``, ``failed``, ``cancelled``, ``interrupted``), in order and without gaps:
        events missed (a router restarted, a link lost for a while) are asked of the robot by
        number, when a later one shows the gap or after ``poll_s`` with none.

        With ``after_seq``, every kept event numbered above it comes first (``-1``: the job's
        whole story, ``started`` included, however early it was published; a worker keeps the
        first :data:`~anyuser.service.events.MAX_KEPT_EVENTS` of a job per boot, and its
        journal prunes ended jobs), then the live ones; nothing, at once, for a job that ended at
        or before ``after_seq`` (its final event was had).
        With ``idle_s``, yields None after every ``idle_s`` without an event: a heartbeat for
        bridges, which find out that way when their own client has gone."""
        inbox: queue.Queue = queue.Queue()
        tp.require_id(job_id, "job_id")
        key = tp.event_key(tp.require_id(robot_id), job_id)
        sub = self.session.declare_subscriber(key, lambda s: inbox.put(bytes(s.payload.to_bytes())))

        def ask(selector: str) -> list[dict[str, Any]]:
            try:
                got = [json.loads(bytes(r.ok.payload.to_bytes()))
                       for r in self._replies(robot_id, selector) if r.ok is not None]
            except tp.TransportError:  # (the robot unreachable now: asked again later)
                return []
            return sorted(got, key=lambda e: e["seq"])

        try:
            # the latest event (a late joiner's first), or the kept ones after ``after_seq``:
            # subscribe first, then ask, so none is missed; what was asked for goes out first
            # (live events published while the question was out wait in the inbox behind it)
            pending = ask(key if after_seq is None else f"{key}?after={after_seq}")
            if after_seq is not None and after_seq >= 0 and not pending:
                # nothing after it: a job that ended at or before it (its final event had) is over,
                # not waited on for live events that will never come
                # (a final rebuilt from the journal, the job fallen out of the robot's cache, has no
                # number of its own: it says nothing of what the caller had)
                latest = ask(key)
                if latest and latest[-1]["type"] in FINAL_EVENTS and latest[-1]["seq"] <= after_seq \
                        and not (latest[-1].get("data") or {}).get("from_journal"):
                    return
            # a replay that found nothing (the robot not answering yet) is asked again at the
            # first live event, so the story still starts at its beginning
            replay_due = after_seq is not None and not pending
            seen = -1
            deadline = None if timeout_s is None else time.monotonic() + timeout_s
            last_heard = last_beat = time.monotonic()
            while True:
                if pending:
                    batch, pending = pending, []
                else:
                    now = time.monotonic()
                    waits = [poll_s - (now - last_heard)]
                    if deadline is not None:
                        waits.append(deadline - now)
                    if idle_s is not None:
                        waits.append(idle_s - (now - last_beat))
                    try:
                        batch = [json.loads(inbox.get(timeout=max(0.0, min(waits))))]
                    except queue.Empty:
                        now = time.monotonic()
                        if deadline is not None and now >= deadline:
                            raise tp.TransportError(f"no final event for job {job_id} within {timeout_s} s",
                                                    code="timeout", field="job_id") from None
                        batch = []
                        if now - last_heard >= poll_s and (seen >= 0 or after_seq is not None):
                            # quiet: anything missed? (a replay that found nothing is asked again)
                            batch = ask(f"{key}?after={seen if seen >= 0 else after_seq}")
                            last_heard = now
                        if not batch:
                            if idle_s is not None and now - last_beat >= idle_s:
                                last_beat = now
                                yield None  # idle: a heartbeat
                            continue
                if replay_due and batch:
                    replay_due = False
                    batch = [e for e in ask(f"{key}?after={after_seq}") if e["seq"] < batch[0]["seq"]] + batch
                if seen >= 0 and batch[0]["seq"] > seen + 1:  # a gap: the missed ones first
                    batch = [e for e in ask(f"{key}?after={seen}") if e["seq"] < batch[0]["seq"]] + batch
                for ev in batch:
                    if ev["seq"] <= seen and ev["type"] not in FINAL_EVENTS:
                        continue  # the cached latest event can arrive twice, a replayed one too
                    seen = max(seen, ev["seq"])
                    last_heard = last_beat = time.monotonic()
                    yield ev
                    if ev["type"] in FINAL_EVENTS:
                        return
        finally:
            sub.undeclare()

    def wait(self, robot_id: str, job_id: str, timeout_s: float = 600.0) -> dict[str, Any] | None:
        """Block until the job ends; returns its journal record with the result (None: the
        robot does not know the job)."""
        for _ in self.events(robot_id, job_id, timeout_s=timeout_s):
            pass
        deadline = time.monotonic() + 5.0
        while True:  # the journal is written before the final event; re-read if a reply raced it
            found = self.jobs(robot_id, job_id)
            rec = found[0] if found else None
            if (rec is not None and rec["state"] in FINAL) or time.monotonic() > deadline:
                return rec
            time.sleep(0.05)
