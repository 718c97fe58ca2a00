"""Keep-out strokes: drawn as closed outlines, grounded on the plane, never entered by
coverage, never crossed by a path (refused, with the rest of that stroke skipped), drawn
hatched on the overlay; an open or all-covering keep-out is a structured error."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely

from anyuser.pipeline import plan, run_job
from anyuser.sketch import Sketch, segment_sketch
from anyuser.testing.kinematic import KinematicRobot
from anyuser.viz.plots import NO_GO, plan_overlay
from anyuser.wire import Job, JobError, parse_sketch
from tests.conftest import densify

AREA = [(1.0, 1.0), (3.0, 1.0), (3.0, 3.0), (1.0, 3.0), (1.0, 1.0)]
RUG = [(1.7, 1.7), (2.3, 1.7), (2.3, 2.3), (1.7, 2.3), (1.7, 1.7)]


def px(camera, world, spacing=0.02):
    return camera.plane_to_pixel(densify(world, spacing))


def sketch(camera, *strokes_kinds):
    strokes = [px(camera, w) for w, _ in strokes_kinds]
    return Sketch(camera.width, camera.height, tuple(strokes), None, tuple(k for _, k in strokes_kinds))


def test_keepout_is_grounded_not_a_segment(top_camera):
    r = segment_sketch(sketch(top_camera, (AREA, "path"), (RUG, "keepout")), grounding=top_camera)
    assert [s.stroke for s in r.segments] == [0] and r.segments[0].is_area
    (k,) = r.keepouts
    assert k.stroke == 1 and shapely.Polygon(k.ground).area == pytest.approx(0.36, rel=0.03)
    assert "keepouts" in r.to_dict()


def test_coverage_never_enters_a_drawn_keepout(top_camera):
    run = run_job(Job(sketch(top_camera, (AREA, "path"), (RUG, "keepout")), camera=top_camera),
                  KinematicRobot((0.8, 0.8, 0.0)))
    (o,) = run.result.segments
    assert o.macro == "cover_area" and o.status == "completed"
    rug = shapely.Polygon(RUG)
    assert not shapely.LineString(run.result.trajectory[:, :2]).intersects(rug.buffer(-0.02))


def test_a_path_into_a_keepout_is_routed_around_it(top_camera):
    path = [(0.8, 2.0), (1.5, 2.0), (2.5, 2.0), (3.2, 2.0), (3.2, 3.0)]
    run = run_job(Job(sketch(top_camera, (path, "path"), (RUG, "keepout")), camera=top_camera),
                  KinematicRobot((0.8, 2.0, 0.0)))
    rug = shapely.Polygon(RUG)
    assert not shapely.LineString(run.result.trajectory[:, :2]).intersects(rug)
    (d,) = run.result.detours
    assert d.status == "driven" and "keep-out" in d.why and d.length_m > 0
    # the stroke beyond the rug is driven to its end
    assert np.hypot(*(run.result.trajectory[-1, :2] - (3.2, 3.0))) < 0.05
    statuses = [o.status for o in run.result.segments]
    assert "keepout" not in statuses and statuses[-1] == "completed"


def test_without_detours_a_path_into_a_keepout_is_refused_and_the_rest_of_its_stroke_skipped(top_camera):
    path = [(0.8, 2.0), (1.5, 2.0), (2.5, 2.0), (3.2, 2.0), (3.2, 3.0)]
    run = run_job(Job(sketch(top_camera, (path, "path"), (RUG, "keepout")), camera=top_camera,
                      params={"detours": False}), KinematicRobot((0.8, 2.0, 0.0)))
    statuses = [o.status for o in run.result.segments]
    assert "keepout" in statuses and run.result.status == "partial" and not run.result.detours
    first = statuses.index("keepout")
    assert all(s == "skipped" for s in statuses[first + 1:])
    assert not shapely.LineString(run.result.trajectory[:, :2]).intersects(shapely.Polygon(RUG))


def test_an_open_keepout_is_a_structured_error(top_camera):
    d = sketch(top_camera, (AREA, "path"), ([(1.7, 1.7), (2.3, 1.7), (2.3, 2.3)], "keepout")).to_dict()
    with pytest.raises(JobError) as e:
        parse_sketch(json.dumps(d))
    assert (e.value.code, e.value.field) == ("keepout_not_closed", "sketch.strokes[1]")


def test_a_keepout_covering_the_whole_area_is_a_structured_error(top_camera):
    big = [(0.5, 0.5), (3.5, 0.5), (3.5, 3.5), (0.5, 3.5), (0.5, 0.5)]
    d = sketch(top_camera, (AREA, "path"), (big, "keepout")).to_dict()
    with pytest.raises(JobError) as e:
        parse_sketch(json.dumps(d))
    assert e.value.code == "keepout_covers_area" and e.value.field == "sketch.kinds"


def test_kinds_must_match_the_strokes_and_old_files_stay_valid(top_camera):
    d = sketch(top_camera, (AREA, "path"), (RUG, "keepout")).to_dict()
    assert parse_sketch(json.dumps(d)).kinds == ("path", "keepout")
    d["kinds"] = ["path"]
    with pytest.raises(JobError) as e:
        parse_sketch(json.dumps(d))
    assert e.value.field == "sketch.kinds"
    del d["kinds"]
    assert parse_sketch(json.dumps(d)).kinds is None


def test_an_area_kind_covers_an_open_stroke(top_camera):
    u = [(1.0, 1.0), (3.0, 1.0), (3.0, 3.0), (1.0, 3.0)]  # three sides only: a path, unless marked
    assert not segment_sketch(sketch(top_camera, (u, "path")), grounding=top_camera).segments[0].is_closed
    (s,) = segment_sketch(sketch(top_camera, (u, "area")), grounding=top_camera).segments
    assert s.is_closed and s.is_area


def test_the_overlay_draws_keepouts_hatched_in_red(top_camera):
    p = plan(sketch(top_camera, (AREA, "path"), (RUG, "keepout")), grounding=top_camera)
    im = np.asarray(plan_overlay(p)).astype(int)
    c = top_camera.plane_to_pixel(np.array([[2.0, 2.0]]))[0]
    x0, y0 = (top_camera.plane_to_pixel(np.array([[1.7, 1.7]]))[0]).astype(int)
    x1, y1 = (top_camera.plane_to_pixel(np.array([[2.3, 2.3]]))[0]).astype(int)
    patch = im[min(y0, y1):max(y0, y1), min(x0, x1):max(x0, x1)]
    red = (np.abs(patch - np.array(NO_GO)).sum(axis=2) < 90).mean()
    assert red > 0.05, red  # the hatching, inside the outline
    assert c[0] > 0


def test_the_approach_to_a_stroke_does_not_cross_a_keepout(top_camera):
    # the robot stands left of the rug, the path starts right of it: the drive there would cross it
    path = [(2.6, 2.0), (3.3, 2.0)]
    job = sketch(top_camera, (path, "path"), (RUG, "keepout"))
    run = run_job(Job(job, camera=top_camera, params={"detours": False}), KinematicRobot((1.2, 2.0, 0.0)))
    assert run.result.segments[0].status == "keepout"
    assert len(run.result.trajectory) == 1  # not moved at all
    # with detours the way there goes around the rug, and the path is driven
    run = run_job(Job(job, camera=top_camera), KinematicRobot((1.2, 2.0, 0.0)))
    assert not shapely.LineString(run.result.trajectory[:, :2]).intersects(shapely.Polygon(RUG))
    assert run.result.status == "completed" and run.result.detours[0].status == "driven"


def _area_around_a_box(top_camera, coverage_min):
    from anyuser.testing.kinematic import Box

    box = Box("stool", (2.0, 2.0), (0.2, 0.2), 0.0, 0.5, 0.0, known=False)  # put down after the photo
    job = Job(sketch(top_camera, (AREA, "path")), camera=top_camera, params={"coverage_min": coverage_min})
    (o,) = run_job(job, KinematicRobot((0.8, 0.8, 0.0), [box])).result.segments
    return o


def test_an_area_swept_to_coverage_min_is_done_though_an_obstacle_cost_legs(top_camera):
    o = _area_around_a_box(top_camera, 0.80)
    assert o.covered_fraction >= 0.8 and "skipped legs" in o.detail and o.status == "completed"
    # asked for more than an obstacle in its middle leaves sweepable: not done
    o = _area_around_a_box(top_camera, 1.0)
    assert o.status == "blocked" and "skipped legs" in o.detail
