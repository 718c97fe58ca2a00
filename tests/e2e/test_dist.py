"""The built distributions work outside the checkout: wheels of the core and the standard
macros, installed into a fresh virtual environment in a temporary folder, run
``anyuser plugins`` and ``anyuser demo --example living_room`` there (the example data
ships inside the wheel); without torch or SAPIEN (the ``learned`` and ``sim`` extras) the core
segments, plans with the rules, serves the kinematic robot, and a command that needs an extra
says which."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def _run(cmd: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout,
                          check=True)


def test_wheels_install_and_run_outside_the_checkout(tmp_path):
    dist = tmp_path / "dist"
    for src in (ROOT, ROOT / "plugins" / "macros" / "standard"):
        _run([sys.executable, "-m", "build", "--no-isolation", "--wheel", "--outdir", str(dist), str(src)],
             cwd=tmp_path)
    wheels = sorted(dist.glob("*.whl"))
    assert [w.name.split("-")[0] for w in wheels] == ["anyuser", "anyuser_macros_standard"]
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py, exe = env_dir / "bin" / "python", env_dir / "bin" / "anyuser"
    _run([str(py), "-m", "pip", "install", "-q", *map(str, wheels)], cwd=tmp_path)
    where = _run([str(py), "-c", "import anyuser; print(anyuser.__file__)"], cwd=tmp_path).stdout.strip()
    assert Path(where).is_relative_to(env_dir), where  # the wheel, not the checkout
    plugins = json.loads(_run([str(exe), "plugins", "--json"], cwd=tmp_path).stdout)["plugins"]
    names = {(p["family"], p["name"]) for p in plugins}
    assert ("robot", "kinematic") in names and ("macro", "cover_area") in names
    _run([str(exe), "demo", "--example", "living_room", "--out", "out"], cwd=tmp_path)
    result = json.loads((tmp_path / "out" / "living_room" / "result.json").read_text())
    # the stroke turns in front of the coffee table (driven to its corner) and ends under it
    assert result["state"] == "completed"
    assert {s["macro"] for s in result["segments"]} >= {"forward", "check_under", "cover_area"}
    for f in ("overlay.png", "topdown.png", "recording.rrd"):
        assert (tmp_path / "out" / "living_room" / f).stat().st_size > 1000
    # the extras are not installed: the core works without them, and says which one a command needs
    for mod in ("torch", "sapien", "placo"):
        found = _run([str(py), "-c", f"import importlib.util as u; print(u.find_spec({mod!r}) is not None)"],
                     cwd=tmp_path).stdout.strip()
        assert found == "False", mod
    sketch = ROOT / "examples" / "sketches" / "square.json"
    seg = json.loads(_run([str(exe), "segment", str(sketch), "--json"], cwd=tmp_path).stdout)
    assert seg["segments"]
    plan = json.loads(_run([str(exe), "plan", "--sketch", str(sketch), "--policy", "rules", "--json",
                            "--out", str(tmp_path / "plan.png")], cwd=tmp_path).stdout)
    assert plan["macros"]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    learned = subprocess.run([str(exe), "plan", "--sketch", str(sketch), "--policy", "learned"], cwd=tmp_path,
                             env=env, capture_output=True, text=True, timeout=120)
    assert learned.returncode == 2 and "missing_extra" in learned.stderr, learned.stderr
    assert "pip install 'anyuser[learned]'" in learned.stderr
    serve = subprocess.Popen([str(exe), "serve", "--robot", "kinematic", "--journal", str(tmp_path / "j.db")],
                             cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True)
    try:
        line = serve.stdout.readline() if serve.stdout else ""
        assert line.startswith("serving robot 'kinematic'"), line
    finally:
        serve.terminate()
        serve.wait(timeout=30)
