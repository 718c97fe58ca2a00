"""The tablet page end to end: headless Chromium draws on the robot's photo with real pointer
events, submits, watches the job finish, and hits the e-stop."""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from anyuser.service.client import Client
from anyuser.testing.workers import tablet_page
from tests.e2e.conftest import start_iiwa_at_a_clear_table

pytestmark = pytest.mark.e2e
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    d = tmp_path_factory.mktemp("tablet")
    wp = start_iiwa_at_a_clear_table(d)
    with tablet_page(wp.endpoint, d) as url:
        yield wp, url
    wp.stop()


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (scripts/setup.sh)")
def test_draw_submit_watch_and_estop_in_headless_chromium(stack):
    from playwright.sync_api import expect, sync_playwright

    wp, url = stack
    with Client(wp.endpoint) as c:
        cam = c.photo("iiwa").camera
    start, end = np.array([0.30, -0.30]), np.array([0.54, -0.30])  # a wiping stroke across the table
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1024, "height": 768}, has_touch=True)  # a tablet
        photos: list[str] = []
        page.on("response",
                lambda r: photos.append(r.json()["id"]) if r.url.endswith("/photo") and r.ok else None)
        page.goto(url)
        expect(page.locator("#robot")).to_have_value("iiwa", timeout=20_000)
        expect(page.locator("body")).to_have_attribute("data-state", "ready", timeout=30_000)
        box = page.locator("#ink").bounding_box()
        assert box["width"] > 600  # the photo fills the screen
        s = box["width"] / cam.width
        px = cam.plane_to_pixel(np.linspace(start, end, 12))
        page.mouse.move(box["x"] + px[0, 0] * s, box["y"] + px[0, 1] * s)
        page.mouse.down()
        for u, v in px[1:]:
            page.mouse.move(box["x"] + u * s, box["y"] + v * s, steps=4)
        page.mouse.up()
        # the plan overlay: segments drawn in their macro colours, with a legend
        expect(page.locator("#legend li[data-macro=forward]")).to_have_count(1, timeout=10_000)
        page.fill("#cue", "wipe along here")
        page.click("#submit")
        expect(page.locator("body")).to_have_attribute("data-state", "completed", timeout=120_000)
        assert page.locator("#progress").evaluate("e => e.value") == 100
        job_id = page.locator("body").get_attribute("data-job")
        # the job reached the worker with the drawn points and finished there
        with Client(wp.endpoint) as c:
            (rec,) = c.jobs("iiwa", job_id)
            assert rec["state"] == "completed"
            traj = rec["result"]["trajectory"]
            assert math.dist(traj[-1][:2], end) <= 0.05
            page.click("#estop")
            expect(page.locator("#resume")).to_be_visible()
            assert c.state("iiwa")["estopped"] is True
            page.click("#resume")
            expect(page.locator("#resume")).to_be_hidden()
            assert c.state("iiwa")["estopped"] is False
        # the next job of a chain is drawn on a photo taken now, after the last one ended
        seen = len(photos)
        page.click("#fresh")
        expect(page.locator("body")).to_have_attribute("data-state", "ready", timeout=30_000)
        assert len(photos) == seen + 1 and photos[-1] != photos[0]
        expect(page.locator("#legend li")).to_have_count(0)  # a clean page for the next sketch
        browser.close()


def _plan_page(p, url, cam, plans):
    """A tablet page in headless chromium, ready, recording every plan it asks for: (browser,
    page, the drawing surface's box, px of the page per px of the photo)."""
    from playwright.sync_api import expect

    browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
    page = browser.new_page(viewport={"width": 1024, "height": 768}, has_touch=True)
    page.on("response", lambda r: plans.append({"req": r.request.post_data_json, "res": r.json()})
            if r.url.endswith("/api/plan") and r.ok else None)
    page.goto(url)
    expect(page.locator("body")).to_have_attribute("data-state", "ready", timeout=30_000)
    box = page.locator("#ink").bounding_box()
    return browser, page, box, box["width"] / cam.width


def _draw(page, box, s, cam, world, *, steps):
    """Draw a stroke through work-plane points with the mouse, ``steps`` moves per leg."""
    pts = cam.plane_to_pixel(np.asarray(world, float))
    page.mouse.move(box["x"] + pts[0, 0] * s, box["y"] + pts[0, 1] * s)
    page.mouse.down()
    for u, v in pts[1:]:
        page.mouse.move(box["x"] + u * s, box["y"] + v * s, steps=steps)
    page.mouse.up()


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (scripts/setup.sh)")
def test_the_no_go_pen_draws_a_keepout_the_plan_respects(stack, tmp_path):
    from playwright.sync_api import expect, sync_playwright

    wp, url = stack
    with Client(wp.endpoint) as c:
        cam = c.photo("iiwa").camera
    plans: list[dict] = []
    with sync_playwright() as p:
        browser, page, box, s = _plan_page(p, url, cam, plans)

        def draw(world):
            _draw(page, box, s, cam, world, steps=6)

        page.click("#nogo")
        expect(page.locator("#nogo")).to_have_attribute("aria-pressed", "true")
        draw([(0.40, -0.12), (0.50, -0.12), (0.50, 0.0), (0.40, 0.0), (0.40, -0.115)])  # a keep-out
        page.click("#nogo")
        draw([(0.30, -0.20), (0.60, -0.20), (0.60, 0.10), (0.30, 0.10), (0.30, -0.195)])  # the area
        expect(page.locator("#legend li[data-macro=cover_area]")).to_have_count(1, timeout=10_000)
        page.screenshot(path=str(tmp_path / "nogo.png"))
        page.click("#submit")  # and the arm wipes the area around it, never in it
        expect(page.locator("body")).to_have_attribute("data-state", "completed", timeout=120_000)
        job_id = page.locator("body").get_attribute("data-job")
        browser.close()
    last = plans[-1]
    assert last["req"]["sketch"]["kinds"] == ["keepout", "path"]
    assert len(last["res"]["keepouts"]) == 1
    assert [s["macro"] for s in last["res"]["segments"]] == ["cover_area"]
    with Client(wp.endpoint) as c:
        (rec,) = c.jobs("iiwa", job_id)
    import shapely

    keepout = shapely.box(0.40, -0.12, 0.50, 0.0).buffer(-0.01)  # as drawn, less the hand's jitter
    path = shapely.LineString([p[:2] for p in rec["result"]["trajectory"]])
    assert path.length > 0.3 and not path.intersects(keepout)
    (seg,) = rec["result"]["segments"]
    assert seg["covered_fraction"] >= 0.8


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (scripts/setup.sh)")
def test_the_sweep_pen_marks_a_stroke_the_arm_wipes_along(stack, tmp_path):
    from playwright.sync_api import expect, sync_playwright

    wp, url = stack
    with Client(wp.endpoint) as c:
        cam = c.photo("iiwa").camera
    plans: list[dict] = []
    with sync_playwright() as p:
        browser, page, box, s = _plan_page(p, url, cam, plans)
        page.click("#nogo")
        page.click("#sweep")  # one pen at a time: the sweep pen takes over from the no-go pen
        expect(page.locator("#nogo")).to_have_attribute("aria-pressed", "false")
        expect(page.locator("#sweep")).to_have_attribute("aria-pressed", "true")
        _draw(page, box, s, cam, [(0.32, -0.15), (0.58, -0.15)], steps=30)
        expect(page.locator("#legend li[data-macro=cover_area]")).to_have_count(1, timeout=10_000)
        page.screenshot(path=str(tmp_path / "sweep.png"))
        browser.close()
    last = plans[-1]
    assert last["req"]["sketch"]["kinds"] == ["sweep"]
    (seg,) = last["res"]["segments"]
    assert seg["macro"] == "cover_area" and seg["is_area"] and len(seg["points"]) == 5  # the band


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (scripts/setup.sh)")
def test_my_photo_is_registered_shown_and_drives_the_arm(stack, tmp_path):
    """A phone photo of the table from another angle (the robot's view re-projected through a
    plane homography, brighter), chosen in the file input: registered, outlined, sketched on
    with a keep-out beside the stroke, and run."""
    import cv2
    from playwright.sync_api import expect, sync_playwright

    wp, url = stack
    with Client(wp.endpoint) as c:
        cam = c.photo("iiwa").camera
        robot_png = c.photo("iiwa").png
    robot = cv2.imdecode(np.frombuffer(robot_png, np.uint8), cv2.IMREAD_COLOR)
    W = cv2.getPerspectiveTransform(np.float32([[0, 0], [640, 0], [640, 480], [0, 480]]),
                                    np.float32([[140, 60], [780, 20], [880, 690], [30, 640]]))
    phone = cv2.warpPerspective(robot, W, (900, 700), borderValue=(90, 90, 90))
    phone = np.clip(phone.astype(float) * 1.15, 0, 255).astype(np.uint8)
    ok, jpeg = cv2.imencode(".jpg", phone, [cv2.IMWRITE_JPEG_QUALITY, 92])
    assert ok

    def to_phone(world):
        px = cam.plane_to_pixel(np.asarray(world, float))
        h = np.column_stack([px, np.ones(len(px))]) @ W.T
        return h[:, :2] / h[:, 2:3]

    start, end = np.array([0.30, -0.30]), np.array([0.54, -0.30])
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1024, "height": 768}, has_touch=True)
        page.goto(url)
        expect(page.locator("body")).to_have_attribute("data-state", "ready", timeout=30_000)
        page.set_input_files("#own", files=[{"name": "phone.jpg", "mimeType": "image/jpeg",
                                             "buffer": jpeg.tobytes()}])
        expect(page.locator("#status")).to_contain_text("registered:", timeout=60_000)
        expect(page.locator("#robotphoto")).to_be_visible()
        assert page.locator("#photo").evaluate("e => e.naturalWidth") == 900
        box = page.locator("#ink").bounding_box()
        s = box["width"] / 900

        def draw(world, steps=4):
            pts = to_phone(world)
            page.mouse.move(box["x"] + pts[0, 0] * s, box["y"] + pts[0, 1] * s)
            page.mouse.down()
            for u, v in pts[1:]:
                page.mouse.move(box["x"] + u * s, box["y"] + v * s, steps=steps)
            page.mouse.up()

        page.click("#nogo")
        draw([(0.40, -0.12), (0.50, -0.12), (0.50, 0.0), (0.40, 0.0), (0.40, -0.115)], steps=6)
        page.click("#nogo")
        draw(np.linspace(start, end, 12))
        expect(page.locator("#legend li[data-macro=forward]")).to_have_count(1, timeout=10_000)
        expect(page.locator("#status")).to_contain_text("On your photo, matched")
        # ANYUSER_SCREENSHOTS=docs/img refreshes the README's picture
        shots = Path(os.environ.get("ANYUSER_SCREENSHOTS", tmp_path))
        page.screenshot(path=str(shots / "tablet_registered.png"))
        page.click("#submit")
        expect(page.locator("body")).to_have_attribute("data-state", "completed", timeout=120_000)
        job_id = page.locator("body").get_attribute("data-job")
        browser.close()
    with Client(wp.endpoint) as c:
        (rec,) = c.jobs("iiwa", job_id)
    assert rec["result"]["metrics"]["grounding"]["method"] == "registration"
    assert math.dist(rec["result"]["trajectory"][-1][:2], end) <= 0.05
