"""Services and actions on the rmw_zenoh wire, against what others wrote.

Fixtures: rmw_zenoh's ``docs/design.md`` (the ``add_two_ints`` service key and its server's
liveliness token); an independent rmw_zenoh client's test fixtures (the five keys and type hashes
of ``example_interfaces/action/Fibonacci`` on Jazzy: send_goal, get_result, cancel_goal, feedback,
status); zenoh-ros2-sdk 0.1.8's service-hash computation. Then a server and a client of ours on
loopback: the call's attachment, the reply's, a malformed request, the action's goal life cycle.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import threading
import time
import types
from typing import Any

import numpy as np
import pytest
import zenoh
from anyuser_robot_ros2 import actions, interfaces, keys
from anyuser_robot_ros2.messages import Messages, zero
from anyuser_robot_ros2.node import Ros2Node, zenoh_config
from anyuser_robot_ros2.services import ServiceClient, ServiceServer, ServiceTimeout

from anyuser.testing.workers import free_port

ADD_TWO_INTS = "example_interfaces/srv/AddTwoInts"
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
FIBONACCI = "example_interfaces/action/Fibonacci"
FIBONACCI_TEXT = "int32 order\n---\nint32[] sequence\n---\nint32[] sequence\n"
FIBONACCI_HASHES = {  # role → (type, RIHS01), Jazzy
    "send_goal": (f"{FIBONACCI}_SendGoal",
                  "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557"),
    "get_result": (f"{FIBONACCI}_GetResult",
                   "RIHS01_1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57"),
    "cancel_goal": ("action_msgs/srv/CancelGoal",
                    "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"),
    "feedback": (f"{FIBONACCI}_FeedbackMessage",
                 "RIHS01_c1de71afd52e49a89c53d8262366884185bc0a02f78ce051c4e46b0a7fe59bb2"),
    "status": ("action_msgs/msg/GoalStatusArray",
               "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e"),
}
FIBONACCI_DDS = {
    "send_goal": "example_interfaces::action::dds_::Fibonacci_SendGoal_",
    "get_result": "example_interfaces::action::dds_::Fibonacci_GetResult_",
    "cancel_goal": "action_msgs::srv::dds_::CancelGoal_",
    "feedback": "example_interfaces::action::dds_::Fibonacci_FeedbackMessage_",
    "status": "action_msgs::msg::dds_::GoalStatusArray_",
}


@pytest.fixture(scope="module")
def msgs() -> Messages:
    m = Messages("jazzy")
    interfaces.install(m.store, interfaces.service_texts(ADD_TWO_INTS, "int64 a\nint64 b", "int64 sum")
                       | interfaces.action_texts(FIBONACCI, FIBONACCI_TEXT))
    return m


class TestDocumented:
    def test_the_design_documents_service_key(self, msgs: Messages) -> None:
        t = msgs.type(ADD_TWO_INTS)
        assert t.hash == ADD_TWO_INTS_HASH
        assert keys.topic_key(2, "/add_two_ints", t) == (
            "2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/" + ADD_TWO_INTS_HASH)

    def test_the_design_documents_service_server_token(self, msgs: Messages) -> None:
        token = keys.entity_token(0, "f1eec80b0794deb18ff9ee5a0182029d", 0, 10, "SS", "/",
                                  "simple_service_server", "/add_two_ints", msgs.type(ADD_TWO_INTS),
                                  keys.Qos(depth=10))
        assert token == ("@ros2_lv/0/f1eec80b0794deb18ff9ee5a0182029d/0/10/SS/%/%/simple_service_server/"
                         "%add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/" + ADD_TWO_INTS_HASH
                         + "/::,10:,:,:,,")

    @pytest.mark.parametrize("role", sorted(FIBONACCI_HASHES))
    def test_an_independent_clients_fibonacci_action_keys(self, msgs: Messages, role: str) -> None:
        type_name, want = FIBONACCI_HASHES[role]
        t = msgs.type(type_name)
        assert (t.dds_name, t.hash) == (FIBONACCI_DDS[role], want)
        assert keys.topic_key(123, actions.role("/e2e_srv/fibonacci", role), t) == (
            f"123/e2e_srv/fibonacci/_action/{role}/{FIBONACCI_DDS[role]}/{want}")

    def test_rosbags_char_is_hashed_as_rosidl_reads_it(self, msgs: Messages) -> None:
        # ServiceEventInfo's client_gid is char[16]; rosidl maps .msg char to uint8, and only so does the
        # documented service hash come out (the mend is what the test above rests on)
        fields = dict(msgs.store.fielddefs["service_msgs/msg/ServiceEventInfo"][1])
        assert "uint8" in repr(fields["client_gid"]) and "char" not in repr(fields["client_gid"])


@pytest.fixture(scope="module")
def sdk() -> Any:
    spec = importlib.util.find_spec("zenoh_ros2_sdk")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("zenoh-ros2-sdk is not installed (pip install --no-deps zenoh-ros2-sdk==0.1.8)")
    alias = "_zenoh_ros2_sdk_leaves"  # its package __init__ needs what a --no-deps install leaves out
    if alias not in sys.modules:
        pkg = types.ModuleType(alias)
        pkg.__path__ = list(spec.submodule_search_locations)
        sys.modules[alias] = pkg
    return importlib.import_module(f"{alias}.utils")


class TestZenohRos2SdkServices:
    def test_add_two_ints(self, sdk: Any, msgs: Messages) -> None:
        assert sdk.compute_service_type_hash(ADD_TWO_INTS, "int64 a\nint64 b", "int64 sum") == \
            msgs.type(ADD_TWO_INTS).hash

    def test_cancel_goal(self, sdk: Any, msgs: Messages) -> None:
        deps = {"action_msgs/msg/GoalInfo":
                "unique_identifier_msgs/UUID goal_id\nbuiltin_interfaces/Time stamp",
                "unique_identifier_msgs/msg/UUID": "uint8[16] uuid",
                "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec"}
        request, response = interfaces.sections(
            (interfaces.files(interfaces.__package__) / "action_msgs__srv__CancelGoal.srv").read_text())
        theirs = sdk.compute_service_type_hash("action_msgs/srv/CancelGoal",
                                               request.replace("GoalInfo", "action_msgs/GoalInfo"),
                                               response.replace("GoalInfo", "action_msgs/GoalInfo"), deps)
        assert theirs == msgs.type("action_msgs/srv/CancelGoal").hash == FIBONACCI_HASHES["cancel_goal"][1]


@pytest.fixture
def pair():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    s1 = zenoh.open(zenoh_config(listen=[endpoint]))
    s2 = zenoh.open(zenoh_config(connect=[endpoint]))
    a, b = Ros2Node(s1, "server_node"), Ros2Node(s2, "client_node")
    interfaces.install(a.msgs.store, interfaces.service_texts(ADD_TWO_INTS, "int64 a\nint64 b", "int64 sum"))
    yield a, b
    b.close()
    a.close()
    s2.close()
    s1.close()


class TestLoopback:
    def test_a_call_carries_the_clients_attachment_and_the_reply_the_request_s(self, pair) -> None:
        a, b = pair
        seen = []

        def add(req):
            seen.append((req.seq, req.client_gid))
            req.reply(a.msgs.new(f"{ADD_TWO_INTS}_Response", sum=req.msg.a + req.msg.b))

        a.add_part(ServiceServer(a, "/add_two_ints", ADD_TWO_INTS, add))
        client = b.add_part(ServiceClient(b, "/add_two_ints", ADD_TWO_INTS))
        time.sleep(0.3)
        assert client.server_hashes() == {ADD_TWO_INTS_HASH}
        for k in (1, 2):
            assert client.call(client.new_request(a=k, b=40), 2.0).sum == 40 + k
        assert seen == [(1, client.gid), (2, client.gid)]
        # the raw reply: the request's sequence number and the client's GID come back attached
        att = keys.encode_attachment(7, time.time_ns(), client.gid)
        reply = next(iter(b.session.get(client.key, payload=b.msgs.encode(client.new_request(a=1, b=1)),
                                        attachment=att, timeout=2.0)))
        seq, _, gid = keys.decode_attachment(reply.ok.attachment.to_bytes())
        assert (seq, gid) == (7, client.gid)

    def test_a_malformed_request_is_answered_with_an_error_not_a_hang(self, pair) -> None:
        a, b = pair
        a.add_part(ServiceServer(a, "/add_two_ints", ADD_TWO_INTS, lambda req: None))
        time.sleep(0.3)
        key = keys.topic_key(0, "/add_two_ints", b.msgs.type(ADD_TWO_INTS))
        t0 = time.monotonic()
        reply = next(iter(b.session.get(key, payload=b"\x00\x01", timeout=2.0)))
        assert reply.err is not None and b"malformed" in reply.err.payload.to_bytes()
        assert time.monotonic() - t0 < 1.0

    def test_no_server_is_a_named_timeout(self, pair) -> None:
        _, b = pair
        client = b.add_part(ServiceClient(b, "/nobody", ADD_TWO_INTS))
        with pytest.raises(ServiceTimeout) as e:
            client.call(client.new_request(a=1, b=2), 0.3)
        assert e.value.code == "service_timeout" and e.value.field == "/nobody"

    def test_an_action_goal_runs_is_cancelled_and_reports_its_status(self, pair) -> None:
        a, b = pair
        fjt = "control_msgs/action/FollowJointTrajectory"
        statuses: list[list[int]] = []
        release = threading.Event()

        def execute(goal):
            while not goal.cancel.is_set() and not release.is_set():
                time.sleep(0.01)
            if goal.cancel.is_set():
                return actions.CANCELED, None
            return actions.SUCCEEDED, zero(a.msgs, f"{fjt}_Result", error_string="done")

        actions.ActionServer(a, "/arm/fjt", fjt, execute,
                             lambda g: None if g.trajectory.joint_names else "none")
        b.subscribe("/arm/fjt/_action/status", actions.STATUS_TYPE,
                    lambda m: statuses.append([s.status for s in m.status_list]))
        client = actions.ActionClient(b, "/arm/fjt", fjt)
        time.sleep(0.3)
        goal = zero(b.msgs, f"{fjt}_Goal",
                    trajectory=zero(b.msgs, "trajectory_msgs/msg/JointTrajectory", joint_names=["j"]))
        first = client.send(goal)
        pending = client.result_later(first, 5.0)
        time.sleep(0.1)
        assert client.cancel(first) == 0
        assert pending.done.wait(3.0) and pending.status == actions.CANCELED
        assert client.cancel(first) == 3  # ERROR_GOAL_TERMINATED
        assert client.cancel(b"\x01" * 16) == 2  # ERROR_UNKNOWN_GOAL_ID
        release.set()
        second = client.send(goal)
        status, result = client.result(second, 5.0)
        assert status == actions.SUCCEEDED and result.error_string == "done"
        assert client.result(b"\x02" * 16, 2.0)[0] == actions.UNKNOWN
        with pytest.raises(actions.GoalRejected):
            client.send(zero(b.msgs, f"{fjt}_Goal"))
        time.sleep(0.2)
        flat = [s for row in statuses for s in row]
        assert {actions.EXECUTING, actions.CANCELING, actions.CANCELED, actions.SUCCEEDED} <= set(flat)
        assert bytes(np.asarray(first)) != bytes(np.asarray(second))
