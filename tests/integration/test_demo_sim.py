"""The two demo jobs end to end in SAPIEN, through the CLI (each in its own process, so this
run's shared rendering scenes stay the only ones here)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.sim


def _demo(name: str, tmp_path: Path) -> tuple[Path, dict]:
    exe = Path(sys.executable).with_name("anyuser")
    p = subprocess.run([str(exe), "demo", "--example", name, "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = tmp_path / name
    return out, json.loads((out / "result.json").read_text())


def test_table_wipe_demo_job(tmp_path):
    out, res = _demo("table_wipe", tmp_path)
    assert res["state"] == "completed"
    segs = res["segments"]
    # the straight arrow on the table is a sweep (rule R7), the closed patch an area (R1)
    assert [(s["macro"], s["rule"]) for s in segs] == [("cover_area", "R7"), ("cover_area", "R1")]
    assert all(s["adherent"] for s in segs)  # within the paper's ±5 cm table band
    assert all(s["covered_fraction"] >= 0.94 for s in segs)
    sketch = json.loads((out / "sketch.json").read_text())
    assert sketch["schema"] == "anyuser.sketch/1" and len(sketch["strokes"]) == 3
    for name in ("overlay.png", "topdown.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"


def test_aidal_living_room_demo_job(tmp_path):
    out, res = _demo("aidal_living_room", tmp_path)
    # the stroke goes on under the coffee table, where the base cannot be: the mop works under it,
    # and the drawn segments beyond it are `unreachable` (neither a success nor adherent), so the job
    # is partial and says which part and why (docs/metrics.md); the rest is driven within the band
    assert res["state"] == "partial" and res["corners"] >= 3
    segs = res["segments"]
    driven = [s for s in segs if s["macro"] != "none"]
    beyond = [s for s in segs if s["macro"] == "none"]
    assert beyond and all(s["status"] == "unreachable" and "cannot be" in s["detail"] for s in beyond)
    assert not any(s["success"] or s["adherent"] for s in beyond)
    assert all(s["adherent"] and s["success"] for s in driven)  # the paper's ±25 cm floor band
    check = next(s for s in segs if s["macro"] == "check_under")
    # the coffee table of living_room seed 4 has 0.35 m under it; the mop went under
    assert check["clearance_m"] == pytest.approx(0.35, abs=0.03) and check["status"] == "completed"
    assert "worked" in check["detail"]
    assert segs[-1]["macro"] == "cover_area" and segs[-1]["covered_fraction"] >= 0.90
    for name in ("overlay.png", "topdown.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
