"""No import goes in a circle, in the core or a built-in plugin (imports inside functions
count: grimp reads every import statement), and every module imports alone."""

from __future__ import annotations

import subprocess
import sys

import grimp
import pytest

PACKAGES = ("anyuser", "anyuser_macros_standard", "anyuser_robot_kuka_iiwa", "anyuser_robot_realman_aidal",
            "anyuser_encoders_standard", "anyuser_robot_ros2")


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph(*PACKAGES, include_external_packages=False)


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_the_core_or_a_plugin(graph):
    edges = {m: set(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    found = cycles(edges)
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_every_module_imports_alone(graph):
    # one interpreter, the project's modules forgotten before each: what a fresh interpreter
    # importing only that module meets (a circle half-initialises a module)
    mods = sorted(m for m in graph.modules if not m.endswith("__main__"))
    code = (
        "import sys, importlib, warnings\n"
        "warnings.simplefilter('ignore')\n"
        f"mods = {mods!r}\n"
        f"roots = {PACKAGES!r}\n"
        "bad = []\n"
        "for m in mods:\n"
        "    for k in [k for k in sys.modules if k.split('.')[0] in roots]:\n"
        "        del sys.modules[k]\n"
        "    try:\n"
        "        importlib.import_module(m)\n"
        "    except Exception as exc:\n"
        "        bad.append(f'{m}: {type(exc).__name__}: {exc}')\n"
        "print('\\n'.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "", out.stdout


@pytest.mark.parametrize(("old", "new"), [
    ("anyuser.segmenter", "anyuser.sketch.segment"), ("anyuser.pen", "anyuser.sketch.pen"),
    ("anyuser.arrowhead", "anyuser.sketch.arrowhead"), ("anyuser.sweep", "anyuser.sketch.sweep"),
    ("anyuser.camera", "anyuser.grounding.camera"), ("anyuser.homography", "anyuser.grounding.homography"),
    ("anyuser.registration", "anyuser.grounding.registration"),
    ("anyuser.executor", "anyuser.execution.executor"), ("anyuser.proxy", "anyuser.execution.proxy"),
    ("anyuser.detour", "anyuser.execution.detour"), ("anyuser.detouring", "anyuser.execution.detouring"),
    ("anyuser.observation", "anyuser.execution.observation"),
    ("anyuser.outcome", "anyuser.execution.outcome")])
def test_a_moved_module_keeps_its_old_path_for_a_release(old, new):
    import importlib

    sys.modules.pop(old, None)
    with pytest.deprecated_call(match=f"{old} is deprecated: import {new}"):
        mod = importlib.import_module(old)
    assert mod is importlib.import_module(new) and mod.__spec__.name == new  # the module itself


def test_the_core_keeps_at_most_twelve_flat_modules():
    # (issue 24) modules of one job live in its package: sketch, grounding, execution, ...
    from pathlib import Path

    import anyuser

    flat = sorted(p.stem for p in Path(anyuser.__file__).parent.glob("*.py")
                  if p.stem not in ("__init__", "__main__"))
    assert len(flat) <= 12, flat
