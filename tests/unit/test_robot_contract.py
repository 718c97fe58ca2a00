"""The robot contract (anyuser.testing.contracts) on the kinematic test robot."""

from __future__ import annotations

import pytest

from anyuser.testing.contracts import RobotContract
from anyuser.testing.kinematic import KinematicRobot


class TestKinematicRobotContract(RobotContract):
    @pytest.fixture(params=["room", "open_floor"])
    def robot(self, request):
        # In a 20 m room a huge step is refused by the walls; on an open floor (20 km) only
        # the step cap keeps it from being driven as asked.
        half = 10.0 if request.param == "room" else 1e4
        return KinematicRobot((0.0, 0.0, 0.0), bounds_m=(-half, -half, half, half))

