"""The robot's answers to small queries may be dropped on a congested link, never waited on
(issue 23): a worker that waited to answer a state query over a link that had just gone down
answered nobody else meanwhile, and a STOP after a blackout got through up to 1.07 s late."""

from __future__ import annotations

import pytest

from anyuser.service import transport as tp
from anyuser.service.client import Client
from anyuser.testing.workers import start_worker

pytestmark = pytest.mark.e2e
ROBOT = "qos"


@pytest.fixture(scope="module")
def worker(tmp_path_factory):
    wp = start_worker("kinematic", ROBOT, tmp_path_factory.mktemp("qos"))
    yield wp
    wp.stop()


def test_small_answers_go_with_drop_and_bulk_ones_are_waited_for(worker):
    import zenoh

    with Client(worker.endpoint) as c:
        (small,) = c._replies(ROBOT, tp.state_key(ROBOT), small=True, first=True)
        (bulk,) = c._replies(ROBOT, tp.state_key(ROBOT), small=False, first=True)
        (stop,) = c._replies(ROBOT, tp.jobs_key(ROBOT), urgent=True, first=True)
        # (a reply goes with its query's congestion control)
        assert small.ok.congestion_control == zenoh.CongestionControl.DROP
        assert stop.ok.congestion_control == zenoh.CongestionControl.DROP
        assert bulk.ok.congestion_control == zenoh.CongestionControl.BLOCK
        assert c.state(ROBOT)["robot_id"] == ROBOT  # (state, jobs and commands ask small)
