"""A ROS 2 node on a Zenoh session, with no ROS installed: publishers, subscriptions, the graph.

On the ``rmw_zenoh`` wire it declares the liveliness tokens rmw_zenoh_cpp declares (so it shows
in ``ros2 node list`` and ``ros2 topic list``) and puts each sample with its attachment; on the
``bridge`` wire it uses zenoh-bridge-ros2dds' plain keys. Payloads are CDR from
:mod:`anyuser_robot_ros2.messages`.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, Literal

from anyuser_robot_ros2 import keys
from anyuser_robot_ros2.keys import Attachment, Qos
from anyuser_robot_ros2.messages import Messages

log = logging.getLogger(__name__)


def _undeclare(*entities: Any) -> None:
    """Undeclare Zenoh entities (None: never declared); one that fails (a closed session) is logged."""
    for z in entities:
        if z is not None:
            try:
                z.undeclare()
            except Exception:
                log.debug("undeclare failed", exc_info=True)


class Publisher:
    """One topic's publisher (``publish(msg)``; thread-safe)."""

    def __init__(self, node: Ros2Node, topic: str, type_name: str, qos: Qos):
        self.topic, self.type = topic, node.msgs.type(type_name)
        self._node = node
        self.key = keys.topic_key(node.domain_id, topic, self.type, node.wire)
        import zenoh

        # a reliable QoS is sent reliably and never dropped under congestion (a zero twist, an
        # e-stop); best effort (sensor data) may be
        reliable = {"reliability": zenoh.Reliability.RELIABLE,
                    "congestion_control": zenoh.CongestionControl.BLOCK} if qos.reliable else \
            {"reliability": zenoh.Reliability.BEST_EFFORT}
        self._pub = node.session.declare_publisher(self.key, **reliable)
        self.token_key = ""
        self.gid = b"\0" * keys.GID_BYTES
        self._token = None
        if node.wire == "rmw_zenoh":
            self.token_key = node.entity_token("MP", topic, self.type, qos)
            self.gid = keys.gid_of(self.token_key)
            self._token = node.session.liveliness().declare_token(self.token_key)
        self._seq = itertools.count(1)
        self._lock = threading.Lock()

    def publish(self, msg: Any) -> None:
        payload = self._node.msgs.encode(msg)
        with self._lock:
            if self._token is None:
                self._pub.put(payload)
                return
            att = keys.encode_attachment(next(self._seq), time.time_ns(), self.gid, self._node.attachment)
            self._pub.put(payload, attachment=att)

    def close(self) -> None:
        _undeclare(self._token, self._pub)


class Subscription:
    """One topic's subscription: each sample decoded and handed to ``callback(msg)`` on Zenoh's
    thread (keep it short); ``latency_s`` keeps the last samples' age at arrival (from the
    attachment's source timestamp)."""

    def __init__(self, node: Ros2Node, topic: str, type_name: str, callback: Callable[[Any], None], qos: Qos):
        self.topic, self.type = topic, node.msgs.type(type_name)
        self.key = keys.topic_key(node.domain_id, topic, self.type, node.wire)
        self.received = self.dropped = 0
        self.latency_s: list[float] = []
        msgs, name = node.msgs, self.type.name

        def on_sample(sample: Any) -> None:
            try:
                if sample.attachment is not None:
                    _, t_ns, _ = keys.decode_attachment(sample.attachment.to_bytes())
                    self.latency_s.append(time.time() - t_ns * 1e-9)
                    del self.latency_s[:-1000]
                msg = msgs.decode(sample.payload.to_bytes(), name)
            except Exception as exc:  # a malformed sample is dropped, said once in a while
                self.dropped += 1
                if self.dropped in (1, 10, 100, 1000):
                    log.warning("%s: %d sample(s) dropped: %s", topic, self.dropped, exc)
                return
            self.received += 1
            try:
                callback(msg)
            except Exception:
                log.exception("%s: callback failed", topic)

        self._sub = node.session.declare_subscriber(self.key, on_sample)
        self._token = None
        if node.wire == "rmw_zenoh":
            token = node.entity_token("MS", topic, self.type, qos)
            self._token = node.session.liveliness().declare_token(token)

    def close(self) -> None:
        _undeclare(self._token, self._sub)


class Ros2Node:
    """A node on an open Zenoh session.

    Args:
        session: An open ``zenoh.Session`` (the node does not close it unless ``owns_session``).
        name: Node name; ``namespace`` its namespace (absolute).
        domain_id: ROS_DOMAIN_ID.
        wire: ``rmw_zenoh`` or ``bridge``.
        distro: Message definitions (type hashes) of this ROS 2 distribution.
        attachment: ``positional`` (rmw_zenoh ≥ 0.2.4) or ``labelled`` (Jazzy 0.2.0-0.2.3).
    """

    def __init__(
        self,
        session: Any,
        name: str,
        namespace: str = "/",
        domain_id: int = 0,
        *,
        wire: str = "rmw_zenoh",
        distro: str = "jazzy",
        attachment: Attachment = "positional",
        owns_session: bool = False,
    ):
        self.session, self.name, self.namespace, self.domain_id = session, name, namespace, int(domain_id)
        self.wire, self.attachment, self.owns_session = wire, attachment, owns_session
        self.msgs = Messages(distro)
        self.zid = str(session.info.zid())
        self._ids = itertools.count(0)
        self.node_id = self.next_id()
        self._parts: list[Any] = []  # publishers, subscriptions, services: closed with the node
        self.token_key = (
            keys.node_token(self.domain_id, self.zid, self.node_id, namespace, name)
            if wire == "rmw_zenoh"
            else ""
        )
        self._token = session.liveliness().declare_token(self.token_key) if self.token_key else None
        self._closed = False

    def next_id(self) -> int:
        return next(self._ids)

    def entity_token(self, kind: Literal["MP", "MS", "SS", "SC"], topic: str, msg: Any, qos: Qos) -> str:
        """The liveliness token of a new publisher (``MP``), subscription (``MS``), service server
        (``SS``) or client (``SC``) of this node."""
        return keys.entity_token(self.domain_id, self.zid, self.node_id, self.next_id(), kind, self.namespace,
                                 self.name, topic, msg, qos, self.attachment)

    def publisher(self, topic: str, type_name: str, qos: Qos | None = None) -> Publisher:
        """A publisher on ``topic`` (fully qualified) of message type ``type_name``."""
        p = Publisher(self, topic, type_name, qos or Qos())
        self._parts.append(p)
        return p

    def subscribe(
        self, topic: str, type_name: str, callback: Callable[[Any], None], qos: Qos | None = None
    ) -> Subscription:
        """A subscription; ``callback(msg)`` gets each decoded message."""
        s = Subscription(self, topic, type_name, callback, qos or Qos())
        self._parts.append(s)
        return s

    def add_part(self, part: Any) -> Any:
        """Keep ``part`` (anything with ``close()``: a service, an action end) to close with the node."""
        self._parts.append(part)
        return part

    def graph(self, timeout_s: float = 1.0) -> list[keys.Token]:
        """Every rmw_zenoh entity of this domain now alive (nodes, publishers, subscriptions)."""
        if self.wire != "rmw_zenoh":
            return []
        out = []
        for reply in self.session.liveliness().get(f"{keys.ADMIN}/{self.domain_id}/**", timeout=timeout_s):
            if reply.ok is not None and (t := keys.parse_token(str(reply.ok.key_expr))) is not None:
                out.append(t)
        return out

    def publishers_of(self, topic: str) -> set[str]:
        """The message types the graph's publishers of ``topic`` (other than this node) announce."""
        return {t.ros_type for t in self.graph() if t.kind == "MP" and t.topic == topic and t.zid != self.zid}

    def close(self) -> None:
        """Withdraw every entity and the node from the graph (and close an owned session)."""
        if self._closed:
            return
        self._closed = True
        for part in reversed(self._parts):
            part.close()
        _undeclare(self._token)
        if self.owns_session:
            self.session.close()


HUB_ENDPOINT = "tcp/127.0.0.1:7447"  # where rmw_zenoh's nodes look for their router (and AnyUser's hub)


def zenoh_config(*, mode: str = "peer", connect: Sequence[str] = (), listen: Sequence[str] = ()) -> Any:
    """A ``zenoh.Config`` as rmw_zenoh's nodes open theirs: multicast scouting off, the given
    endpoints (a peer without ``listen`` listens on a free loopback port, as rmw_zenoh's nodes
    do: other peers that learn of it connect to it directly, and another host reaches it through
    a router); opening fails within 3 s when a ``connect`` endpoint answers nothing."""
    import json

    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/timeout_ms", "3000")
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if listen or mode == "peer":
        cfg.insert_json5("listen/endpoints", json.dumps(list(listen) or ["tcp/127.0.0.1:0"]))
    return cfg


def open_peer(listen: Sequence[str] = (), connect: Sequence[str] = ()) -> Any:
    """A peer session for a served robot: on the endpoints given, else listening on the hub
    endpoint, else (it is taken: a router or a worker there) on a free loopback port connected to
    it, as an AnyUser worker joins the hub.

    Raises:
        TransportError: The session cannot be opened.
    """
    import zenoh

    from anyuser.errors import TransportError

    tries = [(list(listen), list(connect))] if (listen or connect) else \
        [([HUB_ENDPOINT], []), (["tcp/127.0.0.1:0"], [HUB_ENDPOINT])]
    for i, (lis, con) in enumerate(tries):
        try:
            return zenoh.open(zenoh_config(mode="peer", listen=lis, connect=con))
        except Exception as exc:
            if i == len(tries) - 1:
                raise TransportError(f"cannot open the Zenoh session (listen {lis}, connect {con}): {exc}",
                                     field="listen") from exc
    raise AssertionError("unreachable")


def open_node(config: Any) -> Ros2Node:
    """AnyUser's node for a :class:`~anyuser_robot_ros2.config.Ros2Config`, on a session of its own
    connected to the ROS 2 side (rmw_zenohd's router at ``tcp/localhost:7447`` by default).

    Raises:
        TransportError: No Zenoh peer at the endpoints.
    """
    import zenoh

    from anyuser.errors import TransportError

    try:
        session = zenoh.open(zenoh_config(mode=config.mode, connect=config.connect))
    except Exception as exc:
        raise TransportError(
            f"cannot reach the ROS 2 side at {', '.join(config.connect)}: {exc} (is "
            "rmw_zenohd, a bridge or anyuser sim-ros2 running?)",
            field="options.connect",
        ) from exc
    try:
        return Ros2Node(session, config.node_name, config.namespace, config.domain_id, wire=config.wire,
                        distro=config.distro, attachment=config.attachment, owns_session=True)
    except BaseException:
        session.close()
        raise
