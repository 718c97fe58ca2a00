"""A person's own photo, registered to the robot's snapshot, drives the SAPIEN AIDAL over Zenoh.

The person's photo is rendered here from the same seeded room (its own viewpoint: 1.9 m from
the room camera, 1.55 m high, another field of view and resolution); the worker never sees
its camera model. The sketch is drawn on that photo, grounded only by the registration.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from anyuser.demo import draw_on_camera
from anyuser.service.client import Client, RemoteError
from anyuser.testing.workers import start_worker

pytestmark = [pytest.mark.e2e, pytest.mark.sim]
ROOT = Path(__file__).resolve().parents[2]
SCENE = json.loads((ROOT / "anyuser" / "demos" / "aidal_living_room" / "scene.json").read_text())


@pytest.fixture(scope="module")
def aidal(tmp_path_factory):
    wp = start_worker("realman_aidal", "aidal", tmp_path_factory.mktemp("aidal_reg"),
                      extra=["--scene", "living_room", "--seed", "4", "--option", "start=[1.2, 2.0, 0.0]",
                             "--option", "time_scale=0.25"])
    yield wp
    wp.stop()


@pytest.fixture(scope="module")
def phone_photo():
    """The person's photo of the same room (PNG) and its true camera model."""
    from PIL import Image

    from anyuser.sim.household import plan_household
    from anyuser.sim.world import SimWorld

    scene = plan_household("living_room", 4)
    world = SimWorld(ambient=scene.ambient)
    scene.build(world)
    cam = world.add_camera("phone", width=800, height=600, fovy_deg=55.0, eye=(2.2, 0.6, 1.55),
                           target=(1.8, 2.6, 0.0))
    cam.capture()
    buf = io.BytesIO()
    Image.fromarray(cam.rgb()).save(buf, "PNG")
    return buf.getvalue(), cam.model(0.0)


def test_registration_preview_then_a_job_on_the_persons_photo(aidal, phone_photo):
    png, truth = phone_photo
    with Client(aidal.endpoint, timeout_s=30) as c:
        robot_photo = c.photo("aidal")
        reg = c.register("aidal", png, robot_photo)
        assert reg["schema"] == "anyuser.registration/1" and reg["snapshot_id"] == robot_photo.id
        q = reg["quality"]
        assert q["inliers"] >= 20 and q["rms_px"] <= 2.0, q
        # the mapping it found, against the true floor point under each pixel of the sketch area
        H = np.array(reg["H_plane_user"])
        uv = truth.plane_to_pixel(np.array([[1.2, 2.0], [1.9, 2.0], [1.9, 2.5], [2.4, 2.4], [1.5, 2.3]]))
        h = np.column_stack([uv, np.ones(len(uv))]) @ H.T
        err = np.hypot(*(h[:, :2] / h[:, 2:3] - truth.pixel_to_plane(uv)).T)
        assert err.max() < 0.03, err

        sketch = draw_on_camera(SCENE["sketch_world"], truth).to_dict()  # drawn on the person's photo
        sketch["strokes"] = sketch["strokes"][:1]  # the path (the area is the demo's; not needed here)
        sketch.pop("kinds", None)
        sketch.pop("t_ms", None)
        ack = c.submit("aidal", sketch=sketch, image_png=png, snapshot=robot_photo, text="mop along here")
        rec = c.wait("aidal", ack["job_id"], timeout_s=600)
    res = rec["result"]
    assert res["metrics"]["grounding"]["method"] == "registration"
    assert res["metrics"]["grounding"]["quality"]["inliers"] == q["inliers"]  # the preview's, cached
    # as the demo on the robot's own photo: mopped to the coffee table and measured it too low to
    # pass (the mop works under it); the drawn segments under it are unreachable for the base
    assert rec["state"] == "partial"
    segs = res["segments"]
    k = next(i for i, s in enumerate(segs) if s["macro"] == "check_under")
    got = [(s["macro"], s["status"]) for s in segs]
    assert k >= 5 and all(s["status"] == "completed" for s in segs[:k]), got
    assert segs[k]["traversable"] is False and segs[k]["clearance_m"] == pytest.approx(0.35, abs=0.03)
    assert not any(s["success"] for s in segs[k + 1:] if s["macro"] == "none")
    # the robot drove the corners drawn on the person's photo
    traj = np.array(res["trajectory"])[:, :2]
    for corner in SCENE["sketch_world"]["strokes"][0]["points"][1:3]:
        assert np.hypot(*(traj - np.array(corner)).T).min() < 0.06, corner


def test_a_photo_of_nothing_is_refused_with_its_figures(aidal):
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (640, 480), (128, 128, 128)).save(buf, "PNG")
    blank = buf.getvalue()
    with Client(aidal.endpoint, timeout_s=30) as c:
        robot_photo = c.photo("aidal")
        with pytest.raises(RemoteError) as e:
            c.register("aidal", blank, robot_photo)
        assert e.value.code == "registration_failed" and e.value.field == "image"
        assert e.value.details is not None and e.value.details["inliers"] == 0
        line = {"schema": "anyuser.sketch/1", "width": 640, "height": 480,
                "strokes": [[[100, 400], [300, 400], [500, 400]]]}
        ack = c.submit("aidal", sketch=line, image_png=blank, snapshot=robot_photo)
        events = list(c.events("aidal", ack["job_id"], timeout_s=120, after_seq=-1))
    final = events[-1]
    assert final["type"] == "failed" and final["data"]["code"] == "registration_failed"
    assert final["data"]["details"]["inliers"] == 0  # the figures reach the client
