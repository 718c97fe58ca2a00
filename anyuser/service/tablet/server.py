"""The tablet's HTTP server: a Starlette app on uvicorn, guarded and bounded."""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import logging
import secrets
import socket
import threading
from pathlib import Path
from typing import Any

from anyuser.errors import AnyuserError
from anyuser.service.tablet.guard import Guard, is_loopback
from anyuser.service.tablet.plan import plan_payload
from anyuser.wire.messages import MAX_JOB_BYTES

log = logging.getLogger(__name__)
STATIC = Path(__file__).resolve().parent / "static"
MAX_BODY = MAX_JOB_BYTES + 64 * 1024  # a whole job (its 10 MiB image in base64) and a little more
MAX_CONNECTIONS = 256  # open at once (each a few kB); past it, or past a client's share, the
PER_CLIENT = 32  # oldest connection not in a request is closed to make room: STOP always gets in
IDLE_GRACE_S = 0.2  # a connection this new (its head on the way) is not taken for an idle one
CONTROL_THREADS = 4  # control (cancel, e-stop, resume) on threads of its own, never behind photos
REQUEST_TIMEOUT_S = 30.0  # a whole request (head and body) must arrive within this
THREADS = 32  # blocking Zenoh calls in flight at once
EVENT_STREAMS = 32  # open event streams (pages watching a job), on threads of their own
BACKLOG = 2048  # connections the kernel queues before the server accepts them (as uvicorn)


def _error(status: int, code: str, message: str, field: str | None = None) -> Any:
    from starlette.responses import JSONResponse

    return JSONResponse(
        {"schema": "anyuser.error/1", "code": code, "message": message, "field": field},
        status_code=status,
        headers={"Cache-Control": "no-store"},
    )


async def _body(request: Any) -> bytes:
    """The request's body: its size bounded before it is read, its arrival within the timeout
    (parsed by :func:`_parse` on the thread pool, never on the event loop: 16 MiB of JSON would
    hold every other request, STOP among them, while it parses)."""
    n = request.headers.get("content-length")
    if n is not None and (not n.isdigit() or int(n) > MAX_BODY):
        raise _Refused(413, "too_large", f"request body over {MAX_BODY} bytes", "body")
    chunks, size = [], 0

    async def read() -> None:
        nonlocal size
        async for chunk in request.stream():
            size += len(chunk)
            if size > MAX_BODY:
                raise _Refused(413, "too_large", f"request body over {MAX_BODY} bytes", "body")
            chunks.append(chunk)

    try:
        await asyncio.wait_for(read(), REQUEST_TIMEOUT_S)
    except TimeoutError:
        raise _Refused(
            408, "timeout", f"the request body did not arrive within {REQUEST_TIMEOUT_S:g} s", "body"
        ) from None
    return b"".join(chunks)


def _parse(raw: bytes) -> Any:
    """A request body as JSON (on the thread pool), or a 400 refusal."""
    try:
        return json.loads(raw or b"{}")
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise _Refused(400, "invalid_json", f"request body is not JSON: {exc}", "body") from None
    except RecursionError:
        raise _Refused(400, "invalid_json", "request body is nested too deeply", "body") from None


def _call(fn: Any, params: dict, raw: bytes | None, who: dict[str, Any]) -> Any:
    return fn(params, None if raw is None else _parse(raw), who)


class _Refused(Exception):
    def __init__(self, status: int, code: str, message: str, field: str | None):
        super().__init__(message)
        self.status, self.code, self.message, self.field = status, code, message, field


def _routes(server: TabletServer) -> list[Any]:
    from starlette.concurrency import run_in_threadpool
    from starlette.responses import FileResponse, JSONResponse, StreamingResponse
    from starlette.routing import Route

    from anyuser.service import transport as tp
    from anyuser.service.client import RemoteError
    from anyuser.service.tablet.study import study_routes

    c = server.client

    def api(fn: Any, *, own: str | None = None) -> Any:
        """An endpoint: its blocking work on the thread pool (``own``: on the threads of that
        limiter of the server), every failure a JSON error."""

        async def endpoint(request: Any) -> Any:
            try:
                raw = await _body(request) if request.method == "POST" else None
                who = request.scope.get("anyuser") or {"owner": None, "operator": False}
                if own is not None:
                    import anyio.to_thread

                    return await anyio.to_thread.run_sync(_call, fn, request.path_params, raw, who,
                                                          limiter=getattr(server, own))
                return await run_in_threadpool(_call, fn, request.path_params, raw, who)
            except _Refused as r:
                return _error(r.status, r.code, r.message, r.field)
            except RemoteError as exc:
                return JSONResponse({"schema": "anyuser.error/1", **exc.to_dict()}, status_code=422)
            except AnyuserError as exc:
                status = 502 if exc.code in ("no_reply", "transport_error") else 400
                return _error(status, exc.code, exc.message, exc.field)
            except (KeyError, TypeError, ValueError, AttributeError) as exc:
                return _error(400, "bad_request", f"{type(exc).__name__}: {exc}")

        return endpoint

    def robots(p: dict, _: Any, who: dict) -> Any:
        out = []
        for rid in c.robots():
            try:
                out.append(c.state(rid))
            except AnyuserError as exc:
                out.append({"robot_id": rid, "error": exc.message})
        return JSONResponse(out)

    def photo(p: dict, _: Any, who: dict) -> Any:
        """A fresh photo from the camera named in the path (default: the robot's first): one the
        robot serves now (its state's ``cameras``: a head camera looking at a table, say)."""
        cams = c.state(p["rid"])["cameras"]
        if not cams:
            return _error(404, "no_camera", f"robot {p['rid']} serves no camera", "camera")
        cam = p.get("camera") or cams[0]
        if cam not in cams:
            return _error(404, "unknown_camera", f"robot {p['rid']} serves cameras {', '.join(cams)} now, "
                          f"not {cam!r}", "camera")
        return JSONResponse(c._get(tp.camera_key(p["rid"], cam), what="photo", robot_id=p["rid"])
                            | {"camera_name": cam})

    def plan(p: dict, body: Any, who: dict) -> Any:
        defaults = server.robot_defaults(body["robot"]) if body.get("robot") else {}
        return JSONResponse(plan_payload(body, defaults))

    def submit(p: dict, body: Any, who: dict) -> Any:
        if not isinstance(body, dict):
            return _error(400, "invalid_value", "a job is a JSON object", "body")
        # the job is the page's (its id, from its cookie), whatever the page says
        return JSONResponse(c.submit(p["rid"], {**body, "owner": who["owner"]} if who["owner"]
                                     else {k: v for k, v in body.items() if k != "owner"}))

    def mine(rid: str, job_id: str, who: dict) -> dict[str, Any] | None:
        """The job's record, if this page may see it: its owner's, or an operator's."""
        jobs = c.jobs(rid, job_id)
        if not jobs:
            return None
        rec = jobs[0]
        return rec if who["operator"] or (who["owner"] and rec.get("owner") == who["owner"]) else None

    def register(p: dict, body: Any, who: dict) -> Any:
        try:
            image = base64.b64decode(body["image"]["data_b64"], validate=True)
            snap = (str(body["snapshot"]["camera"]), str(body["snapshot"]["id"]))
        except (KeyError, TypeError, ValueError):
            return _error(
                400, "invalid_value", "expected {image: {data_b64}, snapshot: {camera, id}}", "image"
            )
        return JSONResponse(c.register(p["rid"], image, snap))

    def job(p: dict, _: Any, who: dict) -> Any:
        rec = mine(p["rid"], p["job_id"], who)
        if rec is None:  # (another page's job is as unknown here as one that is not)
            return _error(404, "unknown_job", f"robot {p['rid']} has no job {p['job_id']} of yours", "job_id")
        return JSONResponse(rec)

    def control(p: dict, body: Any, who: dict) -> Any:
        command, job_id = str(body.get("command", "")), body.get("job_id")
        if command == "resume" and not who["operator"]:
            return _error(403, "operator_only", "only an operator may resume a robot after an e-stop "
                          "(open the page with the operator's URL)", "command")
        if command == "cancel" and not who["operator"]:
            # a page cancels its own jobs: without an id, the one running, if it is this page's
            job_id = job_id or c.state(p["rid"]).get("current_job")
            if job_id is None:
                return _error(409, "nothing_to_cancel", f"robot {p['rid']} runs no job", "job_id")
            if mine(p["rid"], str(job_id), who) is None:
                return _error(403, "not_owner", f"job {job_id} is not this page's: only the page that "
                              "submitted it, or an operator, may cancel it", "job_id")
        return JSONResponse(c.control(p["rid"], command, job_id))

    def events(p: dict, _: Any, who: dict) -> Any:
        if mine(p["rid"], p["job_id"], who) is None:
            return _error(404, "unknown_job", f"robot {p['rid']} has no job {p['job_id']} of yours", "job_id")

        def stream() -> Any:
            try:
                for ev in c.events(p["rid"], p["job_id"], timeout_s=3600, idle_s=10):
                    # a comment every 10 s without events: a closed page is noticed, its thread freed
                    yield ": ping\n\n" if ev is None else f"data: {json.dumps(ev)}\n\n"
            except AnyuserError as exc:
                yield f"event: error\ndata: {json.dumps(exc.to_dict())}\n\n"

        async def on_own_threads() -> Any:
            # streams wait on threads of their own: open pages never starve control and e-stop
            import anyio.to_thread

            it = stream()
            done = object()
            while (
                chunk := await anyio.to_thread.run_sync(next, it, done, limiter=server.streams)
            ) is not done:
                yield chunk

        return StreamingResponse(
            on_own_threads(), media_type="text/event-stream", headers={"Cache-Control": "no-store"}
        )

    async def static(request: Any) -> Any:
        name = request.path_params.get("name") or "index.html"
        f = (STATIC / name).resolve()
        if STATIC not in f.parents or not f.is_file():
            return _error(404, "not_found", f"no page /{name}")
        return FileResponse(f, headers={"Cache-Control": "no-store"})

    async def not_found(request: Any) -> Any:
        return _error(404, "not_found", f"no {request.method} {request.url.path}")

    return [
        Route("/api/robots", api(robots), methods=["GET"]),
        Route("/api/robots/{rid}/photo", api(photo), methods=["GET"]),
        Route("/api/robots/{rid}/photo/{camera}", api(photo), methods=["GET"]),
        Route("/api/plan", api(plan), methods=["POST"]),
        Route("/api/robots/{rid}/jobs", api(submit), methods=["POST"]),
        Route("/api/robots/{rid}/register", api(register), methods=["POST"]),
        Route("/api/robots/{rid}/jobs/{job_id}/events", api(events), methods=["GET"]),
        Route("/api/robots/{rid}/jobs/{job_id}", api(job), methods=["GET"]),
        # STOP must always get through: photos (10 s), plans and registrations never hold its threads
        Route("/api/robots/{rid}/control", api(control, own="controls"), methods=["POST"]),
        *study_routes(server.study, api),
        Route("/api/{rest:path}", not_found, methods=["GET", "POST", "PUT", "DELETE", "PATCH"]),
        Route("/", static, methods=["GET"]),
        Route("/{name:path}", static, methods=["GET"]),
    ]


class _Connections:
    """The server's open connections, by client (touched on the event loop only)."""

    def __init__(self) -> None:
        self.all: list[Any] = []

    def admit(self, conn: Any, peer: str) -> None:
        """A new connection: past the caps (the client's share, then the server's) the oldest one
        not in a request (idle keep-alive, or a head that has not fully come: a stalled client)
        is closed to make room, the client's own first; past the server's with every connection
        in a request (each bounded by its thread pool and deadline), the new one is refused."""
        conn._peer = peer
        self.all.append(conn)
        open_ = [c for c in self.all if not c.transport.is_closing()]  # (closed ones go at their loss)
        mine = [c for c in open_ if c._peer == peer]
        now = conn.loop.time()
        closed: set[int] = set()
        for over, cap in ((mine, PER_CLIENT), (open_, MAX_CONNECTIONS)):
            over = [c for c in over if id(c) not in closed]
            if len(over) <= cap:
                continue
            idle = [c for c in over if c is not conn and not c.busy()]
            if cap == PER_CLIENT:  # (one client's: not one whose head may still be on its way)
                idle = [c for c in idle if now - c.idle_since >= IDLE_GRACE_S]
            for c in idle[: len(over) - cap]:  # the oldest first, down to the cap where they suffice
                c.transport.close()
                closed.add(id(c))
            if not idle and cap == MAX_CONNECTIONS:  # every one is in a request: refused
                conn.transport.close()

    def gone(self, conn: Any) -> None:
        with contextlib.suppress(ValueError):
            self.all.remove(conn)


def _timed_h11(conns: _Connections | None = None) -> type:
    """uvicorn's HTTP/1.1 protocol with a deadline on each request: a connection whose request
    (its head, then its body) has not fully arrived in time is closed (uvicorn itself only times
    out idle keep-alive connections, and any byte resets that timer), and a connection whose
    response went out before its body was read (a refusal) is closed, not kept waiting for it.
    With ``conns``, connections past the caps make room as :meth:`_Connections.admit` says
    (instead of uvicorn's ``limit_concurrency``, which answers 503 to STOP too)."""
    import h11
    from uvicorn.protocols.http.h11_impl import H11Protocol

    deadline_s = REQUEST_TIMEOUT_S

    class TimedH11(H11Protocol):
        def connection_made(self, transport: Any) -> None:
            super().connection_made(transport)
            self._deadline = self.loop.call_later(deadline_s, self._late)
            self.idle_since = self.loop.time()
            if conns is not None:
                peer = transport.get_extra_info("peername")
                conns.admit(self, str(peer[0]) if peer else "")

        def busy(self) -> bool:
            """A request is in (its head came) and its response has not all gone out (h11 goes
            back to IDLE for the next request only then; a head still coming is IDLE)."""
            return self.conn.their_state is not h11.IDLE

        def _late(self, grace: bool = False) -> None:
            # the request has not fully arrived (h11 buffers a partial head in IDLE, a body in
            # SEND_BODY); a streaming response to a complete request (events) is left alone
            if self.transport.is_closing():
                return
            if self.conn.their_state is h11.SEND_BODY and not grace:
                # the app waits for that body as long and answers 408: let its answer go out first
                self._deadline = self.loop.call_later(2.0, self._late, True)
            elif self.conn.their_state in (h11.IDLE, h11.SEND_BODY):
                self.transport.close()

        def on_response_complete(self) -> None:
            if self.conn.their_state is not h11.DONE:  # answered before its body came: done with it
                self._deadline.cancel()
                self.transport.close()
                return
            super().on_response_complete()
            self.idle_since = self.loop.time()
            self._deadline.cancel()  # the next request on this connection gets its own deadline
            self._deadline = self.loop.call_later(deadline_s, self._late)

        def connection_lost(self, exc: Exception | None) -> None:
            self._deadline.cancel()
            if conns is not None:
                conns.gone(self)
            super().connection_lost(exc)

    return TimedH11


class TabletServer:
    """The HTTP bridge.

    Args:
        client: An open :class:`anyuser.service.client.Client`.
        host: Interface to bind.
        port: TCP port (0: a free one; see :attr:`port`).
        token: The session token API calls must carry; None: one is made when binding beyond
            loopback (:attr:`token`), none needed on loopback.
        allow_hosts: More host names the server answers to (its ``Host`` and ``Origin`` allow-list;
            loopback names, the bound address and, bound to all interfaces, this machine's
            names and addresses are always in it).
        operator_token: The operator's token (:attr:`operator_url`): cancel any job, read every
            job, resume after an e-stop. None: made beyond loopback; on loopback the tokenless
            page is the operator's.
        tls_cert: A PEM certificate (with ``tls_key``): serve HTTPS, cookies ``Secure``.
        tls_key: Its private key.
        study: A :class:`anyuser.service.tablet.study.StudyStore`: the page runs the user study
            (records a task only with the participant's consent) and stores here.
    """

    def __init__(
        self,
        client: Any,
        host: str = "127.0.0.1",
        port: int = 8080,
        *,
        token: str | None = None,
        allow_hosts: tuple[str, ...] = (),
        operator_token: str | None = None,
        tls_cert: str | None = None,
        tls_key: str | None = None,
        study: Any = None,
    ):
        from starlette.applications import Starlette

        self.client = client
        self.study = study
        self._defaults: dict[str, dict[str, Any]] = {}
        loopback = is_loopback(host)
        self.token = token if token or loopback else secrets.token_urlsafe(18)
        self.operator_token = operator_token if operator_token or loopback else secrets.token_urlsafe(18)
        if (tls_cert is None) != (tls_key is None):
            raise AnyuserError("give both a TLS certificate and its key, or neither", code="invalid_value",
                               field="tls_cert" if tls_cert is None else "tls_key")
        self.tls = (tls_cert, tls_key) if tls_cert and tls_key else None
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._sock = socket.socket(family, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((host, port))
        # listening from here on: a page opened as soon as the URL is out waits in the kernel's
        # queue for the server to start, instead of being refused (uvicorn's own backlog)
        self._sock.listen(BACKLOG)
        self.host, self.port = host, int(self._sock.getsockname()[1])
        allowed = {"localhost", "127.0.0.1", "::1", host, *allow_hosts}
        if host in ("0.0.0.0", "::"):
            allowed |= _this_machine()

        self.streams: Any = None  # the event streams' thread limiter (made in the server's loop)
        self.controls: Any = None  # control's own threads (made there too)
        self._conns = _Connections()

        @contextlib.asynccontextmanager
        async def lifespan(_: Any) -> Any:
            import anyio

            self._limit_threads()
            self.streams = anyio.CapacityLimiter(EVENT_STREAMS)
            self.controls = anyio.CapacityLimiter(CONTROL_THREADS)
            yield

        app = Starlette(routes=_routes(self), lifespan=lifespan)
        self.app = Guard(app, allowed, self.token, port=self.port, operator_token=self.operator_token,
                         secure=self.tls is not None)
        self._server: Any = None
        self._thread: threading.Thread | None = None

    @staticmethod
    def _limit_threads() -> None:
        import anyio.to_thread

        anyio.to_thread.current_default_thread_limiter().total_tokens = THREADS

    @property
    def url(self) -> str:
        """The page's URL, with the session token (the page moves it into a cookie and out of
        its address bar)."""
        return self._base() + (f"?token={self.token}" if self.token else "")

    @property
    def operator_url(self) -> str | None:
        """The operator's page URL (None: no operator token: the loopback page is theirs)."""
        if self.operator_token is None:
            return None
        q = ([f"token={self.token}"] if self.token else []) + [f"operator={self.operator_token}"]
        return self._base() + "?" + "&".join(q)

    def _base(self) -> str:
        shown = "127.0.0.1" if self.host in ("0.0.0.0", "::") else self.host
        return f"{'https' if self.tls else 'http'}://{shown}:{self.port}/"

    def _uvicorn(self) -> Any:
        import uvicorn

        config = uvicorn.Config(
            self.app,
            log_level="warning",
            http=_timed_h11(self._conns),
            ws="none",
            lifespan="on",
            timeout_keep_alive=5,
            timeout_graceful_shutdown=2,
            server_header=False,
            ssl_certfile=self.tls[0] if self.tls else None,
            ssl_keyfile=self.tls[1] if self.tls else None,
        )
        self._server = uvicorn.Server(config)
        return self._server

    def serve_forever(self) -> None:
        """Serve in this thread until stopped (Ctrl-C, SIGTERM)."""
        self._uvicorn().run(sockets=[self._sock])

    def start(self) -> None:
        """Serve on a background thread (tests, embedding); returns once it listens."""
        server = self._uvicorn()
        self._thread = threading.Thread(target=server.run, kwargs={"sockets": [self._sock]}, daemon=True)
        self._thread.start()
        for _ in range(200):
            if server.started:
                return
            threading.Event().wait(0.05)
        raise AnyuserError("the tablet server did not start", code="tablet_start_failed")

    def stop(self) -> None:
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(10)
        self._sock.close()

    def robot_defaults(self, robot_id: str) -> dict[str, Any]:
        if robot_id not in self._defaults:
            self._defaults[robot_id] = self.client.state(robot_id).get("default_params", {})
        return self._defaults[robot_id]


def _this_machine() -> set[str]:
    """This machine's names and addresses (what a tablet on the network puts in ``Host``)."""
    names = {socket.gethostname(), socket.getfqdn()}
    for name in list(names):
        try:
            names |= {str(ai[4][0]) for ai in socket.getaddrinfo(name, None)}
        except OSError:
            continue
    try:  # the address of the interface that routes outward (no packet is sent)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))
            names.add(s.getsockname()[0])
    except OSError:
        pass
    return {n.lower() for n in names if n}
