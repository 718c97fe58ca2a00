"""TLS + user/password + access control (examples/zenoh): only authenticated tablets submit."""

from __future__ import annotations

import contextlib
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from anyuser.service.client import Client, RemoteError
from anyuser.service.transport import TransportError
from anyuser.testing.workers import free_port, start_worker

pytestmark = pytest.mark.e2e
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@contextlib.contextmanager
def _router(config: str, log_path: Path):
    """``anyuser router --zenoh-config CONFIG`` (in the current directory), stopped after."""
    import signal
    import sys

    with log_path.open("wb") as log:
        router = subprocess.Popen([str(Path(sys.executable).with_name("anyuser")), "router", "--zenoh-config",
                                   config], stdout=log, stderr=subprocess.STDOUT)
        try:
            yield router
        finally:
            router.send_signal(signal.SIGTERM)
            router.wait(10)
DEMOS = Path(__file__).resolve().parents[2] / "anyuser" / "demos"


def _certs(d: Path) -> None:
    """A throwaway CA and a server certificate for localhost (openssl CLI)."""
    d.mkdir()

    def ssl(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True)

    ssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "2",
        "-subj", "/CN=anyuser-test-ca")
    ssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "server.key", "-out", "server.csr",
        "-subj", "/CN=localhost")
    (d / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    ssl("x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
        "-out", "server.pem", "-days", "2", "-extfile", "ext.cnf")


@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl is not installed")
def test_only_authenticated_tablets_can_submit(tmp_path, monkeypatch):
    _certs(tmp_path / "certs")
    for name in ("secure-worker.json5", "secure-client.json5"):
        shutil.copy(EXAMPLES / "zenoh" / name, tmp_path / name)
    (tmp_path / "users.txt").write_text("tablet:tablet-pw\nviewer:viewer-pw\noperator:operator-pw\n")
    client_conf = (tmp_path / "secure-client.json5").read_text()
    for user, pw in (("tablet", "tablet-pw"), ("viewer", "viewer-pw"), ("tablet", "wrong"),
                     ("operator", "operator-pw")):
        (tmp_path / f"{user}-{pw}.json5").write_text(
            client_conf.replace('user: "tablet"', f'user: "{user}"').replace("change-me-too", pw))
    monkeypatch.chdir(tmp_path)  # the example's paths are relative to the working directory
    endpoint = f"tls/localhost:{free_port()}"
    wp = start_worker("kinematic", "secure", tmp_path, endpoint=endpoint,
                      extra=["--zenoh-config", "secure-worker.json5"])
    job = {"schema": "anyuser.job/1", "job_id": "from-a-tablet",
           "sketch": json.loads((DEMOS / "living_room" / "sketch.json").read_text()),
           "camera": json.loads((DEMOS / "living_room" / "camera.json").read_text())}
    try:
        # no credentials, or a wrong password: the session is refused
        with pytest.raises(TransportError):
            Client(endpoint, zenoh_config=None)
        with pytest.raises(TransportError):
            Client(endpoint, zenoh_config="tablet-wrong.json5")
        # an authenticated viewer sees the robot but its submission gets no ack at all
        with Client(endpoint, zenoh_config="viewer-viewer-pw.json5", timeout_s=3) as viewer:
            assert viewer.state("secure")["robot"] == "kinematic"
            with pytest.raises(TransportError) as e:
                viewer.submit("secure", job)
            assert e.value.code == "no_reply"
        # the tablet user submits, and the job runs
        with Client(endpoint, zenoh_config="tablet-tablet-pw.json5") as tablet:
            ack = tablet.submit("secure", job)
            assert ack["job_id"] == "from-a-tablet"
            assert tablet.wait("secure", "from-a-tablet", timeout_s=120)["state"] == "completed"
            with pytest.raises(RemoteError):
                tablet.submit("secure", b"not json")
            assert [j["job_id"] for j in tablet.jobs("secure")] == ["from-a-tablet"]  # nothing else got in
            _viewers_cannot_forge(endpoint, tablet)
            # a tablet may stop the robot but not start it again: resume is the operator's
            assert tablet.estop("secure")["estopped"] is True
            with pytest.raises(TransportError):
                Client(endpoint, zenoh_config="tablet-tablet-pw.json5", timeout_s=2).resume("secure")
            with Client(endpoint, zenoh_config="operator-operator-pw.json5") as op:
                assert op.resume("secure")["estopped"] is False
            assert tablet.state("secure")["estopped"] is False
    finally:
        wp.stop()


def _viewers_cannot_forge(endpoint: str, tablet: Client) -> None:
    """A viewer's put of a "finished" event and its queryable answering for the robot's state
    never reach the tablet: only the robot speaks on its keys."""
    import queue

    got: queue.Queue = queue.Queue()
    sub = tablet.session.declare_subscriber("anyuser/@v1/robot/secure/job/forged/event",
                                            lambda s: got.put(bytes(s.payload.to_bytes())))
    with Client(endpoint, zenoh_config="viewer-viewer-pw.json5", timeout_s=3) as viewer:
        fake = viewer.session.declare_queryable(
            "anyuser/@v1/robot/secure/state",
            lambda q: q.reply("anyuser/@v1/robot/secure/state", json.dumps({"robot": "forged"})))
        forged = {"schema": "anyuser.event/1", "job_id": "forged", "seq": 1, "type": "finished",
                  "t_ms": 0, "data": {"state": "completed"}}
        import time

        time.sleep(0.5)  # let the declarations travel
        viewer.session.put("anyuser/@v1/robot/secure/job/forged/event", json.dumps(forged))
        replies = [json.loads(bytes(r.ok.payload.to_bytes())) for r in
                   tablet.session.get("anyuser/@v1/robot/secure/state", timeout=3) if r.ok is not None]
        assert [r.get("robot") for r in replies] == ["kinematic"], replies
        with pytest.raises(queue.Empty):
            got.get(timeout=1.5)
        fake.undeclare()
    sub.undeclare()


@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl is not installed")
def test_the_shipped_router_lets_only_workers_speak_for_robots(tmp_path, monkeypatch):
    # issue 23, finding 4: examples/zenoh/router.json5 listened on the LAN with no authentication
    # or access control; any session could declare a robot's queryables and presence
    import time

    _certs(tmp_path / "certs")
    for name in ("router.json5", "worker-via-router.json5", "router-client.json5"):
        shutil.copy(EXAMPLES / "zenoh" / name, tmp_path / name)
    port = free_port()
    for name in ("router.json5", "worker-via-router.json5", "router-client.json5"):
        p = tmp_path / name
        p.write_text(p.read_text().replace("0.0.0.0:7447", f"127.0.0.1:{port}")
                     .replace("localhost:7447", f"localhost:{port}"))
    (tmp_path / "users.txt").write_text("tablet:change-me-too\nworker:change-me-worker\n")
    monkeypatch.chdir(tmp_path)
    endpoint = f"tls/localhost:{port}"
    with _router("router.json5", tmp_path / "router.log") as router:
        deadline = time.monotonic() + 30
        while "running" not in (tmp_path / "router.log").read_text():
            assert router.poll() is None and time.monotonic() < deadline, \
                (tmp_path / "router.log").read_text()
            time.sleep(0.1)
        wp = start_worker("kinematic", "fleet1", tmp_path,
                          extra=["--zenoh-config", "worker-via-router.json5"])
        try:
            with pytest.raises(TransportError):  # no credentials: refused
                Client(endpoint)
            with Client(endpoint, zenoh_config="router-client.json5") as impostor, \
                    Client(endpoint, zenoh_config="router-client.json5") as tablet:
                s = impostor.session  # an authenticated tablet user answering in the robot's name
                fake = json.dumps({"schema": "anyuser.control_reply/1", "command": "estop", "ok": True,
                                   "estopped": True, "detail": "an impostor"})
                q = s.declare_queryable("anyuser/@v1/robot/fleet1/control",
                                        lambda q: q.reply("anyuser/@v1/robot/fleet1/control", fake),
                                        complete=True)
                tok = s.liveliness().declare_token("anyuser/@v1/presence/robot/fleet1/" + "0" * 32)
                time.sleep(0.5)
                assert tablet.robots() == ["fleet1"]  # its token never got past the router
                reply = tablet.estop("fleet1")
                assert reply["estopped"] is True and "impostor" not in reply.get("detail", "")
                assert tablet.state("fleet1")["estopped"] is True
                tok.undeclare()
                q.undeclare()
        finally:
            wp.stop()


@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl is not installed")
def test_the_tablet_serves_https_with_secure_cookies(tmp_path):
    # issue 23, finding 5: the tablet had no TLS; its token and every sketch went in clear text
    import http.client
    import ssl

    from anyuser.service.tablet import TabletServer

    _certs(tmp_path / "certs")
    wp = start_worker("kinematic", "tls", tmp_path)
    try:
        with Client(wp.endpoint) as c:
            server = TabletServer(c, "127.0.0.1", 0, tls_cert=str(tmp_path / "certs" / "server.pem"),
                                  tls_key=str(tmp_path / "certs" / "server.key"))
            server.start()
            try:
                assert server.url.startswith("https://")
                ctx = ssl.create_default_context(cafile=str(tmp_path / "certs" / "ca.pem"))
                conn = http.client.HTTPSConnection("localhost", server.port, context=ctx, timeout=10)
                conn.request("GET", "/", headers={"Host": f"localhost:{server.port}"})
                r = conn.getresponse()
                r.read()
                cookies = [v for k, v in r.getheaders() if k.lower() == "set-cookie"]
                assert r.status == 200 and cookies and all("Secure" in v for v in cookies)
                conn.request("GET", "/api/robots", headers={"Host": f"localhost:{server.port}"})
                r = conn.getresponse()
                assert r.status == 200 and json.loads(r.read())[0]["robot_id"] == "tls"
                conn.close()
                plain = http.client.HTTPConnection("127.0.0.1", server.port, timeout=5)
                with pytest.raises((http.client.HTTPException, OSError)):
                    plain.request("GET", "/")
                    plain.getresponse()
            finally:
                server.stop()
    finally:
        wp.stop()


def test_the_development_router_config_is_reachable_from_this_machine_only(tmp_path, monkeypatch):
    # finding 4: the development config (no authentication, no access control) must listen on
    # loopback only: a worker and a client here work through it, another host's address is refused
    import re
    import socket
    import time

    text = (EXAMPLES / "zenoh" / "router-loopback-dev.json5").read_text()
    assert "DEVELOPMENT ONLY" in text
    endpoints = re.findall(r'"(?:tcp|udp|tls|quic|ws)/([^"]+)"', text)
    assert endpoints and all(e.rsplit(":", 1)[0] in ("127.0.0.1", "[::1]", "localhost") for e in endpoints)
    port = free_port()
    (tmp_path / "dev.json5").write_text(text.replace("127.0.0.1:7447", f"127.0.0.1:{port}"))
    monkeypatch.chdir(tmp_path)
    with _router("dev.json5", tmp_path / "router.log") as router:
        deadline = time.monotonic() + 30
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                assert router.poll() is None and time.monotonic() < deadline
                time.sleep(0.1)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:  # this host's LAN address
            try:
                probe.connect(("10.255.255.255", 1))
                lan = probe.getsockname()[0]
            except OSError:
                lan = None
        if lan and not lan.startswith("127."):
            with pytest.raises(OSError):
                socket.create_connection((lan, port), timeout=1).close()
        wp = start_worker("kinematic", "dev1", tmp_path, connect=f"tcp/127.0.0.1:{port}")
        try:
            with Client(f"tcp/127.0.0.1:{port}") as c:
                assert c.state("dev1")["robot_id"] == "dev1"
        finally:
            wp.stop()
