from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from anyuser_macros_standard.coverage import covered_fraction, plan_coverage, shortest_path
from shapely import affinity

TOOL = 0.30
SPACING = TOOL * 0.9


def plan(area, **kw):
    return plan_coverage(area, tool_width_m=TOOL, spacing_m=SPACING, **kw)


@pytest.mark.parametrize("area", [
    shapely.box(0, 0, 1, 1),
    affinity.rotate(shapely.box(0, 0, 1.5, 0.8), 27, origin="centroid"),
    shapely.Polygon([(0, 0), (1.4, 0), (1.1, 1.0), (0.2, 1.2)]),
], ids=["square", "rotated-rect", "quad"])
def test_convex_coverage_at_least_95_percent(area):
    p = plan(area)
    assert covered_fraction(p.region, p.waypoints, TOOL) >= 0.95


def test_table_area_with_a_wiping_pad():
    area, pad = shapely.box(0, 0, 0.6, 0.5), 0.08
    p = plan_coverage(area, tool_width_m=pad, spacing_m=pad * 0.9)
    assert covered_fraction(p.region, p.waypoints, pad) >= 0.95


def test_l_shape_coverage_and_stays_inside():
    L = shapely.Polygon([(0, 0), (2, 0), (2, 0.8), (0.8, 0.8), (0.8, 2), (0, 2)])
    p = plan(L)
    assert covered_fraction(p.region, p.waypoints, TOOL) >= 0.95
    assert L.buffer(1e-5).covers(shapely.LineString(p.waypoints))


def test_keepout_and_hole_are_respected():
    area = shapely.box(0, 0, 2, 2)
    rug = shapely.box(0.7, 0.7, 1.3, 1.3)
    p = plan(area, keepouts=[rug])
    path = shapely.LineString(p.waypoints)
    assert not path.intersects(rug.buffer(-1e-4))
    assert covered_fraction(p.region, p.waypoints, TOOL) >= 0.95
    holed = shapely.Polygon(area.exterior.coords, [rug.exterior.coords])
    p2 = plan(holed)
    assert not shapely.LineString(p2.waypoints).intersects(rug.buffer(-1e-4))


def test_sweep_direction_minimises_lanes():
    strip = affinity.rotate(shapely.box(0, 0, 3.0, 0.9), 30, origin=(0, 0))
    p = plan(strip)
    assert math.isclose(p.sweep_deg % 180, 30, abs_tol=1.0)
    assert p.n_lanes == 4  # ceil((0.9 - 0.3) / 0.27) + 1: lanes 0.2 m apart
    lanes = [(a, b) for (a, b), lane in zip(zip(p.waypoints[:-1], p.waypoints[1:], strict=False), p.is_lane,
                                            strict=True) if lane]
    for a, b in lanes:  # lanes run along the strip
        ang = math.degrees(math.atan2(b[1] - a[1], b[0] - a[0])) % 180
        assert math.isclose(ang, 30, abs_tol=1.0)


def test_rectangle_connections_are_right_angles():
    p = plan(shapely.box(0, 0, 1.2, 1.0))
    d = np.diff(p.waypoints, axis=0)
    heads = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    turns = (np.diff(heads) + 180) % 360 - 180
    assert np.allclose(np.abs(turns), 90, atol=1e-6)


def test_shortest_path_goes_around_a_keepout():
    region = shapely.box(0, 0, 3, 3).difference(shapely.box(1, 0.5, 2, 3.5))
    path = shortest_path(region, (0.5, 2.5), (2.5, 2.5))
    assert len(path) > 2
    assert region.buffer(1e-5).covers(shapely.LineString(path))


def test_empty_region_gives_an_empty_plan():
    area = shapely.box(0, 0, 1, 1)
    p = plan(area, keepouts=[shapely.box(-1, -1, 2, 2)])
    assert len(p.waypoints) == 0 and p.n_lanes == 0


def test_an_area_only_the_pads_rim_reaches_gives_an_empty_plan_without_nan_geometry():
    # beside a workspace by less than half a tool: within the pad's reach of it, but the tool's
    # centre may go nowhere in it (lanes were cut from an empty region's NaN bounds)
    import warnings

    within = shapely.box(0.0, 0.0, 1.0, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = plan_coverage(shapely.box(1.02, 0.2, 1.5, 0.8), tool_width_m=0.1, spacing_m=0.08,
                          within=within)
    assert not p.region.is_empty and len(p.waypoints) == 0


def test_a_non_turning_footprint_sweeps_its_own_shape():
    region = shapely.box(0, 0, 1.0, 0.2)
    pad = shapely.box(-0.075, -0.1, 0.075, 0.1)
    path = np.array([[0.075, 0.1], [0.5, 0.1], [0.925, 0.1]])
    # the rectangle sweeps the whole strip, corners included; a disc of its width does not
    assert covered_fraction(region, path, 0.15, pad) == pytest.approx(1.0)
    assert covered_fraction(region, path, 0.15) < 0.8
    assert covered_fraction(region, path[:1], 0.15, pad) == pytest.approx(0.15 * 0.2 / 0.2)


def test_a_curved_outline_gets_an_edge_pass(monkeypatch):
    # an ellipse about two tool widths across: lanes inside it leave its rim
    ellipse = affinity.scale(shapely.Point(0, 0).buffer(1.0), 0.6, 0.45)
    p = plan_coverage(ellipse, tool_width_m=0.45, spacing_m=0.405)
    with_rim = covered_fraction(p.region, p.waypoints, 0.45)
    monkeypatch.setattr("anyuser_macros_standard.coverage.EDGE_MISS", 1.0)
    q = plan_coverage(ellipse, tool_width_m=0.45, spacing_m=0.405)
    lanes_only = covered_fraction(q.region, q.waypoints, 0.45)
    assert with_rim >= 0.95 and with_rim > lanes_only + 0.05, (with_rim, lanes_only)
    # a rectangle's lanes leave only its corners: no edge pass, right-angle connections kept
    box = plan(shapely.box(0, 0, 1.2, 1.0))
    assert covered_fraction(box.region, box.waypoints, TOOL) >= 0.95


def test_a_small_half_beside_its_keepout_is_covered_to_its_edges():
    # "keep to the left half" of a small area: the other half is a keep-out the tool never
    # enters (its centre half a tool width from it), but the drawn outline is no wall: with the
    # centre kept half a tool inside the outline too, a hand-drawn 0.8 x 0.7 m half got one lane
    # down its middle (65 % covered in the benchmark); a quarter inside, it is covered
    area = shapely.Polygon([(0, 0), (1.62, 0.03), (1.58, 0.71), (0.02, 0.68)])
    other = shapely.box(0.8, -1, 3, 2).intersection(area)
    half = area.difference(other)
    p = plan_coverage(area, tool_width_m=0.45, spacing_m=0.36, keepouts=[other])
    assert covered_fraction(half, p.waypoints, 0.45) >= 0.97
    # (the lanes keep half a tool width from it; a connection between them may graze it by mm)
    assert min(other.distance(shapely.Point(*w)) for w in p.waypoints) >= 0.225 - 0.01
    # as before: half a tool inside the outline
    q = plan_coverage(area, tool_width_m=0.45, spacing_m=0.36, keepouts=[other], outline_inset=0.5)
    assert covered_fraction(half, q.waypoints, 0.45) < 0.95


def test_a_plans_connections_grow_its_region_once_not_per_visibility_test(monkeypatch):
    """Around round keep-outs a plan's shortest-path connections test thousands of vertex
    pairs; each test used to re-buffer the whole region (seconds per plan, the GIL held)."""
    from shapely.geometry.base import BaseGeometry

    calls = []
    buffer = BaseGeometry.buffer
    monkeypatch.setattr(BaseGeometry, "buffer",
                        lambda self, *a, **k: calls.append(a) or buffer(self, *a, **k))
    area = shapely.Point(0, 0).buffer(1.5, quad_segs=32)
    keepouts = [shapely.box(-0.4, -0.3, 0.3, 0.4), shapely.Point(0.8, -0.6).buffer(0.2)]
    plan = plan_coverage(area, tool_width_m=0.3, spacing_m=0.25, keepouts=keepouts)
    assert len(plan.waypoints) > 50 and plan.region.contains(shapely.Point(0.8, -0.6)) is False
    assert len(calls) < 40, f"{len(calls)} buffers for one plan"
