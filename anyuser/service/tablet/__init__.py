"""``anyuser tablet``: a touch-first web page for sketching jobs, bridged to Zenoh.

A small HTTP server (standard library, threads) serves the static page from
``anyuser/service/tablet/static`` (no build step) and a JSON API that forwards to the robots
through one :class:`anyuser.service.client.Client`:

* ``GET  /api/robots`` — live robots with their state
* ``GET  /api/robots/<id>/photo`` — a fresh ``anyuser.photo/1`` from the robot's camera
* ``POST /api/plan`` — ``{sketch, camera, robot}`` → the segments and the macro the policy picks
  for each (the plan overlay, computed here; nothing moves)
* ``POST /api/robots/<id>/register`` — ``{image, snapshot}`` → ``anyuser.registration/1``: the
  user's own photo registered to the robot's (or ``registration_failed`` with its figures)
* ``POST /api/robots/<id>/jobs`` — an ``anyuser.job/1`` → ack or error, as the robot answered
* ``GET  /api/robots/<id>/jobs/<job_id>/events`` — the job's events as Server-Sent Events
* ``GET  /api/robots/<id>/jobs/<job_id>`` — its journal record with the result
* ``POST /api/robots/<id>/control`` — ``{command, job_id?}`` (cancel, estop, resume)

It binds 127.0.0.1 unless told otherwise: to let a tablet on the network in, run it with
``--host 0.0.0.0`` behind your network's protection, and secure Zenoh (docs/protocol.md).
"""

from __future__ import annotations

import base64
import json
import logging
import re
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from anyuser.errors import AnyuserError

log = logging.getLogger(__name__)
STATIC = Path(__file__).resolve().parent / "static"
_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".css": "text/css; charset=utf-8", ".svg": "image/svg+xml"}
MAX_BODY = 12 * 1024 * 1024


def plan_payload(body: dict[str, Any], defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """The plan overlay for a sketch on a photo: segments (px polylines) and their macros, and
    the arrowheads that end paths (drawn as direction marks, not driven)."""
    from anyuser.homography import PlaneHomography
    from anyuser.params import ExecutionParams
    from anyuser.pipeline import plan
    from anyuser.viz import macro_color
    from anyuser.wire import parse_camera, parse_sketch

    sketch = parse_sketch(json.dumps(body["sketch"]))
    camera: Any = parse_camera(json.dumps({**body["camera"], "schema": "anyuser.camera/1"})) \
        if body.get("camera") else None
    if camera is None and body.get("registration"):  # the user's own photo, as registered
        reg = body["registration"]
        camera = PlaneHomography.from_matrix(sketch.width, sketch.height, reg["H_plane_user"],
                                             reg["robot_outline_px"], source="registration")
    p = plan(sketch, camera=camera, params=ExecutionParams().updated(**(defaults or {})),
             policy=str(body.get("policy") or "rules"), text=body.get("text"))
    return {"corners": p.segmentation.corners, "length_category": p.segmentation.length_category,
            "segments": [{"index": s.index, "points": [[round(float(u), 1), round(float(v), 1)]
                                                       for u, v in s.polyline],
                          "is_area": s.is_area, "macro": d.macro, "confidence": round(d.confidence, 3),
                          "color": "rgb({},{},{})".format(*macro_color(d.macro))}
                         for s, d in zip(p.segmentation.segments, p.decisions, strict=True)],
            "arrowheads": [h.to_dict() for h in p.segmentation.arrowheads],
            "keepouts": [[[round(float(u), 1), round(float(v), 1)] for u, v in k.polygon]
                         for k in p.segmentation.keepouts]}


class TabletServer:
    """The HTTP bridge.

    Args:
        client: An open :class:`anyuser.service.client.Client`.
        host: Interface to bind.
        port: TCP port (0: a free one; see :attr:`port`).
    """

    def __init__(self, client: Any, host: str = "127.0.0.1", port: int = 8080):
        self.client = client
        self._defaults: dict[str, dict[str, Any]] = {}
        server = self

        class Handler(_Handler):
            bridge = server

        self.httpd = ThreadingHTTPServer((host, port), Handler)
        self.httpd.daemon_threads = True
        self.host, self.port = self.httpd.server_address[:2]
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = self.host.decode() if isinstance(self.host, bytes) else self.host
        return f"http://{host}:{self.port}/"

    def serve_forever(self) -> None:
        self.httpd.serve_forever(poll_interval=0.2)

    def start(self) -> None:
        self._thread = threading.Thread(target=self.serve_forever, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()

    def robot_defaults(self, robot_id: str) -> dict[str, Any]:
        if robot_id not in self._defaults:
            self._defaults[robot_id] = self.client.state(robot_id).get("default_params", {})
        return self._defaults[robot_id]


_ROUTES = [
    ("GET", re.compile(r"^/api/robots$"), "robots"),
    ("GET", re.compile(r"^/api/robots/([^/]+)/photo$"), "photo"),
    ("POST", re.compile(r"^/api/plan$"), "plan"),
    ("POST", re.compile(r"^/api/robots/([^/]+)/jobs$"), "submit"),
    ("POST", re.compile(r"^/api/robots/([^/]+)/register$"), "register"),
    ("GET", re.compile(r"^/api/robots/([^/]+)/jobs/([^/]+)/events$"), "events"),
    ("GET", re.compile(r"^/api/robots/([^/]+)/jobs/([^/]+)$"), "job"),
    ("POST", re.compile(r"^/api/robots/([^/]+)/control$"), "control"),
]


class _Handler(BaseHTTPRequestHandler):
    bridge: TabletServer
    server_version = "anyuser-tablet"

    def log_message(self, fmt: str, *args: Any) -> None:  # route to logging, not stderr
        log.debug("%s " + fmt, self.address_string(), *args)

    # -- plumbing ----------------------------------------------------------------------
    def _send(self, status: int, body: bytes, ctype: str = "application/json") -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, obj: Any, status: int = 200) -> None:
        self._send(status, json.dumps(obj).encode())

    def _error(self, status: int, code: str, message: str, field: str | None = None) -> None:
        self._json({"schema": "anyuser.error/1", "code": code, "message": message, "field": field}, status)

    def _body(self) -> Any:
        n = int(self.headers.get("Content-Length") or 0)
        if n < 0 or n > MAX_BODY:
            raise AnyuserError(f"request body over {MAX_BODY} bytes", code="too_large", field="body")
        try:
            return json.loads(self.rfile.read(n) or b"{}")
        except json.JSONDecodeError as exc:
            raise AnyuserError(f"request body is not JSON: {exc}", code="invalid_json", field="body") from exc

    def _dispatch(self, method: str) -> None:
        path = urlparse(self.path).path
        for m, rx, name in _ROUTES:
            if m == method and (hit := rx.match(path)):
                try:
                    getattr(self, f"_api_{name}")(*hit.groups())
                except AnyuserError as exc:
                    status = HTTPStatus.BAD_GATEWAY if exc.code in ("no_reply", "transport_error") \
                        else HTTPStatus.BAD_REQUEST
                    self._error(status, exc.code, exc.message, exc.field)
                except (KeyError, TypeError, ValueError) as exc:
                    self._error(HTTPStatus.BAD_REQUEST, "bad_request", str(exc))
                return
        if method == "GET":
            self._static(path)
        else:
            self._error(HTTPStatus.NOT_FOUND, "not_found", f"no {method} {path}")

    def do_GET(self) -> None:
        self._dispatch("GET")

    def do_POST(self) -> None:
        self._dispatch("POST")

    def _static(self, path: str) -> None:
        name = "index.html" if path in ("", "/") else path.lstrip("/")
        f = (STATIC / name).resolve()
        if STATIC not in f.parents or not f.is_file():
            self._error(HTTPStatus.NOT_FOUND, "not_found", f"no page {path}")
            return
        self._send(200, f.read_bytes(), _TYPES.get(f.suffix, "application/octet-stream"))

    # -- API -----------------------------------------------------------------------------
    def _api_robots(self) -> None:
        c = self.bridge.client
        out = []
        for rid in c.robots():
            try:
                out.append(c.state(rid))
            except AnyuserError as exc:
                out.append({"robot_id": rid, "error": exc.message})
        self._json(out)

    def _api_photo(self, rid: str) -> None:
        c = self.bridge.client
        name = c.state(rid)["cameras"][0] if c.state(rid)["cameras"] else None
        if name is None:
            self._error(HTTPStatus.NOT_FOUND, "no_camera", f"robot {rid} serves no camera", "camera")
            return
        from anyuser.service import transport as tp

        self._json(c._get(tp.camera_key(rid, name), what="photo") | {"camera_name": name})

    def _api_plan(self) -> None:
        body = self._body()
        defaults = self.bridge.robot_defaults(body["robot"]) if body.get("robot") else {}
        self._json(plan_payload(body, defaults))

    def _api_submit(self, rid: str) -> None:
        from anyuser.service.client import RemoteError

        try:
            self._json(self.bridge.client.submit(rid, self._body()))
        except RemoteError as exc:
            self._error(HTTPStatus.UNPROCESSABLE_ENTITY, exc.code, exc.message, exc.field)

    def _api_register(self, rid: str) -> None:
        from anyuser.service.client import RemoteError

        body = self._body()
        try:
            image = base64.b64decode(body["image"]["data_b64"], validate=True)
            photo = (str(body["snapshot"]["camera"]), str(body["snapshot"]["id"]))
        except (KeyError, TypeError, ValueError):
            self._error(HTTPStatus.BAD_REQUEST, "invalid_value", "expected {image: {data_b64}, snapshot: "
                        "{camera, id}}", "image")
            return
        try:
            self._json(self.bridge.client.register(rid, image, photo))
        except RemoteError as exc:
            self._json({"schema": "anyuser.error/1", **exc.to_dict()}, HTTPStatus.UNPROCESSABLE_ENTITY)

    def _api_job(self, rid: str, job_id: str) -> None:
        jobs = self.bridge.client.jobs(rid, job_id)
        if not jobs:
            self._error(HTTPStatus.NOT_FOUND, "unknown_job", f"robot {rid} has no job {job_id}", "job_id")
            return
        self._json(jobs[0])

    def _api_control(self, rid: str) -> None:
        body = self._body()
        self._json(self.bridge.client.control(rid, body.get("command", ""), body.get("job_id")))

    def _api_events(self, rid: str, job_id: str) -> None:
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        try:
            for ev in self.bridge.client.events(rid, job_id, timeout_s=3600, idle_s=10):
                # a comment line every 10 s without events: a closed page shows up as a broken pipe
                self.wfile.write(b": ping\n\n" if ev is None else f"data: {json.dumps(ev)}\n\n".encode())
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            pass  # the page went away
        except AnyuserError as exc:
            self.wfile.write(f"event: error\ndata: {json.dumps(exc.to_dict())}\n\n".encode())
