import math

import pytest
from anyuser_robot_diffdrive.robot import DiffDriveRobot

from anyuser.testing.contracts import RobotContract


class TestDiffDriveContract(RobotContract):
    @pytest.fixture
    def robot(self):
        return DiffDriveRobot()


def test_velocity_caps_hold_for_every_command():
    r = DiffDriveRobot(v_max_mps=0.3, w_max_rps=1.0)
    r.move_step(0.5)
    r.rotate(math.pi)
    assert r.commands
    assert all(abs(v) <= 0.3 + 1e-12 and abs(w) <= 1.0 + 1e-12 for v, w in r.commands)
    assert r.pose().x_m == pytest.approx(0.5)


def test_workspace_limit_refuses_and_changes_nothing():
    r = DiffDriveRobot(bounds_m=(-1, -1, 1, 1))
    res = r.move_step(2.0)
    assert res.refused and r.pose().x_m == 0.0
