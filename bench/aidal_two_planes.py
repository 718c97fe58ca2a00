"""The AIDAL's two-plane trial over seeded rooms (issue 14's measurements). Prints figures;
asserts nothing.

    .venv/bin/python bench/aidal_two_planes.py [--rooms 10] [--policy rules|learned] [--json out.json]

Per room (living rooms and kitchens, seeds 0, 1, …, each with two objects on every table): the
base is placed where a floor job toward the table would end (0.55–0.85 m from the middle of an
edge of the table, off its normal by up to ±20°, seeded; a pose with its pads free and room to raise
its arms: no wall or furniture over 0.25 m within their reach), the head camera takes the photo to
draw on (the robot raises its lift and tilts the head down at the table), and a job with one
sweeping arrow drawn on that photo (along the longer axis of the free top the right arm reaches,
through its middle: beside the clutter) runs through :func:`anyuser.pipeline.run_job`: the robot
parks by itself, wipes, and a floor job afterwards would find it back on the floor (it leaves
the table at the end). Measured: the park pose against the planned one (position, yaw) and the
base's gap to the edge; refusals and why; the coverage of the arrow's band (clipped to the reach);
the lanes' direction against the arrow's; the smallest arm–arm and arm–clutter clearances and the
largest pad tracking error; wall time per room. ``--policy learned``: the shipped network reads
the photo and the arrow (no words) and decides whether the arrow is a sweep (rule R7 for rules).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time

import numpy as np

from anyuser.polyline import wrap_rad


def _arrow(ws, cam, rng):
    """A straight arrow (shaft + barbs, pixel strokes) through the workspace's middle, along its
    longer axis, 0.7 of its chord there; and the arrow's world heading."""
    import shapely
    from shapely.ops import polylabel

    from anyuser.demo import draw_on_camera

    poly = max(getattr(ws, "geoms", [ws]), key=lambda g: g.area)
    c = np.asarray(polylabel(poly, 0.005).coords[0])
    rect = np.asarray(poly.minimum_rotated_rectangle.exterior.coords)[:4]
    e1, e2 = rect[1] - rect[0], rect[2] - rect[1]
    u = e1 if np.linalg.norm(e1) >= np.linalg.norm(e2) else e2
    u = u / np.linalg.norm(u)
    if rng.random() < 0.5:
        u = -u
    chord = shapely.LineString([c - 2 * u, c + 2 * u]).intersection(poly)
    half = max(0.10, 0.35 * chord.length if not chord.is_empty else 0.0)  # ≥ 20 cm: one a person draws
    tail, tip = c - half * u, c + half * u
    n = np.array([-u[1], u[0]])
    barb = min(0.06, 0.3 * half)
    sk = draw_on_camera({"seed": int(rng.integers(1 << 30)), "jitter_px": 0.8, "strokes": [
        {"points": [tail.tolist(), tip.tolist()]},
        {"points": [(tip - barb * u + 0.7 * barb * n).tolist(), tip.tolist(),
                    (tip - barb * u - 0.7 * barb * n).tolist()]}]}, cam)
    return sk, math.degrees(math.atan2(u[1], u[0]))


def lane_error_deg(path: np.ndarray, arrow_deg: float) -> float | None:
    """The executed lanes' direction against the arrow's: the path cut into runs whose steps head
    within 10° of the arrow (either way: the lanes; not the contour passes around keep-outs, nor
    the connections between lanes), a line fitted to each run over 5 cm (its principal axis),
    their angles to the arrow averaged by run length."""
    legs = np.diff(path, axis=0)
    step = np.hypot(*legs.T)
    heads = np.degrees(np.arctan2(legs[:, 1], legs[:, 0]))
    ok = (step > 1e-4) & (np.abs((heads - arrow_deg + 90) % 180 - 90) <= 10)
    runs, cur = [], []
    for i, good in enumerate(ok):
        if good:
            cur.append(i)
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    errs, weights = [], []
    for run in runs:
        pts = path[run[0]:run[-1] + 2]
        length = float(np.hypot(*(pts[-1] - pts[0])))
        if length < 0.05:
            continue
        c = pts - pts.mean(axis=0)
        axis = np.linalg.svd(c, full_matrices=False)[2][0]
        ang = math.degrees(math.atan2(axis[1], axis[0]))
        errs.append(abs((ang - arrow_deg + 90) % 180 - 90))
        weights.append(length)
    return round(float(np.average(errs, weights=weights)), 2) if errs else None


def o_sweep(run) -> float:
    """The heading the robot read from the drawn arrow (the band segment's ``sweep_deg``)."""
    return float(next(s.sweep_deg for s in run.plan.segmentation.segments if s.sweep_deg is not None))


def trial(category: str, seed: int, policy: str = "rules") -> dict:
    from anyuser_robot_realman_aidal import DEFAULT_PARAMS
    from anyuser_robot_realman_aidal import parking as pk
    from anyuser_robot_realman_aidal.robot import AidalRobot

    from anyuser.errors import AnyuserError
    from anyuser.pipeline import run_job
    from anyuser.wire import Job

    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, 14])
    r = AidalRobot(category=category, seed=seed, table_clutter=2)
    out: dict = {"room": f"{category}/{seed}"}
    tables = [f for f in r.scene.furniture if f.kind in pk.TABLE_KINDS and f.clearance_m > 0]
    start = None
    for t in tables:  # in front of an edge, where the floor robot may stand (pads down)
        ring = np.asarray(t.footprint.exterior.coords)[:-1]
        cen = np.asarray(t.footprint.centroid.coords[0])
        for i in rng.permutation(len(ring)):
            a, b = ring[i], ring[(i + 1) % len(ring)]
            mid, e = (a + b) / 2, (b - a) / np.linalg.norm(b - a)
            nrm = np.array([e[1], -e[0]]) * (1 if (mid - cen) @ np.array([e[1], -e[0]]) > 0 else -1)
            for _ in range(6):
                off = math.radians(rng.uniform(-20, 20))
                d = rng.uniform(0.55, 0.85) + pk.BASE_SIZE[0] / 2
                nn = np.array([math.cos(off) * nrm[0] - math.sin(off) * nrm[1],
                               math.sin(off) * nrm[0] + math.cos(off) * nrm[1]])
                p = mid + d * nn + rng.uniform(-0.15, 0.15) * e
                yaw = math.atan2(-nn[1], -nn[0])
                arms = pk.arms_box(p[0], p[1], yaw)
                tall = [fp for n, fp in r.blocking if n != t.name and next(
                    f for f in r.scene.furniture if f.name == n).height_m >= 0.25]
                if (r.refusal(r.footprint(p[0], p[1], yaw)) is None and r.room.contains(arms)
                        and not any(arms.intersects(fp) for fp in tall)):
                    start = (float(p[0]), float(p[1]), yaw)
                    out["table"] = t.name
                    break
            if start:
                break
        if start:
            break
    if start is None:
        out["refused"] = ("no floor pose in front of a table with room for the arms" if tables
                          else "no table")
        return out
    r.reset(start)
    png, cam, _ = r.photo("head", may_move=True)
    try:
        ws = r.table_workspace()
    except AnyuserError as exc:
        out["refused"] = exc.message
        return out
    if ws.area < 1e-4:  # no arrow to draw: the user would see no free reach on the photo
        out["refused"] = ("no free reach on the table: everywhere the right arm or its stick "
                          "would pass within 0.10 m of something on it")
        return out
    sk, arrow_deg = _arrow(ws, cam, rng)
    try:
        run = run_job(Job(sk, camera=cam, image_png=png, policy=policy), r, robot_defaults=DEFAULT_PARAMS,
                      image_png=png)
    except AnyuserError as exc:
        out["refused"] = exc.message
        return out
    plan = r.planes.plan
    base = np.asarray(r.base_pose())
    out["park_error_m"] = round(float(np.hypot(*(base[:2] - plan.pose[:2]))), 4)
    out["park_yaw_error_deg"] = round(abs(math.degrees(wrap_rad(base[2] - plan.pose[2]))), 2)
    import shapely

    front = base[:2] + pk.BASE_SIZE[0] / 2 * np.array([math.cos(base[2]), math.sin(base[2])])
    out["edge_gap_m"] = round(float(shapely.LineString(plan.edge).distance(shapely.Point(*front))), 4)
    segs = [o for o in run.result.segments if o.macro == "cover_area"]
    out["macros"] = [o.macro for o in run.result.segments]
    out["rules"] = [d.rule for d in run.plan.decisions]  # R7 (rules), learned (the network)
    out["status"] = run.result.status
    if segs:
        o = segs[0]
        out["coverage"] = round(float(o.covered_fraction or 0.0), 4)
        a, b = o.trajectory_range
        path = run.result.trajectory[a:b, :2]
        out["lane_dir_error_deg"] = lane_error_deg(path, arrow_deg)
        legs = np.diff(path, axis=0)
        w = np.hypot(*legs.T)
        off = np.abs((np.degrees(np.arctan2(legs[:, 1], legs[:, 0])) - arrow_deg + 90) % 180 - 90)
        out["along_share"] = round(float(w[off <= 5].sum() / max(w.sum(), 1e-9)), 3)  # of the path
        out["sweep_deg_error"] = round(abs((o_sweep(run) - arrow_deg + 180) % 360 - 180), 2)
        out["detail"] = o.detail
    out.update(run.robot_metrics)
    out["table_contacts"] = sorted(set(r.planes.work.contacts)) if r.planes.work is not None else None
    try:
        r.enter_plane("floor")
        out["left_table"] = True
    except AnyuserError as exc:
        out["left_table"] = exc.message
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", type=int, default=10)
    ap.add_argument("--policy", default="rules", choices=("rules", "learned"))
    ap.add_argument("--json", help="write the per-room figures here")
    args = ap.parse_args()
    rooms = list(itertools.islice(((c, s) for s in itertools.count() for c in ("living_room", "kitchen")),
                                  args.rooms))
    rows = []
    for c, s in rooms:
        row = trial(c, s, args.policy)
        rows.append(row)
        print(json.dumps(row), flush=True)
    done = [r for r in rows if "refused" not in r]
    print(f"\n{len(done)}/{len(rows)} rooms parked and wiped; refused: "
          f"{[(r['room'], r['refused']) for r in rows if 'refused' in r]}")
    if done:
        def col(k):
            return np.array([r[k] for r in done if r.get(k) is not None], float)

        for k, how in [("park_error_m", "max"), ("park_yaw_error_deg", "max"), ("edge_gap_m", "range"),
                       ("coverage", "min"), ("lane_dir_error_deg", "max"), ("sweep_deg_error", "max"),
                       ("along_share", "min"), ("min_arm_clearance_m", "min"),
                       ("min_clutter_clearance_m", "min"), ("min_clutter_clearance_left_m", "min"),
                       ("min_clutter_clearance_right_m", "min"), ("max_tracking_error_m", "max"),
                       ("wall_s", "mean")]:
            v = col(k)
            if not len(v):
                continue
            fig = {"max": v.max(), "min": v.min(), "mean": v.mean()}.get(how)
            txt = f"{v.min():.4g}–{v.max():.4g}" if how == "range" else f"{fig:.4g}"
            print(f"  {k:26s} {how:5s} {txt}   (mean {v.mean():.4g}, n={len(v)})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
