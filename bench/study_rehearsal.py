"""A scripted rehearsal of the paper's user study through the tablet page (issue 26).

Headless Chromium with touch emulation, phone-sized (390 × 844), does the paper's two study tasks
on SAPIEN robots served as in a home: "mop the area around the table" (the AIDAL in the living
room) and "wipe this section of the table, avoiding the cup" (the iiwa). Each run draws with the
human stroke model (fitted to the Quick, Draw! drawings: tremor, rounded corners, finger speed,
hooks, per-point timing, played back in real time), half of the runs with words, half without
(then the cup gets a No-go outline instead). The consent box is ticked and the page records
each task in the study folder; the scripted "participant" answers the questions from what it
saw (5 done, 3 partial, 2 otherwise): those answers measure the kit, not people.

    .venv/bin/python bench/study_rehearsal.py --runs 20 --out runs/rehearsal

Prints completion rate and specification steps per task and condition, then the
``anyuser study report`` of the sessions (written to OUT/report).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import shapely

from anyuser.dataset.strokes import StrokeModel, draw
from anyuser.service.client import Client
from anyuser.sim.household import plan_household
from anyuser.study.report import load_sessions, table_markdown, write_report
from anyuser.testing.workers import start_worker, tablet_page

AIDAL_SCENE = {"category": "living_room", "seed": 4}
IIWA = ["--seed", "3", "--option", "clutter=0", "--option", "cup_at=[0.5, 0.16]",
        "--option", "table_size_xy=[0.75, 1.0]", "--option", "start_xy=[0.3, -0.3]"]
CUP_XY = np.array([0.5, 0.16])
WORDS = {"mop_around_table": "mop the area around the table",
         "wipe_avoid_cup": "wipe this section, avoiding the cup"}


def _seen_floor(cam, room) -> shapely.Geometry:
    """The floor the photo shows (inside the room): a person draws only where they see."""
    us, vs = np.meshgrid(np.linspace(0.04, 0.96, 40) * cam.width, np.linspace(0.04, 0.96, 30) * cam.height)
    pts = []
    for uv in np.column_stack([us.ravel(), vs.ravel()]):
        try:
            pts.append(cam.pixel_to_plane(uv[None])[0])
        except Exception:  # above the horizon: a wall, not the floor
            continue
    return shapely.MultiPoint(pts).convex_hull.intersection(room)


def around_table(rng: np.random.Generator, cam) -> np.ndarray:
    """The floor around the coffee table as a person outlines it: its footprint grown by
    0.4–0.6 m, inside the room's walls and the photo, a few corners, drawn loosely."""
    scene = plan_household(AIDAL_SCENE["category"], AIDAL_SCENE["seed"])
    table = next(f for f in scene.furniture if f.kind == "table")
    (cx, cy), (w, d) = table.center_xy, table.size_xy
    grow = rng.uniform(0.4, 0.6)
    rx, ry = scene.room_xy
    ring = shapely.box(cx - w / 2 - grow, cy - d / 2 - grow, cx + w / 2 + grow, cy + d / 2 + grow)
    room = shapely.box(0.35, 0.35, rx - 0.35, ry - 0.35)
    ring = ring.intersection(room).intersection(_seen_floor(cam, room).buffer(-0.1))
    ring = shapely.simplify(ring, 0.05)
    pts = np.asarray(ring.exterior.coords)[:-1]
    return pts + rng.normal(0, 0.04, pts.shape)


def table_section(rng: np.random.Generator) -> np.ndarray:
    """A section of the iiwa's table around the cup, as a person outlines it."""
    x0, x1 = 0.36 + rng.uniform(-0.03, 0.03), 0.62 + rng.uniform(-0.03, 0.03)
    y0, y1 = 0.0 + rng.uniform(-0.03, 0.03), 0.32 + rng.uniform(-0.03, 0.03)
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def cup_outline(rng: np.random.Generator) -> np.ndarray:
    r = rng.uniform(0.06, 0.08)
    a = np.linspace(0, 2 * math.pi, 12, endpoint=False)
    return CUP_XY + np.column_stack([np.cos(a), np.sin(a)]) * r


class Hand:
    """A finger on the page: strokes from the stroke model, played back with their timing."""

    def __init__(self, page, cdp, cam, rng):
        self.page, self.cdp, self.cam, self.rng = page, cdp, cam, rng
        self.steps = 0  # what the participant did to specify the task: lines, taps, words

    def _touch(self, kind, pts):
        self.cdp.send("Input.dispatchTouchEvent", {
            "type": kind, "touchPoints": [{"x": float(x), "y": float(y), "id": 0} for x, y in pts]})

    def line(self, world: np.ndarray, closed: bool) -> None:
        box = self.page.locator("#ink").bounding_box()
        px = self.cam.plane_to_pixel(world)
        diag = math.hypot(self.cam.width, self.cam.height)
        pts, t_ms, _ = draw(px, self.rng, StrokeModel(), diag_px=diag, closed=closed)
        scr = np.column_stack([box["x"] + pts[:, 0] * box["width"] / self.cam.width,
                               box["y"] + pts[:, 1] * box["height"] / self.cam.height])
        t0 = time.monotonic()
        self._touch("touchStart", [scr[0]])
        for p, t in zip(scr[1:], t_ms[1:], strict=True):
            time.sleep(max(0.0, t / 1000 - (time.monotonic() - t0)))
            self._touch("touchMove", [p])
        self._touch("touchEnd", [])
        self.steps += 1
        # a person reads the plan back before the next thing (and the panel stops moving)
        self.page.wait_for_function("() => document.querySelectorAll('#steps li').length > 0", timeout=30_000)
        self.page.wait_for_timeout(400)

    def tap(self, selector: str) -> None:
        loc = self.page.locator(selector)
        loc.scroll_into_view_if_needed()
        loc.tap()
        self.steps += 1

    def words(self, text: str) -> None:
        loc = self.page.locator("#cue")
        loc.scroll_into_view_if_needed()
        loc.tap()
        self.page.keyboard.type(text, delay=40)
        self.steps += 1


def run_once(browser, url, cam, task, with_words, seed, robot_id, policy, out):
    ctx = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True, is_mobile=True)
    try:
        return _run(ctx, url, cam, task, with_words, seed, robot_id, policy)
    except Exception as exc:  # a run that fails is reported with what the page showed, and skipped
        page = ctx.pages[0]
        page.screenshot(path=str(out / f"failed_{task}_{seed}.png"))
        status = page.locator("#status").inner_text()
        return {"task": task, "words": with_words, "seed": seed, "state": "script_failed", "steps": 0,
                "page_errors": [f"{type(exc).__name__}: {str(exc)[:300]}", f"status: {status}"]}
    finally:
        ctx.close()


def _run(ctx, url, cam, task, with_words, seed, robot_id, policy):
    rng = np.random.default_rng(seed)
    group = "rehearsal_words" if with_words else "rehearsal_no_words"
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"{url}?participant=R{seed:03d}&group={group}")
    page.wait_for_selector("#study:not([hidden])", timeout=30_000)
    page.wait_for_function("() => document.body.dataset.state === 'ready'", timeout=60_000)
    if page.locator("#robot").input_value() != robot_id:
        page.select_option("#robot", robot_id)
        page.wait_for_function("() => document.body.dataset.state === 'ready'", timeout=60_000)
    page.check("#consent")
    page.select_option("#task", task)
    with page.expect_response(lambda r: "/photo" in r.url, timeout=60_000):  # the task's fresh photo
        page.locator("#task-start").tap()
    page.wait_for_function("() => document.body.dataset.state === 'ready'", timeout=60_000)
    page.wait_for_timeout(300)
    if policy in page.locator("#policy option").evaluate_all("os => os.map((o) => o.value)"):
        page.click("#more")  # the experimenter's choice, before the phone is handed over
        page.select_option("#policy", policy)
        page.click("#more")
    hand = Hand(page, ctx.new_cdp_session(page), cam, rng)
    if task == "mop_around_table":
        hand.line(around_table(rng, cam), closed=True)
    else:
        hand.line(table_section(rng), closed=True)
        if not with_words:  # no words to say it: the cup gets a no-go outline
            hand.tap("#more")
            hand.tap("#nogo")
            hand.line(cup_outline(rng), closed=True)
            hand.tap("#nogo")
    page.wait_for_function("() => document.querySelectorAll('#steps li').length > 0", timeout=30_000)
    if with_words:  # (once the plan is read back: the panel has stopped moving)
        hand.words(WORDS[task])
        page.wait_for_timeout(300)
    hand.tap("#submit")
    page.wait_for_function("() => ['completed', 'partial', 'failed', 'cancelled', 'refused', 'interrupted']"
                           ".includes(document.body.dataset.state)", timeout=900_000)
    state = page.evaluate("() => document.body.dataset.state")
    if state in ("completed", "partial", "failed", "cancelled", "interrupted"):
        page.wait_for_selector("#questions:not([hidden])", timeout=20_000)
        v = {"completed": 5, "partial": 3}.get(state, 2)
        for q in ("ease", "confidence", "understood", "satisfaction"):
            page.locator(f"input[name=q-{q}][value='{v}']").check()
        page.locator("#questions-send").tap()
        page.wait_for_function("() => document.getElementById('study-note').textContent.includes('recorded')",
                               timeout=20_000)
    return {"task": task, "words": with_words, "seed": seed, "state": state, "steps": hand.steps,
            "page_errors": errors}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=20, help="runs per task (half with words)")
    ap.add_argument("--out", default="runs/rehearsal")
    ap.add_argument("--tasks", default="mop_around_table,wipe_avoid_cup")
    ap.add_argument("--policy", default="learned", help="the page's policy when the robot serves it")
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    workers = {"mop_around_table": ("realman_aidal", "aidal", ["--option", "category=living_room",
                                                                 "--option", "seed=4",
                                                                 "--option", "start=[1.2, 2.0, 0.0]"]),
               "wipe_avoid_cup": ("kuka_iiwa", "iiwa", IIWA)}
    tasks = args.tasks.split(",")
    procs, results = [], []
    try:
        first = None
        for task in tasks:
            robot, rid, extra = workers[task]
            wp = start_worker(robot, rid, out / "workers", connect=first, extra=extra, ready_timeout_s=300)
            first = first or wp.endpoint
            procs.append((task, rid, wp))
        with tablet_page(procs[0][2].endpoint, out, extra=["--study", str(out / "study")]) as url, \
                sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
            for task, rid, _ in procs:
                with Client(procs[0][2].endpoint) as c:
                    cam = c.photo(rid).camera
                for i in range(args.runs):
                    t0 = time.monotonic()
                    r = run_once(browser, url, cam, task, with_words=i % 2 == 0,
                                 seed=1000 * tasks.index(task) + i, robot_id=rid, policy=args.policy, out=out)
                    r["wall_s"] = round(time.monotonic() - t0, 1)
                    results.append(r)
                    print(json.dumps(r), flush=True)
            browser.close()
    finally:
        for _, _, wp in procs:
            wp.stop()
    (out / "rehearsal.json").write_text(json.dumps(results, indent=1))
    print("\n| task | words | runs | completed % | spec. steps (mean) |\n|---|---|---|---|---|")
    for task in tasks:
        for w in (True, False):
            rs = [r for r in results if r["task"] == task and r["words"] == w]
            if rs:
                done = 100 * sum(r["state"] == "completed" for r in rs) / len(rs)
                print(f"| {task} | {'yes' if w else 'no'} | {len(rs)} | {done:.0f} | "
                      f"{statistics.fmean(r['steps'] for r in rs):.1f} |")
    rep = write_report(load_sessions([out / "study"]), out / "report")
    print("\n" + table_markdown(rep.groups))
    return 0


if __name__ == "__main__":
    sys.exit(main())
