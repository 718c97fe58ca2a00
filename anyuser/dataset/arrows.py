"""Arrowheads as people draw them: every form the arrowhead reader (:mod:`anyuser.sketch.arrowhead`)
reads, with its parameters ranged as real people's arrows show them.

A form is the pen's plan for a head at ``tip`` on a shaft arriving along ``d``: which
polylines it draws, in which strokes, and whether before the shaft or after it.

* ``hook``: in the shaft's stroke, out to one barb, back to the tip, out to the other;
* ``person``: the same as people draw it fast: barbs long and unequal, not symmetric about
  the shaft, the return to the tip short of it or past it by a few pixels;
* ``across``: in the shaft's stroke, out to one barb, across to the other, back to the tip
  (an open triangle);
* ``caret``: one extra stroke, a ``<`` with its vertex at the tip;
* ``two``: two extra strokes, one barb each, each from the tip or to it;
* ``triangle`` / ``filled``: one extra stroke, a triangle whose base the shaft runs into
  (filled: scribbled in, in the same stroke).

The extra strokes come after the shaft, or (``shaft_last``) before it. Left- or right-handed
(which barb comes first), any heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ARROW_FORMS = ("hook", "person", "across", "caret", "two", "triangle", "filled")
IN_STROKE = ("hook", "person", "across")


@dataclass(frozen=True)
class HeadPlan:
    """One arrowhead, planned.

    Attributes:
        form: One of :data:`ARROW_FORMS`.
        barbs_frac: Each barb's length as a share of the shaft (first drawn, second).
        spread_deg: Each barb's angle from the backward shaft direction.
        first_right: The barb right of the shaft (image y down) is drawn first.
        return_px: How far short of the tip (> 0) or past it (< 0) the pen comes back.
        shaft_last: Extra strokes drawn before the shaft.
    """

    form: str
    barbs_frac: tuple[float, float]
    spread_deg: tuple[float, float]
    first_right: bool
    return_px: float = 0.0
    shaft_last: bool = False


def _rot(v: np.ndarray, deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([v[0] * math.cos(a) - v[1] * math.sin(a), v[0] * math.sin(a) + v[1] * math.cos(a)])


def plan_head(rng: np.random.Generator, form: str | None = None, *,
              barbs_frac: tuple[float, float] = (0.3, 0.9),
              spread_deg: tuple[float, float] = (20.0, 70.0)) -> HeadPlan:
    """A head of ``form`` (any, by default) with parameters drawn from the ranges people
    use (issue 25: barbs 30–90 % of the shaft at 20–70°); triangles are drawn smaller and
    narrower (at most 40 % of the shaft, 45°), as people do."""
    form = form or str(rng.choice(ARROW_FORMS))
    lo, hi = barbs_frac
    s_lo, s_hi = spread_deg
    if form in ("triangle", "filled"):
        hi, s_hi = min(hi, 0.4), min(s_hi, 45.0)
        lo = min(lo, 0.5 * hi)
    if form in ("hook", "across", "caret", "triangle", "filled"):
        f = rng.uniform(lo, hi)  # a drawn-with-care head: the barbs alike
        barbs, spread = (f * rng.uniform(0.85, 1.0), f), (float(rng.uniform(s_lo, s_hi)),) * 2
    else:
        barbs, spread = tuple(rng.uniform(lo, hi, 2)), tuple(rng.uniform(s_lo, s_hi, 2))
    ret = float(rng.uniform(-4.0, 8.0)) if form == "person" else 0.0
    last = form not in IN_STROKE and rng.random() < 0.3
    return HeadPlan(form, (float(barbs[0]), float(barbs[1])), (float(spread[0]), float(spread[1])),
                    bool(rng.random() < 0.5), ret, last)


def head_polylines(plan: HeadPlan, tip: np.ndarray, d: np.ndarray, shaft_px: float,
                   ) -> tuple[np.ndarray | None, list[np.ndarray], np.ndarray]:
    """What the pen draws for ``plan``: the points the shaft's own stroke goes on with
    (None for an extra-stroke form), the extra strokes' polylines, and where the shaft ends
    (the tip, or a triangle's base)."""
    tip, d = np.asarray(tip, float), np.asarray(d, float) / float(np.hypot(*d))
    sgn = 1.0 if plan.first_right else -1.0  # right of the shaft: rotated clockwise on screen
    b1 = tip + plan.barbs_frac[0] * shaft_px * _rot(-d, -sgn * plan.spread_deg[0])
    b2 = tip + plan.barbs_frac[1] * shaft_px * _rot(-d, sgn * plan.spread_deg[1])
    f = plan.form
    if f in ("hook", "person"):
        back = tip + plan.return_px * (b1 - tip) / float(np.hypot(*(b1 - tip)))
        return np.array([b1, back, b2]), [], tip
    if f == "across":
        return np.array([b1, b2, tip]), [], tip
    if f == "caret":
        return None, [np.array([b1, tip, b2])], tip
    if f == "two":
        return None, [np.array([tip, b1]), np.array([b2, tip])], tip
    if f in ("triangle", "filled"):
        base = tip + d * float(((b1 + b2) / 2 - tip) @ d)  # the shaft ends on the base
        ring = [tip, b1, b2, tip]
        if f == "filled":  # scribbled in: back and forth across it, toward the tip
            for t in np.linspace(0.15, 0.9, 5):
                ring.extend([b1 + t * (tip - b1), b2 + t * (tip - b2)])
            ring.append(tip)
        return None, [np.asarray(ring)], base
    raise ValueError(f"unknown arrow form {f!r}; known: {', '.join(ARROW_FORMS)}")


def _dense(P: np.ndarray, spacing_px: float) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
    t = np.append(np.arange(0.0, s[-1], spacing_px), s[-1])
    return np.column_stack([np.interp(t, s, P[:, 0]), np.interp(t, s, P[:, 1])])


def person_arrow(rng: np.random.Generator, plan: HeadPlan, *, shaft_px: float, heading_deg: float,
                 center: tuple[float, float], jitter_px: float = 0.8,
                 ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """A whole arrow drawn fast, as people draw one on a screen: few points along the
    shaft (8–20 px apart), the head's points dense (2–4 px) and jittery.

    Returns:
        The strokes in drawing order (image px, y down), the tip and the unit direction.
    """
    d = _rot(np.array([1.0, 0.0]), -heading_deg)  # counter-clockwise on screen
    o = np.asarray(center, float) - d * shaft_px / 2
    tip = o + shaft_px * d
    cont, extra, end = head_polylines(plan, tip, d, shaft_px)
    fast, fine = float(rng.uniform(8.0, 20.0)), float(rng.uniform(2.0, 4.0))

    def pen(P: np.ndarray, spacing: float, sigma: float) -> np.ndarray:
        Q = _dense(P, spacing)
        return Q + rng.normal(0.0, sigma, Q.shape)

    shaft = pen(np.array([o, end]), fast, 0.5 * jitter_px)
    if cont is not None:
        shaft = np.vstack([shaft, pen(np.vstack([end, cont]), fine, jitter_px)[1:]])
    heads = [pen(P, fine, jitter_px) for P in extra]
    strokes = [*heads, shaft] if plan.shaft_last else [shaft, *heads]
    return strokes, tip, d
