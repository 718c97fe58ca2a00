"""Regenerate anyuser/demos/living_room/: a synthetic photo, its camera model and a sketch.

The photo is rendered from the same camera model the job carries, so the sketch
grounds exactly onto the scene the kinematic robot drives in. Deterministic.

    python examples/make_living_room.py
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from anyuser.grounding.camera import CameraModel

HERE = Path(__file__).resolve().parents[1] / "anyuser" / "demos" / "living_room"
W, H = 640, 480
ROOM = (0.0, 0.0, 5.0, 4.0)
CAMERA = CameraModel.look_at((2.6, -1.6, 2.3), (2.6, 2.0, 0.0), width=W, height=H,
                             hfov_deg=80.0, name="room")
# name, centre, size, yaw, top height, free height under (0 = solid to the floor)
BOXES = [
    {"name": "coffee_table", "center_xy": [3.0, 2.9], "size_xy": [1.0, 0.6], "height_m": 0.45,
     "clearance_m": 0.35},
    {"name": "sofa", "center_xy": [1.2, 3.55], "size_xy": [1.9, 0.8], "height_m": 0.85,
     "clearance_m": 0.0},
    {"name": "cabinet", "center_xy": [0.4, 2.0], "size_xy": [0.5, 0.7], "height_m": 1.1,
     "clearance_m": 0.0},
]
# A path with three turns that ends under the coffee table, then a floor area to mop.
PATH = [(0.6, 0.6), (2.0, 0.6), (2.0, 2.15), (3.0, 2.15), (3.0, 2.62)]
AREA = [(3.8, 0.7), (4.8, 0.7), (4.8, 1.7), (3.8, 1.7)]


def render() -> Image.Image:
    u, v = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    img = np.zeros((H, W, 3), np.uint8)
    img[:] = (214, 206, 190)  # wall
    uv = np.column_stack([u.ravel(), v.ravel()])
    h = np.column_stack([uv, np.ones(len(uv))]) @ CAMERA.H_plane_image.T
    ok = h[:, 2] > 1e-9
    xy = np.full((len(uv), 2), np.nan)
    xy[ok] = h[ok, :2] / h[ok, 2:3]
    x, y = xy[:, 0], xy[:, 1]
    # The floor runs on toward the camera (the photographer stands in the doorway).
    inside = ok & (x >= ROOM[0]) & (x <= ROOM[2]) & (y <= ROOM[3])
    plank = (np.floor(np.nan_to_num(y) / 0.18).astype(int) % 2 == 0)
    floor = np.where(plank[:, None], [176, 132, 90], [160, 118, 80]).astype(np.uint8)
    flat = img.reshape(-1, 3)
    flat[inside] = floor[inside]
    rug = inside & (x > 2.2) & (x < 3.8) & (y > 2.4) & (y < 3.4)
    flat[rug] = (120, 40, 48)
    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    faces = []
    for b in BOXES:
        cx, cy = b["center_xy"]
        sx, sy = b["size_xy"][0] / 2, b["size_xy"][1] / 2
        z0 = b["clearance_m"]
        z1 = b["height_m"]
        corners = [(cx - sx, cy - sy), (cx + sx, cy - sy), (cx + sx, cy + sy), (cx - sx, cy + sy)]
        base = (92, 64, 51) if b["clearance_m"] > 0 else (70, 90, 120)
        for i in range(4):
            a, c = corners[i], corners[(i + 1) % 4]
            quad = np.array([[*a, z0], [*c, z0], [*c, z1], [*a, z1]])
            faces.append((quad, tuple(int(0.8 * k) for k in base)))
        faces.append((np.array([[*p, z1] for p in corners]), base))
        if z0 > 0:  # table legs
            for px, py in corners:
                lx, ly = px + np.sign(cx - px) * 0.05, py + np.sign(cy - py) * 0.05
                leg = [(lx - 0.03, ly - 0.03), (lx + 0.03, ly - 0.03), (lx + 0.03, ly + 0.03),
                       (lx - 0.03, ly + 0.03)]
                for i in range(4):
                    a, c = leg[i], leg[(i + 1) % 4]
                    faces.append((np.array([[*a, 0], [*c, 0], [*c, z0], [*a, z0]]), (60, 40, 30)))
    eye = CAMERA.T_world_camera[:3, 3]
    faces.sort(key=lambda f: -np.linalg.norm(f[0].mean(axis=0) - eye))
    for quad, color in faces:
        pix, depth = CAMERA.project(quad)
        if np.all(depth > 0):
            draw.polygon([tuple(p) for p in pix], fill=color, outline=(40, 30, 25))
    return im


def hand_drawn(world: list[tuple[float, float]], rng: np.random.Generator, *, closed: bool
               ) -> tuple[list[list[float]], list[float]]:
    pts = list(world) + ([world[0]] if closed else [])
    px = CAMERA.plane_to_pixel(np.array(pts))
    assert np.all((px > 5) & (px < [W - 5, H - 5])), "the sketch must lie inside the photo"
    out = []
    for a, b in itertools.pairwise(px):
        n = max(2, int(np.linalg.norm(b - a) / 4))
        out.extend(a + (b - a) * t for t in np.linspace(0, 1, n, endpoint=False))
    out.append(px[-1])
    arr = np.array(out) + rng.normal(0, 0.7, (len(out), 2))
    arr[:, 0] = np.clip(arr[:, 0], 0, W)
    arr[:, 1] = np.clip(arr[:, 1], 0, H)
    t = np.cumsum(np.r_[0, np.hypot(*np.diff(arr, axis=0).T)]) / 0.6  # ~600 px/s
    return np.round(arr, 2).tolist(), np.round(t, 1).tolist()


def main() -> None:
    HERE.mkdir(parents=True, exist_ok=True)
    render().save(HERE / "photo.png")
    (HERE / "camera.json").write_text(json.dumps(CAMERA.to_dict(), indent=1) + "\n")
    rng = np.random.default_rng(7)
    s1, t1 = hand_drawn(PATH, rng, closed=False)
    s2, t2 = hand_drawn(AREA, rng, closed=True)
    sketch = {"schema": "anyuser.sketch/1", "width": W, "height": H, "strokes": [s1, s2],
              "t_ms": [t1, [t + t1[-1] + 400 for t in t2]]}
    (HERE / "sketch.json").write_text(json.dumps(sketch) + "\n")
    scene = {"robot": "kinematic",
             "robot_options": {"start": [0.6, 0.6, 0.0], "boxes": BOXES, "bounds_m": list(ROOM)},
             "text": "mop along here, check under the coffee table, then mop this corner"}
    (HERE / "scene.json").write_text(json.dumps(scene, indent=1) + "\n")


if __name__ == "__main__":
    main()
