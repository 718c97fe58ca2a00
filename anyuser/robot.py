"""The Robot protocol: the primitives every platform implements (DESIGN §4).

Macros are written only against these primitives. A robot plugin's translator
(g_translate) turns each call into platform commands and enforces the platform's
velocity caps and workspace limits on every command, whatever the caller asks:
a command outside limits is clamped or refused, and the returned
:class:`MotionResult` says so.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from anyuser.grounding.camera import CameraModel


@dataclass(frozen=True)
class Pose2D:
    """Planar pose on the work plane: position in metres, heading in radians (CCW)."""

    x_m: float
    y_m: float
    yaw_rad: float

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x_m, self.y_m)

    def to_list(self) -> list[float]:
        return [round(self.x_m, 5), round(self.y_m, 5), round(self.yaw_rad, 6)]


@dataclass(frozen=True)
class MotionResult:
    """What a motion primitive actually did.

    Attributes:
        done: Amount executed (metres for move_step, radians for rotate).
        requested: Amount asked for.
        clamped: The translator reduced the command to stay within limits.
        refused: The translator refused the command (workspace, collision, e-stop).
        reason: Why it was clamped or refused.
    """

    done: float
    requested: float
    clamped: bool = False
    refused: bool = False
    reason: str = ""


@dataclass(frozen=True)
class ManeuverResult:
    """Outcome of the platform's under-obstacle maneuver.

    Attributes:
        ok: The maneuver ran to its end.
        reach_m: How far under the obstacle the tool reached.
        reason: Why it did not run (unsupported, too low, refused).
    """

    ok: bool
    reach_m: float = 0.0
    reason: str = ""


@runtime_checkable
class Robot(Protocol):
    """The primitives macros may call. Every robot plugin implements them.

    Optional abilities are the small protocols below (:class:`HasCamera`,
    :class:`HasHaltHook`, :class:`HasToolFootprint`, :class:`HasScenery`); the core checks
    them with ``isinstance``, never by attribute name.
    """

    name: str

    def pose(self) -> Pose2D:
        """Planar pose on the work plane (base pose, or tool contact point and heading)."""
        ...

    def move_step(self, d_m: float) -> MotionResult:
        """Advance ``d_m`` along the current heading with the tool in working posture."""
        ...

    def rotate(self, dtheta_rad: float) -> MotionResult:
        """Rotate in place by ``dtheta_rad`` (CCW positive)."""
        ...

    def obstacle_ahead(self, d_m: float) -> bool:
        """Live perception: is anything within ``d_m`` ahead?"""
        ...

    def clearance_under(self, region: Any = None) -> float | None:
        """Free height (m) under the obstacle ahead (or under ``region``), None if unknown.

        ``region`` a LineString: a path the base would drive (world x, y), as a robot that
        senses corridors is asked when its base does not face where the path meets the
        obstacle (:func:`anyuser.macro.measure_clearance`): under what its footprint first meets
        along it."""
        ...

    def under_obstacle_maneuver(self) -> ManeuverResult:
        """The platform's multi-DoF sequence to work under an obstacle."""
        ...

    def halt(self) -> None:
        """Stop now."""
        ...


# -- optional abilities -------------------------------------------------------------


@runtime_checkable
class HasCamera(Protocol):
    """The robot takes photos users sketch on (its first ``RobotSpec.cameras`` entry).

    A worker serves them on ``camera/<name>``, and a snapshot job is grounded through
    :meth:`camera_model`. Without it a job must carry its own image and camera model.
    """

    def photo_png(self) -> bytes:
        """A fresh photo from the user camera, PNG-encoded."""
        ...

    def camera_model(self) -> CameraModel:
        """The user camera's model: intrinsics, ``T_world_camera`` and the work plane."""
        ...


@runtime_checkable
class HasPhotoDepth(Protocol):
    """The user camera also measures depth (a depth camera, or the simulator's render).

    The worker keeps, with each photo it serves, which of its pixels lie on the work plane
    (:func:`anyuser.grounding.registration.plane_mask`), so a photo from another camera can be
    registered to it on the plane only (furniture does not fit one plane homography).
    """

    def photo_depth_m(self) -> Any:
        """H×W depth along the optical axis (metres, 0: no return) of the latest photo."""
        ...


@runtime_checkable
class HasHaltHook(Protocol):
    """The translator polls ``halt_requested`` every control tick (not only between
    primitives), so e-stop and cancel stop a long motion within one tick.

    The worker sets it to a callable returning True when the robot must stop; a
    primitive that sees True stops the platform and returns a refused
    :class:`MotionResult`. The call may take a few milliseconds (at most 5, and at most half
    the robot thread's time): it answers waiting state requests and lets job submissions being
    acknowledged run first. Call it where a pause that long is safe (between control commands).
    """

    halt_requested: Callable[[], bool] | None


@runtime_checkable
class HasToolFootprint(Protocol):
    """The tool translates without turning: coverage is the sweep of this contact shape
    (a shapely polygon, world-aligned, centred on the pose point) instead of a disc of
    ``tool_width_m``."""

    @property
    def tool_footprint(self) -> Any:
        ...


@runtime_checkable
class HasWorkspace(Protocol):
    """The robot knows where its tool point may go on the work plane (a table top within an
    arm's reach, minus what stands on it): coverage plans stay inside it (a sweep's band is
    clipped to it) instead of meeting its edges as refused motions."""

    def workspace(self) -> Any:
        """Where the tool point may be (a shapely geometry, work-plane metres)."""
        ...


@runtime_checkable
class HasJobMetrics(Protocol):
    """The robot measures figures of its own per job (the arms' smallest clearance, the tool's
    tracking error): they go into the result's ``metrics.robot``."""

    def start_metrics(self) -> None:
        """Count from now: a job starts."""
        ...

    def job_metrics(self) -> dict[str, float]:
        """The figures since :meth:`start_metrics`."""
        ...


@runtime_checkable
class HasScenery(Protocol):
    """The robot knows what stands on its work plane, for pictures only (top-down plots,
    recordings): macros never read it; they sense with :meth:`Robot.obstacle_ahead`."""

    def scenery_footprints(self) -> list[Any]:
        """Footprints (shapely polygons, work-plane metres) of the things to draw."""
        ...


@runtime_checkable
class HasFreeSpace(Protocol):
    """The robot knows where its base may go: the scene it was given and what its cameras have
    seen, inflated by the footprint it moves in (pads lifted, arms carried in). The executor
    plans detours in it (:mod:`anyuser.execution.detour`) when a stroke is blocked."""

    @property
    def body_radius_m(self) -> float:
        """The footprint it detours in, as a disc: what it senses on the way is inflated by it."""
        ...

    def free_space(self) -> Any:
        """Where the pose point may be with the footprint clear of everything known (a shapely
        geometry, work-plane metres)."""
        ...


@runtime_checkable
class HasCorridorSensing(Protocol):
    """The robot senses the corridor a path sweeps, not only a ray along its heading: a route
    that turns in front of furniture is driven to its corner, then turned."""

    def clear_along_m(self, path_xy: Any) -> float | None:
        """How far the pose point can go along ``path_xy`` (N×2 world metres, from the robot)
        before its footprint would meet something it senses; None: clear to the path's end."""
        ...


@runtime_checkable
class HasToolAhead(Protocol):
    """The tool works ahead of the pose point along the heading (a mop held in front of a
    differential drive's axle): the executor takes the *tool* along the drawn path and over the
    drawn area (the base aims at the tool's next point on it, so the tool lands there), and the
    trajectory a job reports is the tool's. The pose point stays the base's: what the robot
    senses, plans detours in and drives to is the base's."""

    @property
    def tool_ahead_m(self) -> float:
        """How far ahead of the pose point the tool's centre is now (0: at it)."""
        ...

    def fits_at(self, pose: Pose2D) -> bool:
        """Whether the robot fits at ``pose`` with its tool down, as far as it knows the room
        (where a stroke may start: the approach tries places along it)."""
        ...


@runtime_checkable
class HasToolStow(Protocol):
    """The robot can stow its tool to travel (a mop lifted and the arms drawn in over the base),
    so it fits where the working tool does not. The executor stows it for detours and for the
    approach to a stroke, and works with it down."""

    def stow_tool(self, stowed: bool) -> str | None:
        """Stow (``stowed``) or lower the tool; None when done, else why not (nothing moved)."""
        ...


@runtime_checkable
class HasVelocityDrive(Protocol):
    """The base takes velocity commands, as a ROS 2 base takes ``cmd_vel``: a simulator serves
    such a robot as a ROS 2 robot (``anyuser sim-ros2``: twist in, odometry out)."""

    def drive(self, v_mps: float, w_rps: float, dt_s: float) -> str | None:
        """Drive at ``v_mps`` forward and ``w_rps`` CCW, each clamped to the robot's caps, for
        ``dt_s``; None when done, else why it stopped or did not move (a collision, the
        workspace, a halt)."""
        ...


@runtime_checkable
class HasJointDrive(Protocol):
    """The arm takes joint position targets, as a ROS 2 arm's trajectory controller does: a
    simulator serves such a robot as a ROS 2 arm (``anyuser sim-ros2``: FollowJointTrajectory in,
    ``joint_states`` out)."""

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The driven joints, in the order of every array here (as its URDF names them)."""
        ...

    @property
    def joint_velocity_limits(self) -> Any:
        """Each joint's velocity cap (rad/s)."""
        ...

    @property
    def urdf_path(self) -> str:
        """The arm's URDF (what a controller's client solves its kinematics with)."""
        ...

    def T_world_base(self) -> Any:
        """4×4 pose of the URDF's root link in the world."""
        ...

    def joint_positions(self) -> Any:
        """The joints' positions now (rad)."""
        ...

    def drive_joints(self, q_target: Any, dt_s: float) -> str | None:
        """Move toward ``q_target`` for ``dt_s``, each joint at most at its velocity cap; None
        when done, else why it stopped (a contact, a halt)."""
        ...


@runtime_checkable
class HasDepthCameras(Protocol):
    """The robot carries depth cameras that move with it (what it senses obstacles and free
    heights with): a simulator serves them as ROS 2 depth images (``anyuser sim-ros2``)."""

    @property
    def depth_cameras(self) -> tuple[str, ...]:
        """Their names."""
        ...

    def depth_image(self, name: str) -> tuple[Any, CameraModel]:
        """A fresh H×W depth picture from camera ``name`` (metres along the optical axis; 0 where
        nothing was hit and on the robot's own pixels) and the camera's model now."""
        ...


@runtime_checkable
class HasClose(Protocol):
    """The robot holds connections or threads of its own (a ROS 2 base's Zenoh session and its
    node on the ROS graph): the worker closes it when its robot thread ends, or when starting it
    failed after it was built."""

    def close(self) -> None:
        """Stop the platform and let go of what it holds."""
        ...


@runtime_checkable
class HasEstopSignal(Protocol):
    """The platform has an e-stop line of its own (a ROS 2 robot's e-stop topic): the worker
    tells it the moment an e-stop is taken and when an operator resumes, from the thread that
    took the request (not the robot thread, which may be inside a primitive)."""

    def estop(self, on: bool) -> None:
        """Assert (``on``) or release the platform's e-stop. Must return at once."""
        ...


@dataclass(frozen=True)
class WorkPlane:
    """A plane a robot can work on now (:class:`HasWorkPlanes`).

    Attributes:
        name: ``floor``, ``table``, … (what ``state`` shows).
        z_m: Its height in the world (a photo grounded at this height is a sketch on it).
        cameras: The cameras whose photos are grounded on it now (``camera/<name>``).
        active: The robot works on it now; a job on another plane moves the robot there first.
        params: Execution defaults of jobs on it (over the robot's own): a table's small step
            and narrow tool.
        detail: What a person should know (which table, its measured height).
    """

    name: str
    z_m: float
    cameras: tuple[str, ...]
    active: bool = False
    params: Mapping[str, Any] = field(default_factory=dict)
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "z_m": round(self.z_m, 4), "cameras": list(self.cameras),
                "active": self.active, "detail": self.detail}


@runtime_checkable
class HasWorkPlanes(Protocol):
    """The robot works on more than one plane and moves between them by itself (a mobile
    manipulator mopping the floor that parks at a table to wipe it).

    A job is grounded on the plane its photo's camera says (``plane_z_m``); before it runs,
    :func:`anyuser.pipeline.run_job` asks the robot to :meth:`enter_plane` it. The worker serves
    the cameras :meth:`work_planes` lists (``camera/<name>``) and shows the planes in ``state``.
    """

    def work_planes(self) -> list[WorkPlane]:
        """The planes the robot can work on now, with their cameras."""
        ...

    def enter_plane(self, name: str, *, where: Any = None) -> None:
        """Make ``name`` the active plane (park at the table, or leave it for the floor).

        ``where``: the job's sketch on that plane (a shapely geometry, world metres), so a robot
        with several places at one height (two tables) can check it goes to the one drawn on.

        Raises:
            WorkPlaneError: ``plane_unreachable`` with the reason; the robot stops where that
                happened (on its way, or before it moved when the way is refused up front).
            JobCancelled: A halt request stopped it on the way.
        """
        ...

    def photo(self, camera: str, *, may_move: bool = False) -> tuple[bytes, CameraModel, Any]:
        """A fresh photo from a named camera: PNG, its camera model (grounded on the plane it
        looks at), depth (H×W metres, or None). With ``may_move`` (the robot is idle) the robot
        may move its head, lift and arms, never its base, to take it (raise itself to look down at
        a table, the arms lifted out of the way)."""
        ...
