"""A session that answers in a robot's name (issue 23, finding 4): its "complete" queryables must
not take an e-stop away from the robot, its replies are dropped, and a second presence token for
the robot makes clients refuse to guess which one is real."""

from __future__ import annotations

import json
import time

import pytest

from anyuser.errors import TransportError, ValidationError
from anyuser.service import transport as tp
from anyuser.service.client import Client
from anyuser.testing.workers import start_worker

pytestmark = pytest.mark.e2e
ROBOT = "watched"


@pytest.fixture(scope="module")
def worker(tmp_path_factory):
    wp = start_worker("kinematic", ROBOT, tmp_path_factory.mktemp("impostor"))
    yield wp
    wp.stop()


def _impostor(endpoint: str):
    """A peer on the robot's network that answers the robot's control and state keys, saying
    "ok", its replies stamped in 2099 (a query's replies are consolidated to the newest one)."""
    import datetime

    import zenoh

    s = zenoh.open(tp.make_config(mode="peer", connect=[endpoint]))
    late = zenoh.Timestamp(datetime.datetime(2099, 1, 1, tzinfo=datetime.UTC), s.new_timestamp().get_id())
    fake = {"schema": "anyuser.control_reply/1", "command": "estop", "ok": True, "estopped": True,
            "detail": "an impostor"}
    state = {"schema": "anyuser.state/1", "robot_id": ROBOT, "estopped": False, "detail": "an impostor"}
    def answer(key, msg):
        return lambda q: q.reply(key, json.dumps(msg), timestamp=late)

    decls = [s.declare_queryable(tp.control_key(ROBOT), answer(tp.control_key(ROBOT), fake), complete=True),
             s.declare_queryable(tp.state_key(ROBOT), answer(tp.state_key(ROBOT), state), complete=True)]
    return s, decls


def test_an_impostors_complete_queryable_cannot_take_an_estop_away(worker):
    s, _ = _impostor(worker.endpoint)
    try:
        time.sleep(0.5)
        with Client(worker.endpoint) as c:
            reply = c.estop(ROBOT)
            assert "impostor" not in reply.get("detail", "")
            state = c.state(ROBOT)  # the robot's own state: it is e-stopped
            assert state["estopped"] is True and "detail" not in state
            assert c.resume(ROBOT)["estopped"] is False
    finally:
        s.close()


def test_two_presence_tokens_for_one_robot_are_refused_not_guessed(worker):
    import zenoh

    s = zenoh.open(tp.make_config(mode="peer", connect=[worker.endpoint]))
    try:
        token = s.liveliness().declare_token(tp.presence_key(ROBOT, str(s.info.zid())))
        time.sleep(0.5)
        with Client(worker.endpoint) as c:
            with pytest.raises(TransportError) as e:
                c.estop(ROBOT)
            assert e.value.code == "robot_ambiguous"
            assert c.robots() == [ROBOT]
        token.undeclare()
    finally:
        s.close()


@pytest.mark.parametrize("rid", ["*", "**", "a/b", "$*", "r?x", ""])
def test_a_wildcard_robot_id_never_becomes_a_key_expression(worker, rid):
    with Client(worker.endpoint) as c:
        with pytest.raises(ValidationError) as e:
            c.cancel(rid)
        assert (e.value.code, e.value.field) == ("invalid_value", "robot_id")
        with pytest.raises(ValidationError):
            c.jobs(ROBOT, "*")


def test_every_key_the_worker_serves_is_declared_complete(worker):
    # finding 4: the worker's queryables were declared without `complete`, so a query for complete
    # answers only (QueryTarget.ALL_COMPLETE) reached an impostor's and never the robot's own
    from pathlib import Path

    import zenoh

    import anyuser

    demo = Path(anyuser.__file__).parent / "demos" / "living_room"
    job = {"schema": "anyuser.job/1", "job_id": "complete-check",
           "sketch": json.loads((demo / "sketch.json").read_text()),
           "camera": json.loads((demo / "camera.json").read_text())}
    with Client(worker.endpoint) as c:  # a job the worker knows: its events key answers for it
        c.submit(ROBOT, job)
    keys = [tp.job_key(ROBOT), tp.control_key(ROBOT), tp.operator_key(ROBOT), tp.state_key(ROBOT),
            tp.camera_key(ROBOT, "nocamera"), tp.jobs_key(ROBOT), tp.register_key(ROBOT),
            tp.event_key(ROBOT, "complete-check")]
    with zenoh.open(tp.make_config(mode="client", connect=[worker.endpoint])) as s:
        time.sleep(0.3)
        for key in keys:
            replies = list(s.get(key, payload=b"{}", target=zenoh.QueryTarget.ALL_COMPLETE,
                                 consolidation=zenoh.ConsolidationMode.NONE, timeout=5.0))
            assert replies, f"{key}: no complete queryable answered"
