"""One served AIDAL on two work planes, over Zenoh on loopback: a chain of two jobs ("go to the
table, then wipe this"), the second drawn on the head camera's photo taken after the first ended;
the tablet offers that camera once the robot serves it."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pytest

from anyuser.demo import draw_on_camera
from anyuser.service.client import Client
from anyuser.testing.workers import start_worker, tablet_page

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]
STAGES = json.loads((ROOT / "anyuser" / "demos" / "aidal_table_sweep" / "scene.json").read_text())["stages"]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    d = tmp_path_factory.mktemp("two_planes")
    wp = start_worker("realman_aidal", "aidal", d, extra=[
        "--scene", "kitchen", "--seed", "0", "--option", "table_clutter=2",
        "--option", "start=[2.3, 0.75, 1.5708]"])
    with tablet_page(wp.endpoint, d) as url:
        yield wp, url
    wp.stop()


def _tablet_photo(url: str, camera: str) -> tuple[int, dict]:
    import urllib.error
    import urllib.request

    deadline = time.monotonic() + 20  # the page's server may still be binding its port
    while True:
        try:
            with urllib.request.urlopen(f"{url}api/robots/aidal/photo/{camera}", timeout=60) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as e:
            return e.code, json.loads(e.read())
        except urllib.error.URLError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def test_a_chain_floor_to_the_table_then_a_sweeping_arrow_on_the_head_photo(stack):
    wp, url = stack
    with Client(wp.endpoint) as c:
        s = c.state("aidal")
        assert s["cameras"] == ["room", "head"] and [w["name"] for w in s["work_planes"]] == ["floor"]
        status, shot = _tablet_photo(url, "head")  # no table in front: the head sees the floor ahead
        assert status == 200 and shot["camera"]["plane_z_m"] == 0.0
        assert _tablet_photo(url, "front")[0] == 404  # a depth camera: not one to draw on
        room = c.photo("aidal", "room")
        ack = c.submit("aidal", sketch=draw_on_camera(STAGES[0]["sketch_world"], room.camera).to_dict(),
                       snapshot=room)
        assert c.wait("aidal", ack["job_id"], timeout_s=300)["state"] == "completed"
        # the first job ended in front of the table: state names its plane and the head camera
        s = c.state("aidal")
        planes = {w["name"]: w for w in s["work_planes"]}
        assert s["work_plane"] == "floor" and planes["table"]["z_m"] == pytest.approx(0.74, abs=0.01)
        assert "head" in s["cameras"] and planes["table"]["cameras"] == ["head"]
        status, shot = _tablet_photo(url, "head")  # what the tablet's camera menu fetches
        assert status == 200 and shot["camera_name"] == "head"
        assert shot["camera"]["plane_z_m"] == pytest.approx(planes["table"]["z_m"], abs=1e-4)
        # the second job of the chain, drawn on a photo taken after the first ended
        head = c.photo("aidal", "head")
        ack = c.submit("aidal", sketch=draw_on_camera(STAGES[1]["sketch_world"], head.camera).to_dict(),
                       snapshot=head)
        events = [e["type"] for e in c.events("aidal", ack["job_id"], timeout_s=300, after_seq=-1)]
        rec = c.wait("aidal", ack["job_id"], timeout_s=300)
        assert events[-1] == "finished" and rec["state"] == "completed", rec
        assert events.index("work_plane") < events.index("segment_started")  # parked first
        (seg,) = rec["result"]["segments"]
        assert seg["macro"] == "cover_area" and seg["covered_fraction"] >= 0.95
        figures = rec["result"]["metrics"]["robot"]
        assert figures["min_arm_clearance_m"] >= 0.10 and figures["min_clutter_clearance_m"] >= 0.10
        s = c.state("aidal")
        assert s["work_plane"] == "table"  # parked: its pose is the pad's on the table


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (scripts/setup.sh)")
def test_the_tablet_camera_menu_names_each_camera_with_its_plane(stack):
    from playwright.sync_api import expect, sync_playwright

    _wp, url = stack  # after the chain above: the robot is parked at the table
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1024, "height": 768}, has_touch=True)
        shots: list[dict] = []
        page.on("response", lambda r: shots.append(r.json()) if "/photo" in r.url and r.ok else None)
        page.goto(url)
        expect(page.locator("body")).to_have_attribute("data-state", "ready", timeout=60_000)
        options = page.locator("#camera option").all_text_contents()
        assert options == ["room (floor)", "head (table)"]
        # the head photo is rendered on demand: wait for its response, not a fixed time
        with page.expect_response(lambda r: "/photo/head" in r.url, timeout=120_000):
            page.select_option("#camera", "head")
        expect(page.locator("body")).to_have_attribute("data-state", "ready", timeout=60_000)
        page.wait_for_timeout(300)
        browser.close()
    assert shots[-1]["camera_name"] == "head" and shots[-1]["camera"]["plane_z_m"] > 0.7
