"""ROS 2 actions on Zenoh: three services and two topics under ``<action>/_action/``.

As rcl_action composes them (and rmw_zenoh carries them like any service or topic):
``send_goal`` (``<Action>_SendGoal``), ``get_result`` (``<Action>_GetResult``: the server answers
when the goal ends), ``cancel_goal`` (``action_msgs/srv/CancelGoal``), ``feedback``
(``<Action>_FeedbackMessage``) and ``status`` (``action_msgs/msg/GoalStatusArray``).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from anyuser.errors import ExecutionError
from anyuser_robot_ros2.keys import Qos
from anyuser_robot_ros2.messages import zero
from anyuser_robot_ros2.node import Ros2Node
from anyuser_robot_ros2.services import Request, ServiceClient, ServiceServer

log = logging.getLogger(__name__)

# action_msgs/msg/GoalStatus
UNKNOWN, ACCEPTED, EXECUTING, CANCELING, SUCCEEDED, CANCELED, ABORTED = range(7)
STATUS_NAMES = ("unknown", "accepted", "executing", "canceling", "succeeded", "canceled", "aborted")
TERMINAL = (SUCCEEDED, CANCELED, ABORTED)
CANCEL_TYPE = "action_msgs/srv/CancelGoal"
STATUS_TYPE = "action_msgs/msg/GoalStatusArray"
STATUS_QOS = Qos(transient_local=True, depth=1)  # rcl_action's status topic


class GoalRejected(ExecutionError):
    """The action server did not accept the goal."""

    code = "goal_rejected"


def role(action: str, part: str) -> str:
    """``/arm/fjt`` + ``send_goal`` → ``/arm/fjt/_action/send_goal``."""
    return f"{action.rstrip('/')}/_action/{part}"


def new_goal_id() -> bytes:
    return os.urandom(16)


def uuid(msgs: Any, goal_id: bytes) -> Any:
    """A unique_identifier_msgs/msg/UUID of 16 bytes."""
    return msgs.new("unique_identifier_msgs/msg/UUID", uuid=np.frombuffer(goal_id, np.uint8).copy())


def goal_info(msgs: Any, goal_id: bytes, stamp_s: float) -> Any:
    return msgs.new("action_msgs/msg/GoalInfo", goal_id=uuid(msgs, goal_id), stamp=msgs.stamp(stamp_s))


class ActionClient:
    """A client of action ``name`` of type ``action_type`` (``control_msgs/action/FollowJointTrajectory``).

    Args:
        node: The node it belongs to.
        feedback: Called with each ``<Action>_FeedbackMessage`` (Zenoh's thread).
    """

    def __init__(self, node: Ros2Node, name: str, action_type: str,
                 feedback: Callable[[Any], None] | None = None):
        self.node, self.name, self.type = node, name, action_type
        self.send_goal = node.add_part(ServiceClient(node, role(name, "send_goal"),
                                                     f"{action_type}_SendGoal"))
        self.get_result = node.add_part(ServiceClient(node, role(name, "get_result"),
                                                      f"{action_type}_GetResult"))
        self.cancel_goal = node.add_part(ServiceClient(node, role(name, "cancel_goal"), CANCEL_TYPE))
        if feedback is not None:
            node.subscribe(role(name, "feedback"), f"{action_type}_FeedbackMessage", feedback)

    def _uuid(self, goal_id: bytes) -> Any:
        return uuid(self.node.msgs, goal_id)

    def send(self, goal: Any, timeout_s: float = 5.0) -> bytes:
        """Send ``goal`` (an ``<Action>_Goal``); its id once accepted.

        Raises:
            GoalRejected: The server refused it.
            ServiceTimeout: No server answered.
        """
        goal_id = new_goal_id()
        req = self.send_goal.new_request(goal_id=self._uuid(goal_id), goal=goal)
        resp = self.send_goal.call(req, timeout_s)
        if not resp.accepted:
            raise GoalRejected(f"{self.name}: the action server rejected the goal", field=self.name)
        return goal_id

    def result(self, goal_id: bytes, timeout_s: float) -> tuple[int, Any]:
        """(final status, ``<Action>_Result``) once the goal ends; waits up to ``timeout_s``."""
        resp = self.get_result.call(self.get_result.new_request(goal_id=self._uuid(goal_id)), timeout_s)
        return int(resp.status), resp.result

    def result_later(self, goal_id: bytes, timeout_s: float) -> PendingResult:
        """:meth:`result` on a thread of its own: the caller goes on (watching for a halt)."""
        pending = PendingResult()

        def wait() -> None:
            try:
                pending.status, pending.result = self.result(goal_id, timeout_s)
            except Exception as exc:
                pending.error = exc
            pending.done.set()

        threading.Thread(target=wait, name=f"result {self.name}", daemon=True).start()
        return pending

    def cancel(self, goal_id: bytes, timeout_s: float = 2.0) -> int:
        """Ask the server to cancel a goal; its return code (0: canceling)."""
        m = self.node.msgs
        info = goal_info(m, goal_id, 0.0)
        return int(self.cancel_goal.call(self.cancel_goal.new_request(goal_info=info), timeout_s).return_code)

    def server_hashes(self) -> set[str]:
        """The SendGoal type hashes the graph's servers of this action announce."""
        return self.send_goal.server_hashes()


@dataclass
class PendingResult:
    done: threading.Event = field(default_factory=threading.Event)
    status: int = UNKNOWN
    result: Any = None
    error: BaseException | None = None


@dataclass
class Goal:
    """An accepted goal as the server holds it."""

    goal_id: bytes
    msg: Any
    accepted_s: float
    status: int = ACCEPTED
    result: Any = None
    cancel: threading.Event = field(default_factory=threading.Event)
    ended: threading.Event = field(default_factory=threading.Event)


class ActionServer:
    """An action server: ``execute(goal)`` runs on a thread of its own per accepted goal and returns
    (status, ``<Action>_Result``); it should watch ``goal.cancel``. ``accept(goal_msg)`` returns
    None to accept, else why not (the goal is then rejected)."""

    def __init__(self, node: Ros2Node, name: str, action_type: str,
                 execute: Callable[[Goal], tuple[int, Any]], accept: Callable[[Any], str | None]):
        self.node, self.name, self.type = node, name, action_type
        self._execute, self._accept = execute, accept
        self.goals: dict[bytes, Goal] = {}
        self.rejections: list[str] = []
        self._lock = threading.Lock()
        self._status = node.publisher(role(name, "status"), STATUS_TYPE, STATUS_QOS)
        self._feedback = node.publisher(role(name, "feedback"), f"{action_type}_FeedbackMessage")
        node.add_part(ServiceServer(node, role(name, "send_goal"), f"{action_type}_SendGoal", self._on_goal))
        node.add_part(ServiceServer(node, role(name, "get_result"), f"{action_type}_GetResult",
                                    self._on_result))
        node.add_part(ServiceServer(node, role(name, "cancel_goal"), CANCEL_TYPE, self._on_cancel))

    def _on_goal(self, req: Request) -> None:
        m = self.node.msgs
        goal_id = bytes(np.asarray(req.msg.goal_id.uuid, np.uint8))
        why = self._accept(req.msg.goal)
        now = time.time()
        resp = m.new(f"{self.type}_SendGoal_Response", accepted=why is None, stamp=m.stamp(now))
        if why is not None:
            self.rejections.append(why)
            log.info("%s: goal rejected: %s", self.name, why)
            req.reply(resp)
            return
        goal = Goal(goal_id, req.msg.goal, now)
        with self._lock:
            self.goals[goal_id] = goal
            del_old = [k for k, g in self.goals.items() if g.ended.is_set() and now - g.accepted_s > 900]
            for k in del_old:  # results are kept 15 min (rcl_action's default result timeout)
                del self.goals[k]
        req.reply(resp)
        self._set(goal, EXECUTING)
        threading.Thread(target=self._run, args=(goal,), name=f"goal {self.name}", daemon=True).start()

    def _run(self, goal: Goal) -> None:
        try:
            status, result = self._execute(goal)
        except Exception:
            log.exception("%s: the goal's execution failed", self.name)
            status, result = ABORTED, None
        goal.result = result if result is not None else zero(self.node.msgs, f"{self.type}_Result")
        self._set(goal, status)
        goal.ended.set()

    def _on_result(self, req: Request) -> None:
        m = self.node.msgs
        goal = self.goals.get(bytes(np.asarray(req.msg.goal_id.uuid, np.uint8)))
        if goal is None:
            req.reply(m.new(f"{self.type}_GetResult_Response", status=UNKNOWN,
                            result=zero(m, f"{self.type}_Result")))
            return

        def answer() -> None:  # rcl_action answers when the goal ends, however long that is
            goal.ended.wait()
            req.reply(m.new(f"{self.type}_GetResult_Response", status=goal.status, result=goal.result))

        threading.Thread(target=answer, name=f"result {self.name}", daemon=True).start()

    def _on_cancel(self, req: Request) -> None:
        m = self.node.msgs
        info = req.msg.goal_info
        goal_id = bytes(np.asarray(info.goal_id.uuid, np.uint8))
        stamp = info.stamp.sec + info.stamp.nanosec * 1e-9
        with self._lock:
            if any(goal_id):
                picked = [self.goals[goal_id]] if goal_id in self.goals else []
            else:  # a zero id: every goal (accepted at or before the stamp, when one is given)
                picked = [g for g in self.goals.values() if not stamp or g.accepted_s <= stamp]
        live = [g for g in picked if not g.ended.is_set()]
        for g in live:
            g.cancel.set()
            self._set(g, CANCELING)
        code = 0 if live else 3 if picked else 2  # ERROR_NONE, ERROR_GOAL_TERMINATED, ERROR_UNKNOWN_GOAL_ID
        infos = [goal_info(m, g.goal_id, g.accepted_s) for g in live]
        req.reply(m.new(f"{CANCEL_TYPE}_Response", return_code=code, goals_canceling=infos))

    def publish_feedback(self, goal: Goal, feedback: Any) -> None:
        m = self.node.msgs
        self._feedback.publish(m.new(f"{self.type}_FeedbackMessage", goal_id=uuid(m, goal.goal_id),
                                     feedback=feedback))

    def _set(self, goal: Goal, status: int) -> None:
        m = self.node.msgs
        goal.status = status
        with self._lock:
            goals = list(self.goals.values())
        self._status.publish(m.new(STATUS_TYPE, status_list=[
            m.new("action_msgs/msg/GoalStatus", status=g.status,
                  goal_info=goal_info(m, g.goal_id, g.accepted_s)) for g in goals]))
