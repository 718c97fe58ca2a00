"""The right pad's reach map at one table height, which every parked AIDAL uses (the stand-alone
table cell and the two-plane robot parked at a household table): grid cells in the base frame,
the arm's posture at each, solved once per process per height."""

from __future__ import annotations

from collections import deque
from functools import lru_cache

from anyuser_robot_realman_aidal.urdf_gen import LIFT_LOW_Z_M
from anyuser_robot_realman_aidal.wholebody import (
    MOP_Y_M,
    TABLE_SEED_X_M,
    TUCK_X_M,
    Posture,
    WholeBody,
    arm_clearance_m,
    head_pose,
    mop_posture,
)

MIN_ARM_CLEARANCE_M = 0.10  # the arms keep this much between them (TableLimits' default)
PLATFORM_ABOVE_TOP_M = 0.597  # lift platform above the table top: the right arm's widest band
REACH_X0_M = 0.32  # the reach map's grid, base frame
REACH_STEP_M = 0.04


def cell_xy(i: int, j: int) -> tuple[float, float]:
    """The base-frame point of reach-map cell (i, j)."""
    return (REACH_X0_M + REACH_STEP_M * i, REACH_STEP_M * j)


def lift_for_top(top_z_m: float) -> float:
    """The lift travel that puts the platform :data:`PLATFORM_ABOVE_TOP_M` above a table top."""
    return float(top_z_m + PLATFORM_ABOVE_TOP_M - LIFT_LOW_Z_M)


@lru_cache(maxsize=4)
def table_postures(pad_z_base_m: float, lift_m: float) -> tuple[Posture, dict[tuple[int, int], Posture]]:
    """The tucked left arm and the right pad's reach map at one table height, solved once
    per process: grid cell (i, j) → the posture there, kept only where the IK converges
    and the arms keep their clearance. The grid is flood-filled from a seed cell, each
    cell seeded by the neighbour it was reached from, so the map is one IK branch."""
    wb = WholeBody()
    # seeded from the mop posture: the table postures are on its IK branches, so the arms move
    # between the floor and a table without swinging their elbows over to another branch
    mop = mop_posture().q
    tuck = wb.solve({"l": head_pose(TUCK_X_M, MOP_Y_M + 0.25, pad_z_base_m + 0.35)}, lift_m=lift_m,
                    seed_q=mop, restarts=16)
    start = (round((TABLE_SEED_X_M - REACH_X0_M) / REACH_STEP_M), -7)
    seed = wb.solve({"r": head_pose(*cell_xy(*start), pad_z_base_m)}, lift_m=lift_m, seed_q=tuck.q,
                    restarts=16)
    min_gap = MIN_ARM_CLEARANCE_M
    reach: dict[tuple[int, int], Posture] = {}
    if not (seed.ok and arm_clearance_m(wb, seed.q) >= min_gap):
        return tuck, reach
    reach[start] = seed
    frontier = deque([start])
    while frontier:
        i, j = frontier.popleft()
        for cell in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if cell in reach or not (0 <= cell[0] < 18 and -18 < cell[1] <= 2):
                continue
            p = wb.solve({"r": head_pose(*cell_xy(*cell), pad_z_base_m)}, lift_m=lift_m,
                         seed_q=reach[(i, j)].q, restarts=1, iterations=200)
            if p.ok and arm_clearance_m(wb, p.q) >= min_gap:
                reach[cell] = p
                frontier.append(cell)
    return tuck, reach
