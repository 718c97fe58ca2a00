"""The tablet server trusts no page it did not serve: Host and Origin allow-lists, JSON only,
the session token beyond loopback, bounded bodies, connections and time; every refusal a 4xx
JSON error (each probe from the review that found them)."""

from __future__ import annotations

import http.client
import json
import socket
import threading
import time
from pathlib import Path

import pytest

from anyuser.service.client import Client
from anyuser.service.tablet import MAX_BODY, TabletServer
from anyuser.testing.workers import start_worker

pytestmark = pytest.mark.e2e
ROBOT = "guarded"


@pytest.fixture(scope="module")
def worker(tmp_path_factory):
    wp = start_worker("kinematic", "guarded", tmp_path_factory.mktemp("guard"))
    yield wp
    wp.stop()


@pytest.fixture
def tablet(worker, monkeypatch):
    import anyuser.service.tablet.api as api

    monkeypatch.setattr(api, "REQUEST_TIMEOUT_S", 1.5)  # a slow client is dropped after 1.5 s here
    with Client(worker.endpoint) as c:
        server = TabletServer(c, "127.0.0.1", 0)
        server.start()
        yield server
        server.stop()


def request(server, method, path, body=b"", headers=None):
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    hdrs = {"Host": f"127.0.0.1:{server.port}", **(headers or {})}
    conn.request(method, path, body=body, headers=hdrs)
    r = conn.getresponse()
    data = r.read()
    conn.close()
    return r.status, r.getheader("Content-Type"), data


def error_of(data: bytes) -> str:
    msg = json.loads(data)
    assert msg["schema"] == "anyuser.error/1"
    return msg["code"]


def test_a_page_from_another_origin_cannot_estop_or_resume(tablet, worker):
    for command in ("estop", "resume"):
        status, ctype, data = request(tablet, "POST", "/api/robots/guarded/control",
                                      json.dumps({"command": command}).encode(),
                                      {"Origin": "http://evil.example", "Content-Type": "text/plain"})
        assert status == 403 and ctype == "application/json" and error_of(data) == "origin_not_allowed"
    with Client(worker.endpoint) as c:
        assert c.state("guarded")["estopped"] is False
    # the page's own origin goes through
    status, _, data = request(tablet, "GET", "/api/robots", headers={"Origin": f"http://127.0.0.1:{tablet.port}"})
    assert status == 200 and json.loads(data)[0]["robot_id"] == "guarded"


def test_another_host_name_is_refused_dns_rebinding(tablet):
    status, _, data = request(tablet, "GET", "/api/robots", headers={"Host": "evil.example:80"})
    assert status == 421 and error_of(data) == "host_not_allowed"
    status, _, _ = request(tablet, "GET", "/", headers={"Host": "evil.example"})
    assert status == 421


def test_api_posts_must_be_json_and_bad_bodies_get_json_errors(tablet):
    status, _, data = request(tablet, "POST", "/api/plan", b"{}", {"Content-Type": "text/plain"})
    assert status == 415 and error_of(data) == "json_required"
    deep = b'{"a": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    status, _, data = request(tablet, "POST", "/api/plan", deep, {"Content-Type": "application/json"})
    assert status == 400 and error_of(data) == "invalid_json"
    status, _, data = request(tablet, "POST", "/api/plan", b"{not json", {"Content-Type": "application/json"})
    assert status == 400 and error_of(data) == "invalid_json"
    status, _, data = request(tablet, "POST", "/api/plan", b"{}", {"Content-Type": "application/json"})
    assert status == 400 and error_of(data) == "bad_request"  # no sketch: said, not a traceback
    status, _, data = request(tablet, "GET", "/api/nothing-here")
    assert status == 404 and error_of(data) == "not_found"


def test_a_body_over_the_limit_is_refused_before_it_is_read(tablet):
    conn = http.client.HTTPConnection("127.0.0.1", tablet.port, timeout=10)
    conn.putrequest("POST", "/api/robots/guarded/jobs", skip_host=True)
    conn.putheader("Host", f"127.0.0.1:{tablet.port}")
    conn.putheader("Content-Type", "application/json")
    conn.putheader("Content-Length", str(MAX_BODY + 1))
    conn.endheaders()  # and no body at all: the length alone is refused
    r = conn.getresponse()
    assert r.status == 413 and error_of(r.read()) == "too_large"
    assert MAX_BODY > 4 * 10 * 2**20 // 3  # the protocol's own 10 MiB image in base64 fits


def test_a_nul_byte_in_the_path_is_answered_not_dropped(tablet):
    with socket.create_connection(("127.0.0.1", tablet.port), timeout=10) as s:
        s.sendall(b"GET /api/robots\x00 HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        head = s.recv(4096)
    assert head.startswith(b"HTTP/1.1 4"), head[:80]


def test_half_sent_requests_are_dropped_and_hold_no_threads(tablet, worker):
    from anyuser.service.tablet import PER_CLIENT

    before = threading.active_count()
    socks = []
    for _ in range(150):
        s = socket.create_connection(("127.0.0.1", tablet.port), timeout=10)
        s.sendall(b"POST /api/plan HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-")  # and never the rest
        socks.append(s)
    time.sleep(0.3)
    assert threading.active_count() - before < 10  # no thread per connection
    assert _estop_s(tablet) < 1.0  # STOP gets in: the oldest stalled ones of this client made room
    assert len(tablet._conns.all) <= PER_CLIENT + 1
    with Client(worker.endpoint) as c:
        c.resume(ROBOT)
    t0 = time.monotonic()
    for s in socks:  # past the 1.5 s deadline each is closed (the oldest at once, to make room)
        s.settimeout(5)
        try:
            while s.recv(1024):
                pass
        except ConnectionResetError:  # closed with our unread bytes in its buffer
            pass
        s.close()
    assert time.monotonic() - t0 < 6  # closed by the server, not by our timeouts
    status, _, _ = request(tablet, "GET", "/api/robots")  # and it still serves
    assert status == 200


def _estop_s(server) -> float:
    t0 = time.monotonic()
    status, _, data = request(server, "POST", f"/api/robots/{ROBOT}/control",
                              json.dumps({"command": "estop"}), {"Content-Type": "application/json"})
    took = time.monotonic() - t0
    assert status == 200 and json.loads(data)["estopped"] is True, data
    return took


def test_stop_gets_through_idle_connections_and_a_busy_thread_pool(tablet, worker, monkeypatch):
    # issue 23, finding 3: uvicorn answered 503 once 64 connections were open (idle ones too, no
    # token needed to hold one), and control waited for the pool that photos (10 s) share
    idle = [socket.create_connection(("127.0.0.1", tablet.port), timeout=10) for _ in range(300)]
    try:
        assert _estop_s(tablet) < 1.0
    finally:
        for s in idle:
            s.close()
    gate = threading.Event()
    slow_state = tablet.client.state

    def slow(rid):  # every pool thread held by a robot that answers late
        gate.wait(20)
        return slow_state(rid)

    monkeypatch.setattr(tablet.client, "state", slow)
    held = [threading.Thread(target=request, args=(tablet, "GET", "/api/robots")) for _ in range(40)]
    for t in held:
        t.start()
    try:
        time.sleep(0.5)
        assert _estop_s(tablet) < 1.0
    finally:
        gate.set()
        for t in held:
            t.join(30)
    with Client(worker.endpoint) as c:
        c.resume(ROBOT)


def test_beyond_loopback_every_api_call_needs_the_session_token(worker):
    with Client(worker.endpoint) as c:
        server = TabletServer(c, "0.0.0.0", 0)
        server.start()
        try:
            assert server.token and f"token={server.token}" in server.url
            status, _, data = request(server, "GET", "/api/robots")
            assert status == 401 and error_of(data) == "token_required"
            status, _, _ = request(server, "GET", "/api/robots", headers={"X-AnyUser-Token": "wrong"})
            assert status == 401
            status, _, _ = request(server, "GET", "/api/robots", headers={"X-AnyUser-Token": server.token})
            assert status == 200
            # never in an API URL (logs, histories, Referer): 401 even when it is right
            status, _, data = request(server, "GET", f"/api/robots?token={server.token}")
            assert status == 401 and error_of(data) == "token_in_url"
            status, ctype, _ = request(server, "GET", "/")  # the page itself needs none
            assert status == 200 and ctype.startswith("text/html")
            # the page loaded with it in its URL puts it into an HttpOnly, same-site cookie
            jar = _page_cookies(server, f"/?token={server.token}")
            assert jar["anyuser_token"] == server.token and "anyuser_client" in jar
            status, _, _ = request(server, "GET", "/api/robots", headers={"Cookie": _cookie(jar)})
            assert status == 200
            assert "anyuser_token" not in _page_cookies(server, "/?token=wrong")
        finally:
            server.stop()


def _page_cookies(server, path: str) -> dict[str, str]:
    """Load the page at ``path``; the cookies it set (each HttpOnly and SameSite=Strict)."""
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    conn.request("GET", path, headers={"Host": f"127.0.0.1:{server.port}"})
    r = conn.getresponse()
    r.read()
    conn.close()
    jar = {}
    for k, v in r.getheaders():
        if k.lower() == "set-cookie":
            assert "HttpOnly" in v and "SameSite=Strict" in v, v
            name, value = v.split(";", 1)[0].split("=", 1)
            jar[name] = value
    return jar


def _cookie(jar: dict[str, str]) -> str:
    return "; ".join(f"{k}={v}" for k, v in jar.items())


def test_a_page_may_cancel_and_read_only_its_own_jobs_and_only_the_operator_resumes(tmp_path):
    # issue 23, finding 5: one token for every user; any page could cancel another's job (cancel
    # with no id stopped whoever's job ran), read every job and its events, and resume
    from anyuser.testing.workers import start_worker

    wp = start_worker("kinematic", "shared", tmp_path, extra=["--option", "time_scale=0.1",
                                                             "--option", "start=[0, 0, 0]"])
    try:
        with Client(wp.endpoint) as c:
            server = TabletServer(c, "0.0.0.0", 0)
            server.start()
            try:
                alice = _page_cookies(server, f"/?token={server.token}")
                bob = _page_cookies(server, f"/?token={server.token}")
                op = _page_cookies(server, server.operator_url.split(str(server.port), 1)[1])
                assert alice["anyuser_client"] != bob["anyuser_client"] and "anyuser_operator" in op

                def call(jar, method, path, body=None):
                    h = {"Cookie": _cookie(jar), "Content-Type": "application/json"}
                    raw = json.dumps(body).encode() if body else b""
                    status, _, data = request(server, method, path, raw, h)
                    return status, json.loads(data)

                job = {"schema": "anyuser.job/1", "job_id": "alices", "owner": "bob-pretends",
                       "sketch": {"schema": "anyuser.sketch/1", "width": 640, "height": 480,
                                  "strokes": [[[100, 400], [300, 400], [500, 400]]]},
                       "camera": json.loads((Path(__file__).resolve().parents[2] / "anyuser" / "demos" /
                                             "living_room" / "camera.json").read_text())}
                status, ack = call(alice, "POST", "/api/robots/shared/jobs", job)
                assert status == 200 and ack["job_id"] == "alices", ack
                status, rec = call(alice, "GET", "/api/robots/shared/jobs/alices")
                assert status == 200 and rec["owner"].startswith("tablet-")  # the page's, not the body's
                assert call(bob, "GET", "/api/robots/shared/jobs/alices")[0] == 404
                assert call(bob, "GET", "/api/robots/shared/jobs/alices/events")[0] == 404
                deadline = time.monotonic() + 30
                while c.state("shared").get("current_job") != "alices":
                    assert time.monotonic() < deadline
                    time.sleep(0.05)
                for body in ({"command": "cancel", "job_id": "alices"}, {"command": "cancel"}):
                    status, err = call(bob, "POST", "/api/robots/shared/control", body)
                    assert (status, err["code"]) == (403, "not_owner"), err
                assert c.state("shared")["current_job"] == "alices"
                status, reply = call(alice, "POST", "/api/robots/shared/control", {"command": "cancel"})
                assert status == 200 and reply["ok"], reply  # her own, running: no id needed
                assert c.wait("shared", "alices", timeout_s=30)["state"] == "cancelled"
                # anyone may stop the robot; only the operator starts it again
                assert call(bob, "POST", "/api/robots/shared/control", {"command": "estop"})[1]["estopped"]
                status, err = call(alice, "POST", "/api/robots/shared/control", {"command": "resume"})
                assert (status, err["code"]) == (403, "operator_only")
                assert call(op, "POST", "/api/robots/shared/control", {"command": "resume"})[0] == 200
                assert call(op, "GET", "/api/robots/shared/jobs/alices")[0] == 200
            finally:
                server.stop()
    finally:
        wp.stop()


def _trickle_until_closed(port: int, head: bytes, limit_s: float) -> tuple[bytes, float]:
    """Send a request head, then its body one byte every 0.3 s; (what came back, when it closed)."""
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", port), timeout=limit_s) as s:
        s.sendall(head)
        s.settimeout(0.3)
        got = b""
        while time.monotonic() - t0 < limit_s:
            try:
                s.sendall(b"x")
            except OSError:
                break
            try:
                data = s.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                break
            if not data:
                break
            got += data
        return got, time.monotonic() - t0


def test_a_body_trickled_in_is_cut_off_and_a_refusal_does_not_wait_for_its_body(tablet):
    # a refused request (another host name) with a long body to come: answered and closed at once
    got, t = _trickle_until_closed(
        tablet.port, b"POST /api/plan HTTP/1.1\r\nHost: evil.example\r\nContent-Type: application/json\r\n"
        b"Content-Length: 100000\r\n\r\n", limit_s=8)
    assert got.startswith(b"HTTP/1.1 421") and t < 2.0
    # an allowed one whose body never finishes: 408 within the (here 1.5 s) deadline, then closed
    got, t = _trickle_until_closed(
        tablet.port, f"POST /api/plan HTTP/1.1\r\nHost: 127.0.0.1:{tablet.port}\r\n"
        "Content-Type: application/json\r\nContent-Length: 100000\r\n\r\n".encode(), limit_s=8)
    assert got.startswith(b"HTTP/1.1 408") and t < 4.0


def test_a_page_on_another_port_of_this_machine_is_another_origin(tablet):
    status, _, data = request(tablet, "GET", "/api/robots", headers={"Origin": "http://127.0.0.1:1"})
    assert status == 403 and error_of(data) == "origin_not_allowed"


def test_every_response_forbids_framing_sniffing_and_foreign_content(tablet):
    # issue 23, finding 10: the tokenless loopback page could be framed by any site (clickjacking
    # its STOP and resume); the page, the API and a refusal all carry the headers
    for method, path, headers in (("GET", "/", {}), ("GET", "/api/robots", {}),
                                  ("GET", "/api/robots", {"Host": "evil.example"})):
        conn = http.client.HTTPConnection("127.0.0.1", tablet.port, timeout=10)
        conn.request(method, path, headers={"Host": f"127.0.0.1:{tablet.port}", **headers})
        r = conn.getresponse()
        r.read()
        conn.close()
        assert r.getheader("X-Frame-Options") == "DENY", (path, headers)
        assert r.getheader("X-Content-Type-Options") == "nosniff"
        csp = r.getheader("Content-Security-Policy") or ""
        assert "frame-ancestors 'none'" in csp and "script-src 'self'" in csp


@pytest.mark.parametrize("site", ["cross-site", "same-site"])
def test_a_cross_site_image_or_link_cannot_reach_the_api(tablet, site):
    # an <img src=…/photo/head> on another site sends no Origin but its browser says Sec-Fetch-Site
    # (a photo GET moves an idle AIDAL's head): refused before anything is asked of the robot
    status, _, data = request(tablet, "GET", "/api/robots", headers={"Sec-Fetch-Site": site})
    assert status == 403 and error_of(data) == "cross_site"
    status, _, _ = request(tablet, "GET", "/api/robots", headers={"Sec-Fetch-Site": "same-origin"})
    assert status == 200


def test_request_bodies_are_parsed_off_the_event_loop(tablet, monkeypatch):
    # issue 23, finding 10: a 16 MiB JSON body parsed on the event loop holds every other request
    # (STOP among them) while it parses; it is parsed on the thread pool
    import asyncio

    import anyuser.service.tablet.api as srv

    on_loop: list[bool] = []
    real = srv.json.loads

    def spy(raw, *a, **k):
        try:
            asyncio.get_running_loop()
            on_loop.append(True)
        except RuntimeError:
            on_loop.append(False)
        return real(raw, *a, **k)

    monkeypatch.setattr(srv.json, "loads", spy)
    status, _, _ = request(tablet, "POST", "/api/plan", b'{"sketch": {}}',
                           {"Content-Type": "application/json"})
    assert status == 400 and on_loop == [False]


def test_a_page_opened_as_soon_as_the_url_is_out_is_answered_not_refused(worker):
    # the URL is printed when the server is made, before uvicorn starts: the socket was bound
    # but not listening, so a page (or STOP) in that window was refused outright
    with Client(worker.endpoint) as c:
        server = TabletServer(c, "127.0.0.1", 0)
        try:
            early = socket.create_connection(("127.0.0.1", server.port), timeout=2)
            early.sendall(f"GET /api/robots HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n"
                          "Connection: close\r\n\r\n".encode())
            server.start()
            early.settimeout(10)
            assert early.recv(64).startswith(b"HTTP/1.1 200")
            early.close()
        finally:
            server.stop()


def _sse(data: bytes) -> list[tuple[int, dict]]:
    """An event stream's events: (its id, its message)."""
    out = []
    for block in data.decode().split("\n\n"):
        fields = dict(line.split(": ", 1) for line in block.splitlines() if line and not line.startswith(":"))
        if "data" in fields:
            out.append((int(fields["id"]), json.loads(fields["data"])))
    return out


def test_a_pages_event_stream_tells_the_whole_story_and_resumes_after_the_last_event_it_had(tablet, worker):
    job = {"schema": "anyuser.job/1", "job_id": "story",
           "sketch": {"schema": "anyuser.sketch/1", "width": 640, "height": 480,
                      "strokes": [[[100, 400], [300, 400], [500, 400]]]},
           "camera": json.loads((Path(__file__).resolve().parents[2] / "anyuser" / "demos" / "living_room" /
                                 "camera.json").read_text())}
    h = {"Content-Type": "application/json"}
    status, _, data = request(tablet, "POST", f"/api/robots/{ROBOT}/jobs", json.dumps(job).encode(), h)
    assert status == 200, data
    with Client(worker.endpoint) as c:
        assert c.wait(ROBOT, "story", timeout_s=60)["state"] in ("completed", "partial")
    # a page that opens the stream after the job began (here: after it ended) still gets it all,
    # each event numbered as its SSE id
    status, ctype, data = request(tablet, "GET", f"/api/robots/{ROBOT}/jobs/story/events")
    assert status == 200 and ctype.startswith("text/event-stream")
    story = _sse(data)
    kinds = [ev["type"] for _, ev in story]
    assert kinds[0] == "accepted" and "started" in kinds and kinds[-1] == "finished", kinds
    assert all(i == ev["seq"] for i, ev in story)
    # the browser reconnecting sends the last id it had: the rest, none twice
    _, _, data = request(tablet, "GET", f"/api/robots/{ROBOT}/jobs/story/events",
                         headers={"Last-Event-ID": str(story[2][0])})
    assert [ev["seq"] for _, ev in _sse(data)] == [ev["seq"] for _, ev in story[3:]]
    # past the end of an ended job nothing more comes: 204 (the browser stops reconnecting), not
    # a stream waiting out the job's hour
    t0 = time.monotonic()
    status, _, data = request(tablet, "GET", f"/api/robots/{ROBOT}/jobs/story/events",
                              headers={"Last-Event-ID": str(story[-1][0])})
    assert status == 204 and data == b"" and time.monotonic() - t0 < 30  # (not the hour)
    for bad in ("soon", "+5", "7.0", "1" * 19, "-2"):
        status, _, data = request(tablet, "GET", f"/api/robots/{ROBOT}/jobs/story/events",
                                  headers={"Last-Event-ID": bad})
        assert status == 400 and error_of(data) == "bad_last_event_id", bad
