"""The table-wiping demo job end to end in SAPIEN, through the CLI (its own process, so this
run's shared rendering scene stays the only one here)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.sim


def test_table_wipe_demo_job(tmp_path):
    exe = Path(sys.executable).with_name("anyuser")
    p = subprocess.run([str(exe), "demo", "--example", "table_wipe", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "table_wipe"
    res = json.loads((out / "result.json").read_text())
    assert res["state"] == "completed"
    segs = res["segments"]
    assert [s["macro"] for s in segs][-1] == "cover_area"
    assert all(s["adherent"] for s in segs)  # within the paper's ±5 cm table band
    assert all(s["max_deviation_m"] <= 0.05 for s in segs if not s["is_area"])
    assert segs[-1]["covered_fraction"] >= 0.95
    sketch = json.loads((out / "sketch.json").read_text())
    assert sketch["schema"] == "anyuser.sketch/1" and len(sketch["strokes"]) == 3
    for name in ("overlay.png", "topdown.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
