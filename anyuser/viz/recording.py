"""rerun recordings of a job: the photo with the segments, the camera, the sketch grounded
on the work plane, the executed path over time and the per-segment outcomes.

Open one with ``rerun anyuser-demo/<job>/recording.rrd`` (the viewer ships with rerun-sdk).
rerun is imported here only, so the core stays importable without it.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.errors import AnyuserError
from anyuser.viz.plots import macro_color

log = logging.getLogger(__name__)


def write_recording(run: Any, path: str | Path, *, photo_png: bytes | None = None,
                    grounding: Any = None, obstacles: Sequence[Any] = (), name: str = "job",
                    intended: Sequence[Any] = (), camera: Any = None) -> Path:
    """Write one job's ``.rrd`` recording.

    Args:
        run: An :class:`anyuser.pipeline.JobRun`.
        path: The ``.rrd`` file to write.
        photo_png: The photo the sketch was drawn on.
        grounding: Its grounding (a :class:`anyuser.grounding.camera.CameraModel` is logged as a
            pinhole in the world; a plane homography grounds the drawing only).
        obstacles: Work-plane footprints (shapely polygons) to draw.
        name: Recording id shown in the viewer.
        intended: Work-plane polylines (N×2) of what the user meant (a benchmark task's
            annotation), drawn in green beside what was drawn and what was driven.
        camera: The old name of ``grounding`` (deprecated, removed in 0.3).

    Raises:
        AnyuserError: rerun-sdk is not installed.
    """
    from anyuser.grounding.base import renamed_camera

    grounding = renamed_camera(grounding, camera, "write_recording")
    try:
        import rerun as rr
    except ImportError as exc:  # pragma: no cover - rerun-sdk is a core dependency
        raise AnyuserError("rerun-sdk is not installed: pip install rerun-sdk",
                           code="missing_dependency", field="rerun") from exc
    path = Path(path)
    rec = rr.RecordingStream("anyuser", recording_id=name)
    rec.save(path)
    seg, decisions, result = run.plan.segmentation, run.plan.decisions, run.result
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if photo_png is not None:
        rec.log("photo", rr.EncodedImage(contents=photo_png, media_type="image/png"), static=True)
    for s, d in zip(seg.segments, decisions, strict=True):
        color = macro_color(d.macro)
        rec.log(f"photo/segments/{s.index}", rr.LineStrips2D([np.asarray(s.polyline, float)], colors=[color],
                                                             labels=[f"{s.index} {d.macro}"]), static=True)
        if s.ground is not None:
            g = np.asarray(s.ground, float)
            xyz = np.column_stack([g, np.full(len(g), getattr(grounding, "plane_z_m", 0.0))])
            rec.log(f"world/sketch/{s.index}", rr.LineStrips3D([xyz], colors=[color],
                                                               labels=[f"{s.index} {d.macro}"]), static=True)
    if hasattr(grounding, "T_world_camera"):  # a calibrated camera, not plane points (nor None)
        cam = grounding
        T = np.asarray(cam.T_world_camera, float)
        rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
        K = [[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1]]
        rec.log("world/camera", rr.Pinhole(image_from_camera=K, width=cam.width, height=cam.height),
                static=True)
        if photo_png is not None:
            rec.log("world/camera", rr.EncodedImage(contents=photo_png, media_type="image/png"), static=True)
    for k, poly in enumerate(obstacles):
        ring = np.asarray(poly.exterior.coords, float)
        rec.log(f"world/obstacles/{k}", rr.LineStrips3D([np.column_stack([ring, np.zeros(len(ring))])],
                                                        colors=[(127, 140, 141)]), static=True)
    z = getattr(grounding, "plane_z_m", 0.0)
    for k, line in enumerate(intended):
        g = np.asarray(line, float)
        rec.log(f"world/intended/{k}", rr.LineStrips3D([np.column_stack([g, np.full(len(g), z)])],
                                                       colors=[(39, 174, 96)], labels=["intended"]),
                static=True)
    traj = np.asarray(result.trajectory, float)
    if len(traj):
        rec.log("world/executed", rr.LineStrips3D([np.column_stack([traj[:, :2], np.full(len(traj), z)])],
                                                  colors=[(44, 62, 80)]), static=True)
    for i, (x, y, yaw) in enumerate(traj):
        rec.set_time("step", sequence=i)
        rec.log("world/robot", rr.Arrows3D(origins=[[x, y, z]], vectors=[[0.15 * np.cos(yaw),
                                                                           0.15 * np.sin(yaw), 0.0]],
                                           colors=[(44, 62, 80)]))
    for o in result.segments:
        rec.set_time("step", sequence=o.trajectory_range[1])
        level = "INFO" if o.success else "WARN"
        rec.log("outcomes", rr.TextLog(f"segment {o.index} {o.macro}: {o.status} {o.detail}".strip(),
                                       level=level))
    rec.flush()
    rec.disconnect()
    log.info("wrote %s (%d poses)", path, len(traj))
    return path
