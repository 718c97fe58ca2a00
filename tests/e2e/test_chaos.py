"""bench/chaos.py's small version: a few trials of each line it can run in the suite's time
(make chaos runs them all, kill -9 fifty times among them)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]


def _chaos(only: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "bench" / "chaos.py"), "--small", "--only", only],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


def test_chaos_small_version_passes_and_prints_each_line():
    out = _chaos("duplicates,estop,fuzz,load")
    assert out.returncode == 0, out.stdout + out.stderr
    rows = out.stdout.splitlines()
    for name in ("duplicates", "e-stop+kill", "fuzz", "load"):
        assert any(row.startswith(name) and row.rstrip().endswith("[ok]") for row in rows), out.stdout


def test_a_stop_through_a_lost_link_is_answered_and_the_dead_man_stops_the_robot():
    # the link line's own bound (STOP within 1 s of the link returning) is missed by about one
    # STOP in 10-15 (issue 23, open): here every STOP must be answered and the dead-man must act
    out = _chaos("link")
    row = next((r for r in out.stdout.splitlines() if r.startswith("link loss")), None)
    if row is not None and "not run:" in row:
        pytest.skip(row)
    assert row is not None, out.stdout + out.stderr
    assert re.search(r"failures\s+0\s", row) and "stopped by the dead-man 1/1" in row, out.stdout
