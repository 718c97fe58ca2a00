"""``make mutants`` stays runnable: every hand-written mutant still finds its code (once), and its
tests exist. (Running them all is ``make mutants``: about 20 s.)"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_every_mutant_finds_its_code_once_and_names_tests_that_exist():
    spec = importlib.util.spec_from_file_location("mutants", ROOT / "scripts" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mutants"] = mod  # (dataclasses look their module up there)
    try:
        spec.loader.exec_module(mod)
    finally:
        del sys.modules["mutants"]
    assert len(mod.MUTANTS) >= 15
    for m in mod.MUTANTS:
        assert (ROOT / m.path).read_text().count(m.old) == 1, m.name
        assert m.old != m.new and all((ROOT / t).is_file() for t in m.tests), m.name
