"""A queued job's photo gone by the time it runs (a restart, newer photos): the job fails saying so,
and is never grounded through another camera, or this one as it moved since."""

from __future__ import annotations

import json

from anyuser.plugins import get_catalog
from anyuser.service.jobrun import execute
from anyuser.service.journal import Journal
from anyuser.testing.kinematic import KinematicRobot


class _Host:
    id = "k"
    record_dir = None
    stopping = False
    estopped = False

    def __init__(self, journal):
        self.catalog = get_catalog()
        self.spec = self.catalog.robot("kinematic")
        self.journal, self.robot, self.events = journal, KinematicRobot((1.0, 1.0, 0.0)), []
        self.policy_options: dict = {}

    def emit(self, job_id, kind, **data):
        self.events.append((kind, data))

    def pose_now(self):
        return self.robot.pose().to_list()

    def should_stop(self):
        return False

    def parsed_job(self, job_id):
        return None

    def estop_halted(self):
        return None

    def snapshot(self, photo_id):
        return None  # no longer kept

    def register_photo(self, image, photo_id, camera=None):
        raise AssertionError("not a registration")


def test_a_job_whose_photo_is_gone_fails_saying_so_and_nothing_moves():
    journal = Journal(":memory:", "k")
    job = {"schema": "anyuser.job/1", "job_id": "late",
           "sketch": {"schema": "anyuser.sketch/1", "width": 640, "height": 480,
                      "strokes": [[[100, 400], [500, 400]]]},
           "snapshot": {"camera": "room", "id": "photo-7"}}
    journal.accept("late", json.dumps(job).encode(), 0)
    host = _Host(journal)
    execute(host, "late")
    rec = journal.get("late")
    assert rec.state == "failed" and "no longer kept" in (rec.reason or "")
    ((_, data),) = [e for e in host.events if e[0] == "failed"]
    assert data["code"] == "photo_expired" and data["field"] == "snapshot.id"
    assert host.robot.pose().to_list() == [1.0, 1.0, 0.0]


def test_a_snapshot_without_an_id_is_grounded_only_for_the_default_camera():
    # the robot's camera "as it is now" is its default one: a sketch on another camera's view
    # (the AIDAL's head, tilted at a table) without its photo id is refused, not run on the room's
    from types import SimpleNamespace

    class WithCameras(KinematicRobot):
        def camera_model(self):
            raise AssertionError("not to be grounded")

        def photo_png(self):
            return b""

    journal = Journal(":memory:", "k")
    job = {"schema": "anyuser.job/1", "job_id": "head",
           "sketch": {"schema": "anyuser.sketch/1", "width": 640, "height": 480,
                      "strokes": [[[100, 400], [500, 400]]]},
           "snapshot": {"camera": "head"}}
    journal.accept("head", json.dumps(job).encode(), 0)
    host = _Host(journal)
    host.robot = WithCameras((1.0, 1.0, 0.0))
    host.spec = SimpleNamespace(name="kinematic", cameras=("room", "head"), execution_defaults={})
    execute(host, "head")
    ((_, data),) = [e for e in host.events if e[0] == "failed"]
    assert data["code"] == "snapshot_id_required" and data["field"] == "snapshot.id"
    assert host.robot.pose().to_list() == [1.0, 1.0, 0.0]
