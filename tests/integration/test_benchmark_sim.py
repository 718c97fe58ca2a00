"""Five benchmark tasks in SAPIEN: floor tasks on the AIDAL, table tasks on the iiwa, scored."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.sim


def test_five_tasks_run_on_the_sapien_robots_and_are_scored(tmp_path):
    from anyuser.benchmark import BenchConfig, run_benchmark
    from anyuser.benchmark.tasks import from_sample
    from anyuser.dataset import generate, load

    data = tmp_path / "hs"
    generate(data, 12, seed=4242, workers=1, image_size=64, split="test")
    samples = load(data, "test").samples
    # two table tasks and three floor tasks, from the front of the split
    tables = [s for s in samples if s.scene["category"] == "tabletop"][:2]
    floors = [s for s in samples if s.scene["category"] != "tabletop"][:3]
    assert len(tables) == 2 and len(floors) == 3
    done: dict[str, dict] = {}
    for i, s in enumerate(tables + floors):
        cfg = BenchConfig(str(data), str(tmp_path / f"run{i}"), n=None, robot="auto", mode="closed_loop")
        # one task per run folder: run the whole split's selection down to this sample
        from anyuser.benchmark.runner import Lane, run_task

        row = run_task(from_sample(s), Lane(cfg, load(data, "test")), cfg)
        done[s.id] = row
    for s in tables + floors:
        row = done[s.id]
        assert "error" not in row, row.get("error")
        assert row["n_segments"] >= 1 and row["segments"], row
        assert row["status"] in ("completed", "partial")
        for seg in row["segments"]:
            assert isinstance(seg["success"], bool) and isinstance(seg["adherent"], bool)
        # the robot really moved where the task is: its first executed point (its tool's) is the
        # start pose; the AIDAL's mop leads its base by 0.6 m, and where the base does not fit
        # behind the start it stands on it, the mop that much further on
        t = from_sample(s)
        x0, y0 = row["executed_xy"][0]
        near = 0.05 if s in tables else 0.65
        assert np.hypot(x0 - t.start[0], y0 - t.start[1]) < near, (s.id, (x0, y0), t.start)
    # and the run command over the same split writes its summary
    res = run_benchmark(BenchConfig(str(data), str(tmp_path / "all"), n=2, robot="auto"))
    assert res["n_tasks"] == 2 and res["tasks_per_min"] > 0
