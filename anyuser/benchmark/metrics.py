"""The paper's metrics, scored against what the user *intended* (the annotation), not against
the stroke they drew. Definitions, thresholds and where they depart from the paper:
``docs/metrics.md``.

Per executed segment (an :class:`anyuser.execution.executor.SegmentOutcome` as a dict) the intended
piece is the part of the intended path between the projections of the segment's grounded
ends onto it (areas: the intended region minus the keep-outs the words name).

- **success** (SSSR): the macro completed (no failure, no refusal, no safety halt) and its
  subtask was done: a path segment ended within the band of the intended piece's end (or, its
  way blocked by an obstacle the base cannot pass under, stopped in front of it with the
  clearance measured right: the paper's "not traversable" ends the segment there);
  ``check_under`` measured the clearance within ``clearance_tol_m`` of the truth;
  ``cover_area`` covered at least ``coverage_min`` of the intended region and never entered a
  keep-out.
- **strict adherence** (SSSPAR): the segment kept to its geometry: the executed trajectory
  stayed within the band of the intended piece the whole way (areas: of the intended region),
  never entered a keep-out, and a turn ended within ``heading_tol_deg`` of the intended piece's
  heading (the paper: "lateral deviation for forward, angular error for turns").
- A segment that was not driven (skipped past an obstacle, refused at a keep-out, passed by a
  detour) is processed but neither a success nor adherent; a segment never reached (a cancelled
  job) is not processed.
- **SSSPAR**: adherent segments over *successful* ones (the paper's denominator).
- **FTCR** (the paper's): the task's primary objective was achieved: every area covered to the
  threshold, an interaction's clearance measured right and handled (by the segment that met the
  obstacle), every route segment with some of the intended route in it driven (or passed by a
  detour) and the route's end reached within the band; no keep-out entered.
  Minor departures from the path do not fail it. **FTSPAR**: FTCR and every segment adherent, so
  FTSPAR ≤ FTCR.
- **Drivable**: a route piece with no point where the robot's tool can be at any heading (its
  body does not fit there, or it lies beyond an arm's reach: :mod:`anyuser.benchmark.drivable`)
  is not asked for by FTCR, and a route whose end lies there ends at its last drivable point.
  ``ftcr_as_drawn`` asks for every part of the drawn route all the same.
- The stricter figures of before are kept under their own names: ``ftcr_every_segment`` (every
  segment processed and successful) and ``ftspar_every_segment`` (every segment adherent).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely

from anyuser.polyline import arclength, point_at, project, split_at, wrap_deg

LENGTHS = ("short", "medium", "long")
RATES = ("sssr", "ssspar", "ftcr", "ftspar")
STRICT_RATES = ("ftcr_as_drawn", "ftcr_every_segment", "ftspar_every_segment")
ALL_RATES = RATES + STRICT_RATES
# A segment that was not driven but that a detour drove past (the route went on beyond it).
DETOURED = "detoured"


@dataclass(frozen=True)
class Thresholds:
    """What counts as done.

    Attributes:
        band_m: Adherence band around the intended path (the paper: ±25 cm floor, ±5 cm table).
        heading_tol_deg: A turn's end heading against the intended piece's heading.
        clearance_tol_m: A measured clearance against the truth.
        coverage_min: Share of the intended region a ``cover_area`` must sweep.
    """

    band_m: float
    heading_tol_deg: float = 20.0
    clearance_tol_m: float = 0.02
    coverage_min: float = 0.90


FLOOR = Thresholds(band_m=0.25)
TABLE = Thresholds(band_m=0.05)


def thresholds_for(category: str) -> Thresholds:
    """The paper's bands: the table's for tabletop tasks, the floor's for every room."""
    return TABLE if category == "tabletop" else FLOOR


@dataclass
class SegmentScore:
    """One processed segment, scored against the intended geometry."""

    index: int
    macro: str
    label: str | None
    driven: bool
    success: bool
    adherent: bool
    reason: str  # "" when successful, else why not (a stable code, see docs/metrics.md)
    end_error_m: float | None = None
    max_deviation_m: float | None = None
    heading_error_deg: float | None = None
    clearance_error_m: float | None = None
    coverage: float | None = None
    keepout_entered: bool = False
    progress: float = 0.0  # where along the task this segment lies, 0..1 (failure thirds)
    area: bool = False  # an area segment (cover_area's region), not a route or an interaction
    objective: bool = False  # its part of the task's primary objective was met (FTCR)
    end_ok: bool | None = None  # a path segment ended within the band of its intended end (None: none)
    measured_ok: bool | None = None  # it measured a clearance, right, and completed (None: measured none)
    # the robot's tool can be somewhere on its intended piece (anyuser.benchmark.drivable; None:
    # not judged: its part was driven and its end reached, or the robot says nothing of its reach)
    drivable: bool | None = None
    # its intended end lies where the tool cannot be, and the tool came within the band of the
    # piece's last drivable point (None: not judged, end_ok stands)
    drivable_end_ok: bool | None = None
    # an area: the share of the part of its region the tool can sweep at all (within its radius
    # of where it can be) that it swept (None: not judged: covered to the threshold, a keep-out
    # entered, or the robot says nothing of its reach)
    drivable_coverage: float | None = None
    drivable_objective: bool | None = None  # that share at least the threshold (None: not judged)

    @property
    def route(self) -> bool:
        """A route segment: a path segment that is not an interaction (``check_under``)."""
        return not self.area and self.label != "check_under"


@dataclass
class TaskScore:
    """One task: its segments, and whether the whole task succeeded / adhered."""

    id: str
    category: str
    length: str
    status: str
    n_segments: int
    segments: list[SegmentScore] = field(default_factory=list)

    @property
    def processed(self) -> int:
        return len(self.segments)

    @property
    def complete(self) -> bool:
        """Every segment processed (a cancelled or refused job is not)."""
        return self.processed == self.n_segments > 0 and self.status not in ("cancelled", "error")

    @property
    def ftc(self) -> bool:
        """The paper's full-task completion: the primary objective achieved, every *drivable* part
        of the route driven (module docstring)."""
        return self._ftc(drivable_only=True)

    @property
    def ftc_as_drawn(self) -> bool:
        """The stricter figure: as :attr:`ftc`, but every part of the drawn route asked for, also
        where the robot's body cannot be."""
        return self._ftc(drivable_only=False)

    def _ftc(self, *, drivable_only: bool) -> bool:
        if not self.complete:
            return False
        interaction = any(s.label == "check_under" for s in self.segments)
        if interaction and not self.interaction_ok:
            return False
        # an interaction's route ends where the obstacle was met (the base rightly stops there; what
        # the stroke draws beyond lies under it, the tool's part)
        segs = self._before_interaction()
        if drivable_only:  # a route piece or an area where the tool cannot be, anywhere: not drivable
            parts = [s for s in segs if s.route or s.area]
            if parts and all(s.drivable is False for s in parts):
                return False  # nothing of the task where the robot can be: none of it was done
            segs = [s for s in segs if not ((s.route or s.area) and s.drivable is False)]
        if not all(s.objective or s.label == "check_under" or (drivable_only and self._swept_drivable(s))
                   for s in segs):
            return False
        # the route's end: that of its last segment with something of the intended route in it
        # (an end where the tool cannot be: the last drivable point of that piece)
        routes = [s for s in segs if s.route and s.end_ok is not None]
        if not routes:
            return True
        last = routes[-1]
        if drivable_only and last.drivable_end_ok is not None:
            return last.drivable_end_ok
        return bool(last.end_ok)

    @staticmethod
    def _swept_drivable(s: SegmentScore) -> bool:
        """An area whose sweepable part was covered to the threshold (the rest of it lies where
        the tool cannot be: beyond an arm's reach, under clutter, where the base does not fit)."""
        return s.area and bool(s.drivable_objective) and not s.keepout_entered

    def _before_interaction(self, *, including: bool = False) -> list[SegmentScore]:
        """The segments up to the one that measured the interaction's clearance right (``including``
        it); all of them for a task without one. What the stroke draws beyond lies under the
        obstacle, where the base cannot be: the tool's part, judged by :attr:`interaction_ok`."""
        k = next((k for k, s in enumerate(self.segments) if s.measured_ok), None)
        if k is None or not any(s.label == "check_under" for s in self.segments):
            return list(self.segments)
        return self.segments[:k + 1 if including else k]

    def macro_right(self, k: int) -> bool:
        """Segment ``k``'s macro is its label's; or, in an interaction task, it is ``check_under``
        on a segment before the labelled one that met the obstacle and measured its clearance
        right (the interaction's label goes with the segment that met the obstacle, as
        :attr:`interaction_ok` does: the drawn piece under it starts later than the robot meets it)."""
        s = self.segments[k]
        if s.macro == s.label:
            return True
        first = next((j for j, x in enumerate(self.segments) if x.label == "check_under"), None)
        return s.macro == "check_under" and first is not None and k < first and bool(s.measured_ok)

    @property
    def interaction_ok(self) -> bool:
        """An interaction task's clearance was measured right and handled, by whichever segment
        met the obstacle (the drawn stroke's segment the label names may lie under it)."""
        return any(s.measured_ok for s in self.segments)

    @property
    def ftspa(self) -> bool:
        """FTCR, and every segment the base was to drive within the band of the intended path (an
        interaction's: up to the segment that met the obstacle, that one included)."""
        return self.ftc and all(s.adherent for s in self._before_interaction(including=True))

    @property
    def ftc_every_segment(self) -> bool:
        """The stricter figure: every segment processed and successful."""
        return self.processed == self.n_segments > 0 and all(s.success for s in self.segments)

    @property
    def ftspa_every_segment(self) -> bool:
        """The stricter figure: every segment processed and adherent."""
        return self.processed == self.n_segments > 0 and all(s.adherent for s in self.segments)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "category": self.category,
            "length": self.length,
            "status": self.status,
            "n_segments": self.n_segments,
            "ftc": self.ftc,
            "ftspa": self.ftspa,
            "ftc_as_drawn": self.ftc_as_drawn,
            "ftc_every_segment": self.ftc_every_segment,
            "ftspa_every_segment": self.ftspa_every_segment,
            "segments": [asdict(s) for s in self.segments],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TaskScore:
        return cls(
            d["id"],
            d["category"],
            d["length"],
            d["status"],
            d["n_segments"],
            [SegmentScore(**s) for s in d["segments"]],
        )


def intended_piece(
    path: np.ndarray, ground: np.ndarray, cum: np.ndarray | None = None, after: float = 0.0
) -> tuple[np.ndarray, float]:
    """The part of the intended ``path`` a drawn segment (its grounded polyline) stands for:
    between the projections of its ends (never before ``after``, where the previous piece
    ended). Returns (piece, its end's arc length)."""
    cum = arclength(path) if cum is None else cum
    a = max(after, project(path, np.asarray(ground[0], float), cum))
    b = max(a, project(path, np.asarray(ground[-1], float), cum))
    if b - a < 1e-9:
        p = point_at(path, a, cum)
        return np.array([p, p]), b
    head = split_at(path, a, cum)
    piece = split_at(head[::-1], float(arclength(head)[-1]) - (b - a))[::-1]
    return piece, b


def trajectory_piece(trajectory: np.ndarray, rng: Sequence[int]) -> np.ndarray:
    """The poses of a segment's ``trajectory_range`` ``[first, last)`` (at least its first)."""
    a, b = int(rng[0]), int(rng[1])
    return trajectory[max(0, a) : max(b, a + 1)]


def score_path(
    out: Mapping[str, Any],
    piece: np.ndarray,
    trajectory: np.ndarray,
    th: Thresholds,
    *,
    label: str | None,
    turn_deg: float,
    truth_clearance_m: float | None,
    keepouts: Any,
) -> SegmentScore:
    """A path segment (forward, a turn, check_under) against its intended piece."""
    s = SegmentScore(out["index"], out["macro"], label, out["macro"] != "none", False, False, "")
    pts = trajectory_piece(trajectory, out["trajectory_range"])
    if not s.driven:
        s.reason = out["status"]  # skipped, keepout, no_way, unreachable, detoured
        # a route segment a detour drove past counts as driven for the task's objective, and so
        # does one with nothing of the intended route in it (drawn on past its end: under the
        # table an interaction checks)
        nothing = float(arclength(piece)[-1]) < th.band_m if len(piece) > 1 else True
        s.objective = label != "check_under" and (s.reason == DETOURED or nothing)
        s.end_ok = None if nothing else False  # None: no intended end here to reach
        return s
    line = (
        shapely.LineString(piece)
        if len(piece) > 1 and np.ptp(piece, axis=0).any()
        else shapely.Point(piece[0])
    )
    dev = shapely.distance(line, shapely.points(pts[:, :2]))
    s.max_deviation_m = round(float(dev.max()), 4)
    s.keepout_entered = bool(
        keepouts is not None
        and shapely.intersects(
            keepouts, shapely.LineString(pts[:, :2]) if len(pts) > 1 else shapely.Point(pts[0, :2])
        )
    )
    s.adherent = s.max_deviation_m <= th.band_m and not s.keepout_entered
    s.end_error_m = round(float(np.hypot(*(pts[-1, :2] - piece[-1]))), 4)
    c = out.get("clearance_m")
    if c is not None and truth_clearance_m is not None:
        s.measured_ok = (abs(float(c) - truth_clearance_m) <= th.clearance_tol_m
                         and out["status"] == "completed" and not s.keepout_entered)
    if label == "check_under":
        c = out.get("clearance_m")
        s.clearance_error_m = (
            None if c is None or truth_clearance_m is None else round(abs(float(c) - truth_clearance_m), 4)
        )
        if c is None:
            s.reason = "no_clearance_measured"
        elif s.clearance_error_m is not None and s.clearance_error_m > th.clearance_tol_m:
            s.reason = "clearance_wrong"
        elif out["status"] != "completed":  # measured right, then stopped (refused, blocked, ...)
            s.reason = out["status"]
        elif s.keepout_entered:
            s.reason = "keepout_entered"
        # the base rightly stops in front of what it cannot pass under: the measurement is the subtask
        s.success = not s.reason  # (every failure has its reason: the clearance, a stop, a keep-out)
        s.objective = s.success  # measured right and handled
        s.end_ok = s.end_error_m <= th.band_m
        return s
    d = piece[-1] - piece[0]
    if turn_deg and np.hypot(*d) > 1e-6:
        want = math.degrees(math.atan2(d[1], d[0]))
        s.heading_error_deg = round(abs(wrap_deg(math.degrees(float(pts[-1, 2])) - want)), 2)
    # the base rightly stopped in front of an obstacle it cannot pass under, its clearance measured
    # right (the paper's "not traversable": this segment ends there): its end lies beyond reach
    stopped_right = out.get("traversable") is False and bool(s.measured_ok)
    if out["status"] != "completed":
        s.reason = out["status"]
    elif out.get("safety_events"):
        s.reason = "safety"
    elif s.keepout_entered:
        s.reason = "keepout_entered"
    elif s.end_error_m > th.band_m and not stopped_right:
        s.reason = "end_off"
    s.success = not s.reason
    # a turn's angle is its geometry, like a path's lateral deviation: adherence (SSSPAR), not
    # success (the paper's definitions)
    if s.heading_error_deg is not None and s.heading_error_deg > th.heading_tol_deg:
        s.adherent = False
    s.end_ok = s.end_error_m <= th.band_m
    # a route's part is driven (minor departures, a refused step, a detour do not undo that);
    # what fails the task is a keep-out entered, or the route's end not reached (TaskScore.ftc)
    s.objective = not s.keepout_entered
    return s


def score_area(
    out: Mapping[str, Any],
    region: Any,
    trajectory: np.ndarray,
    th: Thresholds,
    *,
    label: str | None,
    tool: Any,
    keepouts: Any,
) -> SegmentScore:
    """A ``cover_area`` (or whatever ran on an area) against the intended region.

    Args:
        tool: The tool's contact shape centred on the origin (shapely), swept along the path.
    """
    s = SegmentScore(out["index"], out["macro"], label, out["macro"] != "none", False, False, "", area=True)
    if not s.driven:
        s.reason = out["status"]
        return s
    pts = trajectory_piece(trajectory, out["trajectory_range"])[:, :2]
    dev = shapely.distance(region, shapely.points(pts))
    inside = np.flatnonzero(dev <= th.band_m)  # the drive into the area is its approach
    dev = dev[inside[0] :] if len(inside) else dev
    s.max_deviation_m = round(float(dev.max()), 4)
    swept = sweep(pts, tool)
    s.coverage = round(float(swept.intersection(region).area / region.area), 4) if region.area > 0 else 0.0
    # the tool's sweep, not its centre: a mop pad over the rug is on the rug
    s.keepout_entered = bool(keepouts is not None and swept.intersection(keepouts).area > 1e-4)
    s.adherent = s.max_deviation_m <= th.band_m and not s.keepout_entered
    if out["status"] != "completed":
        s.reason = out["status"]
    elif s.keepout_entered:
        s.reason = "keepout_entered"
    elif s.coverage < th.coverage_min:
        s.reason = "coverage_low"
    s.success = not s.reason
    # the area's objective is its coverage, whatever a skipped leg reported
    s.objective = s.coverage >= th.coverage_min and not s.keepout_entered
    return s


def sweep(pts: np.ndarray, tool: Any) -> Any:
    """The union of the tool shape along the path (Minkowski sum with the polyline)."""
    from shapely import affinity

    if len(pts) < 2:
        return affinity.translate(tool, *pts[0])
    # a convex tool swept along a polyline: the hull of the shape at both ends of each piece
    seg = []
    for p, q in itertools.pairwise(pts):
        seg.append(
            shapely.convex_hull(shapely.union(affinity.translate(tool, *p), affinity.translate(tool, *q)))
        )
    return shapely.union_all(seg)


FAILURE_MODES = ("macro_misclassification", "execution_drift", "perception", "grounding", "safety_halt")


def failure_mode(s: SegmentScore) -> str | None:
    """The paper's failure class of a failed segment (None for a success): the wrong macro
    first (whatever happened next follows from it), then drift (the right macro ended off the
    intended path, or failed to take the tool along it with nothing in the way), perception (a
    clearance missed or mismeasured), grounding (a keep-out the words named was entered), and
    safety halts (blocked, refused, skipped after a halt, cancelled)."""
    if s.success:
        return None
    if s.driven and s.label is not None and s.macro != s.label:
        return "macro_misclassification"
    if s.reason in ("end_off", "coverage_low", "failed"):
        return "execution_drift"
    if s.reason in ("no_clearance_measured", "clearance_wrong"):
        return "perception"
    if s.reason == "keepout_entered":
        return "grounding"
    return "safety_halt"


_TASK_RATE = {"ftcr": "ftc", "ftspar": "ftspa", "ftcr_as_drawn": "ftc_as_drawn",
              "ftcr_every_segment": "ftc_every_segment",
              "ftspar_every_segment": "ftspa_every_segment"}


def rate(tasks: Iterable[TaskScore], what: str) -> float | None:
    """One of :data:`ALL_RATES` over tasks: SSSR over their processed segments, SSSPAR over
    their successful ones (the paper's denominator), the task rates over all tasks."""
    tasks = list(tasks)
    if what == "sssr":
        segs = [s.success for t in tasks for s in t.segments]
        return round(float(np.mean(segs)), 4) if segs else None
    if what == "ssspar":
        segs = [s.adherent for t in tasks for s in t.segments if s.success]
        return round(float(np.mean(segs)), 4) if segs else None
    if not tasks:
        return None
    return round(float(np.mean([getattr(t, _TASK_RATE[what]) for t in tasks])), 4)


def by_length(tasks: Sequence[TaskScore], what: str) -> dict[str, float | None]:
    """A rate per length class and over all tasks."""
    out = {k: rate([t for t in tasks if t.length == k], what) for k in LENGTHS}
    out["all"] = rate(tasks, what)
    return out


def summary(tasks: Sequence[TaskScore]) -> dict[str, Any]:
    """The four rates by length, per scene category, the failure reasons and their thirds."""
    res: dict[str, Any] = {
        "n_tasks": len(tasks),
        "n_segments": sum(t.processed for t in tasks),
        **{r: by_length(tasks, r) for r in ALL_RATES},
    }
    cats = sorted({t.category for t in tasks})
    res["per_scene"] = {
        c: {r: by_length([t for t in tasks if t.category == c], r) for r in RATES} for c in cats
    }
    labelled = [(t, k, s) for t in tasks for k, s in enumerate(t.segments)
                if s.label is not None and s.driven]
    res["macro_accuracy"] = (
        round(float(np.mean([t.macro_right(k) for t, k, _ in labelled])), 4) if labelled else None
    )
    res["macro_accuracy_as_labelled"] = (
        round(float(np.mean([s.macro == s.label for _, _, s in labelled])), 4) if labelled else None
    )
    fails = [s for t in tasks for s in t.segments if not s.success]
    reasons: dict[str, int] = {}
    for s in fails:
        reasons[s.reason] = reasons.get(s.reason, 0) + 1
    res["failure_reasons"] = dict(sorted(reasons.items(), key=lambda kv: -kv[1]))
    modes = {m: 0 for m in FAILURE_MODES}
    for s in fails:
        modes[failure_mode(s) or "safety_halt"] += 1
    res["failure_modes"] = {
        m: {"count": k, "share": round(k / len(fails), 4) if fails else 0.0} for m, k in modes.items()
    }
    thirds = [0, 0, 0]
    for s in fails:
        thirds[min(2, int(s.progress * 3))] += 1
    res["failure_thirds"] = [round(k / len(fails), 4) for k in thirds] if fails else [0.0, 0.0, 0.0]
    return res
