from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from anyuser_robot_kuka_iiwa import DEFAULT_PARAMS
from anyuser_robot_kuka_iiwa.kinematics import JOINT_NAMES, JOINT_VEL_RAD_S, ToolIK
from anyuser_robot_kuka_iiwa.urdf_gen import JOINTS, URDF_PATH

from anyuser.pipeline import run_job
from anyuser.sketch import Sketch
from anyuser.wire import Job

pytestmark = pytest.mark.sim


def at(iiwa, x: float, y: float) -> tuple[float, float]:
    """A point given in the arm's cell (base at its origin) in the shared world."""
    return (x + iiwa.origin_xy[0], y + iiwa.origin_xy[1])
FACTS = Path(__file__).resolve().parent / "data" / "kuka_iiwa7_r800_joints.json"


def test_urdf_forward_kinematics_matches_the_facts():
    ik = ToolIK(np.eye(4), 0.01)
    ik.set_q(np.zeros(7))
    assert ik.fk("lbr_link_ee")[:3, 3] == pytest.approx([0, 0, 1.266], abs=1e-9)
    assert ik.fk("tool_tip")[2, 3] == pytest.approx(1.266 + 0.11, abs=1e-9)
    chain = [np.linalg.norm(ik.fk(f"lbr_link_{i + 1}")[:3, 3] - ik.fk(f"lbr_link_{i}")[:3, 3])
             for i in range(7)]
    assert chain == pytest.approx([np.linalg.norm(j[3]) for j in JOINTS], abs=1e-9)


def test_urdf_joints_equal_the_public_facts():
    import xml.etree.ElementTree as ET

    facts = {j["name"]: j for j in json.loads(FACTS.read_text()) if j["type"] == "revolute"}
    root = ET.parse(URDF_PATH).getroot()
    for j in root.iter("joint"):
        if j.get("type") != "revolute":
            continue
        f = facts[j.get("name")]
        assert [float(v) for v in j.find("origin").get("xyz").split()] == pytest.approx(f["origin_xyz"])
        assert [float(v) for v in j.find("axis").get("xyz").split()] == pytest.approx(f["axis"])
        lim = j.find("limit")
        assert float(lim.get("lower")) == pytest.approx(f["lower"], abs=1e-6)
        assert float(lim.get("upper")) == pytest.approx(f["upper"], abs=1e-6)
        assert float(lim.get("velocity")) == pytest.approx(f["velocity"], abs=1e-6)
    assert len(facts) == 7


@pytest.mark.parametrize("xy", [(0.22, 0.0), (0.4, -0.3), (0.55, 0.3), (0.66, 0.0), (0.3, 0.4)])
def test_placo_reaches_table_targets_within_2_mm(iiwa, xy):
    from anyuser_robot_kuka_iiwa.kinematics import SEED_Q

    iiwa.ik.set_q(SEED_Q)
    target = iiwa._target_xyz(np.array(at(iiwa, *xy)))
    _q, err = iiwa.ik.solve(target)
    assert err <= 0.002
    z_axis = iiwa.ik.fk()[:3, 2]
    assert z_axis @ np.array([0, 0, -1.0]) > math.cos(math.radians(1.0))  # tool normal down


def test_sapien_tracks_placo_within_5_mm_and_caps_hold(iiwa):
    iiwa.reset(at(iiwa, 0.35, -0.2))
    n0 = len(iiwa.tracking_errors_m)
    iiwa.max_tool_speed_mps = 0.0
    for _ in range(12):
        assert not iiwa.move_step(0.015).refused
    iiwa.rotate(math.pi / 2)
    for _ in range(12):
        assert not iiwa.move_step(0.015).refused
    errs = np.array(iiwa.tracking_errors_m[n0:])
    assert errs.max() <= 0.005
    p = iiwa.pose()
    assert (p.x_m, p.y_m) == pytest.approx(at(iiwa, 0.35 + 0.18, -0.2 + 0.18), abs=0.005)
    qvel = np.abs(np.asarray(iiwa.art.get_qvel()))
    assert np.all(qvel <= JOINT_VEL_RAD_S * 1.05)
    assert iiwa.max_tool_speed_mps <= 0.15  # commanded at 0.12 m/s; the simulated pad stays under 0.15


def test_workspace_and_keepouts_refuse_and_change_nothing(iiwa):
    iiwa.reset(at(iiwa, 0.4, 0.0))
    before = iiwa.pose()
    r = iiwa.move_step(1.0)
    assert r.refused and "workspace" in r.reason
    assert iiwa.pose().x_m == pytest.approx(before.x_m, abs=1e-3)
    iiwa.reset(at(iiwa, 0.55, 0.26), math.pi / 2)
    r = iiwa.move_step(0.08)
    assert r.refused and "keep-out" in r.reason


def test_cup_is_seen_ahead_and_clearance_is_measured(iiwa):
    iiwa.reset(at(iiwa, 0.55, 0.28), math.pi / 2)  # heading +y, cup centre 12 cm ahead
    assert iiwa.obstacle_ahead(0.05)
    assert iiwa.clearance_under() == pytest.approx(0.0, abs=0.03)
    iiwa.reset(at(iiwa, 0.35, -0.2), 0.0)
    assert not iiwa.obstacle_ahead(0.05)
    assert iiwa.clearance_under() is None


@pytest.mark.parametrize("height_m", [0.04, 0.09])
def test_the_free_height_under_a_raised_object_is_measured(iiwa, height_m):
    # a cup's clearance is 0, which a stub answering 0.0 also gives: a shelf raised above the
    # top has the free height under it measured (two heights: no constant passes both)
    iiwa.reset(at(iiwa, 0.35, -0.2), 0.0)
    top = iiwa.scene.top_z_m
    x, y = at(iiwa, 0.35 + 0.12, -0.2)
    shelf = iiwa.world.add_box("shelf", (x, y, top + height_m + 0.01), (0.04, 0.06, 0.01), (0.5, 0.4, 0.3))
    try:
        assert iiwa.clearance_under() == pytest.approx(height_m, abs=0.005)
    finally:
        iiwa.world.scene.remove_actor(shelf)
    assert iiwa.clearance_under() is None


def test_table_coverage_over_0_3_m2(iiwa):
    iiwa.reset(at(iiwa, 0.3, -0.2))
    cam = iiwa.camera_model()
    area = [at(iiwa, x, y) for x, y in ((0.16, -0.305), (0.665, -0.305), (0.665, 0.305), (0.16, 0.305),
                                        (0.16, -0.305))]
    px = cam.plane_to_pixel(np.array(area))
    dense = np.vstack([np.linspace(a, b, 30, endpoint=False) for a, b in itertools.pairwise(px)])
    sk = Sketch(cam.width, cam.height, (np.vstack([dense, px[-1:]]),))
    run = run_job(Job(sk, camera=cam), iiwa, robot_defaults=DEFAULT_PARAMS)
    (o,) = run.result.segments
    assert o.macro == "cover_area" and o.status == "completed"
    assert shapely.Polygon(area).area >= 0.3
    assert o.covered_fraction >= 0.95
    assert o.adherent


def test_overhead_photo_and_camera_model(iiwa):
    png = iiwa.photo_png()
    assert png[:4] == b"\x89PNG"
    cam = iiwa.camera_model()
    pts = iiwa.camera.points_world()
    u, v = 320, 240
    if not np.isnan(pts[v, u]).any() and abs(pts[v, u, 2] - iiwa.scene.top_z_m) < 1e-3:
        assert cam.pixel_to_plane([[u + 0.5, v + 0.5]])[0] == pytest.approx(pts[v, u, :2], abs=2e-3)
    assert JOINT_NAMES[0] == "lbr_A1"


def test_a_section_with_the_cup_in_it_is_wiped_around_the_cup(iiwa):
    """The paper's study task ("wipe this section of the table, avoiding the cup") drawn with no
    no-go outline: the lanes keep the pad clear of the cup by what the sensing stops for, so no
    leg is cut short at it and the section is done (it once lost a third of its legs there)."""
    from anyuser_robot_kuka_iiwa.urdf_gen import PAD_RADIUS_M

    iiwa.reset(at(iiwa, 0.3, -0.2))
    cam = iiwa.camera_model()
    area = [at(iiwa, x, y) for x, y in ((0.36, 0.22), (0.62, 0.22), (0.62, 0.55), (0.36, 0.55), (0.36, 0.22))]
    px = cam.plane_to_pixel(np.array(area))
    dense = np.vstack([np.linspace(a, b, 30, endpoint=False) for a, b in itertools.pairwise(px)])
    sk = Sketch(cam.width, cam.height, (np.vstack([dense, px[-1:]]),))
    run = run_job(Job(sk, camera=cam), iiwa, robot_defaults=DEFAULT_PARAMS)
    (o,) = run.result.segments
    assert o.macro == "cover_area" and o.status == "completed", o.detail
    assert "blocked" not in o.detail
    cup = next(c.footprint for c in iiwa.scene.clutter if "cup" in c.name)
    pads = shapely.LineString(run.result.trajectory[:, :2]).buffer(PAD_RADIUS_M)
    assert pads.distance(cup) >= 0.02
