"""The action resolutions of the paper's study: their tokens come from the macro plugin, the
rules answer in the job's set, the executor turns by what the set allows."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from anyuser.errors import JobError, UnknownNameError
from anyuser.pipeline import run_job
from anyuser.policy import DecisionContext
from anyuser.policy.base import Task
from anyuser.policy.rules import RulesPolicy
from anyuser.policy.vocab import turn_for
from anyuser.sketch import Sketch, segment_sketch
from anyuser.testing.kinematic import KinematicRobot
from anyuser.wire import Job, parse_job
from tests.conftest import densify

SEG = segment_sketch(Sketch.from_points(800, 600, [densify([(100, 300), (150, 300)])]))
BASE = SEG.segments[0]
ON = DecisionContext(perception=True)
OFF = DecisionContext(perception=False)


def rules_in(catalog, name):
    return RulesPolicy().begin(Task(SEG, actions=catalog.action_set(name)))


def test_the_sets_and_their_turns(anyuser_catalog):
    cat = anyuser_catalog
    assert cat.action_set_names() == ["base", "coarse", "continuous", "fine"]
    assert cat.turns("coarse") == {"forward": 0.0, "turn_p90": 90.0, "turn_n90": -90.0}
    assert sorted(cat.turns("fine").values()) == [-90.0, -45.0, -22.5, 0.0, 22.5, 45.0, 90.0]  # the paper's
    cont = cat.action_set("continuous")
    assert cont.regressed == "turn_yaw" and cont.turns == {"forward": 0.0}
    for name in cat.action_set_names():  # interactions and areas are in every set
        assert {"check_under", "cover_area", "forward"} <= set(cat.action_set(name).tokens)
    with pytest.raises(UnknownNameError) as e:
        cat.action_set("ultra")
    assert e.value.code == "unknown_action_set" and "coarse" in str(e.value)


def test_base_set_is_rule_r2_exactly(anyuser_catalog):
    base = anyuser_catalog.action_set("base")
    for dpsi in np.linspace(-179, 179, 1433):
        token, conf = turn_for(float(dpsi))
        assert base.nearest(float(dpsi))[0] == token
        assert base.confidence(float(dpsi)) == pytest.approx(conf)


@pytest.mark.parametrize(("name", "dpsi", "token", "yaw"), [
    ("coarse", 40.0, "forward", None), ("coarse", 50.0, "turn_p90", None),
    ("coarse", -46.0, "turn_n90", None),
    ("fine", 20.0, "turn_p22", None), ("fine", 40.0, "turn_p45", None), ("fine", -80.0, "turn_n90", None),
    ("fine", 10.0, "forward", None),
    ("continuous", 37.0, "turn_yaw", 37.0), ("continuous", -3.5, "turn_yaw", -3.5),
])
def test_rules_answer_in_the_jobs_set(anyuser_catalog, name, dpsi, token, yaw):
    d = rules_in(anyuser_catalog, name).decide(replace(BASE, dpsi_deg=dpsi), OFF)
    assert (d.macro, d.yaw_deg) == (token, yaw) and d.rule == "R2"
    assert d.macro in anyuser_catalog.action_set(name).tokens


@pytest.mark.parametrize(("name", "token", "yaw"), [
    ("base", "turn_p45", None), ("coarse", "turn_p90", None), ("fine", "turn_p22", None),
    ("continuous", "turn_yaw", 45.0)])
def test_rule_r4_too_low_never_drives_on(anyuser_catalog, name, token, yaw):
    low = DecisionContext(perception=True, obstacle_ahead=True, clearance_m=0.2, h_clearance_m=1.0)
    d = rules_in(anyuser_catalog, name).decide(replace(BASE, dpsi_deg=4.0), low)
    assert (d.macro, d.yaw_deg, d.rule) == (token, yaw, "R4")
    unknown = DecisionContext(perception=True, obstacle_ahead=True, h_clearance_m=1.0)
    assert rules_in(anyuser_catalog, name).decide(replace(BASE, dpsi_deg=4.0), unknown).macro == "check_under"


ROUTE = [(0.5, 1.0), (2.0, 1.0), (2.0 + 1.2 * np.cos(np.radians(35)), 1.0 + 1.2 * np.sin(np.radians(35)))]


@pytest.mark.parametrize(("name", "turn"), [("base", "turn_p45"), ("fine", "turn_p45"),
                                            ("coarse", "forward"), ("continuous", "turn_yaw")])
def test_a_job_runs_in_its_set(top_camera, name, turn):
    # a 35° corner: each resolution turns by what it has; the regressed yaw lands on the end
    px = top_camera.plane_to_pixel(densify(ROUTE, 0.02))
    sk = Sketch(top_camera.width, top_camera.height, (px,))
    run = run_job(Job(sk, camera=top_camera, params={"action_set": name}), KinematicRobot((0.5, 1.0, 0.0)))
    macros = [s.macro for s in run.result.segments]
    assert turn in macros, macros
    end_err = float(np.hypot(*(run.result.trajectory[-1, :2] - ROUTE[-1])))
    if name == "continuous":
        assert end_err < 0.05
        assert any(d.yaw_deg is not None and abs(d.yaw_deg - 35.0) < 3.0 for d in run.plan.decisions)
    elif name == "coarse":
        assert end_err > 0.3  # no 35° turn to take: it drives on straight (the study's point)


def test_an_unknown_set_is_refused_at_validation():
    msg = {"schema": "anyuser.job/1", "sketch": {"width": 100, "height": 100,
                                                   "strokes": [[[1, 1], [50, 50]]]},
           "params": {"action_set": "ultra"}}
    with pytest.raises(JobError) as e:
        parse_job(json.dumps(msg))
    assert (e.value.code, e.value.field) == ("unknown_action_set", "params.action_set")
