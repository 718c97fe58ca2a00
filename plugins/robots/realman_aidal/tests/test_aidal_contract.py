"""The core's robot contract on both SAPIEN AIDAL robots: the mobile base mopping the floor
(``aidal``) and the AIDAL parked at a table (``aidal_table``), from conftest.py."""

from __future__ import annotations

import pytest

from anyuser.testing.contracts import RobotContract

pytestmark = pytest.mark.sim


class TestAidalContract(RobotContract):
    @pytest.fixture
    def robot(self, aidal):
        # open floor ahead of the sofa side of the living room (seed 4): the base drives 1 m
        # east from (0.6, 1.8) and turns there in test_forward_and_turn_land_within_1_cm_and_1_degree
        aidal.reset((1.0, 1.8, 0.0))
        hook = aidal.halt_requested
        yield aidal
        aidal.halt_requested = hook
        aidal.reset((1.0, 1.8, 0.0))

    def let_time_pass(self, robot):
        robot.world.step(120)  # 0.5 s of physics, no command


class TestAidalTableContract(RobotContract):
    @pytest.fixture
    def robot(self, aidal_table):
        # the pad on the table, 0.2 m clear of anything ahead (+x)
        # (test_pad_tracks_placo_on_the_table_and_caps_hold drives there)
        aidal_table.reset((8.60, 0.72))
        hook = aidal_table.halt_requested
        yield aidal_table
        aidal_table.halt_requested = hook

    def let_time_pass(self, robot):
        robot.world.step(120)  # 0.5 s of physics, no command
