"""Dense pen input: the example sketches upsampled ×8/×16 with Gaussian jitter (what a
120–240 Hz stylus or coalesced pointer events deliver), corner counts before the
resolution-relative form (commit 54e601b, from the git history: bench/segment_before.py) and
now; and the human Quick, Draw! drawings per category as expected, as drawn and as a dense
stylus, a mouse and a hand that runs on past a closed shape's start would give them. Prints
figures; asserts nothing.

    .venv/bin/python bench/segment_robustness.py
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import segment_before

from anyuser.dataset.strokes import human_sketches
from anyuser.polyline import arclength, interp
from anyuser.sketch import Sketch, segment_sketch

EX = Path(__file__).resolve().parents[1] / "examples" / "sketches"


def upsample(P: np.ndarray, k: int) -> np.ndarray:
    t = np.arange(k) / k
    seg = P[:-1, None, :] + t[None, :, None] * (P[1:] - P[:-1])[:, None, :]
    return np.vstack([seg.reshape(-1, 2), P[-1:]])


def closed(r) -> bool:
    return any(s.is_closed for s in r.segments)


EXPECTED = {
    "line": lambda r: r.corners <= 1 and not closed(r),
    "square": lambda r: closed(r) and 3 <= r.corners <= 6,
    "triangle": lambda r: closed(r) and 2 <= r.corners <= 4,
    "zigzag": lambda r: r.corners >= 3 and not closed(r),
    "star": lambda r: closed(r) and 4 <= r.corners <= 8,
    "circle": lambda r: closed(r),
}


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"{'sketch':<12} {'as drawn':>8}   {'x8, 1 px':>16}   {'x16, 1 px':>16}   {'x16, 0.3 % diag':>16}")
    print(f"{'':<12} {'':>8}   {'before / now':>16}   {'before / now':>16}   {'before / now':>16}")
    rows = []  # (name, as drawn, [(dense copies of one pen)...])
    for f in sorted(EX.glob("*.json")):
        d = json.loads(f.read_text())
        sk = Sketch.from_points(d["width"], d["height"], d["strokes"])
        pens = []
        for k, sigma in ((8, 1.0), (16, 1.0), (16, 0.003 * sk.diagonal_px)):
            copies = []
            for _ in range(5):
                ups = [upsample(np.asarray(s, float), k) for s in sk.strokes]
                size = [sk.width, sk.height]
                copies.append(Sketch(sk.width, sk.height,
                                     tuple(np.clip(u + rng.normal(0, sigma, u.shape), 0, size) for u in ups)))
            pens.append(copies)
        rows.append((f.stem, sk, pens))
    # the old segmenter on every dense copy at once (one subprocess with the old tree)
    flat = [c for _, _, pens in rows for copies in pens for c in copies]
    old = segment_before.corners([(c.width, c.height, list(c.strokes)) for c in flat])
    at = 0
    for name, sk, pens in rows:
        cells = []
        for copies in pens:
            now = [segment_sketch(c).corners for c in copies]
            before = "–" if old is None else str(int(np.median(old[at:at + len(copies)])))
            at += len(copies)
            cells.append(f"{before:>6} / {int(np.median(now)):<3}")
        print(f"{name:<12} {segment_sketch(sk).corners:>8}   " + "   ".join(f"{c:>16}" for c in cells))
    everything = human_sketches()
    drawings = [(cat, sk) for cat, sk in everything if cat in EXPECTED]
    # the dense pen on real hands: every human drawing x8 points with 1 px jitter keeps its
    # corner count within 1 and its closure (issue 25's figure), five copies each
    rng = np.random.default_rng(4)
    held = n = 0
    missed: dict[str, int] = defaultdict(int)
    for cat, sk in everything:
        r0 = segment_sketch(sk)
        for _ in range(5):
            size = [sk.width, sk.height]
            dense = Sketch(sk.width, sk.height, tuple(
                np.clip(upsample(P, 8) + rng.normal(0, 1.0, (8 * (len(P) - 1) + 1, 2)), 0, size)
                for P in sk.strokes))
            r1 = segment_sketch(dense)
            ok = abs(r1.corners - r0.corners) <= 1 and closed(r1) == closed(r0)
            held += ok
            n += 1
            missed[cat] += not ok
    print(f"human drawings x8 points, 1 px jitter: corners within 1 and closure kept in {held}/{n} "
          f"({held / n:.1%}); missed by category: "
          + ", ".join(f"{k} {v}" for k, v in sorted(missed.items()) if v))
    print("human drawings as expected (median corners of 5 jittered copies above; here: as drawn,")
    print("and as other pens and hands would give them):")
    rng = np.random.default_rng(1)
    for name, pen in PENS.items():
        by: dict[str, list[bool]] = defaultdict(list)
        for cat, sk in drawings:
            drawn = Sketch(sk.width, sk.height, tuple(pen(P, rng, sk.diagonal_px) for P in sk.strokes))
            by[cat].append(EXPECTED[cat](segment_sketch(drawn)))
        rates = ", ".join(f"{c} {np.mean(v):.0%}" for c, v in sorted(by.items()))
        counts = ", ".join(str(len(v)) for _, v in sorted(by.items()))
        print(f"  {name:<28}{rates}" + (f"  (of {counts})" if name == "as drawn" else ""))


def _closed(P: np.ndarray) -> bool:
    s = arclength(P)
    return len(P) > 4 and float(np.hypot(*(P[-1] - P[0]))) <= 0.05 * float(s[-1])


def run_on(P: np.ndarray, frac: float) -> np.ndarray:
    """A closed stroke drawn on past its start, retracing its first ``frac`` of length."""
    if not _closed(P):
        return P
    s = arclength(P)
    return np.vstack([P, interp(np.linspace(0.0, frac * float(s[-1]), 20)[1:], s, P, None)])


def stylus(P: np.ndarray, rng: np.random.Generator, diag: float, tremor: float) -> np.ndarray:
    """A dense pen: a point every 0.2 % of the diagonal along the stroke, low-pass tremor."""
    s = arclength(P)
    if s[-1] <= 0:
        return P
    Q = interp(np.append(np.arange(0.0, float(s[-1]), 0.002 * diag), s[-1]), s, P, None)
    n = rng.normal(0.0, tremor * diag, Q.shape)
    k = np.ones(5) / 5
    return Q + np.column_stack([np.convolve(n[:, 0], k, "same"), np.convolve(n[:, 1], k, "same")])


def mouse(P: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A mouse: whole pixels, a point per pixel moved, and stalls (the same point again)."""
    s = arclength(P)
    if s[-1] <= 0:
        return P
    Q = np.round(interp(np.append(np.arange(0.0, float(s[-1]), 1.0), s[-1]), s, P, None))
    Q = Q[np.r_[True, np.any(np.diff(Q, axis=0) != 0, axis=1)]]
    return np.repeat(Q, rng.integers(1, 3, len(Q)), axis=0)


PENS = {
    "as drawn": lambda P, rng, diag: P,
    "stylus (0.2 % spacing)": lambda P, rng, diag: stylus(P, rng, diag, 0.001),
    "noisy stylus": lambda P, rng, diag: stylus(P, rng, diag, 0.003),
    "mouse (whole pixels)": lambda P, rng, diag: mouse(P, rng),
    "run on past the start 5 %": lambda P, rng, diag: run_on(P, 0.05),
    "run on past the start 12 %": lambda P, rng, diag: run_on(P, 0.12),
}


if __name__ == "__main__":
    main()
