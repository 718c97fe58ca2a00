"""The tablet's HTTP server: a Starlette app on uvicorn, guarded and bounded."""

from __future__ import annotations

import contextlib
import logging
import secrets
import socket
import threading
from typing import Any

import anyuser.service.tablet.api as api
from anyuser.errors import AnyuserError
from anyuser.service.tablet.api import Endpoints, endpoint, not_found, static
from anyuser.service.tablet.guard import Guard, is_loopback

log = logging.getLogger(__name__)
MAX_CONNECTIONS = 256  # open at once (each a few kB); past it, or past a client's share, the
PER_CLIENT = 32  # oldest connection not in a request is closed to make room: STOP always gets in
IDLE_GRACE_S = 0.2  # a connection this new (its head on the way) is not taken for an idle one
CONTROL_THREADS = 4  # control (cancel, e-stop, resume) on threads of its own, never behind photos
THREADS = 32  # blocking Zenoh calls in flight at once
EVENT_STREAMS = 32  # open event streams (pages watching a job), on threads of their own
BACKLOG = 2048  # connections the kernel queues before the server accepts them (as uvicorn)


def _routes(server: TabletServer) -> list[Any]:
    from starlette.routing import Route

    from anyuser.service.tablet.study import study_routes

    e = Endpoints(server)

    def route(fn: Any, *, own: str | None = None) -> Any:
        return endpoint(fn, server, own=own)

    return [
        Route("/api/robots", route(e.robots), methods=["GET"]),
        Route("/api/robots/{rid}/photo", route(e.photo), methods=["GET"]),
        Route("/api/robots/{rid}/photo/{camera}", route(e.photo), methods=["GET"]),
        Route("/api/plan", route(e.plan), methods=["POST"]),
        Route("/api/robots/{rid}/jobs", route(e.submit), methods=["POST"]),
        Route("/api/robots/{rid}/register", route(e.register), methods=["POST"]),
        Route("/api/robots/{rid}/jobs/{job_id}/events", route(e.events), methods=["GET"]),
        Route("/api/robots/{rid}/jobs/{job_id}", route(e.job), methods=["GET"]),
        # STOP must always get through: photos (10 s), plans and registrations never hold its threads
        Route("/api/robots/{rid}/control", route(e.control, own="controls"), methods=["POST"]),
        *study_routes(server.study, route),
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

    deadline_s = api.REQUEST_TIMEOUT_S  # (read as the server starts: one setting for head and body)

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
