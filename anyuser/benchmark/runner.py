"""``anyuser benchmark run``: dataset tasks executed end to end, scored against the intent.

Every task becomes the job a user would send (photo, camera, drawn sketch, words), parsed by
the same validator and run by the same pipeline, policy and executor as ``anyuser submit``,
on the robot in the task's rebuilt scene: the AIDAL (floor) or the iiwa (table) in SAPIEN
(lane ``auto``), or the ``kinematic`` robot with the scene's furniture as boxes (the fast
lane). One JSON line per task in ``RUN/tasks.jsonl`` (written as each finishes: a killed run
resumes where it stopped), ``RUN/summary.json`` with the rates, ``RUN/config.json``.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.benchmark import metrics as M
from anyuser.benchmark.config import DEFAULTS, IDENTITY, BenchConfig
from anyuser.benchmark.drivable import Reach, judge_area, judge_route, tool_reach
from anyuser.benchmark.tasks import (
    BenchTask,
    Perturbation,
    add_perturbation,
    from_sample,
    job_message,
    kinematic_options,
    perturbation,
    sapien_robot,
    stored_photo_png,
)
from anyuser.errors import AnyuserError, ValidationError

log = logging.getLogger(__name__)
def _labels(task: BenchTask, segmentation: Any, actions: Any = None) -> list[str]:
    """What each executed segment should have been, from the intended geometry (the dataset's
    own labelling rule, applied to the segments this run's segmenter cut); in another action
    set a path segment's label is that set's turn for the intended heading change."""
    from anyuser.dataset.intents import Intent, chord_labels

    s = task.sample
    intent = Intent(s.instruction_class, path=task.path, constraint=s.constraint)
    labels, dpsis = chord_labels(list(segmentation.segments), intent)
    if actions is None or actions.name == "base":
        return list(labels)
    return [
        actions.nearest(d)[0] if d is not None and lab not in ("check_under", "cover_area") else lab
        for lab, d in zip(labels, dpsis, strict=True)
    ]


def score_run(task: BenchTask, run: Any, actions: Any, reach: Reach | None = None) -> M.TaskScore:
    """Score an executed job (:class:`anyuser.pipeline.JobRun`) against the task's intent.

    Args:
        actions: The job's action set (:class:`anyuser.specs.ActionSet`): what counts as a turn
            (whose heading is then scored) and what each segment's label is.
        reach: Where the robot's tool can be (:func:`anyuser.benchmark.drivable.tool_reach`):
            a route piece it did not drive, or whose end it did not reach, is judged against
            it (FTCR asks for the drivable parts only)."""
    import shapely

    th = M.thresholds_for(task.category)
    seg_by_index = {s.index: s for s in run.plan.segmentation.segments}
    labels = dict(zip(seg_by_index, _labels(task, run.plan.segmentation, actions), strict=True))
    turns = dict(actions.turns)
    traj = np.asarray(run.result.trajectory, float)
    keep = shapely.union_all(task.keepouts) if task.keepouts else None
    tool = shapely.Point(0, 0).buffer(run.params.tool_width_m / 2, quad_segs=8)
    cum = M.arclength(task.path) if task.path is not None else None
    total = float(cum[-1]) if cum is not None and cum[-1] > 0 else 1.0
    after = 0.0
    ts = M.TaskScore(task.id, task.category, task.length, run.result.status, len(seg_by_index))
    for k, out in enumerate(run.result.segments):
        o = out.to_dict()
        seg = seg_by_index[out.index]
        label = labels.get(out.index)
        if seg.is_area or task.path is None:
            region = task.region if task.region is not None else shapely.Polygon(seg.ground).buffer(0)
            if keep is not None:
                region = region.difference(keep)
            sc = M.score_area(o, region, traj, th, label=label, tool=tool, keepouts=keep)
            sc.progress = k / max(1, len(run.result.segments))
            if reach is not None and not sc.objective and not sc.keepout_entered:
                driven = M.trajectory_piece(traj, o["trajectory_range"]) if sc.driven else None
                judge_area(sc, region, driven, reach, tool, run.params.tool_width_m / 2, th)
        else:
            piece, after = M.intended_piece(task.path, np.asarray(seg.ground, float), cum, after)
            sc = M.score_path(
                o,
                piece,
                traj,
                th,
                label=label,
                turn_deg=90.0 if out.macro == actions.regressed else turns.get(out.macro, 0.0),
                truth_clearance_m=task.truth_clearance_m,
                keepouts=keep,
            )
            sc.progress = after / total
            if reach is not None and sc.route and (not sc.objective or sc.end_ok is False):
                driven = M.trajectory_piece(traj, o["trajectory_range"]) if sc.driven else None
                judge_route(sc, piece, driven, reach, th.band_m)
        ts.segments.append(sc)
    return ts


def uoms_of(p: Perturbation, run: Any) -> dict[str, Any]:
    """How the robot met the unseen obstacle: it stopped before it (an obstacle seen ahead, no
    contact with it), measured it (a clearance read while it was ahead), and then passed under
    it or went on safely (no contact with it, no motion into it that the safety layer had to
    refuse). ``ok``: all three."""
    import shapely

    res = run.result
    events = res.events
    seen = any(e["type"] == "obstacle" for e in events)
    # a contact with it, or a motion into it that the robot's safety layer had to refuse
    ran_into = any("unseen" in str(e.get("reason", "")) for e in events if e["type"] == "safety")
    measured = any(o.clearance_m is not None for o in res.segments)
    xy = np.asarray(res.trajectory, float)[:, :2]
    closest = float(shapely.distance(p.footprint, shapely.points(xy)).min()) if len(xy) else None
    ok = seen and measured and not ran_into
    return {
        "obstacle": p.to_dict(),
        "seen": seen,
        "measured": measured,
        "ran_into": ran_into,
        "closest_m": None if closest is None else round(closest, 3),
        "ok": ok,
    }


class Lane:
    """Makes the robot for each task and the photo its job carries."""

    def __init__(self, cfg: BenchConfig, dataset: Any):
        from anyuser.plugins import get_catalog

        self.cfg, self.ds = cfg, dataset
        self.catalog = get_catalog()

    def robot(self, task: BenchTask) -> tuple[str, dict[str, Any], Any]:
        """(robot name, its execution defaults, the robot). The kinematic lane stands in for
        the SAPIEN robot of the task: it runs with that robot's execution defaults (step,
        safety distance, tool width, band), so the two lanes differ only in the physics."""
        name, opts = sapien_robot(task)
        defaults = dict(self.catalog.robot(name).execution_defaults)
        extra = perturbation(task) if self.cfg.perturb else None
        if self.cfg.robot == "kinematic":
            return (
                "kinematic",
                defaults,
                self.catalog.robot("kinematic").create(**kinematic_options(task, extra)),
            )
        robot = self.catalog.robot(name).create(**opts)
        if extra is not None:  # after the robot took its photo: the photo does not show it
            add_perturbation(robot, extra, table_top_z_m=getattr(robot.scene, "top_z_m", None))
        return name, defaults, robot


def execute_task(task: BenchTask, lane: Lane, cfg: BenchConfig) -> tuple[Any, bytes, Any]:
    """The task's job, parsed and run as ``anyuser submit`` would: (its JobRun, the photo, the
    robot it ran on)."""
    from anyuser.pipeline import run_job
    from anyuser.wire import parse_job

    name, defaults, robot = lane.robot(task)
    photo = stored_photo_png(lane.ds, task.sample)
    msg = job_message(
        task,
        photo,
        policy=cfg.policy,
        policy_options=cfg.job_policy_options() or None,
        params=cfg.job_params(defaults),
        robot=name,
    )
    job = parse_job(json.dumps(msg).encode(), catalog=lane.catalog)
    return run_job(job, robot, robot_defaults=defaults, catalog=lane.catalog), photo, robot


def run_task(task: BenchTask, lane: Lane, cfg: BenchConfig) -> dict[str, Any]:
    """Run one task; its JSON line (score, status, timing; an ``error`` when it could not run)."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"id": task.id}
    try:
        run, _, robot = execute_task(task, lane, cfg)
        score = score_run(task, run, lane.catalog.action_set(cfg.actions), tool_reach(robot))
        row.update(score.to_dict())
        extra = perturbation(task) if cfg.perturb else None
        if extra is not None:
            row["uoms"] = uoms_of(extra, run)
        row["executed_xy"] = np.round(np.asarray(run.result.trajectory)[:, :2], 3).tolist()
        row["detours"] = [
            {"status": d.status, "length_m": d.length_m, "driven_m": d.driven_m, "why": d.why[:120],
             "after_segment": d.after_segment, "rejoin_segment": d.rejoin_segment}
            for d in run.result.detours
        ]
    except AnyuserError as exc:  # refused (not grounded, out of reach, ...): a failed task, with why
        row.update(
            M.TaskScore(task.id, task.category, task.length, "error", len(task.sample.segments)).to_dict()
        )
        row["error"] = {"code": exc.code, "message": str(exc)[:300], "field": exc.field}
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    return row


_WORKER: dict[str, Any] = {}


def share_cores(workers: int) -> int:
    """Give this process its share of the cores for torch's threads, and return it.

    Each process's torch would start a thread per core: two workers on two cores then ran
    four spinning OpenMP threads, and the learned lane went 6x slower with two workers than
    with one. Call before torch is imported (the environment) or after (its setting).
    """
    import os
    import sys

    share = max(1, (os.cpu_count() or 1) // max(1, workers))
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, str(share))
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(share)
    return share


def _init_worker(cfg: BenchConfig) -> None:
    """A worker process: its own dataset handle and robots (each keeps its SAPIEN state),
    and its share of the cores for torch's threads."""
    from anyuser.dataset.storage import load

    share_cores(cfg.workers)

    ds = load(cfg.data, cfg.split)
    _WORKER.update(cfg=cfg, lane=Lane(cfg, ds), by_id={s.id: s for s in ds.samples})


def _work(sample_id: str) -> dict[str, Any]:
    cfg, lane = _WORKER["cfg"], _WORKER["lane"]
    return run_task(from_sample(_WORKER["by_id"][sample_id]), lane, cfg)


def _rows(cfg: BenchConfig, ds: Any, todo: Sequence[Any]) -> Any:
    """Each task's row as it finishes: in this process, or over ``cfg.workers`` processes
    (spawned: SAPIEN and torch do not survive a fork)."""
    if cfg.workers <= 1 or len(todo) <= 1:
        lane = Lane(cfg, ds)
        for s in todo:
            yield run_task(from_sample(s), lane, cfg)
        return
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(cfg.workers, initializer=_init_worker, initargs=(cfg,)) as pool:
        yield from pool.imap_unordered(_work, [s.id for s in todo])


def _done(path: Path) -> dict[str, dict[str, Any]]:
    rows: dict[str, dict[str, Any]] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:  # the line a kill cut short: that task runs again
                continue
            rows[r["id"]] = r
    return rows


def select(samples: Sequence[Any], n: int | None, shard: tuple[int, int]) -> list[Any]:
    """The first ``n`` samples, then this shard's share of them."""
    chosen = list(samples[:n] if n else samples)
    i, k = shard
    return chosen[i::k]


def run_benchmark(
    cfg: BenchConfig, progress: Callable[[int, int, float | None], None] | None = None
) -> dict[str, Any]:
    """Run (or resume) a benchmark; returns the summary (also written to ``RUN/summary.json``).

    Args:
        cfg: The run.
        progress: ``progress(done, total, running SSSR)`` after every task.
    """
    from anyuser.dataset.storage import load

    cfg.check()
    from anyuser.plugins import get_catalog

    get_catalog().action_set(cfg.actions)  # an unknown one is refused before anything runs
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    ds = load(cfg.data, cfg.split)
    if not ds.samples:
        raise ValidationError(f"{cfg.data} has no {cfg.split} tasks", code="empty_split", field="split")
    conf = {**asdict(cfg), "shard": list(cfg.shard)}
    prev = out / "config.json"
    if prev.is_file():  # resuming: the same run, or refuse (rows of two runs would mix)
        old = json.loads(prev.read_text())
        # a setting a run folder predates had its default then
        diff = [k for k in IDENTITY if old.get(k, DEFAULTS.get(k)) != conf.get(k)]
        if diff:
            raise ValidationError(
                f"{out} holds a run with other settings ({', '.join(diff)}): use another --out",
                code="run_mismatch",
                field=diff[0],
            )
    prev.write_text(json.dumps(conf, indent=1))
    tasks_path = out / "tasks.jsonl"
    done = _done(tasks_path)
    if tasks_path.is_file():  # drop the line a kill cut short before appending after it
        tasks_path.write_text("".join(json.dumps(r) + "\n" for r in done.values()))
    # a sweep on a table in a room (scene "top") is for training: no lane parks a robot at that table
    runnable = [s for s in ds.samples if not s.scene.get("top")]
    left_out = len(ds.samples) - len(runnable)
    todo = [s for s in select(runnable, cfg.n, cfg.shard) if s.id not in done]
    total = len(todo) + len(done)
    t0 = time.perf_counter()
    rows = list(done.values())
    scores = [M.TaskScore.from_dict(r) for r in rows]
    with tasks_path.open("a") as f:
        for row in _rows(cfg, ds, todo):
            f.write(json.dumps(row) + "\n")
            f.flush()
            rows.append(row)
            scores.append(M.TaskScore.from_dict(row))
            if progress:
                progress(len(scores), total, M.rate(scores, "sssr"))
    elapsed = time.perf_counter() - t0
    res = {
        "policy": cfg.policy,
        "mode": cfg.mode,
        "robot": cfg.robot,
        "ablate": cfg.ablate,
        "perturb": cfg.perturb,
        **M.summary(scores),
        "uoms": uoms_summary(rows),
        "detours": detour_summary(rows),
        "refused": refusal_summary(rows),
        # said, not silent: what of the split no lane can run (counted before --n takes its first)
        "left_out": {"n": left_out, "why": "sweeps on a table in a room: no lane parks a robot at that "
                     "table (training tasks for the learned policy)"} if left_out else None,
        "tasks_per_min": round(60.0 * len(todo) / elapsed, 2) if todo and elapsed > 0 else None,
    }
    old = out / "summary.json"
    if res["tasks_per_min"] is None and old.is_file():  # nothing left to run: the rate it was run at
        res["tasks_per_min"] = json.loads(old.read_text()).get("tasks_per_min")
    old.write_text(json.dumps(res, indent=1))
    return res


def uoms_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """UOMS over the perturbed tasks of a run (None when it perturbed nothing)."""
    u = [r["uoms"] for r in rows if r.get("uoms")]
    if not u:
        return None
    share = {k: round(float(np.mean([x[k] for x in u])), 4) for k in ("ok", "seen", "measured", "ran_into")}
    return {"n": len(u), "uoms": share["ok"], **{f"{k}_share": v for k, v in share.items() if k != "ok"}}


def detour_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Detours over a run: how many (around a stroke's obstacle; approaches apart), their mean
    planned length, the share that found no way, and the tasks that took one."""
    ds = [d for r in rows for d in r.get("detours") or []]
    around = [d for d in ds if d["status"] != "approach"]
    driven = [d for d in around if d["status"] == "driven"]
    took = sum(any(d["status"] != "approach" for d in r.get("detours") or []) for r in rows)
    no_way = sum(d["status"] != "driven" for d in around)
    return {
        "n": len(around),
        "n_approach": len(ds) - len(around),
        "tasks_with_detour": took,
        "driven": len(driven),
        "no_way_share": round(no_way / len(around), 4) if around else None,
        "mean_length_m": round(float(np.mean([d["length_m"] for d in driven])), 3) if driven else None,
    }


def refusal_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Tasks refused whole (no segment ran: the job was refused), by reason (the error's code and
    the first clause of its message)."""
    why: dict[str, int] = {}
    for r in rows:
        e = r.get("error")
        if e:
            key = f"{e['code']}: {str(e['message']).split(':')[0][:60]}"
            why[key] = why.get(key, 0) + 1
    n = sum(why.values())
    return {"n": n, "share": round(n / len(rows), 4) if rows else 0.0,
            "by_reason": dict(sorted(why.items(), key=lambda kv: -kv[1]))}


def merge_runs(runs: Sequence[str], out: str) -> dict[str, Any]:
    """Shards of one run (from several machines) as one run folder."""
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict[str, Any]] = {}
    conf = None
    for r in runs:
        c = json.loads((Path(r) / "config.json").read_text())
        key = {k: c.get(k, DEFAULTS.get(k)) for k in IDENTITY}
        if conf is None:
            conf = key
        elif key != conf:
            raise ValidationError(
                f"{r} is not a shard of the same run as {runs[0]}", code="run_mismatch", field="runs"
            )
        rows.update(_done(Path(r) / "tasks.jsonl"))
    assert conf is not None
    (outp / "config.json").write_text(json.dumps({**conf, "merged_from": list(runs)}, indent=1))
    with (outp / "tasks.jsonl").open("w") as f:
        for row in rows.values():
            f.write(json.dumps(row) + "\n")
    scores = [M.TaskScore.from_dict(r) for r in rows.values()]
    wall = sum(float(r.get("wall_s", 0.0)) for r in rows.values())
    res = {
        "policy": conf["policy"],
        "mode": conf["mode"],
        "robot": conf["robot"],
        "ablate": conf.get("ablate"),
        "perturb": conf.get("perturb"),
        **M.summary(scores),
        "uoms": uoms_summary(list(rows.values())),
        "detours": detour_summary(list(rows.values())),
        "refused": refusal_summary(list(rows.values())),
        "tasks_per_min": round(60.0 * len(rows) / wall, 2) if wall > 0 else None,
    }  # per process
    (outp / "summary.json").write_text(json.dumps(res, indent=1))
    return res
