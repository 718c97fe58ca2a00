"""Start ``anyuser serve`` workers as subprocesses on free loopback ports (tests, benchmarks)."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)


def _stop(proc: subprocess.Popen, wait_s: float) -> None:
    """SIGTERM, then SIGKILL if it has not ended within ``wait_s``."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(wait_s)
        except subprocess.TimeoutExpired:
            _kill(proc)


@dataclass
class WorkerProcess:
    """A running ``anyuser serve`` subprocess."""

    robot_id: str
    endpoint: str
    journal: Path
    args: list[str]
    proc: subprocess.Popen = field(repr=False)
    log_path: Path = field(repr=False)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def kill(self) -> None:
        """SIGKILL: no clean-up runs (what a crash or power loss does)."""
        _kill(self.proc)

    def stop(self) -> None:
        _stop(self.proc, 20.0)


def start_worker(robot: str, robot_id: str, workdir: Path, *, endpoint: str | None = None,
                 connect: str | None = None, extra: list[str] | None = None, journal: Path | None = None,
                 ready_timeout_s: float = 120.0, env: dict[str, str] | None = None,
                 wrap: list[str] | None = None) -> WorkerProcess:
    """Start a worker and wait until it answers on its endpoint.

    Args:
        robot: Registered robot name.
        robot_id: Its id on the network.
        workdir: Where the journal and the log go.
        endpoint: Listen endpoint (default: a free loopback port).
        connect: An endpoint to connect to (another worker) as well.
        extra: More ``anyuser serve`` arguments (``--scene``, ``--option``, ``--zenoh-config``).
        wrap: A command the worker runs under (``ip netns exec <ns>``: another network).
    """
    workdir.mkdir(parents=True, exist_ok=True)
    endpoint = endpoint or f"tcp/127.0.0.1:{free_port()}"
    journal = journal or workdir / f"{robot_id}.sqlite"
    args = [*(wrap or []), str(Path(sys.executable).with_name("anyuser")), "serve", "--robot", robot,
            "--id", robot_id,
            "--journal", str(journal), "--listen", endpoint, *(["--connect", connect] if connect else []),
            *(extra or [])]
    log_path = workdir / f"{robot_id}.log"
    # a restart appends to the same log: wait for this process's own "serving" line
    before = log_path.read_text(errors="replace").count("serving robot") if log_path.is_file() else 0
    with log_path.open("ab") as log_file:  # the child has its own copy of the descriptor
        proc = subprocess.Popen(args, stdout=log_file, stderr=subprocess.STDOUT,
                                env={**os.environ, **(env or {})})
    wp = WorkerProcess(robot_id, endpoint, journal, args, proc, log_path)
    deadline = time.monotonic() + ready_timeout_s
    while wp.log().count("serving robot") <= before:
        if proc.poll() is not None or time.monotonic() > deadline:
            wp.stop()
            raise RuntimeError(f"worker {robot_id} did not start:\n{wp.log()}")
        time.sleep(0.1)
    return wp


def restart(wp: WorkerProcess, **kw: Any) -> WorkerProcess:
    """Start the same worker again (same id, endpoint, journal)."""
    robot = wp.args[wp.args.index("--robot") + 1]
    extra = wp.args[wp.args.index("--listen") + 2:]
    return start_worker(robot, wp.robot_id, wp.journal.parent, endpoint=wp.endpoint, journal=wp.journal,
                        extra=extra, **kw)


@dataclass
class RouterProcess:
    """A running ``anyuser router`` subprocess (loopback, no access control: tests only)."""

    endpoint: str
    proc: subprocess.Popen = field(repr=False)
    log_path: Path = field(repr=False)

    def kill(self) -> None:
        """SIGKILL: every link through it drops at once."""
        _kill(self.proc)

    def stop(self) -> None:
        _stop(self.proc, 10.0)


def start_router(endpoint: str, workdir: Path, *, ready_timeout_s: float = 30.0) -> RouterProcess:
    """Start ``anyuser router --listen endpoint`` (a ``tcp/127.0.0.1:<port>`` endpoint) and wait
    until its port takes connections."""
    workdir.mkdir(parents=True, exist_ok=True)
    log_path = workdir / "router.log"
    with log_path.open("ab") as log_file:
        proc = subprocess.Popen([str(Path(sys.executable).with_name("anyuser")), "router",
                                 "--listen", endpoint], stdout=log_file, stderr=subprocess.STDOUT)
    rp = RouterProcess(endpoint, proc, log_path)
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    deadline = time.monotonic() + ready_timeout_s
    while True:
        try:
            with socket.create_connection((host, int(port)), timeout=0.5):
                return rp
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                rp.stop()
                why = log_path.read_text(errors="replace")
                raise RuntimeError(f"the router did not start:\n{why}") from None
            time.sleep(0.05)


@contextlib.contextmanager
def tablet_page(connect: str, workdir: Path, *, timeout_s: float = 30.0,
                extra: list[str] | None = None) -> Iterator[str]:
    """An ``anyuser tablet`` bridge to ``connect`` on a free loopback port, for as long as the
    block runs; yields its page URL once it says it serves (``extra``: more arguments, such as
    ``--study DIR``)."""
    port = free_port()
    log_path = workdir / "tablet.log"
    with log_path.open("wb") as log:
        tab = subprocess.Popen([str(Path(sys.executable).with_name("anyuser")), "tablet", "--port", str(port),
                                "--connect", connect, *(extra or [])], stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + timeout_s
        while "tablet page:" not in log_path.read_text():
            if tab.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the tablet bridge did not start:\n{log_path.read_text()}")
            time.sleep(0.1)
        yield f"http://127.0.0.1:{port}/"
    finally:
        tab.terminate()
        tab.wait(10)
