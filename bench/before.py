"""Run a bench script with another git revision's code (client, worker and plugins), in a
subprocess on this machine: the before half of a before/after measured in one run."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_with_revision(rev: str, script: str, argv: list[str]) -> None:
    """``python script *argv --label "before REV"`` with REV's tree first on the import path."""
    with tempfile.TemporaryDirectory(prefix="anyuser-before-") as d:
        tree = Path(d) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev],
                       check=True, capture_output=True)
        try:
            paths = [tree, *(p.parent for p in tree.glob("plugins/*/*/pyproject.toml"))]
            env = {**os.environ, "PYTHONPATH": os.pathsep.join(map(str, paths))}
            subprocess.run([sys.executable, script, *argv, "--label", f"before {rev}"], env=env,
                           check=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                           capture_output=True)
