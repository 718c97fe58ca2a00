"""Human-like strokes: draw an intended pixel polyline as a person's finger would, and the
statistics used to fit that model to real drawings (:data:`HUMAN_STROKES`).

The model, in drawing order: corners rounded with a fillet, points resampled at a finger
speed that slows into corners, low-pass tremor across the stroke, an occasional hook at the
end, and per-point timestamps. Every length is relative to the drawing's diagonal, which is
how the human statistics are measured, so the fit transfers across image sizes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from anyuser.polyline import arclength, interp

# Real Quick, Draw! drawings (CC BY 4.0) shipped with the package; see anyuser/data/QUICKDRAW.md.
HUMAN_STROKES = Path(str(resources.files("anyuser") / "data" / "quickdraw_dev.jsonl"))


@dataclass(frozen=True)
class StrokeModel:
    """Noise parameters (lengths as fractions of the drawing's diagonal).

    Defaults are the fit to the Quick, Draw! development drawings (``fit_report``).
    """

    spacing_median: float = 0.023  # point spacing along the stroke
    spacing_sigma: float = 0.35  # log-normal spread of the spacing
    corner_slowdown: float = 0.2  # spacing factor at a corner (fingers slow down)
    tremor: float = 0.0032  # lateral tremor (std, after low-pass)
    tremor_window: int = 5  # points in the low-pass window
    corner_radius_median: float = 0.010
    corner_radius_sigma: float = 0.5
    hook_prob: float = 0.25
    hook_len: float = 0.025
    arrow_prob: float = 0.2  # paths ending in an arrowhead (hook back, caret, or two strokes)
    arrow_barb: tuple[float, float] = (0.05, 0.12)  # barb length (of the drawing's diagonal)
    arrow_spread_deg: tuple[float, float] = (20.0, 45.0)  # barb angle from the shaft
    dt_median_ms: float = 14.0
    dt_sigma: float = 0.45


def human_sketches() -> list[tuple[str, Any]]:
    """Every drawing of :data:`HUMAN_STROKES` as (its category, a Sketch in its own frame
    with a 10 % margin): what segmentation is measured against real hands with."""
    import json

    from anyuser.sketch import Sketch

    out = []
    for line in HUMAN_STROKES.read_text().splitlines():
        d = json.loads(line)
        strokes = [np.column_stack(s[:2]).astype(float) for s in d["strokes"]]
        pts = np.vstack(strokes)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        m = 0.1 * float((hi - lo).max())
        w, h = (hi - lo + 2 * m).astype(int) + 1
        out.append((d["category"], Sketch(int(w), int(h), tuple(s - lo + m for s in strokes))))
    return out


def _turning(p: np.ndarray) -> np.ndarray:
    d = np.diff(p, axis=0)
    a = np.arctan2(d[:, 1], d[:, 0])
    return np.angle(np.exp(1j * np.diff(a)))


def fillet(poly: np.ndarray, radius: np.ndarray, n_arc: int = 8) -> tuple[np.ndarray, float]:
    """Round each interior vertex with a fillet of about its radius (tangent length clipped to
    40 % of the shorter adjacent side). Returns the line and how far it passes from the
    farthest-cut vertex."""
    if len(poly) < 3:
        return poly, 0.0
    cut = 0.0
    out = [poly[0]]
    for i in range(1, len(poly) - 1):
        a, b, c = poly[i - 1], poly[i], poly[i + 1]
        u, v = a - b, c - b
        lu, lv = np.linalg.norm(u), np.linalg.norm(v)
        if lu < 1e-9 or lv < 1e-9:
            continue
        u, v = u / lu, v / lv
        theta = math.acos(float(np.clip(u @ v, -1, 1)))  # interior angle
        if theta > math.radians(170):  # nearly straight: nothing to round
            out.append(b)
            continue
        # tangent length (a path that doubles back, theta = 0, takes the clip)
        t = min(radius[i] / math.tan(max(theta, 1e-6) / 2), 0.4 * min(lu, lv))
        cut = max(cut, 0.5 * t * math.cos(theta / 2))  # the Bézier's midpoint, its closest to b
        p0, p1 = b + u * t, b + v * t
        # quadratic Bézier through the corner: a smooth fillet without a circle solve
        s = np.linspace(0, 1, n_arc)[:, None]
        out.extend((1 - s) ** 2 * p0 + 2 * s * (1 - s) * b + s**2 * p1)
    out.append(poly[-1])
    return np.asarray(out), cut


def _resample(
    p: np.ndarray, spacing: float, rng: np.random.Generator, m: StrokeModel, corners: np.ndarray
) -> np.ndarray:
    s = arclength(p)
    total = s[-1]
    if total <= 0:
        return p[:1].repeat(2, axis=0)
    # slower (denser) near corners: distance to the nearest corner in arc length
    out_s = [0.0]
    while out_s[-1] < total:
        here = out_s[-1]
        near = np.min(np.abs(corners - here)) if len(corners) else np.inf
        slow = m.corner_slowdown + (1 - m.corner_slowdown) * min(1.0, near / (3 * spacing))
        out_s.append(here + spacing * slow * float(rng.lognormal(0.0, m.spacing_sigma)))
    out_s[-1] = total
    return interp(np.asarray(out_s, float), s, p, None)


def draw(
    poly_px: np.ndarray,
    rng: np.random.Generator,
    model: StrokeModel | None = None,
    diag_px: float | None = None,
    closed: bool = False,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Draw one intended polyline (pixels) as a human stroke.

    Returns:
        (points N×2, t_ms N, noise bound in px): the bound is how far the drawn stroke may
        stray from the intended line (fillet cut + 4σ tremor + hook).
    """
    m = model or StrokeModel()
    poly = np.asarray(poly_px, float)
    if closed:
        poly = np.vstack([poly, poly[:1]])
    diag = diag_px or float(np.linalg.norm(np.ptp(poly, axis=0))) or 1.0
    radii = diag * m.corner_radius_median * rng.lognormal(0.0, m.corner_radius_sigma, len(poly))
    rounded, cut = fillet(poly, radii)
    # corner positions (arc length) on the rounded line, for the slow-down
    s = arclength(rounded)
    turn = np.abs(_turning(rounded)) if len(rounded) > 2 else np.zeros(0)
    corners = s[1:-1][turn > math.radians(8)] if len(turn) else np.zeros(0)
    pts = _resample(rounded, diag * m.spacing_median, rng, m, corners)
    # tremor: low-pass Gaussian noise along the normal
    if len(pts) > 2:
        d = np.gradient(pts, axis=0)
        nrm = np.column_stack([-d[:, 1], d[:, 0]]) / np.maximum(np.linalg.norm(d, axis=1), 1e-9)[:, None]
        w = max(1, m.tremor_window)
        raw = rng.normal(0.0, 1.0, len(pts) + w)
        smooth = np.convolve(raw, np.ones(w) / math.sqrt(w), mode="valid")[: len(pts)]
        pts = pts + nrm * (smooth * diag * m.tremor)[:, None]
    hook = 0.0
    if not closed and len(pts) > 4 and rng.random() < m.hook_prob:
        # the finger curls off at the end: a short bend of 40–100°
        d = pts[-1] - pts[-2]
        ang = math.atan2(d[1], d[0]) + rng.choice([-1, 1]) * math.radians(rng.uniform(40, 100))
        hook = diag * m.hook_len * rng.uniform(0.5, 1.0)
        k = int(rng.integers(2, 5))
        tail = pts[-1] + np.outer(np.arange(1, k + 1) / k, [math.cos(ang), math.sin(ang)]) * hook
        pts = np.vstack([pts, tail])
    dt = rng.lognormal(math.log(m.dt_median_ms), m.dt_sigma, len(pts))
    dt[0] = 0.0
    t = np.round(np.cumsum(dt), 1)
    bound = cut + 4 * diag * m.tremor + hook + 1.0
    return pts, t, bound


# -- statistics (the same for human and synthetic strokes) -----------------------------------
def stroke_stats(drawings: Sequence[Sequence[np.ndarray]]) -> dict[str, float]:
    """Point spacing, jitter and curvature spectrum of drawings (each a list of N×2 strokes),
    lengths relative to each drawing's diagonal."""
    spacing: list[float] = []
    jitter: list[float] = []
    hf: list[float] = []
    for strokes in drawings:
        allp = np.vstack(strokes)
        diag = float(np.linalg.norm(np.ptp(allp, axis=0))) or 1.0
        for p in strokes:
            if len(p) < 8:
                continue
            spacing.extend(np.diff(arclength(p)) / diag)
            sm = np.column_stack([np.convolve(p[:, k], np.ones(5) / 5, mode="valid") for k in (0, 1)])
            jitter.extend(np.linalg.norm(p[2:-2] - sm, axis=1) / diag)
            # curvature spectrum: turning angle per 1% of the diagonal, high-frequency share
            s = arclength(p)
            if s[-1] < 0.2 * diag:
                continue
            u = np.arange(0, s[-1], 0.01 * diag)
            q = interp(np.asarray(u, float), s, p, None)
            k = _turning(q)
            if len(k) < 16:
                continue
            psd = np.abs(np.fft.rfft(k - k.mean())) ** 2
            f = np.fft.rfftfreq(len(k))
            hf.append(float(psd[f > 0.2].sum() / max(psd.sum(), 1e-12)))
    if not spacing:  # no stroke long enough to measure
        return {
            k: float("nan") for k in ("spacing_median", "spacing_iqr", "jitter_median", "curvature_hf_share")
        }
    return {
        "spacing_median": float(np.median(spacing)),
        "spacing_iqr": float(np.subtract(*np.percentile(spacing, [75, 25]))),
        "jitter_median": float(np.median(jitter)),
        "curvature_hf_share": float(np.median(hf)) if hf else float("nan"),
    }


def corner_radius(strokes: Sequence[np.ndarray], min_turn_deg: float = 45.0) -> list[float]:
    """Rounding radius of each corner (arc length over which 80 % of the turn happens,
    divided by that turn), relative to the drawing's diagonal."""
    allp = np.vstack(strokes)
    diag = float(np.linalg.norm(np.ptp(allp, axis=0))) or 1.0
    out = []
    for p in strokes:
        if len(p) < 6:
            continue
        s = arclength(p)
        u = np.arange(0, s[-1], 0.005 * diag)
        if len(u) < 10:
            continue
        q = interp(np.asarray(u, float), s, p, None)
        k = _turning(q)
        w = 12  # window of 6 % of the diagonal
        acc = np.convolve(k, np.ones(w), mode="same")
        i = 0
        while i < len(acc):
            if abs(acc[i]) >= math.radians(min_turn_deg):
                j = min(len(k), i + w)
                lo = max(0, i - w)
                part = np.abs(k[lo:j])
                c = np.cumsum(part)
                a, b = np.searchsorted(c, 0.1 * c[-1]), np.searchsorted(c, 0.9 * c[-1])
                turn = 0.8 * c[-1]
                if turn > 0:
                    out.append(float((b - a + 1) * 0.005 / turn))
                i = j + w
            else:
                i += 1
    return out


# the arrowhead forms of anyuser.dataset.arrows a route's sketch ends in: those its pen (points
# a finger's stride apart, corners rounded) draws legibly at a route's head size; the triangles
# and the open triangle in one stroke are drawn by bench/arrow_forms.py's fast pen only
ARROW_STYLES = ("hook", "person", "caret", "two")


def arrowhead(strokes: list[np.ndarray], times: list[np.ndarray], rng: np.random.Generator,
              model: StrokeModel | None = None, diag_px: float | None = None,
              direction: np.ndarray | None = None) -> str | None:
    """Maybe end the last stroke of a path with an arrowhead, as people do: the barbs drawn
    back from the tip in the same stroke (alike, or as people draw them fast: unequal, the
    return short of the tip or past it), as a caret stroke, or as two short strokes; the extra
    strokes after the path or, for a path of one stroke, before it.

    Appends to ``strokes``/``times`` in place (or puts the head before the path's stroke);
    returns the style drawn (None: no arrowhead). ``direction`` is the intended path's last
    leg (px); by default the drawn end's.
    """
    from anyuser.dataset.arrows import head_polylines, plan_head

    m = model or StrokeModel()
    if not strokes or rng.random() >= m.arrow_prob:
        return None
    P = strokes[-1]
    if len(P) < 6:
        return None
    diag = diag_px or float(np.linalg.norm(np.ptp(np.vstack(strokes), axis=0))) or 1.0
    shaft = float(arclength(P)[-1])
    tip = P[-1]
    back_i = int(np.searchsorted(arclength(P), shaft - min(0.3 * shaft, 0.15 * diag)))
    d = tip - P[min(back_i, len(P) - 2)] if direction is None else np.asarray(direction, float)
    if float(np.hypot(*d)) <= 1e-9:
        return None
    d = d / np.hypot(*d)
    style = ARROW_STYLES[int(rng.integers(len(ARROW_STYLES)))]
    # a route's head is drawn to the drawing's size, not to its (long) shaft's
    frac = [min(diag * rng.uniform(*m.arrow_barb), 0.3 * shaft) / shaft for _ in range(2)]
    plan = plan_head(rng, style, barbs_frac=(min(frac), max(frac)), spread_deg=m.arrow_spread_deg)
    if len(strokes) > 1 and plan.shaft_last:  # a path drawn in pieces: its head comes last
        plan = replace(plan, shaft_last=False)
    cont, extra, _ = head_polylines(plan, tip, d, shaft)
    quiet = StrokeModel(**{**m.__dict__, "hook_prob": 0.0})
    if cont is not None:  # in the path's own stroke
        pts, t, _ = draw(np.vstack([tip, cont]), rng, quiet, diag)
        strokes[-1] = np.vstack([P, pts[1:]])
        times[-1] = np.concatenate([times[-1], float(times[-1][-1]) + t[1:]])
        return style
    heads = []
    t_end = 0.0 if plan.shaft_last else float(times[-1][-1])
    for line in extra:
        pts, t, _ = draw(line, rng, quiet, diag)
        t_end += float(rng.uniform(150, 400))  # the pen lifts and comes back
        heads.append((pts, t_end + t))
        t_end = float(heads[-1][1][-1])
    if plan.shaft_last:  # the head first, from the drawing's first moment; the path after it
        t0 = float(heads[0][1][0])
        shaft_t = times[-1] + (t_end - t0) + float(rng.uniform(150, 400))
        strokes[-1:], times[-1:] = [h for h, _ in heads] + [P], [t - t0 for _, t in heads] + [shaft_t]
    else:
        strokes.extend(h for h, _ in heads)
        times.extend(t for _, t in heads)
    return style
