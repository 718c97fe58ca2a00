"""The shared planar tool translator, against a fake arm (a point that jumps to each target)."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import shapely

import anyuser.sim.planar as planar
from anyuser.robot import MotionResult
from anyuser.sim.planar import HALT_REASON, PlanarToolLimits, PlanarToolTranslator, named_keepouts

DT = 0.01


class FakeArm:
    """One control period moves the tool straight onto the target; halts are counted."""

    def __init__(self):
        self.xy = np.zeros(2)
        self.targets: list[np.ndarray] = []
        self.halts = 0
        self.halt_after: int | None = None  # ask for a halt once this many ticks ran

    def tick(self, target_xy):
        self.targets.append(np.array(target_xy, float))
        self.xy = np.array(target_xy, float)

    def halt(self):
        self.halts += 1

    def halt_requested(self) -> bool:
        return self.halt_after is not None and len(self.targets) >= self.halt_after


class FakeSensing:
    def __init__(self):
        self.calls: list[tuple] = []

    def obstacle_ahead(self, xy, yaw_rad, half_width_m, d_m):
        self.calls.append(("ahead", tuple(xy), yaw_rad, half_width_m, d_m))
        return d_m > 0.1

    def clearance_under(self, xy, yaw_rad, half_width_m):
        self.calls.append(("under", tuple(xy), yaw_rad, half_width_m))
        return 0.07


def make(arm: FakeArm | None = None, *, time_scale: float = 0.0, settle_ticks: int = 6, extra=None,
         xy=(0.5, 0.5)) -> tuple[PlanarToolTranslator, FakeArm, FakeSensing]:
    arm = arm or FakeArm()
    sensing = FakeSensing()
    tr = PlanarToolTranslator(
        PlanarToolLimits(tool_speed_mps=0.1, yaw_rate_rps=1.0, control_dt_s=DT, tool_half_width_m=0.04,
                         settle_ticks=settle_ticks, time_scale=time_scale),
        allowed=shapely.box(0, 0, 1, 1), keepouts=[("cup_0", shapely.Point(0.8, 0.5).buffer(0.1))],
        sensing=sensing, tick=arm.tick, halt=arm.halt, halt_requested=arm.halt_requested,
        extra_refusal=extra, workspace_reason="workspace: outside the table", xy=xy)
    return tr, arm, sensing


def test_move_step_ticks_along_the_line_at_the_speed_cap_then_settles():
    tr, arm, _ = make()
    r = tr.move_step(0.05)  # 0.5 s at 0.1 m/s: 50 periods, then 6 on the target
    assert r == MotionResult(0.05, 0.05)
    assert len(arm.targets) == 50 + 6
    steps = np.linalg.norm(np.diff([(0.5, 0.5), *arm.targets[:50]], axis=0), axis=1)
    assert steps == pytest.approx(np.full(50, 0.001))  # 0.1 m/s × 10 ms, every period
    assert all(t == pytest.approx((0.55, 0.5)) for t in arm.targets[50:])
    assert tr.cmd_xy == pytest.approx((0.55, 0.5))
    assert arm.halts == 0


def test_move_step_backwards_and_along_the_heading():
    tr, arm, _ = make()
    tr.place((0.5, 0.5), math.pi / 2)
    assert tr.move_step(-0.03) == MotionResult(-0.03, -0.03)
    assert tr.cmd_xy == pytest.approx((0.5, 0.47))
    assert arm.xy == pytest.approx((0.5, 0.47))


def test_rotate_keeps_the_point_turns_the_heading_and_wraps():
    tr, arm, _ = make()
    tr.place((0.3, 0.4), 3.0)
    r = tr.rotate(0.5)
    assert r == MotionResult(0.5, 0.5)
    assert tr.yaw_rad == pytest.approx(math.remainder(3.5, math.tau))
    assert tr.cmd_xy == pytest.approx((0.3, 0.4))
    assert len(arm.targets) == 50 + 6  # 0.5 rad at 1 rad/s
    assert all(t == pytest.approx((0.3, 0.4)) for t in arm.targets)


def test_refusals_name_the_reason_and_change_nothing():
    tr, arm, _ = make()
    r = tr.move_step(0.6)  # past x = 1
    assert r.refused and r.done == 0.0 and r.requested == 0.6
    assert r.reason == "workspace: outside the table"
    r = tr.move_step(0.25)  # (0.75, 0.5): inside the cup's keep-out
    assert r.refused and r.reason == "keep-out: too close to cup_0"
    assert arm.targets == [] and tr.cmd_xy == pytest.approx((0.5, 0.5))
    assert tr.refusal((0.2, 0.2)) is None
    assert tr.refusal(np.array([0.8, 0.55])) == "keep-out: too close to cup_0"
    assert tr.refusal((1.0, 0.2)) is None  # the workspace covers its boundary


def test_extra_refusal_runs_last_and_sees_the_target():
    seen = []

    def extra(xy):
        seen.append(tuple(xy))
        return "arm clearance: too close" if xy[1] > 0.6 else None

    tr, _, _ = make(extra=extra)
    tr.place((0.5, 0.5), math.pi / 2)
    assert tr.move_step(0.05) == MotionResult(0.05, 0.05)
    r = tr.move_step(0.1)
    assert r.refused and r.reason == "arm clearance: too close"
    assert seen == [pytest.approx((0.5, 0.55)), pytest.approx((0.5, 0.65))]
    assert tr.move_step(1.0).reason == "workspace: outside the table"  # checked before extra
    assert len(seen) == 2


def test_halt_mid_move_stops_at_the_fraction_done_and_refuses():
    arm = FakeArm()
    arm.halt_after = 20  # the check before the 21st of 50 periods sees it
    tr, _, _ = make(arm)
    r = tr.move_step(0.05)
    assert r.refused and r.reason == HALT_REASON
    assert r.done == pytest.approx(0.05 * 20 / 50)
    assert len(arm.targets) == 20 and arm.halts == 1  # no settling after a halt
    assert tr.cmd_xy == pytest.approx((0.52, 0.5))
    arm.halt_after = None  # cleared: the next step starts from where it stopped
    assert tr.move_step(-0.02) == MotionResult(-0.02, -0.02)
    assert tr.cmd_xy == pytest.approx((0.5, 0.5))


def test_halt_backwards_reports_a_negative_distance():
    arm = FakeArm()
    arm.halt_after = 10
    tr, _, _ = make(arm)
    r = tr.move_step(-0.05)
    assert r.refused and r.done == pytest.approx(-0.01)


def test_halt_during_a_turn_keeps_the_heading():
    arm = FakeArm()
    arm.halt_after = 0  # already requested: not one period runs
    tr, _, _ = make(arm)
    tr.place((0.5, 0.5), 0.25)
    r = tr.rotate(1.0)
    assert r == MotionResult(0.0, 1.0, refused=True, reason=HALT_REASON)
    assert tr.yaw_rad == 0.25 and arm.targets == [] and arm.halts == 1


def test_halt_hook_is_read_each_tick_so_it_can_be_swapped():
    class Robot:  # what the plugins do: the worker assigns robot.halt_requested
        halt_requested = staticmethod(lambda: False)

    robot, arm = Robot(), FakeArm()
    tr, _, _ = make(arm)
    tr.halt_requested = lambda: robot.halt_requested()
    robot.halt_requested = lambda: len(arm.targets) >= 5
    assert tr.move_step(0.05).done == pytest.approx(0.005)
    tr.halt_requested = None  # no hook: never halts
    assert not tr.move_step(0.01).refused


def test_sensing_is_asked_at_the_commanded_point_with_the_tool_width():
    tr, _, sensing = make()
    tr.place((0.2, 0.3), 0.7)
    assert tr.obstacle_ahead(0.05) is False and tr.obstacle_ahead(0.2) is True
    assert tr.clearance_under() == 0.07
    assert sensing.calls == [("ahead", (0.2, 0.3), 0.7, 0.04, 0.05), ("ahead", (0.2, 0.3), 0.7, 0.04, 0.2),
                             ("under", (0.2, 0.3), 0.7, 0.04)]


def test_named_keepouts_pairs_each_margin_with_its_object():
    from anyuser.sim.tabletop import Clutter, TabletopScene

    cup = Clutter("cup_0", "cup", (0.5, 0.5), shapely.Point(0.5, 0.5).buffer(0.04), 0.10)
    plant = Clutter("plant_1", "plant", (0.2, 0.2), shapely.Point(0.2, 0.2).buffer(0.07), 0.22)
    scene = TabletopScene(shapely.box(0, 0, 1, 1), 0.72, (cup, plant))
    (n0, k0), (n1, k1) = named_keepouts(scene, 0.03)
    assert (n0, n1) == ("cup_0", "plant_1")
    assert k0.equals(scene.keepouts(0.03)[0]) and k1.equals(scene.keepouts(0.03)[1])


class FakeClock:
    """time.monotonic/time.sleep for the translator: sleeping and ticking advance it, so
    pacing is checked exactly, with no wall-clock bound that a loaded machine could break."""

    def __init__(self):
        self.now = 100.0
        self.slept: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        assert s >= 0
        self.slept.append(s)
        self.now += s


@pytest.fixture
def clock(monkeypatch):
    c = FakeClock()
    monkeypatch.setattr(planar, "time", c)
    return c


@pytest.mark.parametrize("time_scale", [1.0, 0.25])
def test_time_scale_paces_wall_time_to_simulated_time(clock, time_scale):
    tr, arm, _ = make(time_scale=time_scale, settle_ticks=2)
    t0 = clock.now
    assert not tr.move_step(0.05).refused  # 50 + 2 periods of 10 ms: 0.52 s simulated
    assert len(arm.targets) == 52
    assert clock.now - t0 == pytest.approx(0.52 * time_scale)  # to a schedule, not per-sleep


class StampedArm(FakeArm):
    def __init__(self, clock: FakeClock, work_s: float = 0.0):
        super().__init__()
        self.clock, self.work_s = clock, work_s
        self.stamps: list[float] = []

    def tick(self, target_xy):
        self.stamps.append(self.clock.now)
        self.clock.now += self.work_s  # the physics takes this long
        super().tick(target_xy)


def test_time_scale_paces_every_tick_not_just_the_total(clock):
    arm = StampedArm(clock)
    tr, _, _ = make(arm, time_scale=1.0, settle_ticks=0)
    t0 = clock.now
    tr.move_step(0.01)  # 10 periods
    assert [round(s - t0, 9) for s in arm.stamps] == [round(k * DT, 9) for k in range(10)]


def test_time_scale_counts_the_ticks_own_time(clock):
    arm = StampedArm(clock, work_s=0.006)  # 6 of each 10 ms period are physics
    tr, _, _ = make(arm, time_scale=1.0, settle_ticks=2)
    t0 = clock.now
    tr.move_step(0.05)
    assert len(arm.targets) == 52
    assert clock.now - t0 == pytest.approx(0.52)  # not 0.52 s of sleep on top of 0.31 s of ticks
    assert sum(clock.slept) == pytest.approx(0.52 - 52 * 0.006)


def test_time_scale_zero_does_not_sleep(monkeypatch):
    slept = []
    monkeypatch.setattr(planar.time, "sleep", slept.append)
    tr, arm, _ = make(time_scale=0.0)
    tr.move_step(0.05)
    assert len(arm.targets) == 56 and slept == []


def test_import_does_not_load_the_simulator():
    import subprocess

    code = "import sys, anyuser.sim.planar; print('sapien' in sys.modules, 'placo' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
