"""The rmw_zenoh wire: key expressions, liveliness tokens, QoS strings and the attachment.

As ros2/rmw_zenoh writes them (``docs/design.md``; ``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp``
and ``attachment_helpers.cpp``); the plugin's README says what was checked against what.

- A topic's data key: ``<domain>/<fully qualified name, one leading and trailing '/' removed>/
  <pkg>::msg::dds_::<Type>_/RIHS01_<64 hex>``.
- A liveliness token: ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/
  <namespace>/<node>[/<topic>/<type>/<hash>/<qos>]``, every ``/`` inside a field written ``%``.
- The attachment of every sample: sequence number (int64), source timestamp (int64 ns since the
  epoch) and the publisher's 16-byte GID, in zenoh's own serialisation (``zenoh.ext``);
  ``positional`` since rmw_zenoh 0.2.4 of Jazzy (and Kilted, Rolling), ``labelled`` (each field
  after its name) in Jazzy 0.2.0-0.2.3.
- The bridge wire (zenoh-bridge-ros2dds): the key is the topic name without its leading ``/``,
  no attachment, no tokens.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from anyuser_robot_ros2.messages import MsgType

ADMIN = "@ros2_lv"
Attachment = Literal["positional", "labelled"]
GID_BYTES = 16


def mangle(name: str) -> str:
    """A name inside a token: every ``/`` as ``%`` (``/`` alone is ``%``)."""
    return name.replace("/", "%")


def strip_slashes(name: str) -> str:
    """One leading and one trailing ``/`` removed (inner ones stay key chunks)."""
    name = name[1:] if name.startswith("/") else name
    return name[:-1] if name.endswith("/") else name


def topic_key(domain_id: int, topic: str, msg: MsgType, wire: str = "rmw_zenoh") -> str:
    """The key a topic's samples are put on (``topic`` fully qualified)."""
    if wire == "bridge":
        return strip_slashes(topic)
    return f"{domain_id}/{strip_slashes(topic)}/{msg.dds_name}/{msg.hash}"


@dataclass(frozen=True)
class Qos:
    """The QoS a publisher or subscription declares (what its token says).

    Attributes:
        reliable: RELIABLE, else BEST_EFFORT.
        transient_local: TRANSIENT_LOCAL, else VOLATILE.
        depth: KEEP_LAST depth.
    """

    reliable: bool = True
    transient_local: bool = False
    depth: int = 10

    def token(self, attachment: Attachment = "positional") -> str:
        """``R:D:H,depth:deadline:lifespan:liveliness``, each part empty where it is rmw_zenoh's
        default (RELIABLE; VOLATILE since 0.2.3, TRANSIENT_LOCAL before it, so the releases with the
        labelled attachment get the durability written out; KEEP_LAST 42; infinite durations;
        AUTOMATIC). Empty and written-out parts parse alike."""
        r = "" if self.reliable else "2"
        if attachment == "labelled":  # 0.2.0-0.2.3: the default changed within them, so say it
            d = "1" if self.transient_local else "2"
        else:
            d = "1" if self.transient_local else ""
        depth = "" if self.depth == 42 else str(self.depth)
        return f"{r}:{d}:,{depth}:,:,:,,"


SENSOR_QOS = Qos(reliable=False, depth=5)


def node_token(domain_id: int, zid: str, node_id: int, namespace: str, node: str, enclave: str = "/") -> str:
    """The node's token (what ``ros2 node list`` shows)."""
    return f"{ADMIN}/{domain_id}/{zid}/{node_id}/{node_id}/NN/{mangle(enclave)}/{mangle(namespace)}/{node}"


def entity_token(
    domain_id: int,
    zid: str,
    node_id: int,
    entity_id: int,
    kind: Literal["MP", "MS", "SS", "SC"],
    namespace: str,
    node: str,
    topic: str,
    msg: MsgType,
    qos: Qos,
    attachment: Attachment = "positional",
    enclave: str = "/",
) -> str:
    """A publisher's (``MP``), subscription's (``MS``), service server's (``SS``) or client's
    (``SC``) token (``ros2 topic list``, ``ros2 service list``)."""
    return (
        f"{ADMIN}/{domain_id}/{zid}/{node_id}/{entity_id}/{kind}/{mangle(enclave)}/{mangle(namespace)}/"
        f"{node}/{mangle(topic)}/{msg.dds_name}/{msg.hash}/{qos.token(attachment)}"
    )


@dataclass(frozen=True)
class Token:
    """A parsed liveliness token (the graph as rmw_zenoh announces it)."""

    domain_id: int
    zid: str
    kind: str
    namespace: str
    node: str
    topic: str = ""
    dds_type: str = ""
    type_hash: str = ""

    @property
    def ros_type(self) -> str:
        """``pkg::msg::dds_::Type_`` → ``pkg/msg/Type``."""
        parts = self.dds_type.split("::")
        if len(parts) != 4 or not parts[3].endswith("_"):
            return self.dds_type
        return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"


def parse_token(key: str) -> Token | None:
    """A token's fields, None if ``key`` is not an rmw_zenoh token."""
    parts = str(key).split("/")
    if len(parts) < 9 or parts[0] != ADMIN or not parts[1].isdigit():
        return None
    t = Token(int(parts[1]), parts[2], parts[5], parts[7].replace("%", "/"), parts[8])
    if len(parts) >= 13:
        return Token(
            t.domain_id, t.zid, t.kind, t.namespace, t.node, parts[9].replace("%", "/"), parts[10], parts[11]
        )
    return t


def gid_of(token: str) -> bytes:
    """The entity's GID as rmw_zenoh makes it: XXH3-128 of its liveliness token, the low 64 bits
    first, each half little-endian."""
    import xxhash

    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(GID_BYTES, "little")


def encode_attachment(seq: int, t_ns: int, gid: bytes, form: Attachment = "positional") -> bytes:
    """The attachment of one sample, in zenoh's serialisation (``zenoh.ext``)."""
    from zenoh.ext import Int64, z_serialize

    if len(gid) != GID_BYTES:
        raise ValueError(f"a GID has {GID_BYTES} bytes, not {len(gid)}")
    if form == "labelled":
        fields: tuple = (
            "sequence_number",
            Int64(seq),
            "source_timestamp",
            Int64(t_ns),
            "source_gid",
            bytes(gid),
        )
    else:
        fields = (Int64(seq), Int64(t_ns), bytes(gid))
    return z_serialize(fields).to_bytes()


def decode_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp ns, GID) from either form.

    Raises:
        ValueError: Neither form.
    """
    from zenoh import ZBytes
    from zenoh.ext import Int64, z_deserialize

    raw = bytes(data)
    try:
        if len(raw) == 8 + 8 + 1 + GID_BYTES:
            seq, t, gid = z_deserialize(tuple[Int64, Int64, bytes], ZBytes(raw))
        else:
            names = z_deserialize(tuple[str, Int64, str, Int64, str, bytes], ZBytes(raw))
            if names[0::2] != ("sequence_number", "source_timestamp", "source_gid"):
                raise ValueError(f"labels {names[0::2]}")
            seq, t, gid = names[1], names[3], names[5]
    except Exception as exc:
        raise ValueError(f"not an rmw_zenoh attachment ({len(raw)} bytes): {exc}") from None
    if len(gid) != GID_BYTES:
        raise ValueError(f"the GID has {len(gid)} bytes, not {GID_BYTES}")
    return int(seq), int(t), bytes(gid)
