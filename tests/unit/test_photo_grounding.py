"""A queued job's photo gone by the time it runs (a restart, newer photos): the job fails saying so,
and is never grounded through another camera, or this one as it moved since."""

from __future__ import annotations

import json
import math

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

    def job_photo(self, job_id, photo_id):
        return None  # none kept with the job (a journal from before), nor by the worker

    def register_photo(self, image, photo_id, camera=None, snap=None):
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


def test_a_queued_job_keeps_its_photo_across_newer_photos_and_a_restart(tmp_path):
    # issue 23, finding 2: the photo (and its camera) a job was drawn on is journaled with the
    # job at accept. Before, a worker that had taken 32 newer photos, or restarted, failed the
    # job (photo_expired); it never falls back to the robot's camera as it is now.
    from types import SimpleNamespace

    import numpy as np

    from anyuser.grounding.camera import CameraModel
    from anyuser.service.photos import PhotoStore
    from anyuser.service.worker import Worker

    class CameraNow(KinematicRobot):  # the robot's camera now: looking somewhere else
        def camera_model(self):
            raise AssertionError("grounded through the camera as it is now")

        def photo_png(self):
            return b""

    drawn_on = CameraModel.look_at([2.0, -1.0, 1.6], [2.0, 1.5, 0.0], width=640, height=480,
                                   hfov_deg=60.0, plane_z_m=0.0, name="room")
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (640, 480), (120, 110, 100)).save(buf, format="PNG")
    png = buf.getvalue()
    mask = np.zeros((480, 640), bool)
    mask[300:, 17:401] = True
    photos = PhotoStore("k", max_photos=2)
    photo_id = photos.add(png, drawn_on, mask)
    job = {"schema": "anyuser.job/1", "job_id": "queued-1",
           "sketch": {"schema": "anyuser.sketch/1", "width": 640, "height": 480,
                      "strokes": [[[200, 420], [440, 420]]]},
           "snapshot": {"camera": "room", "id": photo_id}}
    path = tmp_path / "journal.sqlite"
    journal = Journal(path, "k")
    worker = SimpleNamespace(journal=journal, photos=photos)
    parsed = SimpleNamespace(snapshot=("room", photo_id))
    journal.accept("queued-1", json.dumps(job).encode(), 0, Worker._kept_photo(worker, parsed))
    for _ in range(3):  # newer photos push it out of the worker's store
        photos.add(b"\x89PNG-newer", drawn_on)
    assert photos.get(photo_id) is None
    journal.close()

    journal = Journal(path, "k")  # the worker restarted
    worker = SimpleNamespace(journal=journal, photos=PhotoStore("k"))
    kept = Worker.job_photo(worker, "queued-1", photo_id)
    assert kept.png == png and np.array_equal(kept.plane_mask, mask)
    assert np.allclose(kept.camera.T_world_camera, drawn_on.T_world_camera)
    host = _Host(journal)
    host.robot = CameraNow((*drawn_on.pixel_to_plane([[200, 420]])[0], 0.0))
    host.job_photo = lambda job_id, pid: Worker.job_photo(worker, job_id, pid)
    execute(host, "queued-1")
    rec = journal.get("queued-1")
    assert rec.state == "completed", rec.reason
    end = drawn_on.pixel_to_plane([[440, 420]])[0]
    assert math.dist(host.robot.pose().to_list()[:2], end) < 0.1  # driven where the photo put it
    # an ended job's photo goes with it when the journal forgets the job
    journal.prune(keep=0)
    assert journal.photo("queued-1") is None
    assert journal._db.execute("SELECT COUNT(*) FROM photos").fetchone()[0] == 0
