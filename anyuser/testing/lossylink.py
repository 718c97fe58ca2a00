"""A robot's network link that the test controls: the worker runs in its own network namespace,
joined to this one by a point-to-point link of two TUN devices whose packets this process
forwards, dropping a share of them or all of them (a blackout). It does what ``tc netem loss``
does, for kernels without netem (this project's CI machine has none). Root only.

    with LossyLink() as link:      # the robot side is link.robot_ip inside link.netns
        link.loss = 0.3            # 30 % of packets dropped, both ways
        link.loss = 1.0            # the link is gone
"""

from __future__ import annotations

import fcntl
import multiprocessing
import os
import random
import select
import struct
import subprocess
from typing import Any

TUNSETIFF = 0x400454CA
IFF_TUN, IFF_NO_PI = 0x0001, 0x1000


class NoLossyLink(RuntimeError):
    """The namespace or the TUN devices could not be made (not root, no /dev/net/tun)."""


def _ip(*args: str, netns: str | None = None) -> None:
    cmd = ["ip", *(["netns", "exec", netns, "ip"] if netns else []), *args]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise NoLossyLink(f"{' '.join(cmd)}: {r.stderr.strip()}")


def _tun(name: str) -> int:
    try:
        fd = os.open("/dev/net/tun", os.O_RDWR)
        fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    except OSError as exc:
        raise NoLossyLink(f"no TUN device {name}: {exc}") from None
    return fd


class LossyLink:
    """A network namespace ``netns`` where ``robot_ip`` lives, reached from here (``host_ip``)
    through packets this object forwards.

    Attributes:
        loss: The share of packets dropped, each way (0: a clean link, 1: no link); set it any
            time (the forwarding process reads it per packet).
        dropped, forwarded: Packet counts so far.
    """

    def __init__(self, tag: str | None = None, seed: int = 0):
        tag = tag or str(os.getpid() % 100000)
        self.netns = f"anyuser-{tag}"
        self.host_ip, self.robot_ip = "10.231.0.1", "10.231.0.2"
        self._seed = seed
        # the forwarding runs in a process of its own: the test's threads never hold it up
        ctx = multiprocessing.get_context("fork")
        self._ctx = ctx
        self._loss = ctx.Value("d", 0.0, lock=False)
        self._counts = ctx.Array("q", 2, lock=False)  # dropped, forwarded
        self._stop = ctx.Event()
        self._names = (f"auh{tag}"[:15], f"aur{tag}"[:15])
        self._fds: tuple[int, int] | None = None
        self._proc: Any = None

    @property
    def loss(self) -> float:
        return float(self._loss.value)

    @loss.setter
    def loss(self, share: float) -> None:
        self._loss.value = float(share)

    @property
    def dropped(self) -> int:
        return int(self._counts[0])

    @property
    def forwarded(self) -> int:
        return int(self._counts[1])

    def wrap(self, argv: list[str]) -> list[str]:
        """A command line run inside the robot's namespace."""
        return ["ip", "netns", "exec", self.netns, *argv]

    def __enter__(self) -> LossyLink:
        host, robot = self._names
        _ip("netns", "add", self.netns)
        try:
            self._fds = (_tun(host), _tun(robot))
            _ip("link", "set", robot, "netns", self.netns)
            _ip("addr", "add", f"{self.host_ip}/32", "peer", f"{self.robot_ip}/32", "dev", host)
            _ip("link", "set", host, "up")
            _ip("addr", "add", f"{self.robot_ip}/32", "peer", f"{self.host_ip}/32", "dev", robot,
                netns=self.netns)
            _ip("link", "set", robot, "up", netns=self.netns)
            _ip("link", "set", "lo", "up", netns=self.netns)
        except BaseException:
            self.__exit__()
            raise
        self._proc = self._ctx.Process(target=_forward, name="lossy-link", daemon=True,
                                       args=(self._fds, self._loss, self._counts, self._stop, self._seed))
        self._proc.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._proc is not None:
            self._proc.join(timeout=5)
            if self._proc.is_alive():
                self._proc.kill()
            self._proc = None
        if self._fds is not None:
            for fd in self._fds:
                os.close(fd)
            self._fds = None
        subprocess.run(["ip", "netns", "del", self.netns], capture_output=True)


def _forward(fds: tuple[int, int], loss: Any, counts: Any, stop: Any, seed: int) -> None:
    """The forwarding process: every packet from one device to the other, or dropped."""
    rng = random.Random(seed)
    a, b = fds
    peer = {a: b, b: a}
    while not stop.is_set():
        ready, _, _ = select.select([a, b], [], [], 0.1)
        for fd in ready:
            try:
                packet = os.read(fd, 65536)
            except OSError:
                continue
            share = loss.value
            if share > 0 and rng.random() < share:
                counts[0] += 1
                continue
            try:
                os.write(peer[fd], packet)
                counts[1] += 1
            except OSError:  # (a device going away at the end)
                pass
