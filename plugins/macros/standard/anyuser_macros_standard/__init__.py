"""The paper's seven macro-actions, written only against the robot primitives, and the turns of
the paper's action-resolution study (``coarse``: ±90° only; ``fine``: ±22.5°/±45°/±90°;
``continuous``: a regressed yaw) beside the ``base`` set (±45°/±90°)."""

from __future__ import annotations

from typing import Any

from anyuser import hookimpl
from anyuser.specs import MacroSpec

__version__ = "0.1.0"

_TURNS = {"turn_p45": 45.0, "turn_n45": -45.0, "turn_p90": 90.0, "turn_n90": -90.0,
          "turn_p22": 22.5, "turn_n22": -22.5}
ALL_SETS = ("base", "coarse", "fine", "continuous")
# The action resolutions each turn belongs to (forward, check_under, cover_area: all).
_TURN_SETS: dict[str, tuple[str, ...]] = {
    "turn_p45": ("base", "fine"), "turn_n45": ("base", "fine"),
    "turn_p90": ("base", "coarse", "fine"), "turn_n90": ("base", "coarse", "fine"),
    "turn_p22": ("fine",), "turn_n22": ("fine",),
}
# Colours drawn in overlays, plots, recordings and on the tablet, told apart by people with any
# of the common colour-vision deficiencies too: every two colours of an action resolution, and the
# keep-out red, stay >= 12 apart (CAM02-UCS) under normal, deutan, protan and tritan vision
# (tests/test_colors.py; the tablet also numbers every step, so colour is never the only cue).
_COLORS: dict[str, tuple[int, int, int]] = {
    "forward": (0, 170, 170), "turn_p45": (85, 119, 170), "turn_n45": (187, 119, 255),
    "turn_p90": (119, 0, 238), "turn_n90": (136, 68, 102), "check_under": (255, 187, 0),
    "cover_area": (187, 102, 119), "turn_p22": (221, 187, 255), "turn_n22": (153, 170, 102),
    "turn_yaw": (170, 221, 170),
}


def _forward() -> Any:
    from anyuser_macros_standard.macros import Forward

    return Forward()


def _turn(token: str) -> Any:
    def factory() -> Any:
        from anyuser_macros_standard.macros import Turn

        return Turn(token, _TURNS[token])

    return factory


def _turn_yaw() -> Any:
    from anyuser_macros_standard.macros import RegressedTurn

    return RegressedTurn()


def _check_under() -> Any:
    from anyuser_macros_standard.macros import CheckUnder

    return CheckUnder()


def _cover_area() -> Any:
    from anyuser_macros_standard.macros import CoverArea

    return CoverArea()


@hookimpl
def anyuser_register_macros(register: Any) -> None:
    register(MacroSpec("forward", "Follow the segment straight ahead in d_step increments, "
                                  "stopping for obstacles within d_safety.", _forward, "path",
                       color=_COLORS["forward"], action_sets=ALL_SETS))
    for token, deg in _TURNS.items():
        side = "left" if deg > 0 else "right"
        register(MacroSpec(token, f"Rotate {abs(deg):g}° to the {side}, then follow the "
                                  "segment to its end.", _turn(token), "turn", deg,
                           color=_COLORS[token], action_sets=_TURN_SETS[token]))
    register(MacroSpec("turn_yaw", "Rotate by the regressed heading change (any angle), then "
                                   "follow the segment to its end.", _turn_yaw, "turn",
                       color=_COLORS["turn_yaw"], action_sets=("continuous",), regressed=True))
    register(MacroSpec("check_under", "Measure the free height under the obstacle ahead; drive "
                                      "under if it is at least h_clearance, else work under it "
                                      "with the tool if it fits.", _check_under, "interaction",
                       color=_COLORS["check_under"], action_sets=ALL_SETS))
    register(MacroSpec("cover_area", "Sweep the sketched area with a boustrophedon of forward "
                                     "runs and ±90° turns, keep-outs respected.", _cover_area,
                       "area", color=_COLORS["cover_area"], action_sets=ALL_SETS))
