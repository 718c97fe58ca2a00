"""One job end to end: segment, decide, execute. The functions the CLI and the worker call."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from anyuser.errors import AnyuserError, JobCancelled, WorkPlaneError
from anyuser.execution.executor import ExecutionResult, Executor
from anyuser.grounding.base import renamed_camera
from anyuser.grounding.homography import Grounding, PlaneHomography
from anyuser.params import ExecutionParams, require_no_looser
from anyuser.plugins import Catalog, get_catalog
from anyuser.policy.base import Decision, DecisionContext, GroundsConstraints, Task, TaskPolicy, get_policy
from anyuser.robot import HasJobMetrics, HasWorkPlanes, Robot, WorkPlane
from anyuser.sketch import Segmentation, SegmentationConfig, Sketch, segment_sketch
from anyuser.sketch.sweep import apply_sweeps, decided_sweeps, marked_sweeps, swept_indices
from anyuser.wire import Job

NOT_GROUNDED = ("the sketch is not grounded on the work plane, so it cannot be executed: sketch on the "
                "robot's own photo (snapshot); send your photo with the id of a recent robot photo to "
                "register it to (image + snapshot); give four or more points of the photo with their "
                "plane coordinates (plane_points); or send the photo's camera model (camera)")


def segmentation_config(params: ExecutionParams) -> SegmentationConfig:
    """The segmentation parameters that follow from the execution parameters."""
    return SegmentationConfig(theta_turn_deg=params.theta_turn_deg, l_max_m=params.l_max_m,
                              merge_short_m=params.merge_short_m)


@dataclass(frozen=True)
class Plan:
    """Segments and the macro the policy picks for each before execution (η = 0).

    Attributes:
        segmentation: The segments.
        decisions: One decision per segment, with live perception off: the plan a user
            sees before the robot moves. Execution decides again with perception on.
        text: The language cue given with the job.
    """

    segmentation: Segmentation
    decisions: tuple[Decision, ...]
    text: str | None = None
    grounding: dict[str, Any] = field(default_factory=lambda: {"method": "pixel_proxy", "quality": None})
    task_policy: TaskPolicy | None = field(default=None, compare=False, repr=False)

    @property
    def macros(self) -> list[str]:
        return [d.macro for d in self.decisions]

    @property
    def constraint(self) -> dict[str, Any] | None:
        """The policy's grounding of the words' constraint, if it grounds any (learned)."""
        return self.task_policy.constraint() if isinstance(self.task_policy, GroundsConstraints) else None

    def constraint_keepouts(self, grounding: Grounding | None) -> list[Any]:
        """The grounded constraint's keep-outs on the work plane (shapely polygons)."""
        import shapely

        c = self.constraint
        if grounding is None or not c or not c.get("keepouts_px"):
            return []
        out = []
        for ring in c["keepouts_px"]:
            try:
                out.append(shapely.Polygon(grounding.pixel_to_plane(ring)).buffer(0))
            except AnyuserError:  # a cell beyond the horizon: not on the work plane
                continue
        return [k for k in out if not k.is_empty]

    def to_dict(self) -> dict[str, Any]:
        seg = self.segmentation.to_dict()
        for s, d in zip(seg["segments"], self.decisions, strict=True):
            s["decision"] = d.to_dict()
        extra = {"constraint": self.constraint} if self.constraint is not None else {}
        return {"macros": self.macros, "text": self.text, "grounding": self.grounding, **extra, **seg}


def grounding_report(grounding: Grounding | None, method: str | None = None) -> dict[str, Any]:
    """How a sketch is grounded: ``{"method", "quality"}``.

    Methods: ``camera`` (a calibrated camera model came with the photo), ``snapshot`` (the
    robot's own photo and camera), ``plane_points`` (four or more points of known plane
    coordinates; quality: their reprojection error), ``registration`` (the user's photo
    matched to a robot snapshot; quality: inliers, reprojection error, spread),
    ``pixel_proxy`` (none: lengths by the pixel proxy, planning only, not executable).
    """
    if grounding is None:
        return {"method": "pixel_proxy", "quality": None}
    if isinstance(grounding, PlaneHomography) and grounding.source == "registration":
        return {"method": "registration", "quality": dict(grounding.quality or {})}
    if isinstance(grounding, PlaneHomography):
        return {"method": "plane_points",
                "quality": {"points": len(grounding.pixels), "rms_px": round(grounding.rms_px, 3)}}
    return {"method": method or "camera", "quality": "calibrated"}


def decode_image(data: bytes | None) -> Any:
    """PNG/JPEG bytes → H×W×3 uint8 (None stays None): decoded once per job, for the policy."""
    if data is None:
        return None
    import io

    import numpy as np
    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        return np.asarray(im.convert("RGB"))


def plan(sketch: Sketch, *, grounding: Grounding | None = None, text: str | None = None,
         policy: str = "rules", params: ExecutionParams | None = None,
         overrides: dict[int, str] | None = None, grounding_method: str | None = None,
         image: Any = None, policy_options: dict[str, Any] | None = None,
         catalog: Catalog | None = None, camera: Grounding | None = None) -> Plan:
    """Segment a sketch and choose one macro per segment.

    Args:
        sketch: The strokes.
        grounding: How the image maps to the work plane: its camera model, or a
            :class:`~anyuser.grounding.homography.PlaneHomography` from plane points (metric
            segmentation and grounding); None: the pixel proxy, planning only.
        text: Optional language cue (kept with the plan; the rules policy does not read it).
        policy: Policy name.
        params: Execution parameters (segmentation thresholds come from them).
        overrides: Macro per segment index chosen by the user.
        grounding_method: How the grounding came (``snapshot`` for the robot's own photo).
        image: The photo, H×W×3 uint8 (:func:`decode_image`), for policies that read it.
        policy_options: The policy's options (``checkpoint``, ``device``).
        catalog: Plugin catalog (the macros of the job's action set are the vocabulary); the
            process catalog if omitted.
        camera: The old name of ``grounding`` (deprecated, removed in 0.3).
    """
    grounding = renamed_camera(grounding, camera, "plan")
    params = params or ExecutionParams()
    segmentation = segment_sketch(sketch, segmentation_config(params), grounding)
    # the strokes that are sweeps whatever the policy says: marked so, or (arrow_sweeps true)
    # every straight arrow
    kinds = [sketch.kind(i) for i in range(len(sketch.strokes))]
    marked = marked_sweeps(segmentation, kinds, arrows=params.arrow_sweeps is True)
    segmentation = apply_sweeps(segmentation, marked, tool_width_m=params.tool_width_m, grounding=grounding)
    actions = (catalog or get_catalog()).action_set(params.action_set)
    task = Task(segmentation, image, grounding, text, actions.tokens, actions, params.arrow_sweeps)
    decider: TaskPolicy = get_policy(policy, **(policy_options or {})).begin(task)  # the task is read once
    ctx = DecisionContext(perception=False, h_clearance_m=params.h_clearance_m)
    decisions = [decider.decide(s, ctx) for s in segmentation.segments]
    if params.arrow_sweeps is None:  # the policy decided which open strokes are sweeps
        swept = decided_sweeps(segmentation, [d.macro for d in decisions])
        if swept:
            segmentation, decisions, decider = _bands(segmentation, decisions, decider, swept,
                                                      params.tool_width_m, grounding)
    overrides = overrides or {}
    final = tuple(Decision(overrides[s.index], 1.0, "user", "chosen by the user") if s.index in overrides
                  else d for s, d in zip(segmentation.segments, decisions, strict=True))
    return Plan(segmentation, final, text, grounding_report(grounding, grounding_method), decider)


def _bands(segmentation: Segmentation, decisions: list[Decision], decider: TaskPolicy, strokes: set[int],
           tool_width_m: float, grounding: Any) -> tuple[Segmentation, list[Decision], TaskPolicy]:
    """The strokes the policy swept, each made its band (one ``cover_area`` segment), with the
    decisions and the decider renumbered to match."""
    origin = swept_indices(segmentation, strokes)
    banded = apply_sweeps(segmentation, strokes, tool_width_m=tool_width_m, grounding=grounding)
    out: list[Decision] = []
    fixed: dict[int, Decision] = {}
    for seg, raw in zip(banded.segments, origin, strict=True):
        if seg.stroke not in strokes:
            out.append(decisions[raw])
            continue
        said = [d for s, d in zip(segmentation.segments, decisions, strict=True)
                if s.stroke == seg.stroke and d.macro == "cover_area"]
        fixed[seg.index] = Decision("cover_area", sum(d.confidence for d in said) / len(said), said[0].rule,
                                    f"a sweep: {said[0].reason}")
        out.append(fixed[seg.index])
    return banded, out, _BandedDecider(decider, origin, fixed)


class _BandedDecider:
    """A task policy on the segments after its sweeps became bands: a band keeps the sweep the
    plan decided; every other segment is decided as the segment it was."""

    def __init__(self, inner: TaskPolicy, origin: list[int], fixed: dict[int, Decision]):
        self.inner, self.origin, self.fixed = inner, origin, fixed

    def decide(self, segment: Any, context: DecisionContext) -> Decision:
        if segment.index in self.fixed:
            return self.fixed[segment.index]
        i = segment.index
        raw = self.origin[i] if 0 <= i < len(self.origin) else i
        return self.inner.decide(replace(segment, index=raw), context)

    def __getattr__(self, name: str) -> Any:  # what else the policy offers (constraint())
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


PLANE_TOL_M = 0.05  # a photo grounded within this of a plane's height is a sketch on that plane


def work_plane_for(robot: Any, grounding: Any) -> WorkPlane | None:
    """The plane a job grounded through ``grounding`` is on, for a robot with several
    (:class:`~anyuser.robot.HasWorkPlanes`); None for a robot with one.

    Raises:
        WorkPlaneError: The grounding's plane is none the robot can work on now.
    """
    if not isinstance(robot, HasWorkPlanes) or grounding is None:
        return None
    z = float(getattr(grounding, "plane_z_m", 0.0))
    planes = robot.work_planes()
    best = min(planes, key=lambda p: abs(p.z_m - z), default=None)
    if best is None or abs(best.z_m - z) > PLANE_TOL_M:
        known = ", ".join(f"{p.name} (z = {p.z_m:.3f} m)" for p in planes) or "none"
        raise WorkPlaneError(f"the sketch is grounded on a plane at z = {z:.3f} m, and the robot can work "
                             f"on {known} now", field="camera.plane_z_m")
    return best


@dataclass(frozen=True)
class JobSetting:
    """What a job runs with, resolved once per job: its grounding, the work plane that puts it on
    (a robot with several), and its execution parameters (the robot's defaults, then its plane's,
    then the job's own)."""

    grounding: Any
    plane: WorkPlane | None
    params: ExecutionParams


def job_setting(job: Job, robot: Any, *, grounding: Grounding | None = None,
                robot_defaults: dict[str, Any] | None = None, operator: bool = True,
                camera: Grounding | None = None) -> JobSetting:
    """Resolve a job's grounding, work plane and parameters (:func:`run_job` does it itself when
    not given them; a worker resolves them first, for its events).

    Raises:
        AnyuserError: ``not_grounded``: neither the job nor ``grounding`` grounds it.
        WorkPlaneError: The grounding's plane is none the robot can work on now.
        ValidationError: ``safety_loosened`` (``operator`` False).

    ``camera`` is the old name of ``grounding`` (deprecated, removed in 0.3).
    """
    grounding = renamed_camera(grounding, camera, "job_setting")
    cam = job.grounding or grounding
    if cam is None:
        raise AnyuserError(NOT_GROUNDED, code="not_grounded", field="camera")
    plane = work_plane_for(robot, cam)
    defaults = {**(robot_defaults or {}), **(dict(plane.params) if plane else {})}
    if not operator:
        require_no_looser(job.params, ExecutionParams().updated(**defaults))
    return JobSetting(cam, plane, job.execution_params(defaults))


@dataclass(frozen=True)
class JobRun:
    """A planned and executed job."""

    plan: Plan
    result: ExecutionResult
    params: ExecutionParams
    robot_metrics: dict[str, float] = field(default_factory=dict)  # the robot's own (HasJobMetrics)


def run_job(job: Job, robot: Robot, *, grounding: Grounding | None = None,
            catalog: Catalog | None = None, robot_defaults: dict[str, Any] | None = None,
            keepouts: Sequence[Any] = (), should_stop: Callable[[], bool] = lambda: False,
            on_event: Callable[[dict[str, Any]], None] | None = None, image_png: bytes | None = None,
            policy_options: dict[str, Any] | None = None, operator: bool = True,
            setting: JobSetting | None = None, camera: Grounding | None = None) -> JobRun:
    """Plan and execute a validated job on a robot.

    Args:
        job: The validated job.
        robot: The robot to run it on.
        grounding: The grounding, if the job carried neither a camera model nor plane points
            (a robot's snapshot camera).
        catalog: Plugin catalog for macros (the process catalog if omitted).
        robot_defaults: The robot's parameter overrides (``RobotSpec.execution_defaults``).
        keepouts: Work-plane polygons not to enter.
        should_stop: Polled before every motion; True cancels.
        on_event: Receives every execution event.
        image_png: The photo the sketch was drawn on, when the job does not carry it (a
            snapshot job: the robot's photo), for the policy.
        policy_options: Options of the job's policy (a worker's ``--policy-option``).
        operator: The job comes from the robot's operator (a script, the benchmark), who may
            loosen its safety settings (an ablation with perception off); False (a worker's
            jobs, from anyone on the network): the job may only tighten them
            (:func:`anyuser.params.require_no_looser`).
        setting: The job's grounding, plane and parameters, if the caller resolved them
            (:func:`job_setting`); else resolved here from ``grounding``, ``robot_defaults`` and
            ``operator``.
        camera: The old name of ``grounding`` (deprecated, removed in 0.3).

    Raises:
        ValidationError: ``safety_loosened`` (``operator`` False): nothing moved.
    """
    grounding = renamed_camera(grounding, camera, "run_job")
    if setting is None:
        setting = job_setting(job, robot, grounding=grounding, robot_defaults=robot_defaults,
                              operator=operator)
    cam, plane, params = setting.grounding, setting.plane, setting.params
    catalog = catalog or get_catalog()
    p = plan(job.sketch, grounding=cam, text=job.text, policy=job.policy, params=params,
             overrides=job.overrides, grounding_method=None if job.grounding is not None else "snapshot",
             image=decode_image(job.image_png or image_png),
             policy_options={**(policy_options or {}), **job.policy_options}, catalog=catalog)
    assert p.task_policy is not None
    if plane is not None and not plane.active and isinstance(robot, HasWorkPlanes):
        # the robot moves to the job's plane by itself (parks at the table, or leaves it); a
        # cancel meanwhile stops it, and the executor below then ends the job as cancelled
        if on_event is not None:
            on_event({"type": "work_plane", "plane": plane.name, "detail": plane.detail})
        import shapely

        grounded = [s.ground for s in p.segmentation.segments if s.ground is not None]
        where = shapely.MultiPoint([tuple(q) for g in grounded for q in g]) if grounded else None
        try:
            robot.enter_plane(plane.name, where=where)
        except JobCancelled:  # stopped on the way: the executor ends the job as cancelled at once
            should_stop = _always
    # execution decides again, with perception on, through the same task policy: the photo and
    # the words are not read again
    # the words' constraint as the policy grounded it ("avoid the rug"): keep-outs like drawn ones
    keepouts = (*keepouts, *p.constraint_keepouts(cam))
    ex = Executor(robot, p.task_policy, catalog, params,
                  keepouts=keepouts, should_stop=should_stop, on_event=on_event)
    if isinstance(robot, HasJobMetrics):
        robot.start_metrics()
    result = ex.run(p.segmentation, job.overrides)
    robot_metrics = robot.job_metrics() if isinstance(robot, HasJobMetrics) else {}
    return JobRun(p, result, params, robot_metrics)


def _always() -> bool:
    return True


def result_message(job_id: str, run: JobRun) -> Any:
    """The ``anyuser.result/1`` message of an executed job."""
    from anyuser.wire import ResultMsg

    res = run.result
    segments = []
    by_index = {s.index: s for s in run.plan.segmentation.segments}
    for o in res.segments:  # a cancelled job has outcomes for the segments it reached only
        s = by_index[o.index]
        segments.append({**o.to_dict(), "is_area": s.is_area, "length_m": s.length_m,
                         "dpsi_deg": round(s.dpsi_deg, 3)})
    metrics = {"grounding": run.plan.grounding,
               "segment_success_rate": round(res.success_rate, 4),
               "segment_adherence_rate": round(res.adherence_rate, 4),
               "mode": run.params.mode, "perception": run.params.perception,
               "detours": run.params.detours,
               **({"robot": run.robot_metrics} if run.robot_metrics else {})}
    return ResultMsg(job_id, res.status, run.plan.segmentation.corners,  # type: ignore[arg-type]
                     run.plan.segmentation.length_category, segments,
                     [list(map(float, p)) for p in res.to_dict()["trajectory"]], metrics,
                     [d.to_dict() for d in res.detours])
