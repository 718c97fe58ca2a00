"""The tablet's HTTP API: what each route does (:class:`Endpoints`, on the thread pool: every
one makes blocking Zenoh calls), request bodies bounded and parsed off the event loop, and every
failure a JSON error (``anyuser.error/1``)."""

from __future__ import annotations

import asyncio
import base64
import json
import re
from pathlib import Path
from typing import Any

from anyuser.errors import AnyuserError
from anyuser.service.journal import FINAL
from anyuser.service.tablet.plan import plan_payload
from anyuser.wire.messages import MAX_JOB_BYTES

STATIC = Path(__file__).resolve().parent / "static"
MAX_BODY = MAX_JOB_BYTES + 64 * 1024  # a whole job (its 10 MiB image in base64) and a little more
REQUEST_TIMEOUT_S = 30.0  # a whole request (head and body) must arrive within this
ENDED_REPLAY_S = 5.0  # a stream resumed on an ended job: how long its replay may take


def error(status: int, code: str, message: str, field: str | None = None) -> Any:
    """An ``anyuser.error/1`` response."""
    from starlette.responses import JSONResponse

    return JSONResponse(
        {"schema": "anyuser.error/1", "code": code, "message": message, "field": field},
        status_code=status,
        headers={"Cache-Control": "no-store"},
    )


class Refused(Exception):
    """A request refused before its endpoint ran (its body too large, late, not JSON)."""

    def __init__(self, status: int, code: str, message: str, field: str | None):
        super().__init__(message)
        self.status, self.code, self.message, self.field = status, code, message, field


async def read_body(request: Any) -> bytes:
    """The request's body: its size bounded before it is read, its arrival within the timeout
    (parsed by :func:`parse_body` on the thread pool, never on the event loop: 16 MiB of JSON
    would hold every other request, STOP among them, while it parses)."""
    n = request.headers.get("content-length")
    if n is not None and (not n.isdigit() or int(n) > MAX_BODY):
        raise Refused(413, "too_large", f"request body over {MAX_BODY} bytes", "body")
    chunks, size = [], 0

    async def read() -> None:
        nonlocal size
        async for chunk in request.stream():
            size += len(chunk)
            if size > MAX_BODY:
                raise Refused(413, "too_large", f"request body over {MAX_BODY} bytes", "body")
            chunks.append(chunk)

    try:
        await asyncio.wait_for(read(), REQUEST_TIMEOUT_S)
    except TimeoutError:
        raise Refused(
            408, "timeout", f"the request body did not arrive within {REQUEST_TIMEOUT_S:g} s", "body"
        ) from None
    return b"".join(chunks)


def parse_body(raw: bytes) -> Any:
    """A request body as JSON (on the thread pool), or a 400 refusal."""
    try:
        return json.loads(raw or b"{}")
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise Refused(400, "invalid_json", f"request body is not JSON: {exc}", "body") from None
    except RecursionError:
        raise Refused(400, "invalid_json", "request body is nested too deeply", "body") from None


def _call(fn: Any, params: dict, raw: bytes | None, who: dict[str, Any]) -> Any:
    return fn(params, None if raw is None else parse_body(raw), who)


def endpoint(fn: Any, server: Any, *, own: str | None = None) -> Any:
    """A route's endpoint: ``fn(path_params, body, who)`` run on the thread pool (``own``: on
    the threads of that limiter of the server), every failure a JSON error."""
    from starlette.concurrency import run_in_threadpool
    from starlette.responses import JSONResponse

    from anyuser.service.client import RemoteError

    async def handle(request: Any) -> Any:
        try:
            raw = await read_body(request) if request.method == "POST" else None
            who = request.scope.get("anyuser") or {"owner": None, "operator": False}
            params = dict(request.path_params)
            if (last := request.headers.get("last-event-id")) is not None:
                params["last_event_id"] = last  # an event stream resumed (EventSource sends it)
            if own is not None:
                import anyio.to_thread

                return await anyio.to_thread.run_sync(_call, fn, params, raw, who,
                                                      limiter=getattr(server, own))
            return await run_in_threadpool(_call, fn, params, raw, who)
        except Refused as r:
            return error(r.status, r.code, r.message, r.field)
        except RemoteError as exc:
            return JSONResponse({"schema": "anyuser.error/1", **exc.to_dict()}, status_code=422)
        except AnyuserError as exc:
            status = 502 if exc.code in ("no_reply", "transport_error") else 400
            return error(status, exc.code, exc.message, exc.field)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            return error(400, "bad_request", f"{type(exc).__name__}: {exc}")

    return handle


class Endpoints:
    """What each API route does for one tablet server (``fn(path_params, body, who)``: ``who``
    is the page's owner id and whether it is the operator's)."""

    def __init__(self, server: Any):
        self.server = server
        self.c = server.client

    def robots(self, p: dict, _: Any, who: dict) -> Any:
        from starlette.responses import JSONResponse

        out = []
        for rid in self.c.robots():
            try:
                out.append(self.c.state(rid))
            except AnyuserError as exc:
                out.append({"robot_id": rid, "error": exc.message})
        return JSONResponse(out)

    def photo(self, p: dict, _: Any, who: dict) -> Any:
        """A fresh photo from the camera named in the path (default: the robot's first): one the
        robot serves now (its state's ``cameras``: a head camera looking at a table, say)."""
        from starlette.responses import JSONResponse

        from anyuser.service import transport as tp

        cams = self.c.state(p["rid"])["cameras"]
        if not cams:
            return error(404, "no_camera", f"robot {p['rid']} serves no camera", "camera")
        cam = p.get("camera") or cams[0]
        if cam not in cams:
            return error(404, "unknown_camera", f"robot {p['rid']} serves cameras {', '.join(cams)} now, "
                         f"not {cam!r}", "camera")
        return JSONResponse(self.c._get(tp.camera_key(p["rid"], cam), what="photo", robot_id=p["rid"])
                            | {"camera_name": cam})

    def plan(self, p: dict, body: Any, who: dict) -> Any:
        from starlette.responses import JSONResponse

        defaults = self.server.robot_defaults(body["robot"]) if body.get("robot") else {}
        return JSONResponse(plan_payload(body, defaults))

    def submit(self, p: dict, body: Any, who: dict) -> Any:
        from starlette.responses import JSONResponse

        if not isinstance(body, dict):
            return error(400, "invalid_value", "a job is a JSON object", "body")
        # the job is the page's (its id, from its cookie), whatever the page says
        return JSONResponse(self.c.submit(p["rid"], {**body, "owner": who["owner"]} if who["owner"]
                                          else {k: v for k, v in body.items() if k != "owner"}))

    def _mine(self, rid: str, job_id: str, who: dict) -> dict[str, Any] | None:
        """The job's record, if this page may see it: its owner's, or an operator's."""
        jobs = self.c.jobs(rid, job_id)
        if not jobs:
            return None
        rec = jobs[0]
        return rec if who["operator"] or (who["owner"] and rec.get("owner") == who["owner"]) else None

    def register(self, p: dict, body: Any, who: dict) -> Any:
        from starlette.responses import JSONResponse

        try:
            image = base64.b64decode(body["image"]["data_b64"], validate=True)
            snap = (str(body["snapshot"]["camera"]), str(body["snapshot"]["id"]))
        except (KeyError, TypeError, ValueError):
            return error(
                400, "invalid_value", "expected {image: {data_b64}, snapshot: {camera, id}}", "image"
            )
        return JSONResponse(self.c.register(p["rid"], image, snap))

    def job(self, p: dict, _: Any, who: dict) -> Any:
        from starlette.responses import JSONResponse

        rec = self._mine(p["rid"], p["job_id"], who)
        if rec is None:  # (another page's job is as unknown here as one that is not)
            return error(404, "unknown_job", f"robot {p['rid']} has no job {p['job_id']} of yours", "job_id")
        return JSONResponse(rec)

    def control(self, p: dict, body: Any, who: dict) -> Any:
        from starlette.responses import JSONResponse

        command, job_id = str(body.get("command", "")), body.get("job_id")
        if command == "resume" and not who["operator"]:
            return error(403, "operator_only", "only an operator may resume a robot after an e-stop "
                         "(open the page with the operator's URL)", "command")
        if command == "cancel" and not who["operator"]:
            # a page cancels its own jobs: without an id, the one running, if it is this page's
            job_id = job_id or self.c.state(p["rid"]).get("current_job")
            if job_id is None:
                return error(409, "nothing_to_cancel", f"robot {p['rid']} runs no job", "job_id")
            if self._mine(p["rid"], str(job_id), who) is None:
                return error(403, "not_owner", f"job {job_id} is not this page's: only the page that "
                             "submitted it, or an operator, may cancel it", "job_id")
        return JSONResponse(self.c.control(p["rid"], command, job_id))

    def events(self, p: dict, _: Any, who: dict) -> Any:
        from starlette.responses import StreamingResponse

        # a page's first look at a job gets its whole story (it may have started before the page
        # asked); a stream the browser resumes gets what came after the last event it had
        last = p.get("last_event_id", "-1")
        if not re.fullmatch(r"-1|[0-9]{1,18}", last):
            return error(400, "bad_last_event_id",
                         f"Last-Event-ID must be an event's number, not {last[:40]!r}", "Last-Event-ID")
        after = int(last)
        rec = self._mine(p["rid"], p["job_id"], who)
        if rec is None:
            return error(404, "unknown_job", f"robot {p['rid']} has no job {p['job_id']} of yours", "job_id")
        c, streams = self.c, self.server.streams
        ended: list[dict[str, Any]] | None = None
        if after >= 0 and rec.get("state") in FINAL:
            # a stream resumed on a job that has ended: what is left of it, or, past its end,
            # nothing more will come (204: the browser stops reconnecting; a stream would wait
            # out the job's hour for a live event)
            try:
                ended = list(c.events(p["rid"], p["job_id"], timeout_s=ENDED_REPLAY_S, after_seq=after))
            except AnyuserError:
                ended = []
            if not ended:
                from starlette.responses import Response

                return Response(status_code=204)

        def stream() -> Any:
            try:
                events: Any = ended if ended is not None else c.events(
                    p["rid"], p["job_id"], timeout_s=3600, idle_s=10, after_seq=after)
                for ev in events:
                    # a comment every 10 s without events: a closed page is noticed, its thread freed;
                    # each event's number as its SSE id, which the browser sends back on a reconnect
                    yield ": ping\n\n" if ev is None else f"id: {ev['seq']}\ndata: {json.dumps(ev)}\n\n"
            except AnyuserError as exc:
                yield f"event: error\ndata: {json.dumps(exc.to_dict())}\n\n"

        async def on_own_threads() -> Any:
            # streams wait on threads of their own: open pages never starve control and e-stop
            import anyio.to_thread

            it = stream()
            done = object()
            while (chunk := await anyio.to_thread.run_sync(next, it, done, limiter=streams)) is not done:
                yield chunk

        return StreamingResponse(
            on_own_threads(), media_type="text/event-stream", headers={"Cache-Control": "no-store"}
        )


async def static(request: Any) -> Any:
    """The page and its files (``static/``), nothing outside it."""
    from starlette.responses import FileResponse

    name = request.path_params.get("name") or "index.html"
    f = (STATIC / name).resolve()
    if STATIC not in f.parents or not f.is_file():
        return error(404, "not_found", f"no page /{name}")
    return FileResponse(f, headers={"Cache-Control": "no-store"})


async def not_found(request: Any) -> Any:
    return error(404, "not_found", f"no {request.method} {request.url.path}")
