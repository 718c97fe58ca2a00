"""What turns, for every work stroke of a sketch at once (numpy's overhead per call, not its
arithmetic, is what a sketch's few strokes cost): their corners and the turning at each of their
vertices, the same numbers as :func:`anyuser.polyline.turning_angles` with
:func:`anyuser.polyline.corner_indices` and :func:`anyuser.polyline.vertex_turning` give
stroke by stroke."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from anyuser.polyline import corner_indices, open_turning_angles, vertex_turning
from anyuser.sketch import pen


def corners_at_once(forms: Sequence[tuple[pen.Stroke, bool] | None], window: float, gap_px: float,
                  sigma_px: float, picking: tuple[float, float, float]) -> dict[int, np.ndarray]:
    """The corners (arc length on each form) of every work stroke, in one pass: a stroke's
    turning is 0 within a window of either end, so the open strokes' runs of turning never meet
    when their angles are joined; a loop's corners are picked on its own angles (its runs wrap
    over the seam), measured with the rest. ``picking``: the hysteresis' on and off angles and
    the prominence. What ``corners_of`` measures of each, the same numbers."""
    measurable = [wi for wi, f in enumerate(forms) if f is not None and len(f[0].S) >= 3]
    batch = [wi for wi in measurable if not forms[wi][1] and forms[wi][0].s_px[-1] > 1e-6]  # type: ignore[index]
    loops = [wi for wi in measurable if forms[wi][1] and forms[wi][0].s_px[-1] > 0]  # type: ignore[index]
    corners_at: dict[int, np.ndarray] = {}
    if not batch and not loops:
        return corners_at
    sts = [forms[wi][0] for wi in (*loops, *batch)]  # type: ignore[index]
    legs = [(st.S, st.s_px, window * g, gap_px * g)  # g: the growth corners_of measures with
            for st, g in ((st, st.sigma_px / sigma_px) for st in sts)]
    theta = open_turning_angles(legs, [True] * len(loops))
    start = np.cumsum([0, *(len(st.S) for st in sts)]).tolist()
    on, off, prominence = picking
    for k, wi in enumerate(loops):
        corners_at[wi] = sts[k].s_px[corner_indices(theta[start[k]:start[k + 1]], on, off, True, prominence)]
    if batch:
        n0 = start[len(loops)]  # the open strokes' angles, after the loops'
        at = np.array(corner_indices(theta[n0:], on, off, False, prominence), int) + n0
        part = at.searchsorted(start[len(loops):])
        for k, wi in enumerate(batch, start=len(loops)):
            corners_at[wi] = sts[k].s_px[at[part[k - len(loops)]:part[k - len(loops) + 1]] - start[k]]
    return corners_at


def vertex_turnings(polylines: Sequence[np.ndarray]) -> list[np.ndarray]:
    """:func:`anyuser.polyline.vertex_turning` of each polyline: measured once on them all
    joined (a vertex's turning is its own two edges', so every vertex but the joints' is its
    polyline's), each polyline's interior then copied out, 0 at both ends."""
    joined = vertex_turning(np.concatenate(polylines)) if len(polylines) > 1 else None
    out = []
    at = 0
    for P in polylines:
        n = len(P)
        if joined is None:
            out.append(vertex_turning(P))
        else:
            v = np.zeros(n)
            if n >= 3:
                v[1:-1] = joined[at + 1:at + n - 1]
            out.append(v)
        at += n
    return out
