"""The AIDAL's body in the numbers its modules share (the robot, its travel, its maneuvers), and
its execution defaults: kept here, below all of them, so none imports another for a constant."""

from __future__ import annotations

from anyuser_robot_realman_aidal.urdf_gen import MOP_PAD_SIZE
from anyuser_robot_realman_aidal.wholebody import MOP_X_M

ROBOT_HEIGHT_M = 1.72
FRONT_X_M = MOP_X_M + MOP_PAD_SIZE[0] / 2  # the pads' leading edge, base frame
EXPECTED_CONTACT = frozenset({"ground"})  # what the robot touches by design

DEFAULT_PARAMS = {"d_step_m": 0.05, "d_safety_m": 0.30, "h_clearance_m": 1.0, "tool_width_m": 0.45,
                  "adherence_band_m": 0.25}
TABLE_PARAMS = {"d_step_m": 0.02, "d_safety_m": 0.03, "h_clearance_m": 0.05, "tool_width_m": 0.15,
                "adherence_band_m": 0.05, "coverage_overlap": 0.15}
