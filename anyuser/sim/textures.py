"""Seeded procedural textures for the simulated rooms: wood planks, tiles, carpet, concrete,
fabric, painted walls.

Flat-coloured boxes give a photo nothing to hold on to: feature matching (registering a
user's photo to the robot's view) finds no keypoints on them, and a vision encoder learns
colour patches instead of surfaces. Each texture here is drawn from a seed, in physical
units (``m_per_px``), with detail from about 1 cm to half a metre, so a floor looks like a
floor from 1 m and from 5 m and no two planks or tiles are alike (repeated patterns make
feature matches ambiguous).

Pure numpy + Pillow (its bicubic resize is the fast upsampler of the noise octaves).
Textures are cached by their arguments: a dataset rebuilds the same scene many times.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

MAX_SIDE_PX = 2048


@dataclass(frozen=True)
class Texture:
    """An RGB texture and the physical size one copy of it covers.

    Attributes:
        rgb: H×W×3 uint8 (read-only).
        size_m: (along x, along y) metres covered by one copy (it repeats beyond).
    """

    rgb: np.ndarray
    size_m: tuple[float, float]


def _upsample(a: np.ndarray, h: int, w: int) -> np.ndarray:
    from PIL import Image

    im = Image.fromarray(a.astype(np.float32), mode="F")
    return np.asarray(im.resize((w, h), Image.Resampling.BICUBIC))


def fbm(rng: np.random.Generator, h: int, w: int, m_per_px: float, scales_m: Sequence[float],
        gain: float = 0.6) -> np.ndarray:
    """Fractal value noise in [-1, 1]: one octave per feature size in ``scales_m``."""
    out = np.zeros((h, w), np.float32)
    amp, total = 1.0, 0.0
    for s in sorted(scales_m, reverse=True):
        cell_px = max(s / m_per_px, 1.0)
        gh, gw = max(2, math.ceil(h / cell_px) + 2), max(2, math.ceil(w / cell_px) + 2)
        out += amp * _upsample(rng.uniform(-1, 1, (gh, gw)), h, w)
        total += amp
        amp *= gain
    return np.clip(out / total * 1.6, -1, 1)


def _shape(size_m: tuple[float, float], m_per_px: float) -> tuple[int, int, float]:
    """Texture rows (along y), cols (along x) and the px size actually used (≤ MAX_SIDE_PX a side)."""
    m = max(m_per_px, max(size_m) / MAX_SIDE_PX)
    return max(8, round(size_m[1] / m)), max(8, round(size_m[0] / m)), m


def _rgb(shade: np.ndarray, color: Sequence[float]) -> np.ndarray:
    c = np.asarray(color, np.float32)[None, None, :3]
    return np.clip(shade[..., None] * c * 255.0, 0, 255).astype(np.uint8)


def wood(rng: np.random.Generator, size_m: tuple[float, float], color: Sequence[float],
         m_per_px: float = 4e-3, plank_m: tuple[float, float] = (0.10, 0.20)) -> Texture:
    """Planks along x: their own tone each, staggered end joints, warped grain, a few knots."""
    h, w, m = _shape(size_m, m_per_px)
    y = np.arange(h, dtype=np.float32)[:, None] * m
    x = np.arange(w, dtype=np.float32)[None, :] * m
    shade = np.ones((h, w), np.float32)
    warp = fbm(rng, h, w, m, (0.4, 0.1, 0.03))
    y0 = 0.0
    while y0 < size_m[1]:
        pw = float(rng.uniform(*plank_m))
        rows = slice(int(y0 / m), min(h, int((y0 + pw) / m) + 1))
        ends = np.cumsum(rng.uniform(0.6, 1.6, 16)) - float(rng.uniform(0, 1.2))
        seg = np.searchsorted(ends, x[0])
        tone = rng.uniform(0.78, 1.12, len(ends) + 1).astype(np.float32)[seg]
        freq = float(rng.uniform(25, 60))  # grain lines per metre across the plank
        grain = 0.5 + 0.5 * np.sin(2 * np.pi * (y[rows] * freq + 3.0 * warp[rows]))
        shade[rows] = tone[None, :] * (0.86 + 0.14 * grain ** 3)
        joints = np.searchsorted(x[0], ends[(ends > 0) & (ends < size_m[0])])
        shade[rows, np.clip(joints, 0, w - 1)] *= 0.6  # the planks' end joints
        r0 = rows.start
        shade[r0:r0 + max(1, int(0.004 / m))] *= 0.55  # the joint between planks
        y0 += pw
    for _ in range(int(rng.poisson(size_m[0] * size_m[1] * 1.5))):  # knots
        cx, cy = rng.uniform(0, size_m[0]), rng.uniform(0, size_m[1])
        r = float(rng.uniform(0.008, 0.025))
        c0, c1 = max(0, int((cx - 2.2 * r) / m)), min(w, int((cx + 2.2 * r) / m) + 2)
        r0, r1 = max(0, int((cy - r) / m)), min(h, int((cy + r) / m) + 2)
        d2 = ((x[:, c0:c1] - cx) / (2.2 * r)) ** 2 + ((y[r0:r1] - cy) / r) ** 2
        shade[r0:r1, c0:c1] *= np.where(d2 < 1, 0.55 + 0.45 * np.sqrt(d2), 1.0).astype(np.float32)
    shade *= 1 + 0.06 * fbm(rng, h, w, m, (0.02, 0.008))
    return Texture(_rgb(shade, color), size_m)


def tiles(rng: np.random.Generator, size_m: tuple[float, float], color: Sequence[float],
          m_per_px: float = 4e-3, tile_m: tuple[float, float] = (0.3, 0.6)) -> Texture:
    """Square tiles with grout; each tile a different patch of marbled stone."""
    h, w, m = _shape(size_m, m_per_px)
    t = float(rng.uniform(*tile_m))
    y = np.arange(h, dtype=np.float32)[:, None] * m
    x = np.arange(w, dtype=np.float32)[None, :] * m
    ix, iy = np.floor(x / t).astype(int), np.floor(y / t).astype(int)
    tone = rng.uniform(0.85, 1.1, (int(size_m[1] / t) + 2, int(size_m[0] / t) + 2)).astype(np.float32)
    vein = fbm(rng, h, w, m, (0.25, 0.08, 0.025, 0.01))
    marble = 0.88 + 0.12 * np.abs(np.sin(6.0 * vein + 4.0 * fbm(rng, h, w, m, (0.15, 0.04))))
    shade = tone[iy, ix] * marble
    g = 0.006
    grout = ((x % t) < g) | ((y % t) < g)
    shade = np.where(grout, 0.55, shade)
    return Texture(_rgb(shade, color), size_m)


def carpet(rng: np.random.Generator, size_m: tuple[float, float], color: Sequence[float],
           m_per_px: float = 4e-3) -> Texture:
    """Pile: fine fibre noise over soft mottling and a few worn patches."""
    h, w, m = _shape(size_m, m_per_px)
    shade = (1.0 + 0.10 * fbm(rng, h, w, m, (0.5, 0.15, 0.05)) + 0.12 * fbm(rng, h, w, m, (0.02, 0.008))
             + 0.06 * rng.uniform(-1, 1, (h, w)).astype(np.float32))
    return Texture(_rgb(shade, color), size_m)


def concrete(rng: np.random.Generator, size_m: tuple[float, float], color: Sequence[float],
             m_per_px: float = 4e-3) -> Texture:
    """Trowelled concrete: blotches at several sizes, dark pores, hairline cracks."""
    h, w, m = _shape(size_m, m_per_px)
    shade = 1.0 + 0.16 * fbm(rng, h, w, m, (0.6, 0.2, 0.06, 0.02, 0.008))
    pores = rng.random((h, w)) < 0.004
    shade = np.where(pores, 0.6, shade).astype(np.float32)
    crack = np.abs(fbm(rng, h, w, m, (0.8, 0.3))) < 0.012
    shade = np.where(crack, shade * 0.7, shade)
    return Texture(_rgb(shade, color), size_m)


def fabric(rng: np.random.Generator, size_m: tuple[float, float], color: Sequence[float],
           m_per_px: float = 3e-3, pattern: bool = False) -> Texture:
    """Woven cloth (sofas, beds, rugs); ``pattern``: a rug's border and printed motifs."""
    h, w, m = _shape(size_m, m_per_px)
    y = np.arange(h, dtype=np.float32)[:, None] * m
    x = np.arange(w, dtype=np.float32)[None, :] * m
    weave = 0.5 + 0.25 * (np.sin(2 * np.pi * x / 0.006) + np.sin(2 * np.pi * y / 0.006))
    shade = 0.92 + 0.06 * weave + 0.08 * fbm(rng, h, w, m, (0.3, 0.08, 0.02))
    rgb = _rgb(shade, color).astype(np.float32)
    if pattern:
        accent = np.asarray(rng.uniform(0.2, 0.9, 3), np.float32) * 255
        border = float(rng.uniform(0.06, 0.15))
        edge = np.minimum(np.minimum(x, size_m[0] - x), np.minimum(y, size_m[1] - y))
        band = (edge > border * 0.3) & (edge < border)
        motif = fbm(rng, h, w, m, (0.25, 0.1, 0.04)) > 0.25
        mask = (band | (motif & (edge > border * 1.3)))[..., None]
        rgb = np.where(mask, 0.45 * rgb + 0.55 * accent * shade[..., None], rgb)
    return Texture(np.clip(rgb, 0, 255).astype(np.uint8), size_m)


def paint(rng: np.random.Generator, size_m: tuple[float, float], color: Sequence[float],
          m_per_px: float = 8e-3) -> Texture:
    """A painted wall: roller mottling, faint and broad."""
    h, w, m = _shape(size_m, m_per_px)
    shade = 1.0 + 0.05 * fbm(rng, h, w, m, (0.8, 0.25, 0.06, 0.02))
    return Texture(_rgb(shade, color), size_m)


MAKERS = {"wood": wood, "tiles": tiles, "carpet": carpet, "concrete": concrete, "fabric": fabric,
          "paint": paint}


@functools.lru_cache(maxsize=24)  # a room's worth (floor, walls, pieces) twice over; floors are MBs
def make(kind: str, seed: int, size_m: tuple[float, float], color: tuple[float, ...],
         **kw: object) -> Texture:
    """A texture of one kind (see :data:`MAKERS`), the same for the same arguments."""
    tex = MAKERS[kind](np.random.default_rng(seed), size_m, color, **kw)  # type: ignore[arg-type]
    tex.rgb.setflags(write=False)
    return tex
