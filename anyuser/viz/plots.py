"""Pictures users look at: plan overlays on the photo, top-down sketched-vs-executed plots."""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.plugins import Catalog, get_catalog

_KP = {"start": (255, 255, 255), "end": (20, 20, 20), "corner": (241, 196, 15)}


def macro_color(name: str, catalog: Catalog | None = None) -> tuple[int, int, int]:
    """The colour a macro is drawn in: its :class:`~anyuser.specs.MacroSpec` ``color``, or a
    stable colour made from its name (an unregistered token, a ``none`` outcome)."""
    cat = catalog or get_catalog()
    if name in cat.macros and (c := cat.macro(name).color) is not None:
        return c
    h = zlib.crc32(name.encode())
    return (80 + h % 120, 80 + (h >> 8) % 120, 80 + (h >> 16) % 120)


NO_GO = (214, 48, 49)


def _hatched(draw: Any, pts: list[tuple[float, float]], lw: int) -> None:
    """A keep-out: red outline, light red fill, diagonal hatching clipped to the outline."""
    import shapely

    if len(pts) < 3:
        return
    draw.polygon(pts, fill=(*NO_GO, 45))
    poly = shapely.Polygon(pts).buffer(0)
    x0, y0, x1, y1 = poly.bounds
    step = max(6.0, 2.5 * lw)
    t = x0 - (y1 - y0)
    while t < x1:
        cut = poly.intersection(shapely.LineString([(t, y0), (t + (y1 - y0), y1)]))
        for g in getattr(cut, "geoms", [cut]):
            if g.geom_type == "LineString" and not g.is_empty:
                draw.line(list(g.coords), fill=(*NO_GO, 200), width=max(1, lw // 2))
        t += step
    draw.line([*pts, pts[0]], fill=(*NO_GO, 255), width=lw)


def plan_overlay(plan: Any, image: Any = None, *, path: str | Path | None = None) -> Any:
    """Draw each segment over the photo in its macro's colour, with keypoints and a legend.

    Args:
        plan: An :class:`anyuser.pipeline.Plan`.
        image: A PIL image, a path, PNG bytes, or None for a blank canvas.
        path: Where to write the PNG, if given.

    Returns:
        The PIL image.
    """
    import io

    from PIL import Image, ImageDraw

    seg = plan.segmentation
    if image is None:
        im = Image.new("RGB", (seg.width, seg.height), (236, 240, 241))
    elif isinstance(image, (bytes, bytearray)):
        im = Image.open(io.BytesIO(image)).convert("RGB")
    elif isinstance(image, (str, Path)):
        im = Image.open(image).convert("RGB")
    else:
        im = image.convert("RGB")
    im = Image.blend(im, Image.new("RGB", im.size, (255, 255, 255)), 0.25)
    draw = ImageDraw.Draw(im, "RGBA")
    lw = max(3, round(0.006 * max(im.size)))
    r = lw + 1
    for s, d in zip(seg.segments, plan.decisions, strict=True):
        color = macro_color(d.macro)
        pts = [tuple(map(float, p)) for p in s.polyline]
        if s.is_area and len(pts) > 2:
            draw.polygon(pts, fill=(*color, 70))
        if len(pts) > 1:
            draw.line(pts, fill=(*color, 255), width=lw, joint="curve")
        for k in s.keypoints:
            x, y = k.xy
            draw.ellipse((x - r, y - r, x + r, y + r), fill=_KP[k.type], outline=(0, 0, 0))
        x, y = s.polyline[len(s.polyline) // 2]
        draw.text((float(x) + r, float(y) + r), str(s.index), fill=(0, 0, 0))
    for k in getattr(seg, "keepouts", ()):
        _hatched(draw, [(float(x), float(y)) for x, y in k.polygon], lw)
    for head in getattr(seg, "arrowheads", ()):
        # a direction mark, not a place to go: drawn as a filled arrowhead at the path's end
        tip = head.tip
        draw.polygon([head.barbs[0], tip, head.barbs[1]], fill=(20, 20, 20, 200))
        for b in head.barbs:
            draw.line([b, tip], fill=(20, 20, 20, 255), width=max(2, lw // 2))
    used = list(dict.fromkeys(d.macro for d in plan.decisions))
    pad, row = 6, 14
    box_h = pad * 2 + row * len(used)
    draw.rectangle((4, 4, 130, 4 + box_h), fill=(255, 255, 255, 210), outline=(0, 0, 0))
    for i, m in enumerate(used):
        y = 4 + pad + i * row
        draw.rectangle((10, y + 2, 24, y + 11), fill=macro_color(m))
        draw.text((30, y), m, fill=(0, 0, 0))
    if path is not None:
        im.save(path)
    return im


def topdown_plot(plan: Any, result: Any, path: str | Path, *, obstacles: Sequence[Any] = (),
                 tool_width_m: float | None = None, title: str = "") -> None:
    """Top-down plot of the sketched (grounded) path and areas vs the executed path.

    Args:
        plan: The plan (its segments must be grounded).
        result: The :class:`anyuser.execution.executor.ExecutionResult`.
        path: PNG to write.
        obstacles: Shapely polygons to draw as obstacles.
        tool_width_m: If given, the swept area is shaded.
        title: Plot title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import shapely

    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    for ob in obstacles:
        for g in getattr(ob, "geoms", [ob]):
            x, y = g.exterior.xy
            ax.fill(x, y, color="#7f8c8d", alpha=0.5, lw=0)
    traj = np.asarray(result.trajectory, float)
    if tool_width_m and len(traj) > 1:
        swath = shapely.LineString(traj[:, :2]).buffer(tool_width_m / 2)
        for g in getattr(swath, "geoms", [swath]):
            x, y = g.exterior.xy
            ax.fill(x, y, color="#f1c40f", alpha=0.25, lw=0)
    first = True
    for s, d in zip(plan.segmentation.segments, plan.decisions, strict=True):
        if s.ground is None:
            continue
        c = np.array(macro_color(d.macro)) / 255
        g = s.ground
        if s.is_area:
            ax.fill(g[:, 0], g[:, 1], color=c, alpha=0.15)
        ax.plot(g[:, 0], g[:, 1], "--", color=c, lw=2, label="sketched" if first else None)
        first = False
    if len(traj):
        ax.plot(traj[:, 0], traj[:, 1], "-", color="#2c3e50", lw=1.2, label="executed")
        ax.plot(*traj[0, :2], "o", color="#27ae60", label="start")
        ax.plot(*traj[-1, :2], "s", color="#c0392b", label="end")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def registration_overlay(photo_png: bytes, registration: dict[str, Any], *, path: str | Path | None = None
                         ) -> Any:
    """The user's photo with the robot's view of the work plane outlined on it (green) and
    the registration's figures: what a user checks before pressing Go.

    Args:
        photo_png: The user's photo (PNG/JPEG bytes).
        registration: An ``anyuser.registration/1`` reply (``robot_outline_px``, ``quality``).
        path: Where to write the PNG, if given.
    """
    import io

    from PIL import Image, ImageDraw

    im = Image.open(io.BytesIO(photo_png)).convert("RGB")
    draw = ImageDraw.Draw(im, "RGBA")
    lw = max(2, round(0.004 * max(im.size)))
    outline = [(float(x), float(y)) for x, y in registration.get("robot_outline_px", [])]
    if len(outline) >= 3:
        draw.polygon(outline, fill=(46, 204, 113, 50))
        draw.line([*outline, outline[0]], fill=(39, 174, 96, 255), width=lw)
    q = registration.get("quality", {})
    text = (f"registered: {q.get('inliers')} inliers, {q.get('rms_px')} px rms"
            + (f" ({100 * q['rms_m']:.1f} cm)" if q.get("rms_m") is not None else ""))
    draw.rectangle((4, 4, 12 + 6 * len(text), 22), fill=(255, 255, 255, 220), outline=(0, 0, 0))
    draw.text((8, 7), text, fill=(0, 0, 0))
    if path is not None:
        im.save(path)
    return im
