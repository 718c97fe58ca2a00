"""Zenoh sessions and the AnyUser key space (DESIGN §6).

Defaults keep everything on this host: workers are peers that listen on loopback (the
first one on the hub endpoint ``tcp/127.0.0.1:7447``, later ones on a free port,
connected to the hub), with multicast scouting off; clients (CLI, tablet bridge,
scripts) open in client mode and connect to the hub. Nothing is exposed beyond
127.0.0.1. A Zenoh JSON5 config file (``--zenoh-config``, or ``ANYUSER_ZENOH_CONFIG``)
replaces these defaults for routers, TLS, authentication and access control
(docs/protocol.md, examples/zenoh/).
"""

from __future__ import annotations

import json
import logging
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from anyuser.errors import TransportError, ValidationError

log = logging.getLogger(__name__)

PREFIX = "anyuser/@v1"
HUB_ENDPOINT = "tcp/127.0.0.1:7447"


# -- key space --------------------------------------------------------------------------
def presence_key(robot_id: str = "*", zid: str = "*") -> str:
    """A serving worker's liveliness token: its robot id and its session's Zenoh id (a client
    takes replies in the robot's name only from that session)."""
    return f"{PREFIX}/presence/robot/{robot_id}/{zid}"


ROBOT_ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
JOB_ID_RE = re.compile(r"[A-Za-z0-9_.-]{1,64}")


def require_id(value: str, what: str = "robot_id") -> str:
    """A robot or job id as it may go into a key expression (no ``*``, ``/``, ``$``, ``?``: a
    wildcard would reach every robot), else ``invalid_value``."""
    rx = ROBOT_ID_RE if what == "robot_id" else JOB_ID_RE
    if not isinstance(value, str) or rx.fullmatch(value) is None:
        raise ValidationError(f"{what} {value!r} is not an id (letters, digits, '_', '.', '-'; at most 64)",
                              code="invalid_value", field=what)
    return value


def claim_key(robot_id: str, stamp: str = "*") -> str:
    """A starting worker's claim on an id (``<start ms>-<zid>``): the earliest claim keeps it."""
    return f"{PREFIX}/presence/claim/{robot_id}/{stamp}"


def job_key(robot_id: str) -> str:
    return f"{PREFIX}/robot/{robot_id}/job"


def event_key(robot_id: str, job_id: str = "*") -> str:
    return f"{PREFIX}/robot/{robot_id}/job/{job_id}/event"


def control_key(robot_id: str) -> str:
    return f"{PREFIX}/robot/{robot_id}/control"


def operator_key(robot_id: str) -> str:
    """Operator commands (``resume`` after an e-stop): a key of its own, so access rules can
    give it to operators only while everyone who may stop the robot has ``control``."""
    return f"{PREFIX}/robot/{robot_id}/operator"


def state_key(robot_id: str) -> str:
    return f"{PREFIX}/robot/{robot_id}/state"


def camera_key(robot_id: str, name: str = "*") -> str:
    return f"{PREFIX}/robot/{robot_id}/camera/{name}"


def jobs_key(robot_id: str) -> str:
    return f"{PREFIX}/robot/{robot_id}/jobs"


def register_key(robot_id: str) -> str:
    return f"{PREFIX}/robot/{robot_id}/register"


# -- sessions ---------------------------------------------------------------------------
def _endpoints(value: str | Sequence[str] | None, env: str) -> list[str]:
    if value is None:
        value = os.environ.get(env)
    if value is None:
        return []
    if isinstance(value, str):
        return [v.strip() for v in value.split(",") if v.strip()]
    return list(value)


ZENOH_MAX_MESSAGE = 2**30  # Zenoh's own default for the largest message a link takes
MAX_MESSAGE_BYTES = 17 * 2**20  # a worker's: the largest job (MAX_JOB_BYTES) and its envelope


def make_config(*, mode: str = "client", listen: Sequence[str] = (), connect: Sequence[str] = (),
                config_file: str | Path | None = None) -> Any:
    """A ``zenoh.Config``: from ``config_file`` if given (endpoints given here are added),
    else loopback defaults with multicast scouting off."""
    import zenoh

    path = config_file or os.environ.get("ANYUSER_ZENOH_CONFIG")
    if path:
        try:
            cfg = zenoh.Config.from_file(str(path))
        except Exception as exc:
            raise TransportError(f"cannot read Zenoh config {path}: {exc}", field="zenoh_config") from exc
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps(mode))
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("connect/timeout_ms", "3000")
        # a link lost (a router restarted, a blackout) is tried again every quarter second at most,
        # not every 4 s (Zenoh's default), and a link silent for 1 s (not 10 s) is given up and
        # made again: a TCP link that lost packets backs off for seconds, a fresh one does not,
        # so a STOP gets through soon after the network is back (and the dead-man sees the loss)
        cfg.insert_json5("connect/retry", json.dumps({"period_init_ms": 100, "period_max_ms": 250,
                                                      "period_increase_factor": 2}))
        cfg.insert_json5("transport/link/tx/lease", "1000")
        cfg.insert_json5("transport/link/tx/keep_alive", "4")
        cfg.insert_json5("transport/unicast/open_timeout", "400")  # (a lost SYN: a fresh try)
    rx_max = json.loads(cfg.get_json("transport/link/rx/max_message_size"))
    if mode != "client" and rx_max == ZENOH_MAX_MESSAGE:
        # no key takes more than a job: a larger message is dropped as it arrives, not gathered
        # whole first (a flood of them held ~100 MB of a worker's memory after it refused them)
        cfg.insert_json5("transport/link/rx/max_message_size", str(MAX_MESSAGE_BYTES))
    if listen:
        cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return cfg


def open_client(connect: str | Sequence[str] | None = None, config_file: str | Path | None = None,
                *, connect_timeout_ms: int | None = None) -> Any:
    """A client session connected to the hub (or ``connect``: endpoints, comma-separated);
    ``connect_timeout_ms``: how long opening may wait for a link (else the config's)."""
    import zenoh

    endpoints = _endpoints(connect, "ANYUSER_ZENOH_CONNECT") or ([] if config_file else [HUB_ENDPOINT])
    cfg = make_config(mode="client", connect=endpoints, config_file=config_file)
    if connect_timeout_ms is not None:
        cfg.insert_json5("connect/timeout_ms", str(int(connect_timeout_ms)))
    try:
        return zenoh.open(cfg)
    except Exception as exc:
        where = ", ".join(endpoints) or "the configured endpoints"
        raise TransportError(f"cannot reach a Zenoh peer at {where}: {exc}. Is a worker running "
                             "(anyuser serve)?", field="connect") from exc


def open_worker(listen: str | Sequence[str] | None = None, connect: str | Sequence[str] | None = None,
                config_file: str | Path | None = None) -> Any:
    """A worker's peer session. Without endpoints: take the hub endpoint if it is free,
    else a free loopback port connected to the hub (so a second worker joins the first)."""
    import zenoh

    listen_eps = _endpoints(listen, "ANYUSER_ZENOH_LISTEN")
    connect_eps = _endpoints(connect, "ANYUSER_ZENOH_CONNECT")
    if config_file or listen_eps or connect_eps:
        try:
            return zenoh.open(make_config(mode="peer", listen=listen_eps, connect=connect_eps,
                                          config_file=config_file))
        except Exception as exc:
            raise TransportError(f"cannot open the worker's Zenoh session: {exc}", field="listen") from exc
    try:
        return zenoh.open(make_config(mode="peer", listen=[HUB_ENDPOINT]))
    except Exception:
        log.info("%s is taken: joining it from a free loopback port", HUB_ENDPOINT)
    try:
        return zenoh.open(make_config(mode="peer", listen=["tcp/127.0.0.1:0"], connect=[HUB_ENDPOINT]))
    except Exception as exc:
        raise TransportError(f"cannot open the worker's Zenoh session: {exc}", field="listen") from exc


def reply_json(query: Any, key: str, obj: Any, *, urgent: bool = False, express: bool = False) -> None:
    """Answer a query with a JSON payload (msgspec struct or plain data); ``urgent`` (control)
    at real-time priority, sent at once; ``express``: sent at once (not batched with the events
    going out meanwhile) at the usual priority."""
    import msgspec
    import zenoh

    from anyuser.wire.validate import enc_hook

    data = obj if isinstance(obj, bytes | bytearray) else msgspec.json.encode(obj, enc_hook=enc_hook)
    qos: dict[str, Any] = {"priority": zenoh.Priority.REAL_TIME, "express": True} if urgent else {}
    if express:
        qos["express"] = True
    query.reply(key, bytes(data), encoding=zenoh.Encoding.APPLICATION_JSON, **qos)
