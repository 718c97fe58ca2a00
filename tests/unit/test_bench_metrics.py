"""The benchmark's metrics on constructed trajectories: against the intended geometry, with
skipped, refused and cancelled segments."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from anyuser.benchmark import metrics as M

PATH = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])  # east 2 m, then north 2 m


def out(index, macro, a, b, status="completed", **kw):
    return {
        "index": index,
        "macro": macro,
        "status": status,
        "trajectory_range": [a, b],
        "safety_events": [],
        "clearance_m": None,
        **kw,
    }


def line(*pts, n=21):
    pts = np.asarray(pts, float)
    seg = [np.linspace(p, q, n) for p, q in itertools.pairwise(pts)]
    xy = np.vstack(seg)
    return np.column_stack([xy, np.zeros(len(xy))])


def test_the_intended_piece_is_cut_between_the_projections_of_the_drawn_ends():
    drawn = np.array([[0.1, 0.08], [1.9, -0.05]])  # a drawn first segment, a little off
    piece, end = M.intended_piece(PATH, drawn)
    assert np.allclose(piece[0], [0.1, 0.0]) and np.allclose(piece[-1], [1.9, 0.0])
    assert end == pytest.approx(1.9)
    # the next piece starts no earlier than where this one ended, even if drawn overlapping
    piece2, end2 = M.intended_piece(PATH, np.array([[1.5, 0.1], [2.05, 1.0]]), after=end)
    assert np.allclose(piece2[0], [1.9, 0.0]) and np.allclose(piece2[-1], [2.0, 1.0])
    assert end2 == pytest.approx(3.0)


def test_a_path_segment_succeeds_at_the_intended_end_and_adheres_within_the_band():
    th = M.FLOOR
    piece = np.array([[0.0, 0.0], [2.0, 0.0]])
    good = line([0, 0], [1.0, 0.2], [2.0, 0.1])  # 20 cm off at most, ends 10 cm off
    s = M.score_path(
        out(0, "forward", 0, len(good)),
        piece,
        good,
        th,
        label="forward",
        turn_deg=0.0,
        truth_clearance_m=None,
        keepouts=None,
    )
    assert s.success and s.adherent and s.reason == ""
    wide = line([0, 0], [1.0, 0.4], [2.0, 0.1])  # 40 cm off on the way, ends within the band
    s = M.score_path(
        out(0, "forward", 0, len(wide)),
        piece,
        wide,
        th,
        label="forward",
        turn_deg=0.0,
        truth_clearance_m=None,
        keepouts=None,
    )
    assert s.success and not s.adherent
    short = line([0, 0], [1.5, 0.0])  # stopped 0.5 m short
    s = M.score_path(
        out(0, "forward", 0, len(short)),
        piece,
        short,
        th,
        label="forward",
        turn_deg=0.0,
        truth_clearance_m=None,
        keepouts=None,
    )
    assert not s.success and s.reason == "end_off" and s.adherent


def test_a_turns_angle_is_its_geometry_adherence_not_success():
    piece = np.array([[2.0, 0.0], [2.0, 2.0]])
    traj = line([2.0, 0.0], [2.0, 2.0])
    traj[:, 2] = np.pi / 2
    kw = dict(label="turn_p90", turn_deg=90.0, truth_clearance_m=None, keepouts=None)
    ok = M.score_path(out(1, "turn_p90", 0, len(traj)), piece, traj, M.FLOOR, **kw)
    assert ok.success and ok.heading_error_deg == pytest.approx(0.0, abs=1e-6)
    traj[-1, 2] = np.radians(45)  # arrived, but facing 45° off
    off = M.score_path(out(1, "turn_p90", 0, len(traj)), piece, traj, M.FLOOR, **kw)
    # the paper: SSSPAR counts "angular error for turns"; the turn got there (SSSR)
    assert off.success and not off.adherent and off.heading_error_deg == pytest.approx(45.0)


def test_a_route_segment_stopped_right_in_front_of_what_it_cannot_pass_under_succeeded():
    # the paper's "not traversable": the segment ends there; its intended end lies under the table
    piece = np.array([[0.0, 0.0], [1.0, 0.0]])
    traj = line([0.0, 0.0], [0.6, 0.0])
    kw = dict(label="forward", turn_deg=0.0, truth_clearance_m=0.40, keepouts=None)
    right = M.score_path(out(0, "check_under", 0, len(traj), clearance_m=0.41, traversable=False),
                         piece, traj, M.FLOOR, **kw)
    assert right.success and right.measured_ok and not right.end_ok
    wrong = M.score_path(out(0, "check_under", 0, len(traj), clearance_m=0.30, traversable=False),
                         piece, traj, M.FLOOR, **kw)
    assert not wrong.success and wrong.reason == "end_off"  # measured wrong: it should have gone on
    unmeasured = M.score_path(out(0, "forward", 0, len(traj)), piece, traj, M.FLOOR, **kw)
    assert not unmeasured.success and unmeasured.reason == "end_off"


def test_check_under_is_judged_by_the_clearance_it_measured():
    piece = np.array([[0.0, 0.0], [1.0, 0.0]])
    traj = line([0.0, 0.0], [0.6, 0.0])  # the base stops in front of the table
    kw = dict(label="check_under", turn_deg=0.0, truth_clearance_m=0.62, keepouts=None)
    right = M.score_path(out(0, "check_under", 0, len(traj), clearance_m=0.615), piece, traj, M.FLOOR, **kw)
    wrong = M.score_path(out(0, "check_under", 0, len(traj), clearance_m=0.55), piece, traj, M.FLOOR, **kw)
    none = M.score_path(out(0, "forward", 0, len(traj)), piece, traj, M.FLOOR, **kw)
    assert right.success and not wrong.success and wrong.reason == "clearance_wrong"
    assert not none.success and none.reason == "no_clearance_measured"
    # measured right, then stopped: a failure with its reason (the failure table had a blank one)
    refused = M.score_path(out(0, "check_under", 0, len(traj), status="refused", clearance_m=0.615),
                           piece, traj, M.FLOOR, **kw)
    assert not refused.success and refused.reason == "refused"


def test_skipped_and_refused_segments_are_processed_but_neither_success_nor_adherent():
    traj = line([0, 0], [1, 0])
    for status in ("skipped", "keepout"):
        s = M.score_path(
            out(2, "none", len(traj), len(traj), status=status),
            PATH,
            traj,
            M.FLOOR,
            label="forward",
            turn_deg=0.0,
            truth_clearance_m=None,
            keepouts=None,
        )
        assert not s.driven and not s.success and not s.adherent and s.reason == status


def test_cover_area_needs_coverage_and_never_enters_a_keepout():
    region = shapely.box(0, 0, 1, 1)
    rug = shapely.box(0.6, 0.6, 1.0, 1.0)
    tool = shapely.Point(0, 0).buffer(0.15)
    lanes = line(
        *[
            (x, y)
            for k, x in enumerate(np.arange(0.1, 1.0, 0.2))
            for y in ((0.1, 0.9) if k % 2 == 0 else (0.9, 0.1))
        ]
    )
    s = M.score_area(
        out(0, "cover_area", 0, len(lanes)),
        region,
        lanes,
        M.FLOOR,
        label="cover_area",
        tool=tool,
        keepouts=None,
    )
    assert s.success and s.coverage >= 0.9 and s.adherent
    s = M.score_area(
        out(0, "cover_area", 0, len(lanes)),
        region.difference(rug),
        lanes,
        M.FLOOR,
        label="cover_area",
        tool=tool,
        keepouts=rug,
    )
    assert not s.success and s.keepout_entered and s.reason == "keepout_entered" and not s.adherent
    half = lanes[: len(lanes) // 3]
    s = M.score_area(
        out(0, "cover_area", 0, len(half)),
        region,
        half,
        M.FLOOR,
        label="cover_area",
        tool=tool,
        keepouts=None,
    )
    assert not s.success and s.reason == "coverage_low"


def _task(id_, length, flags, n=None, category="living_room"):
    """A route task: (success, adherent) per segment; a failed one ended off its intended end."""
    t = M.TaskScore(id_, category, length, "completed", len(flags) if n is None else n)
    for i, (ok, adh) in enumerate(flags):
        t.segments.append(M.SegmentScore(i, "forward", "forward", True, ok, adh, "" if ok else "end_off",
                                         objective=True, end_ok=ok))
    return t


def test_the_four_rates_by_length_and_a_cancelled_task_fails_the_full_task_rates():
    tasks = [
        _task("a", "short", [(True, True), (True, True)]),
        _task("b", "short", [(True, False), (False, False)]),
        # cancelled after one good segment of three: its unprocessed segments count nowhere
        # in SSSR, but the task is not fully completed
        _task("c", "long", [(True, True)], n=3),
    ]
    assert M.rate(tasks, "sssr") == pytest.approx(4 / 5)
    # SSSPAR: adherent over *successful* segments (4 successes, 3 of them adherent)
    assert M.rate(tasks, "ssspar") == pytest.approx(3 / 4)
    assert M.rate(tasks, "ftcr") == pytest.approx(1 / 3, abs=1e-4)
    assert M.rate(tasks, "ftspar") == pytest.approx(1 / 3, abs=1e-4)
    s = M.summary(tasks)
    assert s["sssr"]["short"] == 0.75 and s["sssr"]["long"] == 1.0 and s["sssr"]["medium"] is None
    assert s["ftcr"]["long"] == 0.0 and s["n_segments"] == 5
    assert s["failure_reasons"] == {"end_off": 1}
    back = M.TaskScore.from_dict(tasks[2].to_dict())
    assert back.ftc is False and back.processed == 1


def test_ftcr_is_the_primary_objective_and_ftspar_also_keeps_the_band():
    # a route whose middle segment ended off its intended end but whose end was reached: a minor
    # departure does not fail the task (FTCR), and it was in the band throughout (FTSPAR too)
    minor = _task("m", "medium", [(True, True), (False, True), (True, True)])
    # the same, but it left the band on the way: completed, not within the tolerances
    wide = _task("w", "medium", [(True, True), (True, False), (True, True)])
    # the route's end not reached
    short = _task("s", "medium", [(True, True), (True, True), (False, True)])
    assert minor.ftc and minor.ftspa and not minor.ftc_every_segment
    assert wide.ftc and not wide.ftspa and wide.ftc_every_segment and not wide.ftspa_every_segment
    assert not short.ftc and not short.ftspa
    tasks = [minor, wide, short]
    assert M.rate(tasks, "ftcr") == pytest.approx(2 / 3, abs=1e-4)
    assert M.rate(tasks, "ftspar") == pytest.approx(1 / 3, abs=1e-4)
    assert M.rate(tasks, "ftcr_every_segment") == pytest.approx(1 / 3, abs=1e-4)
    assert M.summary(tasks)["ftspar_every_segment"]["all"] == pytest.approx(2 / 3, abs=1e-4)


def _score_route(statuses):
    """Route segments along PATH's first leg, scored as the runner would, each driven (or not)."""
    traj = line([0, 0], [2, 0])
    out_ = []
    piece = np.array([[0, 0], [2.0, 0]])
    for i, status in enumerate(statuses):
        if status in ("detoured", "no_way", "skipped"):
            o = out(i, "none", len(traj), len(traj), status=status)
        else:
            o = out(i, "forward", 0, len(traj), status=status)
        out_.append(M.score_path(o, piece, traj, M.FLOOR, label="forward", turn_deg=0.0,
                                 truth_clearance_m=None, keepouts=None))
    t = M.TaskScore("d", "kitchen", "short", "partial", len(statuses))
    t.segments = out_
    return t


def test_a_detour_drives_the_route_but_leaves_its_band_and_no_way_fails_it():
    # blocked, passed by a detour, then the rest driven to the end: the route is driven (FTCR)
    detoured = _score_route(["blocked", "detoured", "completed"])
    assert detoured.ftc and not detoured.ftspa and not detoured.ftc_every_segment
    # no way around: the rest of the stroke is not driven, the task not completed
    stuck = _score_route(["blocked", "no_way", "no_way"])
    assert not stuck.ftc and not stuck.ftspa
    skipped = _score_route(["completed", "skipped"])
    assert not skipped.ftc


def test_a_route_part_where_the_robot_cannot_be_is_not_asked_for_but_ftcr_as_drawn_asks():
    from anyuser.benchmark.drivable import judge_route

    def reach(points):  # the tool can be anywhere but on 0.8 < x < 1.2 (a gap narrower than the body)
        p = np.asarray(points, float)
        return ~((p[:, 0] > 0.8) & (p[:, 0] < 1.2))

    traj = line([0, 0], [2, 0])
    first, gap = np.array([[0, 0], [0.8, 0]]), np.array([[0.85, 0], [1.15, 0]])
    last = np.array([[1.2, 0], [2, 0]])
    segs = [M.score_path(out(0, "forward", 0, 9), first, traj, M.FLOOR, label="forward", turn_deg=0.0,
                         truth_clearance_m=None, keepouts=None),
            M.score_path(out(1, "none", 9, 9, status="no_way"), gap, traj, M.FLOOR, label="forward",
                         turn_deg=0.0, truth_clearance_m=None, keepouts=None),
            M.score_path(out(2, "forward", 12, len(traj)), last, traj, M.FLOOR, label="forward",
                         turn_deg=0.0, truth_clearance_m=None, keepouts=None)]
    t = M.TaskScore("g", "corridor", "short", "completed", 3, segs)
    assert not t.ftc and not t.ftc_as_drawn  # not judged yet: the gap's part is asked for
    judge_route(segs[1], gap, None, reach, M.FLOOR.band_m)
    assert segs[1].drivable is False
    assert t.ftc and not t.ftc_as_drawn and not t.ftspa
    # a gap the tool could be in somewhere (its first 5 cm) is asked for
    wider = np.array([[0.7, 0], [1.15, 0]])
    segs[1] = M.score_path(out(1, "none", 9, 9, status="no_way"), wider, traj, M.FLOOR, label="forward",
                           turn_deg=0.0, truth_clearance_m=None, keepouts=None)
    judge_route(segs[1], wider, None, reach, M.FLOOR.band_m)
    assert segs[1].drivable is True and not t.ftc


def test_a_route_whose_end_the_robot_cannot_reach_ends_at_its_last_drivable_point():
    from anyuser.benchmark.drivable import judge_route

    def reach(points):  # nothing beyond x = 1.5 (a sofa the drawing ends in)
        return np.asarray(points, float)[:, 0] <= 1.5

    piece = np.array([[0.0, 0.0], [2.0, 0.0]])
    for stop, reached in ((1.4, True), (0.9, False)):  # refused there; within the band of 1.5, or not
        traj = line([0, 0], [stop, 0])
        s = M.score_path(out(0, "forward", 0, len(traj), status="refused"), piece, traj, M.FLOOR,
                         label="forward", turn_deg=0.0, truth_clearance_m=None, keepouts=None)
        assert s.end_ok is False
        judge_route(s, piece, traj, reach, M.FLOOR.band_m)
        t = M.TaskScore("e", "bedroom", "short", "completed", 1, [s])
        assert s.drivable and s.drivable_end_ok is reached
        assert t.ftc is reached and not t.ftc_as_drawn


def test_an_area_partly_beyond_an_arms_reach_asks_ftcr_for_the_part_within_it_ftcr_as_drawn_for_all():
    from anyuser.benchmark.drivable import Workspace, judge_area

    region = shapely.box(0, 0, 1, 1)
    tool = shapely.Point(0, 0).buffer(0.1)
    reach = Workspace(shapely.box(-1, -1, 0.5, 2))  # the tool's centre reaches x <= 0.5 only
    # lanes over what it reaches (its centre to x = 0.5: its pad sweeps to x = 0.6)
    lanes = line(*[(x, y) for k, x in enumerate(np.arange(0.05, 0.51, 0.15))
                   for y in ((0.05, 0.95) if k % 2 == 0 else (0.95, 0.05))])
    seg = M.score_area(out(0, "cover_area", 0, len(lanes)), region, lanes, M.TABLE, label="cover_area",
                       tool=tool, keepouts=None)
    t = M.TaskScore("r", "tabletop", "short", "completed", 1, [seg])
    assert seg.coverage < 0.7 and not t.ftc  # not judged yet: all of it is asked for
    judge_area(seg, region, lanes, reach, tool, 0.1, M.TABLE)
    assert seg.drivable and seg.drivable_coverage >= 0.9 and seg.drivable_objective
    assert t.ftc and not t.ftc_as_drawn and not seg.success  # (SSSR: the segment as drawn)
    # half the reachable part left: not its objective
    half = line((0.05, 0.05), (0.05, 0.95), (0.2, 0.95), (0.2, 0.05))
    seg2 = M.score_area(out(0, "cover_area", 0, len(half)), region, half, M.TABLE, label="cover_area",
                        tool=tool, keepouts=None)
    judge_area(seg2, region, half, reach, tool, 0.1, M.TABLE)
    assert seg2.drivable and seg2.drivable_coverage < 0.9
    assert not M.TaskScore("h", "tabletop", "short", "completed", 1, [seg2]).ftc
    # an area wholly out of reach is not asked for (not driven at all)
    far = shapely.box(2, 0, 3, 1)
    none = M.score_area(out(0, "cover_area", 0, 0, status="refused"), far, lanes, M.TABLE,
                        label="cover_area", tool=tool, keepouts=None)
    judge_area(none, far, None, reach, tool, 0.1, M.TABLE)
    assert none.drivable is False
    # not asked for beside an area done; a task with nothing where the robot can be is not done
    assert M.TaskScore("b", "tabletop", "short", "partial", 2, [seg, none]).ftc is True
    nt = M.TaskScore("n", "tabletop", "short", "refused", 1, [none])
    assert nt.complete and nt.ftc is False and nt.ftc_as_drawn is False
    # an empty region (a drawing wholly inside a keep-out) is nothing to sweep, not an error
    judge_area(none, shapely.Polygon(), None, reach, tool, 0.1, M.TABLE)
    assert none.drivable is False


def test_a_keepout_entered_fails_the_task_and_an_area_needs_its_coverage():
    region = shapely.box(0, 0, 1, 1)
    tool = shapely.Point(0, 0).buffer(0.15)
    lanes = line(*[(x, y) for k, x in enumerate(np.arange(0.1, 1.0, 0.2))
                   for y in ((0.1, 0.9) if k % 2 == 0 else (0.9, 0.1))])
    good = M.score_area(out(0, "cover_area", 0, len(lanes)), region, lanes, M.FLOOR, label="cover_area",
                        tool=tool, keepouts=None)
    rug = shapely.box(0.6, 0.6, 1.0, 1.0)
    onrug = M.score_area(out(0, "cover_area", 0, len(lanes)), region.difference(rug), lanes, M.FLOOR,
                         label="cover_area", tool=tool, keepouts=rug)
    for seg, ok in ((good, True), (onrug, False)):
        t = M.TaskScore("a", "kitchen", "short", "completed", 1, [seg])
        assert t.ftc is ok and t.ftspa is ok


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans(),
                          st.sampled_from(["", "end_off", "detoured", "no_way", "keepout_entered"]),
                          st.booleans(), st.booleans()),
                min_size=1, max_size=8),
       st.integers(0, 2))
def test_ftspar_never_exceeds_ftcr_and_ssspar_counts_successes_only(segs, missing):
    tasks = []
    for k in range(3):
        t = M.TaskScore(f"t{k}", "bedroom", "long", "completed", len(segs) + (missing if k == 0 else 0))
        for i, (ok, adh, obj, end, reason, drivable, end_there) in enumerate(segs):
            # as the runner judges: reach only where the part was not driven or its end not reached
            judged = not obj or not end
            t.segments.append(M.SegmentScore(i, "forward", "forward", reason not in ("detoured", "no_way"),
                                             ok, adh, "" if ok else reason, objective=obj, end_ok=end,
                                             keepout_entered=reason == "keepout_entered",
                                             drivable=drivable if judged else None,
                                             drivable_end_ok=end_there if judged and drivable and not end
                                             else None))
        tasks.append(t)
    for t in tasks:
        assert t.ftspa <= t.ftc
        assert t.ftc_as_drawn <= t.ftc  # asking for the undrivable parts too only takes tasks away
    assert M.rate(tasks, "ftspar") <= M.rate(tasks, "ftcr")
    assert M.rate(tasks, "ftcr_as_drawn") <= M.rate(tasks, "ftcr")
    succ = [s for t in tasks for s in t.segments if s.success]
    want = np.mean([s.adherent for s in succ]) if succ else None
    assert M.rate(tasks, "ssspar") == (None if want is None else pytest.approx(want, abs=1e-4))


def test_an_interaction_counts_where_the_obstacle_was_met():
    # the segment before the table measured the clearance right and the tool worked under it; the
    # drawn segments under the table (the label's) are not driven: the interaction is done
    t = M.TaskScore("i", "kitchen", "short", "partial", 3)
    t.segments = [
        M.SegmentScore(0, "forward", "forward", True, True, True, "", objective=True, end_ok=True),
        M.SegmentScore(1, "check_under", "forward", True, False, True, "end_off", objective=True,
                       end_ok=False, measured_ok=True),
        M.SegmentScore(2, "none", "check_under", False, False, False, "unreachable", end_ok=False),
    ]
    assert t.ftc and t.interaction_ok and not t.ftc_every_segment
    # FTSPAR: the route the base was to drive kept to the band; beneath the table is the tool's part
    assert t.ftspa and not t.ftspa_every_segment
    t.segments[0].adherent = False
    assert t.ftc and not t.ftspa
    t.segments[0].adherent = True
    t.segments[1].adherent = False  # the segment that met the obstacle strayed on its way there
    assert not t.ftspa
    t.segments[1].measured_ok = False  # measured wrong, or the tool did not get under
    assert not t.ftc and not t.ftspa


def test_macro_accuracy_gives_the_interactions_label_to_the_segment_that_met_the_obstacle():
    # the robot meets the table one segment before the drawn piece under it (the label's):
    # check_under decided there, the clearance measured right, is the interaction, not a wrong
    # macro; as labelled it is one (kept as macro_accuracy_as_labelled)
    def task(measured):
        t = M.TaskScore("i", "kitchen", "short", "partial", 3)
        t.segments = [
            M.SegmentScore(0, "forward", "forward", True, True, True, ""),
            M.SegmentScore(1, "check_under", "forward", True, True, True, "", measured_ok=measured),
            M.SegmentScore(2, "turn_p45", "check_under", True, False, False, "end_off"),
        ]
        return t

    s = M.summary([task(True)])
    assert s["macro_accuracy"] == pytest.approx(2 / 3, abs=1e-4)
    assert s["macro_accuracy_as_labelled"] == pytest.approx(1 / 3, abs=1e-4)
    # measured wrong, it is a wrong macro; so is check_under after the labelled segment, or in a
    # task without an interaction
    assert M.summary([task(False)])["macro_accuracy"] == pytest.approx(1 / 3, abs=1e-4)
    late = task(True)
    late.segments[0].label, late.segments[1].label = "check_under", "forward"
    assert not late.macro_right(1)
    plain = task(True)
    plain.segments[2].label = "turn_p45"
    assert not plain.macro_right(1)


def test_only_the_left_half_scores_the_other_half_as_kept_out():
    # the rules read no words and clean all of it: that enters the half the user left out
    from types import SimpleNamespace

    from anyuser.benchmark.tasks import from_sample

    drawn = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]
    left = {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]]]}
    sample = SimpleNamespace(id="h", constraint="half", scene={"category": "living_room", "seed": 1},
                             length_category="short", target=None, instruction_class="area",
                             intended={"path": None, "region": left, "drawn_region": drawn, "keepouts": []})
    (other,) = from_sample(sample).keepouts
    assert other.within(shapely.box(1.0, 0.0, 2.0, 1.0)) and other.area > 0.1
    assert not other.intersects(shapely.box(0.0, 0.0, 1.2, 1.0))  # a band's overlap is a minor departure
    sample.constraint = None
    assert from_sample(sample).keepouts == ()


def test_a_tracker_that_could_not_take_the_tool_along_with_nothing_in_the_way_is_drift_not_a_halt():
    # `failed` (the path runs back under a base that may not back up onto it) was scored end_off,
    # execution drift, before it had its own status; nothing halted the robot
    failed = M.SegmentScore(0, "forward", "forward", True, False, False, "failed")
    refused = M.SegmentScore(1, "forward", "forward", True, False, False, "refused")
    assert M.failure_mode(failed) == "execution_drift"
    assert M.failure_mode(refused) == "safety_halt"
