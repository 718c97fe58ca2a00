"""bench/chaos.py's small version: a few trials of each line it can run in the suite's time
(make chaos runs them all, kill -9 fifty times among them)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]


def test_chaos_small_version_passes_and_prints_each_line():
    out = subprocess.run([sys.executable, str(ROOT / "bench" / "chaos.py"), "--small",
                          "--only", "duplicates,estop,fuzz,load,link"], capture_output=True, text=True,
                         timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    rows = out.stdout.splitlines()
    for name in ("duplicates", "e-stop+kill", "fuzz", "load", "link loss"):
        assert any(row.startswith(name) and row.rstrip().endswith("[ok]") for row in rows), out.stdout
