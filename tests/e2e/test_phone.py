"""The tablet page on a phone, as a person holds it: 390 × 844 upright and 844 × 390 on its side,
a finger drawing (Chromium's touch emulation through the DevTools protocol, so the page gets real
touch pointers), two fingers pinch-zooming, the read-back before Go, a step changed by a tap, the
robot drawn on the photo while it moves, the outcome in words.

``ANYUSER_SCREENSHOTS=docs/img`` writes the screenshots the docs show (scripts/phone_screenshots.sh).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from anyuser.service.client import Client
from anyuser.testing.workers import tablet_page
from tests.e2e.conftest import start_iiwa_at_a_clear_table

pytestmark = pytest.mark.e2e
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
SHOTS = os.environ.get("ANYUSER_SCREENSHOTS")
PORTRAIT, LANDSCAPE = {"width": 390, "height": 844}, {"width": 844, "height": 390}
START, CORNER, END = np.array([0.30, -0.30]), np.array([0.52, -0.30]), np.array([0.52, -0.12])


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    d = tmp_path_factory.mktemp("phone")
    wp = start_iiwa_at_a_clear_table(d)
    with Client(wp.endpoint) as c:
        cam = c.photo("iiwa").camera
    with tablet_page(wp.endpoint, d) as url:
        yield wp, url, cam
    wp.stop()


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (scripts/setup.sh)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


class Phone:
    """A page on a phone-sized touch screen, with fingers."""

    def __init__(self, browser, url, viewport):
        from playwright.sync_api import expect

        self.ctx = browser.new_context(viewport=viewport, has_touch=True, is_mobile=True,
                                       device_scale_factor=2)
        self.page = self.ctx.new_page()
        self.errors: list[str] = []
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.plans: list[dict] = []
        self.page.on("request", lambda r: self.plans.append(r.post_data_json)
                     if r.url.endswith("/api/plan") else None)
        self.cdp = self.ctx.new_cdp_session(self.page)
        self.page.goto(url)
        expect(self.page.locator("body")).to_have_attribute("data-state", "ready", timeout=30_000)
        self.page.wait_for_timeout(200)

    def touch(self, kind: str, points) -> None:
        touches = [{"x": float(x), "y": float(y), "id": i} for i, (x, y) in enumerate(points)]
        self.cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": touches})

    def screen(self, cam, xy) -> np.ndarray:
        """Work-plane points to screen points, through the photo as the page shows it now."""
        box = self.page.locator("#ink").bounding_box()
        px = cam.plane_to_pixel(np.atleast_2d(xy))
        return np.column_stack([box["x"] + px[:, 0] * box["width"] / cam.width,
                                box["y"] + px[:, 1] * box["height"] / cam.height])

    def finger_line(self, pts) -> None:
        self.touch("touchStart", [pts[0]])
        for p in pts[1:]:
            self.touch("touchMove", [p])
            self.page.wait_for_timeout(12)
        self.touch("touchEnd", [])

    def tap(self, p) -> None:
        self.touch("touchStart", [p])
        self.touch("touchEnd", [])

    def shot(self, name: str) -> None:
        if SHOTS:
            Path(SHOTS).mkdir(parents=True, exist_ok=True)
            self.page.screenshot(path=str(Path(SHOTS) / f"{name}.png"), scale="css")  # 1 px per CSS px

    def close(self) -> None:
        assert not self.errors, self.errors
        self.ctx.close()


def _route(cam, phone):
    return np.concatenate([phone.screen(cam, np.linspace(START, CORNER, 10)),
                           phone.screen(cam, np.linspace(CORNER, END, 9))[1:]])


CONTROLS = ("#robot", "#estop", "#cue", "#submit", "#undo", "#clear", "#more", "#nogo", "#sweep", "#ownlabel",
            "#fresh", "#policy")


def _controls_fit(page, viewport) -> None:
    """Every control, once the panel is scrolled to it: in view, at least 44 px, clear of STOP
    (which never scrolls away), named for a screen reader."""
    for sel in CONTROLS:
        loc = page.locator(sel)
        loc.scroll_into_view_if_needed()
        page.wait_for_timeout(30)
        b, stop = loc.bounding_box(), page.locator("#estop").bounding_box()
        assert b["width"] >= 44 and b["height"] >= 44, f"{sel} is {b['width']:.0f} × {b['height']:.0f} px"
        assert b["x"] >= 0 and b["x"] + b["width"] <= viewport["width"] + 0.5, (sel, b)
        assert b["y"] >= 0 and b["y"] + b["height"] <= viewport["height"] + 0.5, (sel, b)
        assert stop["y"] >= 0 and stop["y"] + stop["height"] <= viewport["height"], "STOP scrolled away"
        if sel != "#estop":
            apart = (b["x"] >= stop["x"] + stop["width"] or b["x"] + b["width"] <= stop["x"]
                     or b["y"] >= stop["y"] + stop["height"] or b["y"] + b["height"] <= stop["y"])
            assert apart, f"STOP covers {sel}"
        name = loc.get_attribute("aria-label") or loc.inner_text()
        assert name.strip(), f"{sel} has no accessible name"


@pytest.mark.parametrize("viewport", [PORTRAIT, LANDSCAPE], ids=["portrait", "landscape"])
def test_every_control_is_in_reach_on_a_phone(stack, browser, viewport):
    from playwright.sync_api import expect

    _, url, _ = stack
    phone = Phone(browser, url, viewport)
    page = phone.page
    box = page.locator("#ink").bounding_box()
    side = min(viewport["width"], viewport["height"])
    assert box["width"] >= 0.6 * side and box["height"] >= 0.45 * side  # the photo, large enough to draw on
    phone.shot(f"phone_{'portrait' if viewport is PORTRAIT else 'landscape'}")
    page.locator("#more").scroll_into_view_if_needed()
    page.click("#more")
    expect(page.locator("#nogo")).to_be_visible()
    _controls_fit(page, viewport)
    phone.close()


def test_a_finger_draws_the_plan_is_read_back_a_tap_changes_a_step_and_it_is_shown_moving(stack, browser):
    from playwright.sync_api import expect

    wp, url, cam = stack
    phone = Phone(browser, url, PORTRAIT)
    page = phone.page
    phone.finger_line(_route(cam, phone))
    expect(page.locator("#steps li")).to_have_count(2, timeout=15_000)
    words = page.locator("#summary").inner_text()
    # in words before Go: forward ~0.22 m, a 90° turn, ~0.18 m; no macro token in sight
    assert "go forward 0.2 m" in words and "90°" in words, words
    assert "turn_p90" not in page.locator("#panel").inner_text() + page.locator("#legend").inner_text()
    phone.shot("phone_readback")
    # a tap on the second step's line on the photo offers the other macros for it
    phone.tap(phone.screen(cam, (CORNER + END) / 2)[0])
    expect(page.locator("#choices")).to_be_visible()
    options = page.locator("#choice-list label").all_inner_texts()
    assert len(options) >= 4 and any("45°" in o for o in options), options
    page.locator("#choice-list label", has_text="45° to its left").first.click()
    expect(page.locator("#steps li").nth(1)).to_contain_text("(your choice)")
    phone.shot("phone_change_step")
    page.click("#choices-close")
    page.click("#submit")
    expect(page.locator("body")).to_have_attribute("data-state", "running", timeout=30_000)
    # while it runs, the tool's position is drawn on the photo from the job's moved events
    page.wait_for_function("() => Number(document.getElementById('stage').dataset.poses || 0) >= 1"
                           " || !document.body.dataset.state.match(/running|accepted/)", timeout=60_000)
    phone.shot("phone_progress")
    page.wait_for_function("() => ['completed', 'partial'].includes(document.body.dataset.state)",
                           timeout=120_000)
    # after it: each step done or not in words (a 45° turn at a 90° corner leaves the line: why, said)
    items = page.locator("#steps li")
    expect(items).to_have_count(2)
    assert "done" in (items.nth(0).get_attribute("class") or "")
    for i in range(2):
        text = items.nth(i).inner_text()
        assert text.startswith(f"Step {i + 1}:") and ("done" in text), text
    assert "_" not in page.locator("#panel").inner_text()
    assert int(page.locator("#stage").get_attribute("data-poses") or 0) >= 1  # it was drawn moving
    job_id = page.locator("body").get_attribute("data-job")
    with Client(wp.endpoint) as c:
        (rec,) = c.jobs("iiwa", job_id)
    seg = rec["result"]["segments"]
    assert seg[1]["macro"] == "turn_p45" and seg[1]["rule"] == "user"  # the tapped choice ran
    phone.shot("phone_done")
    phone.close()


def test_two_fingers_zoom_the_photo_and_a_line_drawn_zoomed_lands_where_it_was_drawn(stack, browser):
    from playwright.sync_api import expect

    _, url, cam = stack
    phone = Phone(browser, url, PORTRAIT)
    page = phone.page
    before = page.locator("#ink").bounding_box()
    mid = phone.screen(cam, START)[0]
    apart = np.array([20.0, 0.0])
    phone.touch("touchStart", [mid - apart, mid + apart])
    for k in range(1, 9):  # spread the fingers: 40 px → 120 px apart
        phone.touch("touchMove", [mid - apart * (1 + k / 4), mid + apart * (1 + k / 4)])
    phone.touch("touchEnd", [])
    after = page.locator("#ink").bounding_box()
    assert after["width"] > 2.5 * before["width"]
    expect(page.locator("#fit")).to_be_visible()
    assert page.evaluate("() => document.getElementById('steps').children.length") == 0  # no line
    far = START + np.array([0.06, 0.0])
    pts = phone.screen(cam, np.linspace(START, far, 8))  # 6 cm, now ~3× larger on screen
    phone.finger_line(pts)
    expect(page.locator("#steps li")).to_have_count(1, timeout=15_000)
    drawn = np.asarray(phone.plans[-1]["sketch"]["strokes"][0])
    want = cam.plane_to_pixel(np.array([START, far]))
    assert np.linalg.norm(drawn[0] - want[0]) < 4 and np.linalg.norm(drawn[-1] - want[1]) < 4
    page.click("#fit")
    assert page.locator("#ink").bounding_box()["width"] == pytest.approx(before["width"], abs=1)
    # words typed after drawing are read back too: the plan is asked for again with them
    page.fill("#cue", "wipe along here")
    page.wait_for_function("() => true", timeout=100)
    page.wait_for_timeout(1500)
    assert phone.plans[-1]["text"] == "wipe along here"
    phone.shot("phone_zoomed")
    phone.close()


def test_the_words_field_and_go_stay_in_view_when_the_keyboard_is_up(stack, browser):
    _, url, _ = stack
    # a phone's on-screen keyboard takes ~45 % of an upright screen; the page resizes to what is left
    phone = Phone(browser, url, {"width": 390, "height": 460})
    page = phone.page
    page.focus("#cue")
    page.keyboard.type("mop around the table")
    page.wait_for_timeout(400)
    for sel in ("#cue", "#submit", "#estop"):
        b = page.locator(sel).bounding_box()
        assert b["y"] >= 0 and b["y"] + b["height"] <= 460, sel
    phone.close()


def test_a_keyboard_alone_draws_and_submits(stack, browser):
    """No pointer at all: Tab to the photo, arrows and Enter draw, Tab to Go."""
    from playwright.sync_api import expect

    _, url, _ = stack
    phone = Phone(browser, url, LANDSCAPE)
    page = phone.page
    page.focus("#ink")
    page.keyboard.press("Enter")
    for _ in range(6):
        page.keyboard.press("ArrowDown")
    page.keyboard.press("Enter")
    expect(page.locator("#steps li")).to_have_count(1, timeout=15_000)
    page.locator("#steps button").first.press("Enter")  # a step's choices, by keyboard too
    expect(page.locator("#choices")).to_be_visible()
    assert page.evaluate("() => document.activeElement.name") == "macro"
    phone.close()


def test_a_refusal_is_said_in_words_with_what_to_do_and_the_code_in_the_details(stack, browser):
    """A job drawn on a photo the robot no longer keeps (32 newer ones taken since)."""
    from playwright.sync_api import expect

    wp, url, cam = stack
    phone = Phone(browser, url, PORTRAIT)
    page = phone.page
    phone.finger_line(phone.screen(cam, np.linspace(START, CORNER, 8)))
    expect(page.locator("#steps li")).to_have_count(1, timeout=15_000)
    with Client(wp.endpoint) as c:
        for _ in range(33):
            c.photo("iiwa")
    page.click("#submit")
    expect(page.locator("body")).to_have_attribute("data-state", "refused", timeout=20_000)
    text = page.locator("#status").inner_text()
    assert "New photo" in text and "_" not in text, text  # what to do, no code in the words
    page.click("#errbox summary")
    assert "snapshot" in page.locator("#errcode").inner_text()
    phone.shot("phone_refused")
    phone.close()


@pytest.fixture(scope="module")
def study(stack, tmp_path_factory):
    """A second page bridge to the same robot, running the user study."""
    wp, _, cam = stack
    d = tmp_path_factory.mktemp("study")
    with tablet_page(wp.endpoint, d, extra=["--study", str(d / "study")]) as url:
        yield url, d / "study", cam


def _do_task(phone, cam, *, undo: bool) -> None:
    from playwright.sync_api import expect

    page = phone.page
    page.select_option("#task", "wipe_avoid_cup")
    page.click("#task-start")
    expect(page.locator("#task-shown")).to_contain_text("avoiding the cup")
    expect(page.locator("body")).to_have_attribute("data-state", "ready", timeout=30_000)
    page.wait_for_timeout(200)
    if undo:  # a first try taken back: one more attempt
        phone.finger_line(phone.screen(cam, np.linspace(START, START + np.array([0.0, 0.1]), 8)))
        expect(page.locator("#steps li")).to_have_count(1, timeout=15_000)
        page.locator("#undo").scroll_into_view_if_needed()
        page.click("#undo")
        expect(page.locator("#steps li")).to_have_count(0, timeout=15_000)
    phone.finger_line(phone.screen(cam, np.linspace(START, CORNER, 10)))
    expect(page.locator("#steps li")).to_have_count(1, timeout=15_000)
    page.locator("#submit").scroll_into_view_if_needed()
    page.click("#submit")
    page.wait_for_function("() => ['completed', 'partial'].includes(document.body.dataset.state)",
                           timeout=120_000)


def test_the_study_records_a_task_only_with_consent_and_the_report_reads_it(study, browser, tmp_path):
    from playwright.sync_api import expect

    url, root, cam = study
    phone = Phone(browser, url + "?participant=P01&group=control", PORTRAIT)
    page = phone.page
    expect(page.locator("#study")).to_be_visible(timeout=10_000)
    assert not page.locator("#consent").is_checked()  # off by default, and said so on screen
    assert "Nothing is recorded" in page.locator("#study-note").inner_text()
    assert page.locator("#participant").input_value() == "P01"  # the experimenter's link prefilled it
    _do_task(phone, cam, undo=False)
    page.wait_for_timeout(500)
    assert page.locator("#questions").is_hidden()
    assert not (root / "sessions.jsonl").exists()  # no consent: nothing kept
    page.check("#consent")
    _do_task(phone, cam, undo=True)
    expect(page.locator("#questions")).to_be_visible(timeout=10_000)
    for q, v in (("ease", 5), ("confidence", 4), ("understood", 4), ("satisfaction", 3)):
        page.locator(f"input[name=q-{q}][value='{v}']").check()
    phone.shot("phone_study_questions")
    page.click("#questions-send")
    expect(page.locator("#study-note")).to_contain_text("recorded", timeout=10_000)
    phone.close()
    (rec,) = [json.loads(x) for x in (root / "sessions.jsonl").read_text().splitlines()]
    assert rec["participant"] == "P01" and rec["group"] == "control" and rec["task"] == "wipe_avoid_cup"
    assert rec["attempts"]["undo"] == 1 and rec["attempts"]["clear"] == 0
    assert 0 < rec["spec_time_s"] < 120 and rec["job_state"] in ("completed", "partial")
    assert rec["answers"] == {"ease": 5, "confidence": 4, "understood": 4, "satisfaction": 3}
    assert len(rec["strokes"]) == 1 and len(rec["executed_px"]) > 3 and (root / rec["photo"]).is_file()
    assert "name" not in json.dumps(rec).lower()  # a code and a group, nothing personal
    out = tmp_path / "report"
    r = subprocess.run([str(Path(sys.executable).with_name("anyuser")), "study", "report", str(root),
                        "--out", str(out), "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    row = rep["groups"]["control"]
    assert row["ours"]["attempts"]["mean"] == 2.0 and row["ours"]["ease"]["mean"] == 5.0
    assert row["paper"]["spec_time_s"]["mean"] == 49.8  # the paper's control row beside ours
    assert "paper, on its own data: control" in (out / "report.md").read_text()
    assert (out / "sheet" / "0000.png").is_file() and "0000.png" in (out / "rating_sheet.html").read_text()
