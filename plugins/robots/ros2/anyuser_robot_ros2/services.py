"""ROS 2 services on Zenoh, as rmw_zenoh_cpp makes them: a queryable per server, a get per call.

- The key is a topic's (``<domain>/<name>/<dds type>/<hash>``) with the *service's* type and hash
  (``pkg::srv::dds_::Name_``, the hash of ``Name`` itself, not of its request or response).
- A server's queryable is declared ``complete``; its liveliness token is an ``SS`` entity, a
  client's an ``SC`` one (``ros2 service list`` shows both).
- A call is a get (target ALL_COMPLETE, no consolidation) with the request's CDR as payload and the
  client's attachment (its sequence number, the time, its GID); the reply carries the response's
  CDR and an attachment with the request's sequence number and the client's GID.
- On the bridge wire (zenoh-bridge-ros2dds) the key is the service name alone and nothing is
  attached.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from anyuser.errors import TransportError
from anyuser_robot_ros2 import keys
from anyuser_robot_ros2.keys import Qos
from anyuser_robot_ros2.node import Ros2Node, _undeclare

log = logging.getLogger(__name__)

SERVICE_QOS = Qos(depth=10)  # rclcpp's default for services: reliable, volatile, keep last 10


class ServiceTimeout(TransportError):
    """No server answered a call within its timeout."""

    code = "service_timeout"


class Request:
    """One call as a server sees it: the decoded request, and :meth:`reply` (once, from any
    thread, now or later: a result that waits for a goal to end replies when it ends)."""

    def __init__(self, server: ServiceServer, query: Any, msg: Any, seq: int, gid: bytes):
        self.msg, self.seq, self.client_gid = msg, seq, gid
        self._server, self._query = server, query
        self._done = False

    def reply(self, response: Any) -> None:
        if self._done:
            return
        self._done = True
        s = self._server
        att = None
        if s.node.wire == "rmw_zenoh":
            att = keys.encode_attachment(self.seq, time.time_ns(), self.client_gid, s.node.attachment)
        try:
            self._query.reply(s.key, s.node.msgs.encode(response), attachment=att)
        finally:
            self._query.drop()  # the final reply: the caller's get ends here


class ServiceServer:
    """A service server: ``handler(request)`` runs on Zenoh's thread for each call and must
    :meth:`Request.reply` (at once, or later from another thread)."""

    def __init__(self, node: Ros2Node, name: str, srv_type: str, handler: Callable[[Request], None]):
        self.node, self.name = node, name
        self.type = node.msgs.type(srv_type)
        self.key = keys.topic_key(node.domain_id, name, self.type, node.wire)
        self.calls = 0
        request_type = f"{srv_type}_Request"

        def on_query(query: Any) -> None:
            try:
                seq, gid = 0, b"\0" * keys.GID_BYTES
                if query.attachment is not None:
                    seq, _, gid = keys.decode_attachment(query.attachment.to_bytes())
                msg = node.msgs.decode(query.payload.to_bytes(), request_type)
            except Exception as exc:  # a malformed call is answered with an error, not a hang
                log.warning("%s: a malformed call refused: %s", name, exc)
                query.reply_err(f"malformed request: {exc}".encode())
                query.drop()
                return
            self.calls += 1
            try:
                handler(Request(self, query, msg, seq, gid))
            except Exception as exc:
                log.exception("%s: handler failed", name)
                query.reply_err(f"server error: {exc}".encode())
                query.drop()

        self._queryable = node.session.declare_queryable(self.key, on_query, complete=True)
        self._token = None
        if node.wire == "rmw_zenoh":
            self._token = node.session.liveliness().declare_token(
                node.entity_token("SS", name, self.type, SERVICE_QOS))

    def close(self) -> None:
        _undeclare(self._token, self._queryable)


class ServiceClient:
    """A service client: :meth:`call` sends a request and waits for the response."""

    def __init__(self, node: Ros2Node, name: str, srv_type: str):
        self.node, self.name, self.srv_type = node, name, srv_type
        self.type = node.msgs.type(srv_type)
        self.key = keys.topic_key(node.domain_id, name, self.type, node.wire)
        self.gid = b"\0" * keys.GID_BYTES
        self._token = None
        if node.wire == "rmw_zenoh":
            token = node.entity_token("SC", name, self.type, SERVICE_QOS)
            self.gid = keys.gid_of(token)
            self._token = node.session.liveliness().declare_token(token)
        self._seq = itertools.count(1)
        self._lock = threading.Lock()

    def new_request(self, **fields: Any) -> Any:
        return self.node.msgs.new(f"{self.srv_type}_Request", **fields)

    def call(self, request: Any, timeout_s: float) -> Any:
        """The server's response to ``request``.

        Raises:
            ServiceTimeout: No server answered within ``timeout_s`` (``field`` names the service).
            TransportError: The server answered with an error.
        """
        import zenoh

        with self._lock:
            seq = next(self._seq)
        att = None
        if self.node.wire == "rmw_zenoh":
            att = keys.encode_attachment(seq, time.time_ns(), self.gid, self.node.attachment)
        replies = self.node.session.get(
            self.key, payload=self.node.msgs.encode(request), attachment=att,
            target=zenoh.QueryTarget.ALL_COMPLETE, consolidation=zenoh.ConsolidationMode.NONE,
            timeout=timeout_s)
        for reply in replies:
            if reply.ok is not None:
                return self.node.msgs.decode(reply.ok.payload.to_bytes(), f"{self.srv_type}_Response")
            if reply.err is not None:
                why = reply.err.payload.to_bytes().decode(errors="replace")
                if "timeout" in why.lower():
                    break
                raise TransportError(f"{self.name}: the server answered an error: {why}", field=self.name)
        raise ServiceTimeout(f"{self.name}: no {self.srv_type} server answered within {timeout_s:g} s",
                             field=self.name)

    def server_hashes(self) -> set[str]:
        """The type hashes the graph's servers of this service announce (rmw_zenoh wire)."""
        return {t.type_hash for t in self.node.graph() if t.kind == "SS" and t.topic == self.name}

    def close(self) -> None:
        _undeclare(self._token)
