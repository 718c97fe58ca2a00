"""The rmw_zenoh wire, byte for byte, against fixtures taken from the documented formats.

Every expected value below is written out from a source, not produced by the plugin:

- [design] ros2/rmw_zenoh ``docs/design.md`` ("Topic and Service name mapping to Zenoh key
  expressions", "Graph Cache", "Publishers"): the example keys and liveliness tokens, quoted verbatim.
- [liveliness] ``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp``: ``qos_to_keyexpr`` (an empty part
  is rmw_zenoh's default: RELIABLE, VOLATILE since Jazzy 0.2.3, TRANSIENT_LOCAL before, KEEP_LAST 42),
  ``mangle_name`` (``/`` → ``%``) and the GID (XXH3-128 of the token, low 64 bits first).
- [attachment] ``rmw_zenoh_cpp/src/detail/attachment_helpers.cpp``: int64 sequence number, int64
  timestamp, ``std::array<uint8_t, 16>`` GID through ``zenoh::ext::Serializer`` (little-endian
  fixed-width numbers; sequences and strings LEB128 length first), positional since Jazzy 0.2.4,
  each field after its string label in Jazzy 0.2.0-0.2.3.
- [rihs] RIHS01 values quoted in the research notes' table (rmw_zenoh design.md for String, real
  ``ros2 topic info -v`` output for Twist and LaserScan, golden-hash tests in other repositories).
- [bridge] zenoh-plugin-ros2dds ``ros2_utils.rs`` ``ros2_name_to_key_expr``: the topic name without
  its leading ``/``; no domain, type or hash.
- [cdr] rmw_zenoh ``cdr.cpp``/``type_support.cpp``: classic CDR after the 4-byte encapsulation header
  ``00 01 00 00`` (CDR_LE); alignment counted from after the header.

The last class cross-checks against zenoh-ros2-sdk 0.1.8 (an independent pure-Python rmw_zenoh peer)
where it is installed.
"""

from __future__ import annotations

import importlib
import importlib.util
import struct
import sys
import time
import types
from typing import Any

import pytest
import xxhash
from anyuser_robot_ros2 import keys, names
from anyuser_robot_ros2.config import Ros2Config
from anyuser_robot_ros2.keys import Qos
from anyuser_robot_ros2.messages import Messages, MsgType, dds_type_name
from anyuser_robot_ros2.node import Ros2Node

from anyuser.errors import ValidationError

# -- fixtures from the sources --------------------------------------------------------------------

# [rihs] the notes' table (§8), each value quoted from a source other than our code
RIHS01 = {
    "std_msgs/msg/String": "df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    "geometry_msgs/msg/Twist": "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    "nav_msgs/msg/Odometry": "3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    "sensor_msgs/msg/LaserScan": "64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
    "geometry_msgs/msg/TwistStamped": "5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
    "sensor_msgs/msg/Image": "d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
    "sensor_msgs/msg/Imu": "7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b",
    "geometry_msgs/msg/PoseStamped": "10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
}
STRING_HASH = "RIHS01_" + RIHS01["std_msgs/msg/String"]
TWIST_HASH = "RIHS01_" + RIHS01["geometry_msgs/msg/Twist"]
# [design] the service example's hash, quoted in full in the key example
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"

# [design] "Topic and Service name mapping to Zenoh key expressions", verbatim
DESIGN_KEY_CHATTER = (
    "0/chatter/std_msgs::msg::dds_::String_/"
    "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
)
DESIGN_KEY_ROBOT1_CHATTER = (  # the same topic in namespace /robot1
    "0/robot1/chatter/std_msgs::msg::dds_::String_/"
    "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
)
DESIGN_KEY_ADD_TWO_INTS = (
    "2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/"
    "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
)

# [design] "Graph Cache": the liveliness tokens of `ros2 run demo_nodes_cpp listener` / `talker`
LISTENER_ZID = "aac3178e146ba6f1fc6e6a4085e77f21"
TALKER_ZID = "8b20917502ee955ac4476e0266340d5c"
SERVER_ZID = "f9980ee0495eaafb3e38f0d19e2eae12"
DESIGN_NN_LISTENER = "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
DESIGN_MS_LISTENER = (
    "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
    "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
)
# The doc prints this hash shortened (RIHS01_df66…1a18); it is String's, written out as in the MS example.
DESIGN_MP_TALKER = (
    "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
    "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
)
# The doc prints this hash shortened (RIHS01_e118…c81a); the service key example has it in full.
DESIGN_SS_SERVER = (
    "@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/SS/%/%/add_two_ints_server/%add_two_ints/"
    "example_interfaces::srv::dds_::AddTwoInts_/"
    "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a/::,10:,:,:,,"
)

# [attachment] the notes' zenoh-python run: z_serialize((Int64(5), Int64(1700000000123456789),
# bytes(range(1, 17)))) = 0500000000000000 15cd853dfe9c9717 10 0102…0f10 (33 bytes)
NOTES_ATTACHMENT = bytes.fromhex("0500000000000000 15cd853dfe9c9717 10 0102030405060708090a0b0c0d0e0f10")
SEQ, TS_NS, GID = 5, 1_700_000_000_123_456_789, bytes(range(1, 17))


def leb128(n: int) -> bytes:
    """Unsigned LEB128, as zenoh-ext's ``VarInt<usize>`` writes a length."""
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


def zstr(s: str) -> bytes:
    """A string in zenoh-ext's serialisation: LEB128 byte length, then UTF-8."""
    raw = s.encode()
    return leb128(len(raw)) + raw


def positional(seq: int, ts: int, gid: bytes) -> bytes:
    """[attachment] ≥ 0.2.4 / design.md §Publishers: i64le seq | i64le ts | len | gid."""
    return struct.pack("<q", seq) + struct.pack("<q", ts) + leb128(len(gid)) + gid


def labelled(seq: int, ts: int, gid: bytes) -> bytes:
    """[attachment] Jazzy 0.2.0-0.2.3: each field after its label (a serialised ``std::string``)."""
    return (
        zstr("sequence_number")
        + struct.pack("<q", seq)
        + zstr("source_timestamp")
        + struct.pack("<q", ts)
        + zstr("source_gid")
        + leb128(len(gid))
        + gid
    )


@pytest.fixture(scope="module")
def msgs() -> Messages:
    return Messages("jazzy")


# -- 1. topic data keys ---------------------------------------------------------------------------


class TestTopicKeys:
    """``<domain>/<name without one leading and trailing '/'>/<dds type>/<RIHS01 hash>`` and the
    bridge's plain name."""

    def test_design_doc_chatter(self, msgs: Messages) -> None:
        assert keys.topic_key(0, "/chatter", msgs.type("std_msgs/msg/String")) == DESIGN_KEY_CHATTER

    def test_design_doc_namespaced(self, msgs: Messages) -> None:
        fq = names.resolve("chatter", names.namespace("/robot1"), "options.topic")
        assert keys.topic_key(0, fq, msgs.type("std_msgs/msg/String")) == DESIGN_KEY_ROBOT1_CHATTER

    def test_design_doc_service_in_domain_2(self) -> None:
        # the service key names the service type (Response_ cut off) and its hash
        srv = MsgType(
            "example_interfaces/srv/AddTwoInts",
            dds_type_name("example_interfaces/srv/AddTwoInts"),
            ADD_TWO_INTS_HASH,
        )
        assert keys.topic_key(2, "/add_two_ints", srv) == DESIGN_KEY_ADD_TWO_INTS

    def test_other_domain(self, msgs: Messages) -> None:
        # ROS_DOMAIN_ID in decimal is the first chunk
        assert keys.topic_key(42, "/chatter", msgs.type("std_msgs/msg/String")) == (
            "42/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
        )

    def test_inner_slashes_stay_chunks(self, msgs: Messages) -> None:
        assert keys.topic_key(7, "/robot1/base/cmd_vel", msgs.type("geometry_msgs/msg/Twist")) == (
            "7/robot1/base/cmd_vel/geometry_msgs::msg::dds_::Twist_/" + TWIST_HASH
        )

    @pytest.mark.parametrize(("topic", "key"), [("/cmd_vel", "cmd_vel"), ("/bot1/cmd_vel", "bot1/cmd_vel")])
    @pytest.mark.parametrize("domain", [0, 5])
    def test_bridge_wire_is_the_bare_name(self, msgs: Messages, topic: str, key: str, domain: int) -> None:
        # [bridge] no domain, type or hash
        assert keys.topic_key(domain, topic, msgs.type("geometry_msgs/msg/Twist"), "bridge") == key

    def test_strip_slashes_removes_one_each_end(self) -> None:
        assert keys.strip_slashes("/a/b/") == "a/b"
        assert keys.strip_slashes("//a") == "/a"
        assert keys.strip_slashes("a") == "a"


# -- 2. type hashes and DDS names -----------------------------------------------------------------


class TestTypes:
    """RIHS01 hashes (rosbags' Jazzy store) equal the quoted values; rosidl's DDS type names."""

    @pytest.mark.parametrize("name", sorted(RIHS01))
    def test_rihs01_hash(self, msgs: Messages, name: str) -> None:
        assert msgs.type(name).hash == "RIHS01_" + RIHS01[name]

    @pytest.mark.parametrize(
        ("name", "dds"),
        [
            ("geometry_msgs/msg/Twist", "geometry_msgs::msg::dds_::Twist_"),
            ("std_msgs/msg/String", "std_msgs::msg::dds_::String_"),
            ("nav_msgs/msg/Odometry", "nav_msgs::msg::dds_::Odometry_"),
            ("sensor_msgs/msg/LaserScan", "sensor_msgs::msg::dds_::LaserScan_"),
        ],
    )
    def test_dds_name(self, msgs: Messages, name: str, dds: str) -> None:
        t = msgs.type(name)
        assert (t.name, t.dds_name) == (name, dds)

    def test_hash_is_lowercase_hex(self, msgs: Messages) -> None:
        # rosidl_stringify_type_hash: "RIHS01_" + 64 x "%02x"; the key must match byte for byte
        h = msgs.type("sensor_msgs/msg/Imu").hash
        assert len(h) == 7 + 64 and h[7:] == h[7:].lower() and int(h[7:], 16) >= 0

    def test_unknown_type(self, msgs: Messages) -> None:
        with pytest.raises(ValidationError) as exc:
            msgs.type("geometry_msgs/msg/Nope")
        assert exc.value.code == "unknown_type"


# -- 3. liveliness tokens -------------------------------------------------------------------------


class TestTokens:
    """Node and entity tokens reproduce design.md's examples; parse_token reads them back."""

    def test_node_token_design_doc(self) -> None:
        assert keys.node_token(2, LISTENER_ZID, 0, "/", "listener") == DESIGN_NN_LISTENER

    def test_subscription_token_design_doc(self, msgs: Messages) -> None:
        token = keys.entity_token(
            2, LISTENER_ZID, 0, 10, "MS", "/", "listener", "/chatter", msgs.type("std_msgs/msg/String"), Qos()
        )
        assert token == DESIGN_MS_LISTENER

    def test_publisher_token_design_doc(self, msgs: Messages) -> None:
        token = keys.entity_token(
            2,
            TALKER_ZID,
            0,
            10,
            "MP",
            "/",
            "talker",
            "/chatter",
            msgs.type("std_msgs/msg/String"),
            Qos(depth=7),
        )
        assert token == DESIGN_MP_TALKER

    def test_namespaced_node(self, msgs: Messages) -> None:
        # [liveliness] mangle_name: every '/' of namespace and topic as '%'
        zid = "1f"
        assert keys.node_token(0, zid, 3, "/robot1", "anyuser") == "@ros2_lv/0/1f/3/3/NN/%/%robot1/anyuser"
        token = keys.entity_token(
            0,
            zid,
            3,
            4,
            "MP",
            "/robot1",
            "anyuser",
            "/robot1/cmd_vel",
            msgs.type("geometry_msgs/msg/Twist"),
            Qos(),
        )
        assert token == (
            "@ros2_lv/0/1f/3/4/MP/%/%robot1/anyuser/%robot1%cmd_vel/geometry_msgs::msg::dds_::Twist_/"
            + TWIST_HASH
            + "/::,10:,:,:,,"
        )

    def test_enclave_is_mangled(self) -> None:
        assert (
            keys.node_token(0, "ab", 0, "/", "n", enclave="/sros/enc") == "@ros2_lv/0/ab/0/0/NN/%sros%enc/%/n"
        )

    def test_parse_node_token(self) -> None:
        t = keys.parse_token(DESIGN_NN_LISTENER)
        assert t == keys.Token(2, LISTENER_ZID, "NN", "/", "listener")
        assert (t.topic, t.dds_type, t.ros_type) == ("", "", "")

    @pytest.mark.parametrize(
        ("token", "zid", "kind", "node", "topic", "dds", "ros", "type_hash"),
        [
            (
                DESIGN_MS_LISTENER, LISTENER_ZID, "MS", "listener", "/chatter",
                "std_msgs::msg::dds_::String_", "std_msgs/msg/String", STRING_HASH,
            ),
            (
                DESIGN_MP_TALKER, TALKER_ZID, "MP", "talker", "/chatter",
                "std_msgs::msg::dds_::String_", "std_msgs/msg/String", STRING_HASH,
            ),
            (
                DESIGN_SS_SERVER, SERVER_ZID, "SS", "add_two_ints_server", "/add_two_ints",
                "example_interfaces::srv::dds_::AddTwoInts_", "example_interfaces/srv/AddTwoInts",
                ADD_TWO_INTS_HASH,
            ),
        ],
    )  # fmt: skip
    def test_parse_entity_token(
        self, token: str, zid: str, kind: str, node: str, topic: str, dds: str, ros: str, type_hash: str
    ) -> None:
        t = keys.parse_token(token)
        assert t is not None
        assert (t.domain_id, t.zid, t.kind, t.namespace, t.node) == (2, zid, kind, "/", node)
        assert (t.topic, t.dds_type, t.ros_type, t.type_hash) == (topic, dds, ros, type_hash)

    def test_parse_round_trip_namespaced(self, msgs: Messages) -> None:
        tw = msgs.type("geometry_msgs/msg/Twist")
        token = keys.entity_token(3, "abc", 1, 2, "MS", "/robot1", "n", "/robot1/cmd_vel", tw, Qos(False))
        t = keys.parse_token(token)
        assert t == keys.Token(3, "abc", "MS", "/robot1", "n", "/robot1/cmd_vel", tw.dds_name, tw.hash)
        assert t.ros_type == "geometry_msgs/msg/Twist"

    @pytest.mark.parametrize(
        "key",
        [
            DESIGN_KEY_CHATTER,  # a data key
            "@ros2_lv/x/zid/0/0/NN/%/%/n",  # domain not a number
            "@ros2_lv/0/zid/0/0/NN/%/%",  # too short
            # the bridge's own token scheme (zenoh-plugin-ros2dds liveliness_mgt.rs)
            "@/8b20917502ee955ac4476e0266340d5c/@ros2_lv/MP/cmd_vel/geometry_msgs::msg::Twist/qos",
        ],
    )
    def test_parse_not_a_token(self, key: str) -> None:
        assert keys.parse_token(key) is None

    def test_ros_type_of_odd_dds_name(self) -> None:
        assert keys.Token(0, "z", "MP", "/", "n", "/t", "weird", "h").ros_type == "weird"


# -- 4. QoS strings -------------------------------------------------------------------------------


def rmw_parts(qos: str) -> list[list[str]]:
    """Split as [liveliness] keyexpr_to_qos does; it needs 6 ':' parts with 1, 1, 2, 2, 2, 3 ','-parts."""
    parts = [p.split(",") for p in qos.split(":")]
    assert [len(p) for p in parts] == [1, 1, 2, 2, 2, 3], qos
    return parts


class TestQos:
    """[liveliness] qos_to_keyexpr: ``R:D:H,depth:DLs,DLns:LSs,LSns:LV,LVs,LVns``, defaults empty."""

    @pytest.mark.parametrize(
        ("qos", "form", "expected"),
        [
            (Qos(), "positional", "::,10:,:,:,,"),  # [design] worked example, rclcpp default, ≥ 0.2.3
            (Qos(reliable=False), "positional", "2::,10:,:,:,,"),  # BEST_EFFORT = 2
            (Qos(transient_local=True), "positional", ":1:,10:,:,:,,"),  # TRANSIENT_LOCAL = 1
            (Qos(depth=42), "positional", "::,:,:,:,,"),  # 42 is rmw_zenoh's default depth
            (Qos(reliable=False, depth=5), "positional", "2::,5:,:,:,,"),
            # Jazzy 0.2.0-0.2.3: the default durability changed inside them, so it is written out;
            # on ≤ 0.2.2 the rclcpp default gives exactly ":2:,10:,:,:,," (VOLATILE = 2)
            (Qos(), "labelled", ":2:,10:,:,:,,"),
            (Qos(transient_local=True), "labelled", ":1:,10:,:,:,,"),
            (Qos(reliable=False, depth=42), "labelled", "2:2:,:,:,:,,"),
        ],
    )
    def test_token(self, qos: Qos, form: keys.Attachment, expected: str) -> None:
        assert qos.token(form) == expected
        rmw_parts(expected)

    def test_sensor_qos(self) -> None:
        assert keys.SENSOR_QOS.token() == "2::,5:,:,:,,"

    def test_entity_token_carries_the_form(self, msgs: Messages) -> None:
        t = keys.entity_token(
            0, "z", 0, 1, "MS", "/", "n", "/c", msgs.type("std_msgs/msg/String"), Qos(), "labelled"
        )
        assert t.endswith("/" + STRING_HASH + "/:2:,10:,:,:,,")


# -- 5. attachment --------------------------------------------------------------------------------


class TestAttachment:
    """The positional (33-byte) and labelled (77-byte) attachments, built here with struct."""

    def test_positional_matches_notes_run(self) -> None:
        assert positional(SEQ, TS_NS, GID) == NOTES_ATTACHMENT  # our builder vs the quoted run
        assert keys.encode_attachment(SEQ, TS_NS, GID) == NOTES_ATTACHMENT

    @pytest.mark.parametrize(
        ("seq", "ts"), [(1, 0), (2**63 - 1, 1_767_225_600_000_000_000), (300, 2**40), (-1, -2)]
    )
    def test_positional_bytes(self, seq: int, ts: int) -> None:
        gid = bytes(range(0xF0, 0x100))
        expected = struct.pack("<qqB16s", seq, ts, 16, gid)
        assert len(expected) == 33
        assert keys.encode_attachment(seq, ts, gid, "positional") == expected

    def test_labelled_bytes(self) -> None:
        expected = (
            b"\x0fsequence_number" + struct.pack("<q", SEQ)
            + b"\x10source_timestamp" + struct.pack("<q", TS_NS)
            + b"\x0asource_gid" + b"\x10" + GID
        )  # fmt: skip
        assert len(expected) == 77 and expected == labelled(SEQ, TS_NS, GID)
        assert keys.encode_attachment(SEQ, TS_NS, GID, "labelled") == expected

    @pytest.mark.parametrize("build", [positional, labelled])
    def test_decode(self, build: Any) -> None:
        gid = bytes(range(100, 116))
        assert keys.decode_attachment(build(42, 1_700_000_000_000_000_001, gid)) == (
            42,
            1_700_000_000_000_000_001,
            gid,
        )

    @pytest.mark.parametrize("form", ["positional", "labelled"])
    def test_round_trip(self, form: keys.Attachment) -> None:
        gid = xxhash.xxh3_128_digest(b"x")
        assert keys.decode_attachment(keys.encode_attachment(7, 123, gid, form)) == (7, 123, gid)

    @pytest.mark.parametrize(
        "data",
        [
            b"",
            b"garbage",
            b"\xff" * 33,
            b"\x00" * 77,
            positional(1, 2, GID)[:-1],  # truncated
            positional(1, 2, bytes(15)),  # 15-byte GID (32 bytes)
            positional(1, 2, bytes(17)),  # 17-byte GID (34 bytes)
            labelled(1, 2, bytes(15)),
            labelled(1, 2, bytes(24)),  # Humble-sized GID
            labelled(1, 2, GID).replace(b"source_gid", b"source_gix"),  # wrong label
        ],
    )
    def test_decode_rejects(self, data: bytes) -> None:
        with pytest.raises(ValueError):
            keys.decode_attachment(data)

    @pytest.mark.parametrize("n", [0, 15, 17, 24])
    def test_encode_rejects_gid_length(self, n: int) -> None:
        with pytest.raises(ValueError):
            keys.encode_attachment(1, 2, bytes(n))


# -- 6. GID ---------------------------------------------------------------------------------------


class TestGid:
    """[liveliness] L437-442: XXH3-128 of the token; memcpy(low64), memcpy(high64) on little-endian."""

    @pytest.mark.parametrize("token", [DESIGN_MS_LISTENER, DESIGN_MP_TALKER, DESIGN_NN_LISTENER])
    def test_gid_of(self, token: str) -> None:
        h = xxhash.xxh3_128_intdigest(token.encode())
        low, high = h & (2**64 - 1), h >> 64
        assert keys.gid_of(token) == struct.pack("<QQ", low, high)

    def test_gid_differs_per_token(self) -> None:
        assert keys.gid_of(DESIGN_MS_LISTENER) != keys.gid_of(DESIGN_MP_TALKER)
        assert len(keys.gid_of("")) == keys.GID_BYTES == 16


# -- 7. CDR ---------------------------------------------------------------------------------------


class TestCdr:
    """[cdr] Encapsulation header 00 01 00 00, then little-endian classic CDR."""

    def test_twist(self, msgs: Messages) -> None:
        v3 = msgs.vector3
        tw = msgs.new("geometry_msgs/msg/Twist", linear=v3(1.0, 2.0, 3.0), angular=v3(4.0, 5.0, 6.0))
        expected = b"\x00\x01\x00\x00" + struct.pack("<6d", 1, 2, 3, 4, 5, 6)
        data = msgs.encode(tw)
        assert len(expected) == 52 and data == expected
        back = msgs.decode(expected, "geometry_msgs/msg/Twist")
        assert (back.linear.x, back.linear.y, back.linear.z) == (1.0, 2.0, 3.0)
        assert (back.angular.x, back.angular.y, back.angular.z) == (4.0, 5.0, 6.0)

    def test_twist_helper(self, msgs: Messages) -> None:
        assert msgs.encode(msgs.twist(0.5, -0.25)) == b"\x00\x01\x00\x00" + struct.pack(
            "<6d", 0.5, 0, 0, 0, 0, -0.25
        )

    def test_string(self, msgs: Messages) -> None:
        # header | uint32 length 3 (with the NUL) | "hi\0"; the notes quote exactly these 11 bytes and no
        # trailing padding (whether Fast-CDR pads to 4 is marked unverified there)
        expected = bytes.fromhex("00010000 03000000 686900")
        assert msgs.encode(msgs.new("std_msgs/msg/String", data="hi")) == expected
        assert msgs.decode(expected, "std_msgs/msg/String").data == "hi"

    def test_string_padded_to_four_decodes(self, msgs: Messages) -> None:
        # a sender that pads the body to a 4-byte boundary: receivers should not care (notes §4)
        assert msgs.decode(bytes.fromhex("00010000 03000000 68690000"), "std_msgs/msg/String").data == "hi"

    def test_alignment_after_header(self, msgs: Messages) -> None:
        # Header: int32 sec, uint32 nanosec, string frame_id; then Twist's float64s aligned to 8 from
        # after the 4-byte encapsulation header: body offset 4 + 4 + 4 + 2 = 14 → 2 pad bytes → 16
        ts = msgs.new(
            "geometry_msgs/msg/TwistStamped", header=msgs.header(1.5, "b"), twist=msgs.twist(1.0, 2.0)
        )
        expected = (
            b"\x00\x01\x00\x00"
            + struct.pack("<iI", 1, 500_000_000)
            + struct.pack("<I", 2) + b"b\x00"
            + b"\x00" * 2
            + struct.pack("<6d", 1, 0, 0, 0, 0, 2)
        )  # fmt: skip
        assert msgs.encode(ts) == expected


# -- 8. names -------------------------------------------------------------------------------------


class TestNames:
    """ROS 2 name rules: relative names go under the namespace, absolute ones stay."""

    @pytest.mark.parametrize(
        ("topic", "ns", "full"),
        [
            ("cmd_vel", "/", "/cmd_vel"),
            ("cmd_vel", "/robot1", "/robot1/cmd_vel"),
            ("base/cmd_vel", "/robot1", "/robot1/base/cmd_vel"),
            ("/odom", "/robot1", "/odom"),
            ("/a/b_2/_c", "/", "/a/b_2/_c"),
        ],
    )
    def test_resolve(self, topic: str, ns: str, full: str) -> None:
        assert names.resolve(topic, ns, "options.x") == full

    @pytest.mark.parametrize(
        ("ns", "absolute"),
        [("", "/"), ("/", "/"), ("robot1", "/robot1"), ("/robot1/", "/robot1"), ("a/b", "/a/b")],
    )
    def test_namespace(self, ns: str, absolute: str) -> None:
        assert names.namespace(ns) == absolute

    @pytest.mark.parametrize(
        "topic", ["9bad", "a//b", "cmd_vel/", "~priv", "__x", "a/__x", "a b", "", "/", "/9a"]
    )
    def test_resolve_rejects(self, topic: str) -> None:
        with pytest.raises(ValidationError) as exc:
            names.resolve(topic, "/robot1", "options.cmd_vel")
        assert (exc.value.field, exc.value.code) == ("options.cmd_vel", "invalid_option")

    @pytest.mark.parametrize("ns", ["9bad", "a//b", "__x", "/ok/1no", "~"])
    def test_namespace_rejects(self, ns: str) -> None:
        with pytest.raises(ValidationError) as exc:
            names.namespace(ns)
        assert exc.value.field == "options.namespace"

    @pytest.mark.parametrize("name", ["a/b", "9x", "__x", "", "a-b"])
    def test_node_name_rejects(self, name: str) -> None:
        with pytest.raises(ValidationError) as exc:
            names.node_name(name)
        assert exc.value.field == "options.node_name"


# -- 9. config ------------------------------------------------------------------------------------


class TestConfig:
    """``Ros2Config.from_options`` checks every option and names it."""

    @pytest.mark.parametrize(
        ("options", "field"),
        [
            ({"mode": "router"}, "options.mode"),
            ({"wire": "dds"}, "options.wire"),
            ({"attachment": "map"}, "options.attachment"),
            ({"distro": "rolling"}, "options.distro"),
            ({"cmd_vel_type": "geometry_msgs/msg/Pose"}, "options.cmd_vel_type"),
            ({"domain_id": 233}, "options.domain_id"),
            ({"domain_id": -1}, "options.domain_id"),
            ({"domain_id": "1.5"}, "options.domain_id"),
            ({"domain_id": "zero"}, "options.domain_id"),
            ({"rate_hz": 1000}, "options.rate_hz"),
            ({"v_max_mps": "nan"}, "options.v_max_mps"),
            ({"stale_s": 0}, "options.stale_s"),
            ({"scan_x_m": "inf"}, "options.scan_x_m"),
            ({"namespace": "9bad"}, "options.namespace"),
            ({"cmd_vel": "a//b"}, "options.cmd_vel"),
            ({"odom": ""}, "options.odom"),
            ({"node_name": "any/user"}, "options.node_name"),
            ({"camera_image": "camera/image_raw"}, "options.camera_info"),
            ({"base_frame": "/base_link"}, "options.base_frame"),
        ],
    )
    def test_rejects(self, options: dict[str, Any], field: str) -> None:
        with pytest.raises(ValidationError) as exc:
            Ros2Config.from_options(options)
        assert (exc.value.field, exc.value.code) == (field, "invalid_option")

    def test_bounds_are_inclusive_and_strings_parse(self) -> None:
        cfg = Ros2Config.from_options({"domain_id": "232", "rate_hz": "200", "front_m": 0})
        assert (cfg.domain_id, cfg.rate_hz, cfg.front_m) == (232, 200.0, 0.0)

    def test_defaults(self) -> None:
        cfg = Ros2Config.from_options({})
        assert (cfg.namespace, cfg.cmd_vel_topic, cfg.odom_topic, cfg.scan_topic, cfg.estop_topic) == (
            "/",
            "/cmd_vel",
            "/odom",
            "/scan",
            "",
        )
        assert (cfg.wire, cfg.attachment, cfg.distro, cfg.connect) == (
            "rmw_zenoh",
            "positional",
            "jazzy",
            ("tcp/localhost:7447",),
        )

    def test_resolves_in_namespace(self, msgs: Messages) -> None:
        cfg = Ros2Config.from_options(
            {
                "namespace": "robot1",
                "odom": "/odom",
                "scan": "sensors/scan",
                "camera_image": "camera/image_raw",
                "camera_info": "/camera/camera_info",
                "connect": "tcp/10.0.0.2:7447, tcp/10.0.0.3:7447",
            }
        )
        assert cfg.namespace == "/robot1"
        assert cfg.cmd_vel_topic == "/robot1/cmd_vel"
        assert (cfg.odom_topic, cfg.scan_topic) == ("/odom", "/robot1/sensors/scan")
        assert (cfg.camera_image_topic, cfg.camera_info_topic) == (
            "/robot1/camera/image_raw",
            "/camera/camera_info",
        )
        assert cfg.connect == ("tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447")
        key = keys.topic_key(cfg.domain_id, cfg.cmd_vel_topic, msgs.type(cfg.cmd_vel_type))
        assert key == "0/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/" + TWIST_HASH

    # Humble's rmw_zenoh (0.1.x) keys topics with 'TypeHashNotSupported' (ros2/rmw_zenoh#388)
    def test_humble_on_rmw_zenoh_is_rejected_or_uses_humbles_hash(self) -> None:
        try:
            cfg = Ros2Config.from_options({"distro": "humble", "wire": "rmw_zenoh"})
        except ValidationError as exc:  # one fix: refuse the combination
            assert exc.field == "options.distro"
            return
        key = keys.topic_key(cfg.domain_id, "/chatter", Messages(cfg.distro).type("std_msgs/msg/String"))
        assert key == "0/chatter/std_msgs::msg::dds_::String_/TypeHashNotSupported"  # the other fix


# -- 10. the node over a fake session (what node.py declares and puts) ---------------------------


class _Zid:
    def __init__(self, zid: str) -> None:
        self.zid = zid

    def __str__(self) -> str:
        return self.zid


class _Recorder:
    """Stands for a publisher, subscriber or token: remembers its key and what went through it."""

    def __init__(self, key: str, callback: Any = None) -> None:
        self.key, self.callback, self.puts, self.undeclared = key, callback, [], False

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        self.puts.append((bytes(payload), attachment))

    def undeclare(self) -> None:
        self.undeclared = True


class _Reply:
    def __init__(self, key: str) -> None:
        self.ok = types.SimpleNamespace(key_expr=key)


class FakeSession:
    """The slice of ``zenoh.Session`` the node uses, with no network."""

    def __init__(self, zid: str, graph: tuple[str, ...] = ()) -> None:
        self.info = types.SimpleNamespace(zid=lambda: _Zid(zid))
        self.tokens: list[_Recorder] = []
        self.pubs: list[_Recorder] = []
        self.pub_qos: list[dict[str, Any]] = []
        self.subs: list[_Recorder] = []
        self.gets: list[str] = []
        self._graph = graph

    def liveliness(self) -> Any:
        def declare_token(key: str) -> _Recorder:
            self.tokens.append(_Recorder(key))
            return self.tokens[-1]

        def get(key: str, timeout: float = 1.0) -> list[_Reply]:
            self.gets.append(key)
            return [_Reply(k) for k in self._graph]

        return types.SimpleNamespace(declare_token=declare_token, get=get)

    def declare_publisher(self, key: str, **qos: Any) -> _Recorder:
        self.pubs.append(_Recorder(key))
        self.pub_qos.append(qos)
        return self.pubs[-1]

    def declare_subscriber(self, key: str, callback: Any) -> _Recorder:
        self.subs.append(_Recorder(key, callback))
        return self.subs[-1]


def _sample(payload: bytes, attachment: bytes | None) -> Any:
    wrap = types.SimpleNamespace
    return wrap(
        payload=wrap(to_bytes=lambda: payload),
        attachment=None if attachment is None else wrap(to_bytes=lambda: attachment),
    )


class TestNode:
    """``Ros2Node`` declares design.md's tokens and puts CDR with the attachment (fake session)."""

    def test_tokens_keys_and_samples(self, msgs: Messages) -> None:
        s = FakeSession(TALKER_ZID)
        node = Ros2Node(s, "talker", "/", 2)
        assert node.token_key == "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/0/NN/%/%/talker"
        pub = node.publisher("/chatter", "std_msgs/msg/String", Qos(depth=7))
        # design.md's talker token, with the entity id this node hands out (1) for rclcpp's 10
        assert pub.token_key == DESIGN_MP_TALKER.replace("/0/10/MP/", "/0/1/MP/")
        assert [t.key for t in s.tokens] == [node.token_key, pub.token_key]
        assert s.pubs[0].key == "2/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
        import zenoh  # a reliable topic (the default: a twist, an e-stop) is never dropped under congestion

        assert s.pub_qos[0] == {"reliability": zenoh.Reliability.RELIABLE,
                                "congestion_control": zenoh.CongestionControl.BLOCK}
        h = xxhash.xxh3_128_intdigest(pub.token_key.encode())
        gid = struct.pack("<QQ", h & (2**64 - 1), h >> 64)
        t0 = time.time_ns()
        pub.publish(msgs.new("std_msgs/msg/String", data="hi"))
        pub.publish(msgs.new("std_msgs/msg/String", data="hi"))
        t1 = time.time_ns()
        for seq, (payload, att) in enumerate(s.pubs[0].puts, start=1):  # rmw's sequence_number_ starts at 1
            assert payload == bytes.fromhex("00010000 03000000 686900")
            assert len(att) == 33
            got_seq, ts, n = struct.unpack_from("<qqB", att)
            assert (got_seq, n, att[17:]) == (seq, 16, gid) and t0 <= ts <= t1
        node.close()
        assert all(r.undeclared for r in s.tokens + s.pubs)

    def test_labelled_node(self, msgs: Messages) -> None:
        s = FakeSession("ab")
        node = Ros2Node(s, "n", "/robot1", 0, attachment="labelled")
        pub = node.publisher("/robot1/cmd_vel", "geometry_msgs/msg/Twist")
        assert pub.token_key.endswith(
            "/%robot1%cmd_vel/geometry_msgs::msg::dds_::Twist_/" + TWIST_HASH + "/:2:,10:,:,:,,"
        )
        pub.publish(msgs.twist(0.0, 0.0))
        att = s.pubs[0].puts[0][1]
        assert len(att) == 77 and att.startswith(b"\x0fsequence_number\x01" + bytes(7))

    def test_subscription(self, msgs: Messages) -> None:
        s = FakeSession(LISTENER_ZID)
        node = Ros2Node(s, "listener", "/", 2)
        got: list[str] = []
        sub = node.subscribe("/chatter", "std_msgs/msg/String", lambda m: got.append(m.data))
        assert s.subs[0].key == "2/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
        assert s.tokens[-1].key == DESIGN_MS_LISTENER.replace("/0/10/MS/", "/0/1/MS/")
        hi = bytes.fromhex("00010000 03000000 686900")
        s.subs[0].callback(_sample(hi, positional(1, time.time_ns(), GID)))
        s.subs[0].callback(_sample(hi, labelled(2, time.time_ns(), GID)))
        s.subs[0].callback(_sample(hi, b"not an attachment"))
        s.subs[0].callback(_sample(b"\x00\x01", None))
        assert got == ["hi", "hi"] and (sub.received, sub.dropped) == (2, 2)

    def test_bridge_wire(self, msgs: Messages) -> None:
        s = FakeSession("ab")
        node = Ros2Node(s, "n", "/bot1", 0, wire="bridge")
        pub = node.publisher("/bot1/cmd_vel", "geometry_msgs/msg/Twist")
        node.subscribe("/bot1/odom", "nav_msgs/msg/Odometry", lambda m: None)
        pub.publish(msgs.twist(1.0, 0.0))
        assert s.tokens == [] and node.token_key == "" and node.graph() == []
        assert (s.pubs[0].key, s.subs[0].key) == ("bot1/cmd_vel", "bot1/odom")
        assert s.pubs[0].puts == [(b"\x00\x01\x00\x00" + struct.pack("<6d", 1, 0, 0, 0, 0, 0), None)]

    def test_graph(self) -> None:
        # this node's own publisher of /chatter (another type) does not count as a publisher of it
        own = DESIGN_MP_TALKER.replace(TALKER_ZID, LISTENER_ZID).replace("String_", "Bool_")
        graph = (DESIGN_NN_LISTENER, DESIGN_MS_LISTENER, DESIGN_MP_TALKER, own, "0/x")
        s = FakeSession(LISTENER_ZID, graph=graph)
        node = Ros2Node(s, "listener", "/", 2)
        assert [t.kind for t in node.graph()] == ["NN", "MS", "MP", "MP"]
        assert s.gets[-1] == "@ros2_lv/2/**"
        assert node.publishers_of("/chatter") == {"std_msgs/msg/String"}
        assert node.publishers_of("/other") == set()


# -- 11. cross-check with zenoh-ros2-sdk 0.1.8 -----------------------------------------------------

# The standard field lines of ros2/common_interfaces (and rcl_interfaces' builtin_interfaces), Jazzy,
# comments and constants dropped: zenoh-ros2-sdk hashes .msg text, which it otherwise clones from git.
MSG_DEFS = {
    "std_msgs/msg/String": "string data\n",
    "geometry_msgs/msg/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Twist": "Vector3 linear\nVector3 angular\n",
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/msg/TwistStamped": "std_msgs/Header header\nTwist twist\n",
    "sensor_msgs/msg/LaserScan": (
        "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n"
        "float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n"
        "float32[] ranges\nfloat32[] intensities\n"
    ),
}
MSG_DEPS = {
    "std_msgs/msg/String": (),
    "geometry_msgs/msg/Twist": ("geometry_msgs/msg/Vector3",),
    "geometry_msgs/msg/TwistStamped": (
        "std_msgs/msg/Header",
        "builtin_interfaces/msg/Time",
        "geometry_msgs/msg/Twist",
        "geometry_msgs/msg/Vector3",
    ),
    "sensor_msgs/msg/LaserScan": ("std_msgs/msg/Header", "builtin_interfaces/msg/Time"),
}
SDK_ALIAS = "_zenoh_ros2_sdk_leaves"


@pytest.fixture(scope="module")
def sdk() -> Any:
    """zenoh-ros2-sdk's stdlib-only modules (keyexpr, entity, attachment, qos, utils).

    Its package ``__init__`` imports json5 and GitPython (for its session and .msg cache), which a
    ``--no-deps`` install leaves out, so ``pytest.importorskip("zenoh_ros2_sdk")`` would skip here
    although the code under comparison is present. The modules are loaded under a private package name
    instead (``zenoh_ros2_sdk`` itself stays unimported); absent the distribution, the class skips.
    """
    spec = importlib.util.find_spec("zenoh_ros2_sdk")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("zenoh-ros2-sdk is not installed (pip install --no-deps zenoh-ros2-sdk==0.1.8)")
    if SDK_ALIAS not in sys.modules:
        pkg = types.ModuleType(SDK_ALIAS)
        pkg.__path__ = list(spec.submodule_search_locations)
        sys.modules[SDK_ALIAS] = pkg
    mods = ("keyexpr", "entity", "attachment", "qos", "utils")
    return types.SimpleNamespace(**{m: importlib.import_module(f"{SDK_ALIAS}.{m}") for m in mods})


class TestZenohRos2Sdk:
    """Ours against an independent implementation, where both claim rmw_zenoh's format."""

    @pytest.mark.parametrize(
        ("domain", "topic", "type_name"),
        [
            (0, "/chatter", "std_msgs/msg/String"),
            (0, "/robot1/chatter", "std_msgs/msg/String"),
            (3, "/cmd_vel", "geometry_msgs/msg/Twist"),
            (232, "/bot1/base/scan", "sensor_msgs/msg/LaserScan"),
        ],
    )
    def test_topic_key(self, sdk: Any, msgs: Messages, domain: int, topic: str, type_name: str) -> None:
        t = msgs.type(type_name)
        assert sdk.utils.ros2_to_dds_type(type_name) == t.dds_name
        assert keys.topic_key(domain, topic, t) == sdk.keyexpr.topic_keyexpr(
            domain, topic, t.dds_name, t.hash
        )

    @pytest.mark.parametrize("type_name", sorted(MSG_DEPS))
    def test_type_hash(self, sdk: Any, msgs: Messages, type_name: str) -> None:
        deps = {d: MSG_DEFS[d] for d in MSG_DEPS[type_name]}
        theirs = sdk.utils.compute_type_hash_from_msg(type_name, MSG_DEFS[type_name], deps)
        assert theirs == msgs.type(type_name).hash == "RIHS01_" + RIHS01[type_name]

    @pytest.mark.parametrize(("ns", "name", "node_id"), [("/", "listener", 0), ("/robot1", "anyuser", 3)])
    def test_node_token(self, sdk: Any, ns: str, name: str, node_id: int) -> None:
        # default enclave only: the SDK writes a non-default enclave unmangled
        node = sdk.entity.NodeEntity(
            domain_id=2, session_id=LISTENER_ZID, node_id=node_id, node_name=name, namespace=ns
        )
        assert keys.node_token(2, LISTENER_ZID, node_id, ns, name) == sdk.keyexpr.node_liveliness_keyexpr(
            node
        )

    @pytest.mark.parametrize(
        ("kind", "ns", "topic", "type_name"),
        [
            ("MS", "/", "/chatter", "std_msgs/msg/String"),
            ("MP", "/", "/chatter", "std_msgs/msg/String"),
            ("MP", "/robot1", "/robot1/cmd_vel", "geometry_msgs/msg/Twist"),
            ("MS", "/robot1", "/scan", "sensor_msgs/msg/LaserScan"),
        ],
    )
    def test_entity_token(
        self, sdk: Any, msgs: Messages, kind: str, ns: str, topic: str, type_name: str
    ) -> None:
        t = msgs.type(type_name)
        node = sdk.entity.NodeEntity(
            domain_id=0, session_id=TALKER_ZID, node_id=0, node_name="n", namespace=ns
        )
        ep = sdk.entity.EndpointEntity(
            node=node,
            entity_id=10,
            kind=sdk.entity.EntityKind(kind),
            name=topic,
            dds_type_name=t.dds_name,
            type_hash=t.hash,
            qos=sdk.qos.QosProfile().encode(),  # the SDK's default: RELIABLE, VOLATILE, KEEP_LAST 10
        )
        ours = keys.entity_token(0, TALKER_ZID, 0, 10, kind, ns, "n", topic, t, Qos())  # type: ignore[arg-type]
        assert ours == sdk.keyexpr.endpoint_liveliness_keyexpr(ep)

    def test_design_doc_token(self, sdk: Any) -> None:
        node = sdk.entity.NodeEntity(domain_id=2, session_id=LISTENER_ZID, node_id=0, node_name="listener")
        ep = sdk.entity.EndpointEntity(
            node,
            10,
            sdk.entity.EntityKind.SUBSCRIPTION,
            "/chatter",
            "std_msgs::msg::dds_::String_",
            STRING_HASH,
            sdk.qos.QosProfile().encode(),
        )
        # the SDK agrees with the doc too
        assert sdk.keyexpr.endpoint_liveliness_keyexpr(ep) == DESIGN_MS_LISTENER

    @pytest.mark.parametrize(
        ("ours", "kw"),
        [
            (Qos(), {}),
            (Qos(reliable=False), {"reliability": "BEST_EFFORT"}),
            (Qos(transient_local=True), {"durability": "TRANSIENT_LOCAL"}),
            (Qos(reliable=False, depth=5), {"reliability": "BEST_EFFORT", "history_depth": 5}),
        ],
    )
    def test_qos(self, sdk: Any, ours: Qos, kw: dict[str, Any]) -> None:
        q = sdk.qos
        enums = {"reliability": q.QosReliability, "durability": q.QosDurability}
        profile = q.QosProfile(**{k: enums[k][v] if k in enums else v for k, v in kw.items()})
        assert ours.token() == profile.encode()
        back = q.QosProfile.decode(ours.token())
        assert (back.reliability, back.durability, back.history_depth) == (
            profile.reliability,
            profile.durability,
            ours.depth,
        )

    def test_qos_depth_42_differs_harmlessly(self, sdk: Any) -> None:
        # rmw_zenoh elides its default depth 42 (we do); the SDK always writes the depth. Both parse.
        assert Qos(depth=42).token() == "::,:,:,:,,"
        assert sdk.qos.QosProfile(history_depth=42).encode() == "::,42:,:,:,,"
        rmw_parts(sdk.qos.QosProfile(history_depth=42).encode())

    @pytest.mark.parametrize("seq", [0, 1, 2**40])
    def test_attachment(self, sdk: Any, seq: int) -> None:
        gid = keys.gid_of(DESIGN_MP_TALKER)
        theirs = sdk.attachment.Attachment(sequence_id=seq, timestamp_ns=TS_NS, gid=gid).to_bytes()
        assert keys.encode_attachment(seq, TS_NS, gid) == theirs
        assert keys.decode_attachment(theirs) == (seq, TS_NS, gid)
        back = sdk.attachment.Attachment.from_bytes(keys.encode_attachment(seq, TS_NS, gid))
        assert (back.sequence_id, back.timestamp_ns, back.gid) == (seq, TS_NS, gid)
