"""Arrowheads read off a sketch's work strokes before any segment is cut: a head in the path's
own stroke (a hook), or in the unmarked strokes drawn just after it or just before it (a caret,
a triangle, two barbs; the shaft may be drawn last), so that a head drawn before its shaft is
known when its strokes come up (:mod:`anyuser.sketch.arrowhead` judges each shape)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from anyuser.sketch import arrowhead, headstrokes, pen
from anyuser.sketch.arrowhead import Arrowhead

# per work stroke: its points and times (the head's taken off), its form, closed, its corners
# (arc length on the form) and its arrowhead
Read = tuple[np.ndarray, np.ndarray | None, pen.Stroke, bool, np.ndarray, Arrowhead | None]


def read_strokes(work: Sequence[pen.WorkStroke], forms: Sequence[tuple[pen.Stroke, bool] | None],
                 kinds: Sequence[str], corners_at: dict[int, np.ndarray],
                 corners_of: Callable[[pen.Stroke, bool], np.ndarray],
                 prep: Callable[[np.ndarray, int], tuple[pen.Stroke, bool]], *, reach_px: float,
                 sigma_px: float) -> dict[int, Read]:
    """Each work stroke that is not another's arrowhead, with its own arrowhead taken off.

    Args:
        work: The work strokes (:func:`anyuser.sketch.pen.assemble_loops`).
        forms: Each one's resolution-relative form and whether it is closed (None: a keep-out).
        kinds: Each input stroke's kind (``path``, ``area``, ``keepout``, ``sweep``).
        corners_at: The strokes' corners measured at once (open ones and loops), by work stroke.
        corners_of: How the corners of any other form are measured.
        prep: The resolution-relative form of some points of input stroke ``si``.
        reach_px: How far a corner's measurement reaches (gap + legs) at ``sigma_px``.
    """
    read: dict[int, tuple] = {}  # work stroke -> (P, T, form, closed, corners, head)
    taken: set[int] = set()  # work strokes that are another path's arrowhead

    def head_stroke(j: int) -> bool:  # a stroke that may be a head: one unmarked stroke
        return 0 <= j < len(work) and len(work[j].members) == 1 and kinds[work[j].stroke] == "path" \
            and j not in taken and (j not in read or read[j][5] is None)

    for wi, ws in enumerate(work):
        form = forms[wi]
        if wi in taken or form is None:
            continue
        si = ws.stroke
        P, T = ws.points, ws.t_ms
        st, closed = form
        corners_px = corners_at[wi] if wi in corners_at else corners_of(st, closed)
        head = None
        if not closed and len(P) > 2:
            reach = reach_px * st.sigma_px / sigma_px
            corners_l = corners_px.tolist()
            hook = arrowhead.hook_in_stroke(P, st.s_raw, st.S, st.s_px, st.u, corners_l, reach)
            if hook is not None:  # the path ends at the tip; the barbs after it are the arrowhead
                k, tip, d, barbs = hook
                cut = k + 1  # the path keeps the fold; the arrowhead owns what follows
                shaft_st, shaft_closed = prep(P[:cut], si)
                if shaft_closed:  # a loop with a tail: an area, not an arrow
                    hook = None
                else:
                    head = Arrowhead((float(tip[0]), float(tip[1])), (float(d[0]), float(d[1])), barbs,
                                     "hook", (si,), start=cut)
                    P, T, st, closed = P[:cut], None if T is None else T[:cut], shaft_st, False
                    corners_px = corners_of(st, closed)
            if hook is None:
                # on the points as drawn: the smoothed form would round a small arrow's end
                ds = arrowhead.shaft_directions(P, st.s_raw, float(st.s_raw[-1]),
                                                np.interp(corners_l, st.s_px, st.u).tolist())
                # its size: its arc, or its extent where it winds (np.ptp's numbers, without its overhead)
                x, y = P[:, 0], P[:, 1]
                extent = math.hypot(float(x.max() - x.min()), float(y.max() - y.min()))
                shaft_size = min(float(st.s_raw[-1]), extent)
                # barbs are unmarked strokes drawn right after this one, or right before it
                for group in ([j for j in (wi + 1, wi + 2) if head_stroke(j)],
                              [j for j in (wi - 1, wi - 2) if head_stroke(j)]):
                    found = None if not ds or not group else headstrokes.barb_strokes(
                        P[-1], ds, shaft_size, [work[j].points for j in group], P[0],
                        [float(forms[j][0].s_raw[-1]) for j in group])  # type: ignore[index]
                    if found is not None:
                        n, tip, d, barbs = found
                        taken.update(group[:n])
                        for j in group[:n]:
                            read.pop(j, None)
                        head = Arrowhead((float(tip[0]), float(tip[1])), (float(d[0]), float(d[1])),
                                         barbs, "stroke" if n == 1 else "strokes",
                                         tuple(sorted(work[j].stroke for j in group[:n])))
                        break
        read[wi] = (P, T, st, closed, corners_px, head)
    return read
