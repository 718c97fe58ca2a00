"""The README's command blocks, run as a newcomer would paste them (the long ones at a small size),
so the README cannot drift from what works. Every block is named in :data:`PLAN`: run here, or
not, with why; a block the README gains that the plan does not know fails the first test."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def blocks() -> list[tuple[str, str]]:
    """(language, text) of every fenced block of the README, in order."""
    return [(m.group(1), m.group(2)) for m in
            re.finditer(r"^```(\w*)\n(.*?)^```", (ROOT / "README.md").read_text(), re.M | re.S)]


def key(text: str) -> str:
    """A block's name: its first line (a Python snippet's first line after its imports, when that
    first line is a bare ``import``: snippets begin alike)."""
    lines = text.splitlines()
    if lines[0].startswith("import "):
        return next(x for x in lines if x.strip() and not x.startswith(("import ", "from ")))[:40]
    return lines[0][:40]


# each block by its first line: how it runs here ("run"), or why it does not (a reason)
PLAN: dict[str, str] = {
    "make setup && source .venv/bin/activate ": "run",
    "make demo       # set up .venv (first ru": "the make targets: CI runs make test; make demo's jobs are "
                                                 "tests/integration/test_demo_sim.py",
    "anyuser serve --robot realman_aidal --sc": "run",   # the kitchen AIDAL, for the chain below
    "stages = json.load(open(\"anyuser/demos/a": "run",  # the chain
    "source .venv/bin/activate": "run",
    "anyuser robots                          ": "run",
    "scene = json.load(open(\"anyuser/demos/ai": "run",
    "anyuser dataset generate --out hs-500 --": "run",
    "from anyuser.dataset import load": "run",
    "D=anyuser/demos/living_room": "run",
    "anyuser dataset generate --out hs --n 30": "training the network takes tens of minutes: "
                                                "tests/integration/test_model_training.py trains a small one",
    "anyuser dataset generate --out hs-test -": "run",
    "anyuser plugins --json": "run",
    "anyuser segment examples/sketches/right_": "run",
    "anyuser plan --image anyuser/demos/livin": "run",
    "anyuser register --robot realman_aidal -": "needs your own phone photo: tests/e2e/test_registration.py "
                                                "registers a rendered one",
    "anyuser plan --image phone.png --sketch ": "needs your own photo and its points: "
                                                "tests/unit/test_plane_points.py grounds one",
    "anyuser validate examples/jobs/living_ro": "run",
    "from anyuser.wire import parse_camera, p": "run",
    "from anyuser.wire import Job": "run",
    "pip install -e examples/plugin_template": "installs into the environment: "
                                                "tests/e2e/test_plugin_template.py does it in a fresh venv",
    "from anyuser import RobotSpec, hookimpl": "a fragment of a plugin (make_mybot is yours): "
                                               "examples/plugin_template is the whole of one",
    "from anyuser.plugins import get_robots": "run",
    "anyuser/             the core: flat modu": "the layout: test_the_layout_names_what_is_there checks it",
    "anyuser sim-ros2 --robot realman_aidal -": "three processes and your own sketch: "
                                                "plugins/robots/ros2/tests/test_e2e_sim_ros2.py runs them",
    "anyuser tablet --port 8080 --study study": "needs participants on phones: tests/e2e/test_phone.py "
                                                "runs a study task through the page and reports it",
}

# what makes a long command small here (a pattern and its replacement)
SMALL = [(r"--n 500\b", "--n 6"), (r"--n 35000\b", "--n 8"), (r"--n 3000\b", "--n 6")]
BACKGROUND = ("anyuser serve", "anyuser tablet")


def test_every_readme_block_is_run_here_or_says_why_not():
    unknown = [key(t) for _, t in blocks() if key(t) not in PLAN]
    assert not unknown, f"README blocks the test does not know (add them to PLAN): {unknown}"
    stale = set(PLAN) - {key(t) for _, t in blocks()}
    assert not stale, f"PLAN names blocks the README no longer has: {stale}"


def test_the_layout_names_what_is_there():
    (layout,) = [t for lang, t in blocks() if key(t) == "anyuser/             the core: flat modu"]
    named = {line.split()[0] for line in layout.splitlines() if line.strip()}
    for path in named:
        assert (ROOT / path).exists(), f"the README's layout names {path}, which is not there"
    pkgs = {f"anyuser/{p.name}/" for p in (ROOT / "anyuser").iterdir()
            if p.is_dir() and (p / "__init__.py").exists()}
    assert pkgs <= named, f"subpackages the layout leaves out: {sorted(pkgs - named)}"
    # bench/: every script runs on its own
    for script in (ROOT / "bench").glob("*.py"):
        assert script.read_text().lstrip().startswith(('"""', "#!")), script


def _commands(text: str) -> list[str]:
    """The block's commands: continuation lines joined, comments and the venv's activation left out."""
    out, cur = [], ""
    for line in text.splitlines():
        cur += line.rstrip("\\") + (" " if line.endswith("\\") else "")
        if line.endswith("\\"):
            continue
        cmd = cur.strip()
        cur = ""
        if not cmd or cmd.startswith("#"):
            continue
        cmd = re.sub(r"\s+#\s.*$", "", cmd)  # a comment after the command (never inside quotes here)
        for pat, rep in SMALL:
            cmd = re.sub(pat, rep, cmd)
        out.append(cmd)
    return out


class Session:
    """A newcomer's shell: cwd a fresh folder with the repo's files at hand, state kept apart."""

    def __init__(self, tmp: Path):
        self.cwd = tmp
        for name in ("anyuser", "examples", "plugins"):
            (tmp / name).symlink_to(ROOT / name)
        self.env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}",
                    "ANYUSER_STATE_DIR": str(tmp / "state"), "RERUN_ANALYTICS": "0"}
        self.bg: list[subprocess.Popen] = []
        self.vars: dict[str, str] = {}

    def run(self, cmd: str, timeout_s: float = 300) -> subprocess.CompletedProcess:
        if m := re.fullmatch(r"(\w+)=(\S+)", cmd):  # a variable for the next lines
            self.vars[m.group(1)] = m.group(2)
            return subprocess.CompletedProcess(cmd, 0, "", "")
        if cmd.startswith("make setup") or cmd.startswith("source .venv"):
            return subprocess.CompletedProcess(cmd, 0, "", "")  # the suite runs in the set-up venv
        env = {**self.env, **self.vars}
        if cmd.startswith(BACKGROUND):
            log = open(self.cwd / f"bg{len(self.bg)}.log", "w")  # kept open for the process
            self.bg.append(subprocess.Popen(["bash", "-c", cmd], cwd=self.cwd, env=env, stdout=log,
                                            stderr=subprocess.STDOUT, start_new_session=True))
            self._ready(cmd)
            return subprocess.CompletedProcess(cmd, 0, "", "")
        return subprocess.run(["bash", "-c", cmd], cwd=self.cwd, env=env, capture_output=True, text=True,
                              timeout=timeout_s)

    def _ready(self, cmd: str, timeout_s: float = 180) -> None:
        t0 = time.monotonic()
        args = shlex.split(cmd)
        while time.monotonic() - t0 < timeout_s:
            if self.bg[-1].poll() is not None:
                log = (self.cwd / f"bg{len(self.bg) - 1}.log").read_text()
                raise AssertionError(f"{cmd!r} exited: {log}")
            if args[1] == "tablet":
                port = args[args.index("--port") + 1]
                try:
                    urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2).close()
                    return
                except OSError:
                    pass
            else:
                rid = args[args.index("--id") + 1] if "--id" in args else args[args.index("--robot") + 1]
                p = subprocess.run([str(BIN / "anyuser"), "robots", "--json"], capture_output=True, text=True,
                                   env=self.env, timeout=60)
                if p.returncode == 0 and any(r.get("robot_id") == rid and "error" not in r
                                             for r in json.loads(p.stdout)):
                    return
            time.sleep(1.0)
        raise AssertionError(f"{cmd!r} not ready in {timeout_s} s")

    def close(self) -> None:
        for p in self.bg:
            try:
                os.killpg(p.pid, 2)
                p.wait(timeout=20)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                os.killpg(p.pid, 9)
        self.bg.clear()


@pytest.fixture
def shell(tmp_path):
    s = Session(tmp_path)
    yield s
    s.close()


def _block(first: str) -> str:
    (text,) = [t for _, t in blocks() if key(t) == first]
    return text


def _expect_ok(shell: Session, text: str, *, fails: tuple[str, ...] = (),
               leave_out: tuple[str, ...] = ()) -> None:
    for cmd in _commands(text):
        if any(x in cmd for x in leave_out):
            continue
        p = shell.run(cmd)
        if any(f in cmd for f in fails):
            assert p.returncode == 2, (cmd, p.stdout[-500:], p.stderr[-500:])
            continue
        assert p.returncode == 0, (cmd, p.stdout[-1500:], p.stderr[-1500:])
        assert "internal error" not in p.stderr and "Traceback" not in p.stderr, (cmd, p.stderr[-1500:])


def _python(shell: Session, text: str, timeout_s: float = 600) -> str:
    p = subprocess.run([sys.executable, "-c", text], cwd=shell.cwd, env=shell.env, capture_output=True,
                       text=True, timeout=timeout_s)
    assert p.returncode == 0, p.stderr[-3000:]
    return p.stdout


def test_the_quick_start_runs_as_pasted(shell):
    _expect_ok(shell, _block("make setup && source .venv/bin/activate "))
    assert (shell.cwd / "anyuser-demo" / "living_room" / "result.json").is_file()


def test_the_local_commands_run_as_pasted(shell):
    for first in ("anyuser plugins --json", "anyuser segment examples/sketches/right_",
                  "anyuser plan --image anyuser/demos/livin", "D=anyuser/demos/living_room"):
        # (make model's own checkpoint is not made here; serve and submit run in the network test)
        _expect_ok(shell, _block(first), leave_out=("runs/model", "anyuser serve", "anyuser submit"))
    _expect_ok(shell, _block("anyuser validate examples/jobs/living_ro"), fails=("bad_point_outside",))
    for first in ("from anyuser.wire import parse_camera, p", "from anyuser.wire import Job",
                  "from anyuser.plugins import get_robots"):
        _python(shell, _block(first))


def _small(text: str, n: int = 40) -> str:
    """The README's commands with every ``--n`` at most ``n`` (that they run, not their size)."""
    return re.sub(r"--n (\d+)", lambda m: f"--n {min(int(m[1]), n)}", text)


def test_the_dataset_and_benchmark_commands_run_at_a_small_size(shell):
    _expect_ok(shell, _small(_block("anyuser dataset generate --out hs-500 --")))
    out = _python(shell, _block("from anyuser.dataset import load").replace(
        "for batch in ds.batches(32)", "for batch in list(ds.batches(2))[:1]") + "\nprint(len(ds.samples))")
    assert int(out.split()[-1]) > 0
    lines = _commands(_small(_block("anyuser dataset generate --out hs-test -")))
    small = []
    for cmd in lines:
        if cmd.startswith("make benchmark"):
            continue  # every run behind docs/benchmark.md: hours
        if cmd.startswith("anyuser benchmark run"):
            cmd += " --n 1"  # one task each: that it runs, not its figures
            if "--robot" not in cmd and "--policy rules --out runs/bench/rules " not in cmd + " ":
                cmd += " --robot kinematic"  # the SAPIEN lane once (the first run), the rest fast
        small.append(cmd)
    for cmd in small:
        if "--shard 0/2" in cmd:  # the other shard, as the README says, then the merge
            p = shell.run(cmd.replace("--shard 0/2", "--shard 1/2").replace("runs/bench/s0", "runs/bench/s1"))
            assert p.returncode == 0, p.stderr[-1500:]
        p = shell.run(cmd, timeout_s=900)
        assert p.returncode == 0, (cmd, p.stderr[-1500:])


def test_the_robots_on_the_network_commands_run_as_pasted(shell):
    serve = _commands(_block("source .venv/bin/activate"))
    for cmd in serve:
        shell.run(cmd)
    for cmd in _commands(_block("anyuser robots                          ")):
        # the README's own photo and sketch placeholders are the living-room example's here
        cmd = cmd.replace("--image photo.png --camera camera.json --sketch my.json",
                          "--image anyuser/demos/living_room/photo.png --camera anyuser/demos/living_room/"
                          "camera.json --sketch anyuser/demos/living_room/sketch.json")
        p = shell.run(cmd)
        assert p.returncode in (0, 1), (cmd, p.stderr[-1500:])  # 1: a job that ended partial (--wait)
        assert "error" not in p.stderr.lower() or cmd.startswith("anyuser cancel"), (cmd, p.stderr[-1500:])
    shell.run("anyuser resume --robot realman_aidal")
    out = _python(shell, _block("scene = json.load(open(\"anyuser/demos/ai"))
    assert out.strip().splitlines()[-1] in ("completed", "partial")


def test_the_two_planes_chain_runs_as_pasted(shell):
    for cmd in _commands(_block("anyuser serve --robot realman_aidal --sc")):
        shell.run(cmd.replace("--port 8080", "--port 8093"))
    out = _python(shell, _block("stages = json.load(open(\"anyuser/demos/a"))
    assert out.split() == ["completed", "completed"], out
