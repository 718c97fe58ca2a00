"""The core's robot contract on the SAPIEN iiwa (the shared ``iiwa`` of conftest.py)."""

from __future__ import annotations

import pytest

from anyuser.testing.contracts import RobotContract

pytestmark = pytest.mark.sim


class TestIiwaContract(RobotContract):
    @pytest.fixture
    def robot(self, iiwa):
        # the pad in the open near half of the table, heading +x: 0.18 m free ahead and to the
        # left (test_sapien_tracks_placo_within_5_mm_and_caps_hold drives there)
        ox, oy = iiwa.origin_xy
        iiwa.reset((ox + 0.35, oy - 0.2), 0.0)
        hook = iiwa.halt_requested
        yield iiwa
        iiwa.halt_requested = hook

    def let_time_pass(self, robot):
        robot.world.step(120)  # 0.5 s of physics, no command
