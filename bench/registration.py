"""Grounding a person's photo in SAPIEN: registration to the robot's snapshot, and four points.

For each scene (the eight household categories in turn, seeds from ``--seed``), the robot's
room camera takes its snapshot (RGB + depth: the worker's plane mask), and a person takes a
photo from their own viewpoint: eye 1.2–1.8 m high, 1–3 m from the robot camera, another
field of view (vertical 45–75°) and resolution, looking at the floor the robot camera looks
at (± 0.6 m). The person's photo is then grounded two ways:

* **registration** (:func:`anyuser.grounding.registration.register`) to the robot snapshot;
* **four points**: four floor marks (a 1–2 m rectangle ahead of the person) clicked with
  ``--noise-px`` Gaussian noise, fitted as ``plane_points``.

Each grounded pixel is compared with the true floor point under it (the person camera's true
model), over the photo's floor pixels (depth = the floor's; furniture excluded) whose point is
within 4 m of the person. Prints median / 95th percentile errors and the share of scenes
refused (a refused scene contributes no points: the job is refused, not executed badly), and
how often the photo registers to *another* room's snapshot (a false mapping: must be 0).
Asserts nothing.

    .venv/bin/python bench/registration.py [--scenes 24] [--seed 100] [--png DIR]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from anyuser.errors import AnyuserError, RegistrationError
from anyuser.grounding.homography import PlaneHomography
from anyuser.grounding.registration import plane_mask, register
from anyuser.sim.household import CATEGORIES, plan_household
from anyuser.sim.world import SimWorld

ROBOT_CAMERA = {"width": 640, "height": 480, "fovy_deg": 62.0}  # the AIDAL's room camera
RESOLUTIONS = [(800, 600), (1024, 768), (640, 480), (720, 960)]


def person_view(scene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float, tuple[int, int]]:
    """Eye, target, vertical fov and resolution of a person's photo of the robot camera's floor."""
    W, D = scene.room_xy
    eye0 = np.array(scene.camera_eye)
    target0 = np.array(scene.camera_target)
    for _ in range(200):
        a = rng.uniform(0, 2 * math.pi)
        d = rng.uniform(1.0, 3.0)
        xy = eye0[:2] + d * np.array([math.cos(a), math.sin(a)])
        if not (0.2 <= xy[0] <= W - 0.2 and 0.1 <= xy[1] <= D - 0.2):
            continue
        if any(f.footprint.buffer(0.2).contains(_pt(xy)) for f in scene.obstacles()):
            continue  # not standing in furniture
        target = target0 + np.array([*rng.uniform(-0.6, 0.6, 2), 0.0])
        if np.hypot(*(target[:2] - xy)) < 1.0:
            continue
        eye = np.array([xy[0], xy[1], rng.uniform(1.2, 1.8)])
        return eye, target, float(rng.uniform(45, 75)), RESOLUTIONS[int(rng.integers(len(RESOLUTIONS)))]
    raise RuntimeError("no viewpoint")


def _pt(xy):
    import shapely

    return shapely.Point(*xy)


def floor_pixels(cam_model, depth: np.ndarray, eye: np.ndarray, step: int = 6
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The photo's floor pixels on a grid (depth = the floor's) within 4 m of the eye; truth."""
    mask = plane_mask(cam_model, depth, tol_m=0.008)
    v, u = np.mgrid[step // 2:depth.shape[0]:step, step // 2:depth.shape[1]:step]
    keep = mask[v, u]
    uv = np.column_stack([u[keep], v[keep]]).astype(float) + 0.5
    truth = cam_model.pixel_to_plane(uv)
    near = np.hypot(*(truth - eye[:2]).T) <= 4.0
    return uv[near], truth[near]


def four_points(cam_model, eye, rng, noise_px) -> PlaneHomography | None:
    fwd = cam_model.T_world_camera[:2, 2] / np.linalg.norm(cam_model.T_world_camera[:2, 2])
    side = np.array([-fwd[1], fwd[0]])
    for _ in range(50):
        c = eye[:2] + rng.uniform(1.5, 3.0) * fwd
        half = rng.uniform(0.5, 1.0, 2)
        marks = np.array([c + sx * half[0] * side + sy * half[1] * fwd
                          for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        try:
            px = cam_model.plane_to_pixel(marks)
        except AnyuserError:
            continue
        if ((px >= 0) & (px <= [cam_model.width, cam_model.height])).all():
            return PlaneHomography(cam_model.width, cam_model.height, px + rng.normal(0, noise_px, px.shape),
                                   marks)
    return None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=24)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--noise-px", type=float, default=1.0)
    ap.add_argument("--png", default=None, help="write each scene's photo pair here")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    errs: dict[str, list[np.ndarray]] = {"registration": [], "four_points": []}
    refused = {"registration": 0, "four_points": 0}
    rows = []
    false_accepts, prev = 0, None
    t0 = time.perf_counter()
    for i in range(args.scenes):
        cat = CATEGORIES[i % len(CATEGORIES)]
        scene = plan_household(cat, args.seed + i)
        world = SimWorld(ambient=scene.ambient)
        scene.build(world)
        rc = world.add_camera("room", eye=scene.camera_eye, target=scene.camera_target, **ROBOT_CAMERA)
        eye, target, fovy, (w, h) = person_view(scene, rng)
        pc = world.add_camera("phone", width=w, height=h, fovy_deg=fovy, eye=eye, target=target)
        rc.capture()
        robot_rgb, robot_depth, robot_model = rc.rgb(), rc.depth_m(), rc.model(0.0)
        pc.capture()
        user_rgb, user_depth, user_model = pc.rgb(), pc.depth_m(), pc.model(0.0)
        uv, truth = floor_pixels(user_model, user_depth, eye)
        if args.png:
            from pathlib import Path

            from PIL import Image

            Path(args.png).mkdir(parents=True, exist_ok=True)
            Image.fromarray(robot_rgb).save(f"{args.png}/{i:02d}_robot.png")
            Image.fromarray(user_rgb).save(f"{args.png}/{i:02d}_user.png")
        t = time.perf_counter()
        row = {"scene": f"{cat}/{args.seed + i}", "floor": scene.floor, "points": len(uv)}
        try:
            reg = register(user_rgb, robot_rgb, robot_model, robot_mask=plane_mask(robot_model, robot_depth))
            got = reg.grounding.pixel_to_plane(uv)
            e = np.hypot(*(got - truth).T)
            errs["registration"].append(e)
            row.update(reg=f"{np.median(e) * 100:.1f}/{np.percentile(e, 95) * 100:.1f} cm",
                       inliers=reg.figures["inliers"], rms_px=reg.figures["rms_px"])
        except RegistrationError as exc:
            refused["registration"] += 1
            row.update(reg="refused", why=exc.message[:90], **{k: exc.figures.get(k) for k in ("matches",
                                                                                             "inliers")})
        except AnyuserError as exc:  # a floor pixel beyond the registered plane's horizon
            refused["registration"] += 1
            row.update(reg=f"error {exc.code}")
        row["t_s"] = round(time.perf_counter() - t, 2)
        fp = four_points(user_model, eye, rng, args.noise_px)
        if fp is None:
            refused["four_points"] += 1
        else:
            try:
                e4 = np.hypot(*(fp.pixel_to_plane(uv) - truth).T)
                errs["four_points"].append(e4)
                row["four"] = f"{np.median(e4) * 100:.1f}/{np.percentile(e4, 95) * 100:.1f} cm"
            except AnyuserError:
                refused["four_points"] += 1
        if prev is not None:  # the photo against another room's snapshot: must be refused
            try:
                register(user_rgb, prev[0], prev[1], robot_mask=prev[2])
                false_accepts += 1
                row["wrong_room"] = "ACCEPTED"
            except RegistrationError:
                row["wrong_room"] = "refused"
        prev = (robot_rgb, robot_model, plane_mask(robot_model, robot_depth))
        rows.append(row)
        print(" ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    print(f"\n{args.scenes} scenes, seeds {args.seed}..{args.seed + args.scenes - 1}, "
          f"{time.perf_counter() - t0:.0f} s")
    for name in ("registration", "four_points"):
        e = np.concatenate(errs[name]) if errs[name] else np.array([np.nan])
        print(f"{name:13s} median {np.median(e) * 100:5.1f} cm   p95 {np.percentile(e, 95) * 100:5.1f} cm   "
              f"points {len(e) if errs[name] else 0:6d}   refused {refused[name]}/{args.scenes} "
              f"({refused[name] / args.scenes:.0%})")
    print(f"registration to another room's snapshot: accepted {false_accepts}/{args.scenes - 1} (must be 0)")


if __name__ == "__main__":
    main()
