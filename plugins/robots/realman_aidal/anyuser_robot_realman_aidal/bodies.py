"""What each helper of the AIDAL sees of the robot: a small protocol per helper, not the robot;
and what the robot sees of the mode it is in (:class:`WorkMode`).

:class:`~anyuser_robot_realman_aidal.robot.AidalRobot` satisfies every one (mypy checks it
where it hands itself to a helper); a helper asks for no more than its protocol names, so a
reader knows what a module may touch, and a test can hand a helper a smaller body.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from anyuser.sim.planar import Translator


class RoomBody(Protocol):
    """The room the base stands in, the furniture it cannot pass under, and its footprint."""

    room: Any  # shapely box of the room's floor
    blocking: list[tuple[str, Any]]  # (name, footprint) of the furniture lower than the robot
    scene: Any  # the household scene (its furniture, what stands on the tables)

    def base_pose(self) -> tuple[float, float, float]: ...

    def footprint(self, x: float, y: float, yaw: float, *, stowed: bool | None = None) -> Any: ...

    def refusal(self, shape: Any, *, arms: Any = None) -> str | None: ...

    def refusal_at(self, x: float, y: float, yaw: float, *, stowed: bool | None = None) -> str | None: ...

    def elbows(self, x: float, y: float, yaw: float) -> Any: ...


class CarryBody(RoomBody, Protocol):
    """What :class:`~anyuser_robot_realman_aidal.carrydrive.CarriedDrive` uses: the base drive."""

    limits: Any
    control_dt_s: float

    def drive_ticks(self, v: float, w: float, ticks: int) -> str | None: ...


class ArmBody(RoomBody, Protocol):
    """What :class:`~anyuser_robot_realman_aidal.armmoves.ArmMoves` uses: the joints, the world,
    contacts, the halt hook and the pacing."""

    world: Any
    joints: dict[str, Any]
    substeps: int
    control_dt_s: float
    time_scale: float
    halt_requested: Callable[[], bool]

    def joint_positions(self) -> dict[str, float]: ...

    def set_joint_targets(self, q: dict[str, float], *, teleport: bool = False) -> None: ...

    def contacts_now(self, expected: set[str] | frozenset[str]) -> list[str]: ...


class TravelBody(ArmBody, Protocol):
    """What :class:`~anyuser_robot_realman_aidal.travel.Travel` uses: the room, the arm moves
    that stow the pads, the depth rig, the mop posture, and a teleport for the start."""

    limits: Any
    posture: Any
    sensors: Any

    def T_world_base(self) -> np.ndarray: ...

    def footprint_half_width_m(self) -> float: ...

    def reset(self, pose: tuple[float, float, float], *, stowed: bool = False) -> None: ...


class PlanesBody(ArmBody, CarryBody, Protocol):
    """What :class:`~anyuser_robot_realman_aidal.planes.AidalPlanes` uses: the arm moves' and the
    carried drive's bodies, and the articulation, the head camera's link, the room photo, the
    pads and what stands on the tables."""

    art: Any
    links: dict[str, Any]
    posture: Any
    sensors: Any
    table_clutter: tuple[Any, ...]
    travel: Any  # (its ``stowed``: the pads put down from the table are the mop posture's)

    def camera_model(self) -> Any: ...

    def photo_png(self) -> bytes: ...

    def photo_depth_m(self) -> np.ndarray: ...

    def mop_heads_world(self) -> dict[str, np.ndarray]: ...

    def move_step(self, d_m: float) -> Any: ...


class ManeuverBody(Protocol):
    """What :func:`~anyuser_robot_realman_aidal.maneuver.under_obstacle` uses: the primitives,
    what the cameras see ahead, and the arm joints."""

    world: Any
    sensors: Any
    posture: Any
    substeps: int
    control_dt_s: float
    contacts: list[str]
    last_maneuver: Any

    def T_world_base(self) -> np.ndarray: ...

    def move_step(self, d_m: float) -> Any: ...

    def rotate(self, dtheta_rad: float) -> Any: ...

    def clearance_under(self, region: Any = None) -> float | None: ...

    def range_ahead(self) -> float | None: ...

    def face_angle(self) -> float | None: ...

    def joint_positions(self) -> dict[str, float]: ...

    def set_joint_targets(self, q: dict[str, float], *, teleport: bool = False) -> None: ...

    def contacts_now(self, expected: set[str] | frozenset[str]) -> list[str]: ...

    def mop_heads_world(self) -> dict[str, np.ndarray]: ...


class FloorBody(TravelBody, ManeuverBody, Protocol):
    """What :class:`~anyuser_robot_realman_aidal.floor.FloorDrive` uses: the travel helper, the
    base drive, the commanded pose and what the cameras see in the lane (it hands itself to the
    maneuver under an obstacle: a :class:`ManeuverBody`)."""

    travel: Any

    def drive_ticks(self, v: float, w: float, ticks: int) -> str | None: ...

    def commanded_base(self) -> tuple[float, float, float]: ...

    def hold_base(self, pose: tuple[float, float, float]) -> None: ...

    def corridor_points(self) -> np.ndarray: ...


class WorkMode(Protocol):
    """What the AIDAL hands to the mode it is in (floor drive or table work)."""

    @property
    def translator(self) -> Translator:
        """The primitives' translator in this mode."""
        ...

    @property
    def tool_footprint(self) -> Any: ...

    @property
    def tool_ahead_m(self) -> float: ...

    def workspace(self) -> Any: ...

    def free_space(self) -> Any: ...

    def clear_along_m(self, path_xy: Any) -> float | None: ...

    def stow_tool(self, stowed: bool) -> str | None: ...

    def start_metrics(self) -> None: ...

    def job_metrics(self) -> dict[str, float]: ...
