"""The segmenter as it was before the resolution-relative form (commit 54e601b), run from the git
history, for ``bench/segment.py`` and ``bench/segment_robustness.py`` to print beside today's in
the same run: that revision's ``anyuser`` package is taken out of the repository
(``git archive``) and run in a subprocess with it first on the import path, on the same inputs.

In a clone without that commit (a shallow one) the before figures are left out (None).
"""

from __future__ import annotations

import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
REV = "54e601b"


def _ask(request: dict[str, Any]) -> Any | None:
    """The child's answer to ``request``, computed with revision :data:`REV`'s segmenter."""
    with tempfile.TemporaryDirectory(prefix="anyuser-segment-before-") as d:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", REV, "anyuser"], capture_output=True)
        if archive.returncode != 0:
            return None
        subprocess.run(["tar", "-x", "-C", d], input=archive.stdout, check=True)
        env = {**os.environ, "PYTHONPATH": d}
        out = subprocess.run([sys.executable, __file__, "--child"], input=pickle.dumps(request),
                             capture_output=True, env=env, check=True)
        return pickle.loads(out.stdout)


def corners(sketches: list[tuple[int, int, list[Any]]]) -> list[int] | None:
    """The corner count of each sketch (width, height, strokes) by the old segmenter."""
    return _ask({"what": "corners", "sketches": sketches})


def timings(cases: list[tuple[int, int, list[Any], dict | None, int]]) -> list[tuple[int, float]] | None:
    """(segments, median seconds) of each case (width, height, strokes, camera dict, repeats)."""
    return _ask({"what": "timings", "cases": cases})


def _child() -> None:
    from anyuser.camera import CameraModel  # the old revision's layout

    from anyuser.sketch import Sketch, segment_sketch

    req = pickle.loads(sys.stdin.buffer.read())
    if req["what"] == "corners":
        res: Any = [segment_sketch(Sketch(w, h, tuple(strokes))).corners for w, h, strokes in req["sketches"]]
    else:
        res = []
        for w, h, strokes, cam, repeat in req["cases"]:
            sk = Sketch(w, h, tuple(strokes))
            camera = CameraModel.from_dict(cam) if cam is not None else None
            n = len(segment_sketch(sk, camera=camera).segments)
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                segment_sketch(sk, camera=camera)
                times.append(time.perf_counter() - t0)
            res.append((n, statistics.median(times)))
    sys.stdout.buffer.write(pickle.dumps(res))


if __name__ == "__main__" and sys.argv[1:] == ["--child"]:
    _child()
