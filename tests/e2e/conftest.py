"""What the browser tests share."""

from __future__ import annotations

from pathlib import Path

from anyuser.testing.workers import WorkerProcess, start_worker

# the iiwa at a clear table, its pad at (0.3, -0.3): the tablet tests draw strokes from there
IIWA_TABLE = ["--seed", "3", "--option", "clutter=0", "--option", "start_xy=[0.3, -0.3]",
              "--option", "table_size_xy=[0.75, 1.0]"]


def start_iiwa_at_a_clear_table(workdir: Path) -> WorkerProcess:
    """An iiwa worker (id ``iiwa``) at a table with nothing on it."""
    return start_worker("kuka_iiwa", "iiwa", workdir, extra=IIWA_TABLE)
