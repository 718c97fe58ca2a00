"""A third-party robot plugin, installed into its own venv, is found through entry points."""

from __future__ import annotations

import json
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TEMPLATE = ROOT / "examples" / "plugin_template"


@pytest.mark.e2e
def test_template_installs_into_a_venv_and_is_discovered(tmp_path):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=False)
    py = env_dir / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    # The new venv sees this environment's packages (anyuser and its dependencies) the way
    # a site directory does, .pth files included, so only the plugin itself is installed.
    ours = [p for p in site.getsitepackages() if p.endswith("site-packages")]
    (Path(purelib) / "_anyuser_parent.pth").write_text(
        "".join(f"import site; site.addsitedir({p!r})\n" for p in ours))
    pip = [sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps",
           "--no-build-isolation", str(TEMPLATE)]
    subprocess.run(pip, check=True, capture_output=True, text=True)
    out = subprocess.run([str(py), "-m", "anyuser", "plugins", "--json"], capture_output=True,
                         text=True, check=True).stdout
    robots = {r["name"]: r for r in json.loads(out)["plugins"] if r["family"] == "robot"}
    assert robots["diffdrive"]["distribution"] == "anyuser-robot-diffdrive"
    assert robots["diffdrive"]["platform"] == "mobile"
    # ...and its own tests (the core's robot contract) pass there.
    test = subprocess.run([str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(TEMPLATE / "tests")], capture_output=True, text=True, cwd=tmp_path)
    assert test.returncode == 0, test.stdout + test.stderr
    # Not installed in this environment: the plugin lives only in the new venv.
    here = subprocess.run([sys.executable, "-m", "anyuser", "plugins", "--json"], capture_output=True,
                          text=True, check=True).stdout
    assert "diffdrive" not in here
