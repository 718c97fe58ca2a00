"""``anyuser benchmark``: a 20-task kinematic run through the CLI, resume, shards and merge, a
report from two runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e
EXE = [sys.executable, "-m", "anyuser"]


@pytest.fixture(scope="module")
def testset(tmp_path_factory):
    from anyuser.dataset import generate

    root = tmp_path_factory.mktemp("bench") / "hs-test"
    generate(root, 24, seed=909, workers=1, image_size=64, split="test")
    return root


def bench(*args: str) -> dict:
    p = subprocess.run([*EXE, "benchmark", *args, "--json"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


def kinematic(data: Path, out: Path, n: int, *extra: str) -> dict:
    """``benchmark run`` of the first ``n`` tasks on the kinematic lane into ``out``."""
    return bench("run", "--data", str(data), "--n", str(n), "--robot", "kinematic", *extra, "--out", str(out))


def test_a_kinematic_run_scores_every_task_and_resumes(testset, tmp_path):
    out = tmp_path / "run"
    res = kinematic(testset, out, 20, "--mode", "closed_loop")
    assert res["n_tasks"] == 20 and res["policy"] == "rules" and res["robot"] == "kinematic"
    for rate in ("sssr", "ssspar", "ftcr", "ftspar", "ftcr_every_segment", "ftspar_every_segment"):
        assert set(res[rate]) == {"short", "medium", "long", "all"}
        assert 0.0 <= res[rate]["all"] <= 1.0
    # the paper's FTSPAR is FTCR within the band; every segment right is stricter than FTCR
    assert res["ftspar"]["all"] <= res["ftcr"]["all"]
    assert res["ftcr_every_segment"]["all"] <= res["ftcr"]["all"]
    assert res["ftcr_every_segment"]["all"] <= res["sssr"]["all"] or res["sssr"]["all"] == 1.0
    assert res["detours"]["n"] >= 0 and res["refused"]["share"] == 0.0
    assert res["tasks_per_min"] > 0 and 0.0 < res["macro_accuracy"] <= 1.0
    # what of the split no lane runs is said, with why (sweeps on tables in rooms)
    from anyuser.dataset import load

    tops = sum(1 for s in load(testset, "test").samples if s.scene.get("top"))
    assert (res["left_out"] or {"n": 0})["n"] == tops
    assert sum(v["count"] for v in res["failure_modes"].values()) == sum(res["failure_reasons"].values())
    rows = [json.loads(x) for x in (out / "tasks.jsonl").read_text().splitlines()]
    assert len(rows) == 20 and len({r["id"] for r in rows}) == 20
    # a killed run: the last line cut short and two tasks lost; the rerun does only those
    lines = (out / "tasks.jsonl").read_text().splitlines()
    (out / "tasks.jsonl").write_text("\n".join(lines[:18]) + "\n" + lines[18][:40])
    again = kinematic(testset, out, 20, "--mode", "closed_loop")
    assert again["n_tasks"] == 20 and again["sssr"] == res["sssr"]
    rows = [r for r in (json.loads(x) for x in _good(out / "tasks.jsonl"))]
    assert len({r["id"] for r in rows}) == 20
    # the same folder with other settings is refused, not mixed
    p = subprocess.run(
        [
            *EXE,
            "benchmark",
            "run",
            "--data",
            str(testset),
            "--robot",
            "kinematic",
            "--mode",
            "paper",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode != 0 and "run_mismatch" in p.stderr


def _good(path: Path) -> list[str]:
    out = []
    for x in path.read_text().splitlines():
        try:
            json.loads(x)
        except json.JSONDecodeError:
            continue
        out.append(x)
    return out


def test_an_unseen_obstacle_run_reports_uoms(testset, tmp_path):
    res = kinematic(testset, tmp_path / "u", 10, "--mode", "closed_loop", "--perturb", "obstacles")
    u = res["uoms"]
    paths = [json.loads(x) for x in (tmp_path / "u" / "tasks.jsonl").read_text().splitlines()]
    perturbed = [r for r in paths if r.get("uoms")]
    assert u["n"] == len(perturbed) > 0 and 0.0 <= u["uoms"] <= 1.0
    for r in perturbed:
        assert r["uoms"]["ok"] == (r["uoms"]["seen"] and r["uoms"]["measured"] and not r["uoms"]["ran_into"])
    # the obstacle is where the task says, every run: the same task meets the same one
    again = kinematic(testset, tmp_path / "u2", 10, "--mode", "closed_loop", "--perturb", "obstacles")
    assert again["uoms"] == u


def test_shards_merge_into_the_whole_run_and_two_runs_make_a_report(testset, tmp_path):
    # two worker processes, and two shards run one after the other: the same tasks, the same rates
    whole = kinematic(testset, tmp_path / "w", 12, "--workers", "2")
    for i in range(2):
        kinematic(testset, tmp_path / f"s{i}", 12, "--shard", f"{i}/2")
    merged = bench("merge", str(tmp_path / "s0"), str(tmp_path / "s1"), "--out", str(tmp_path / "m"))
    assert merged["n_tasks"] == 12
    for rate in ("sssr", "ssspar", "ftcr", "ftspar"):
        assert merged[rate] == whole[rate]
    kinematic(testset, tmp_path / "c", 12, "--mode", "closed_loop")
    rep = bench("report", str(tmp_path / "w"), str(tmp_path / "c"), "--out", str(tmp_path / "rep"))
    for key in (
        "n_tasks",
        "policy",
        "mode",
        "sssr",
        "ssspar",
        "ftcr",
        "ftspar",
        "macro_accuracy",
        "per_scene",
        "failure_modes",
        "uoms",
        "tasks_per_min",
    ):
        assert key in rep
    assert [r["mode"] for r in rep["runs"]] == ["paper", "closed_loop"]
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "Table I" in md and "| w | rules | kinematic | paper | base | – | zero | 12 |" in md
    assert (tmp_path / "rep" / "overall.png").stat().st_size > 5000
    worst = [f for f in rep["figures"] if "worst-" in f]
    assert worst and all(Path(f).stat().st_size > 5000 for f in worst)
    # the worst five of each run, run again into rerun recordings
    rrd = [Path(f) for f in rep["figures"] if f.endswith(".rrd")]
    assert len(rrd) == 10 and all(f.stat().st_size > 1000 for f in rrd)
    assert {f.name.split("-", 1)[0] for f in rrd} == {"w", "c"} and "rerun recordings" in md


def test_action_resolutions_answer_in_their_own_tokens(testset, tmp_path):
    from anyuser.plugins import get_catalog

    for actions in ("coarse", "fine", "continuous"):
        res = kinematic(testset, tmp_path / actions, 8, "--actions", actions)
        assert res["n_tasks"] == 8
        rows = [json.loads(x) for x in (tmp_path / actions / "tasks.jsonl").read_text().splitlines()]
        used = {s["macro"] for r in rows for s in r["segments"]} - {"none"}
        assert used and used <= set(get_catalog().action_set(actions).tokens), (actions, used)
        conf = json.loads((tmp_path / actions / "config.json").read_text())
        assert conf["actions"] == actions
    p = subprocess.run([*EXE, "benchmark", "run", "--data", str(testset), "--robot", "kinematic",
                        "--actions", "ultra", "--out", str(tmp_path / "x")], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode != 0 and "unknown_action_set" in p.stderr
