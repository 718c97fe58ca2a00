"""Hand-written mutants of the core and the robot plugins, each a small plausible fault: the suite
must fail on every one.

Each mutant is applied to a copy of ``anyuser/`` (the working tree is never touched), and the tests
that should catch it run against that copy (``PYTHONPATH``). Prints killed / survived per module and
exits 1 when one survives: a fault the project would not notice. ``make mutants`` runs it.

    python scripts/mutants.py            # all of them
    python scripts/mutants.py -k journal # those whose name has "journal"
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
AIDAL = "plugins/robots/realman_aidal/anyuser_robot_realman_aidal"
AIDAL_TABLE_TESTS = "plugins/robots/realman_aidal/tests/test_aidal_table.py"


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str  # under the repository root
    old: str
    new: str
    tests: tuple[str, ...]  # the tests that must fail on it


MUTANTS = (
    Mutant("ftcr and ftspar swapped", "anyuser/benchmark/metrics.py",
           '_TASK_RATE = {"ftcr": "ftc", "ftspar": "ftspa",',
           '_TASK_RATE = {"ftcr": "ftspa", "ftspar": "ftc",',
           ("tests/unit/test_fault_catchers.py", "tests/unit/test_bench_metrics.py")),
    Mutant("a turn's angle back in success", "anyuser/benchmark/metrics.py",
           "    s.success = not s.reason\n    # a turn's angle",
           "    s.success = not s.reason and not (s.heading_error_deg or 0) > th.heading_tol_deg\n"
           "    # a turn's angle",
           ("tests/unit/test_bench_metrics.py",)),
    Mutant("journal commits not synced", "anyuser/service/journal.py",
           'db.execute("PRAGMA synchronous=FULL")', 'db.execute("PRAGMA synchronous=OFF")',
           ("tests/unit/test_fault_catchers.py",)),
    Mutant("origin host not checked", "anyuser/service/tablet/guard.py",
           'or (o.hostname or "").lower() not in self.allowed', "or False",
           ("tests/unit/test_fault_catchers.py",)),
    Mutant("token compared by prefix", "anyuser/service/tablet/guard.py",
           "if not hmac.compare_digest(given.encode(), self.token.encode()):",
           "if not given.startswith(self.token):", ("tests/unit/test_fault_catchers.py",)),
    Mutant("parse_job's size limit gone", "anyuser/wire/validate.py",
           "    if len(data) > MAX_JOB_BYTES:\n        raise JobError(f\"the job is",
           "    if False:\n        raise JobError(f\"the job is", ("tests/unit/test_fault_catchers.py",)),
    Mutant("no halt on cancel", "anyuser/execution/executor.py",
           '            status = "cancelled"\n            self.robot.halt()',
           '            status = "cancelled"', ("tests/unit/test_fault_catchers.py",)),
    Mutant("the short step blind", "anyuser/macro.py",
           "if check_obstacles and p.perception and along > 0 and \\",
           "if False and check_obstacles and p.perception and along > 0 and \\",
           ("tests/unit/test_executor.py",)),
    Mutant("the half turn to a goal just behind", "anyuser/macro.py",
           "if dist <= NEAR_M and abs(side) <= max(2 * tol_m, 0.2 * abs(along)) and along >= -BACK_M:",
           "if False:", ("tests/unit/test_executor.py",)),
    Mutant("the base, not the tool, along the drawing", "anyuser/macro.py",
           "    if closed and robot.ahead_m > 0:\n        return track_path(",
           "    if False:\n        return track_path(", ("tests/unit/test_tool_ahead.py",)),
    Mutant("a failed job leaves the robot moving", "anyuser/execution/executor.py",
           "            try:\n                self.robot.halt()\n            except Exception:",
           "            try:\n                pass\n            except Exception:",
           ("tests/unit/test_failure_halts.py",)),
    Mutant("a job may turn perception off", "anyuser/params.py",
           'if job_params.get("perception") is False and safe.perception:',
           "if False:", ("tests/unit/test_job.py",)),
    Mutant("a job may lower d_safety", "anyuser/params.py",
           "if isinstance(v, (int, float)) and v < floor:", "if False:", ("tests/unit/test_job.py",)),
    Mutant("a torn e-stop record read as none", "anyuser/service/latch.py",
           "            return dict(_UNKNOWN)", "            return None",
           ("tests/unit/test_estop_latch.py",)),
    Mutant("the e-stop latch not read at start", "anyuser/service/worker.py",
           'held = self.journal.get_state("estop") or self.latch.read()',
           'held = self.journal.get_state("estop")', ("tests/unit/test_estop_latch.py",)),
    Mutant("a job id may end in a newline", "anyuser/wire/messages.py",
           'JobId = Annotated[str, Meta(pattern=r"^[A-Za-z0-9._-]{1,128}\\Z")]',
           'JobId = Annotated[str, Meta(pattern=r"^[A-Za-z0-9._-]{1,128}$")]', ("tests/unit/test_job.py",)),
    Mutant("the photo never reaches the network", "anyuser/policy/learned.py",
           "            self.cls, self.patches = policy.vision(x)",
           "            self.cls, self.patches = (v * 0 for v in policy.vision(x))",
           ("tests/unit/test_model.py",)),
    Mutant("the kinematic robot's halt hook not polled", "anyuser/testing/kinematic.py",
           "        hook = self.halt_requested\n", "        hook = None\n",
           ("tests/unit/test_robot_contract.py",)),
    Mutant("the labels' band edges moved", "anyuser/policy/vocab.py",
           '"turn_p45": 45.0, "turn_n45": -45.0', '"turn_p45": 60.0, "turn_n45": -60.0',
           ("tests/unit/test_rules.py",)),
    Mutant("the free height under an object a stub's 0", "anyuser/sim/tabletop.py",
           "        return float(hit[0] + 0.001)", "        return 0.0",
           ("plugins/robots/kuka_iiwa/tests/test_kuka_iiwa.py",)),
    Mutant("the arms' refusal blind to the left arm", f"{AIDAL}/tablework.py",
           "        q = {**self._q, **{n: there[n] for n in ARM_JOINTS[\"r\"]}}",
           "        q = {**self._q, **there}", (AIDAL_TABLE_TESTS,)),
    Mutant("the left arm does not yield", f"{AIDAL}/arms.py",
           "        self.solver.solve(True)\n        self.robot.update_kinematics()\n"
           "        return self.q()\n\n\ndef yield_target",
           "        return self.q()\n\n\ndef yield_target", (AIDAL_TABLE_TESTS,)),
    Mutant("a half keeps out the whole image", "anyuser/policy/learned.py",
           "        out = area.intersection(halves[OPPOSITE[kept]])",
           "        out = shapely.box(0, 0, w, h)", ("tests/unit/test_constraint_grounding.py",)),
    Mutant("the side the words name is ignored", "anyuser/policy/learned.py",
           "        kept = side if side in halves else max(halves, key=score)",
           "        kept = max(halves, key=score)", ("tests/unit/test_constraint_grounding.py",)),
    Mutant("an area is decided with P_t", "anyuser/policy/learned.py",
           "        clear = (not context.obstacle_ahead and c is None) or segment.is_area",
           "        clear = not context.obstacle_ahead and c is None",
           ("tests/unit/test_model.py",)),
    Mutant("a negated side is kept", "anyuser/policy/sides.py",
           "            found.add(OPPOSITE[side] if negated else side)",
           "            found.add(side)", ("tests/unit/test_constraint_grounding.py",)),
)


def run(m: Mutant | None, python: str, tests: tuple[str, ...] = ()) -> tuple[bool, float, str]:
    """(killed, seconds, the tests' output tail): the mutant applied to a copy of the core, its
    tests run against it (``m`` None: the copy as it is, with ``tests``: the baseline)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="anyuser-mutant-") as tmp:
        work = Path(tmp)
        shutil.copytree(ROOT / "anyuser", work / "anyuser", ignore=shutil.ignore_patterns("__pycache__"))
        for name in ("tests", "examples", "plugins", "pyproject.toml"):  # (plugins: their tests)
            src = ROOT / name
            (shutil.copytree if src.is_dir() else shutil.copy)(src, work / name)
        if m is not None:
            target = work / m.path
            text = target.read_text()
            if text.count(m.old) != 1:
                raise SystemExit(f"mutant {m.name!r}: its text is not in {m.path} once (the code moved)")
            target.write_text(text.replace(m.old, m.new))
            tests = m.tests
        # the copy's core and plugins ahead of the installed (editable) ones
        paths = [work, *(d.parent for d in sorted(work.glob("plugins/*/*/pyproject.toml")))]
        p = subprocess.run([python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                           cwd=work, env={"PYTHONPATH": os.pathsep.join(map(str, paths)),
                                          "PATH": str(Path(python).parent),
                                          "HOME": str(Path.home())},
                           capture_output=True, text=True, timeout=900)
    return p.returncode != 0, time.perf_counter() - t0, (p.stdout + p.stderr)[-1500:]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", default="", help="only mutants whose name has this")
    args = ap.parse_args()
    chosen = [m for m in MUTANTS if args.k in m.name]
    # the same tests on the copy unmutated must pass: else a "kill" says nothing
    failed, dt, out = run(None, sys.executable, tuple(sorted({t for m in chosen for t in m.tests})))
    if failed:
        print(f"the tests fail on the unmutated copy ({dt:.1f} s):\n{out}")
        return 2
    print(f"baseline: the tests pass on the unmutated copy ({dt:.1f} s)")
    survived: list[Mutant] = []
    by_module: dict[str, list[int]] = {}
    for m in chosen:
        killed, dt, _ = run(m, sys.executable)
        by_module.setdefault(m.path, [0, 0])[0 if killed else 1] += 1
        print(f"{'killed  ' if killed else 'SURVIVED'} {m.name} ({m.path}; {dt:.1f} s)", flush=True)
        if not killed:
            survived.append(m)
    print("\nmodule: killed / survived")
    for path, (k, s) in sorted(by_module.items()):
        print(f"  {path}: {k} / {s}")
    print(f"{len(chosen) - len(survived)} of {len(chosen)} mutants killed")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
