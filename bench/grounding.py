"""Grounding without a calibrated camera: four-point (plane_points) homography error.

A person photographs a floor from their own viewpoint (eye 1.2–1.8 m, 1–3 m from the robot's
camera position, vertical field of view 50–75°, looking 1.5–3.5 m ahead, heading noise),
marks four floor points of known coordinates (the corners of a 1–2 m rug ahead of them) with
1 px of click noise, and the sketch is grounded through the fitted homography. Each grounded
pixel is compared with the true floor point under it (the photo's true camera), over floor
points within 4 m of the person that the photo sees. Prints figures; asserts nothing.

    .venv/bin/python bench/grounding.py [--scenes 20] [--noise-px 1.0]

(The registration of a user's photo to a robot snapshot, the paper's other way, is not built
yet: see the issue notes.)
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from anyuser.errors import AnyuserError
from anyuser.grounding.camera import CameraModel
from anyuser.grounding.homography import PlaneHomography


def viewpoint(rng: np.random.Generator) -> CameraModel:
    a = rng.uniform(0, 2 * math.pi)
    d = rng.uniform(1.0, 3.0)  # from the robot's camera position at the origin
    eye = np.array([d * math.cos(a), d * math.sin(a), rng.uniform(1.2, 1.8)])
    look = a + math.pi + rng.normal(0, 0.4)  # roughly back across the room
    ahead = rng.uniform(1.5, 3.5)
    target = eye[:2] + ahead * np.array([math.cos(look), math.sin(look)])
    vfov = rng.uniform(50, 75)
    hfov = math.degrees(2 * math.atan(math.tan(math.radians(vfov) / 2) * 640 / 480))
    return CameraModel.look_at(tuple(eye), (*target, 0.0), width=640, height=480, hfov_deg=hfov, name="phone")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--noise-px", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    errs, refused, n = [], 0, 0
    while n < args.scenes:
        cam = viewpoint(rng)
        eye = cam.T_world_camera[:2, 3]
        fwd = cam.T_world_camera[:2, 2] / np.linalg.norm(cam.T_world_camera[:2, 2])
        side = np.array([-fwd[1], fwd[0]])
        c = eye + rng.uniform(1.8, 3.0) * fwd
        half = rng.uniform(0.5, 1.0, 2)
        corners = ((-1, -1), (1, -1), (1, 1), (-1, 1))
        rug = np.array([c + sx * half[0] * side + sy * half[1] * fwd for sx, sy in corners])
        px = cam.plane_to_pixel(rug)
        if not ((px >= 0) & (px <= [640, 480])).all():
            continue  # the rug is not in this photo: another viewpoint
        n += 1
        try:
            h = PlaneHomography(640, 480, px + rng.normal(0, args.noise_px, px.shape), rug)
        except AnyuserError:
            refused += 1
            continue
        # floor points the photo sees, within 4 m of the person
        uv = np.column_stack([rng.uniform(0, 640, 4000), rng.uniform(0, 480, 4000)])
        h_true = np.column_stack([uv, np.ones(len(uv))]) @ cam.H_plane_image.T
        uv = uv[h_true[:, 2] > 1e-9]
        truth = cam.pixel_to_plane(uv)
        keep = np.hypot(*(truth - eye).T) <= 4.0
        try:
            got = h.pixel_to_plane(uv[keep])
        except AnyuserError:
            refused += 1
            continue
        errs.append(np.hypot(*(got - truth[keep]).T))
    e = np.concatenate(errs) if errs else np.zeros(1)
    print(f"four-point grounding, {args.noise_px:g} px click noise, {n} viewpoints, "
          f"{sum(len(x) for x in errs)} floor points within 4 m")
    print(f"  error median {100 * np.median(e):.1f} cm, 95th percentile {100 * np.percentile(e, 95):.1f} cm, "
          f"max {100 * e.max():.1f} cm; refused {refused}/{n} viewpoints")
    print(f"  (targets: median <= 3 cm, 95th percentile <= 8 cm; {np.mean(e <= 0.08):.0%} of points "
          "within 8 cm)")


if __name__ == "__main__":
    main()
