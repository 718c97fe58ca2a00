"""What a benchmark run's settings put into each job: the ablations and the checks."""

from __future__ import annotations

import pytest

from anyuser.benchmark import BenchConfig
from anyuser.errors import ValidationError


def cfg(**kw):
    return BenchConfig("data", "out", **kw)


def test_ablations_become_the_jobs_params_and_policy_options():
    # paper mode is the paper's Algorithm 1: no detours
    assert cfg().job_params() == {"mode": "paper", "detours": False}
    no_p = cfg(ablate="perception", mode="closed_loop")
    assert no_p.job_params() == {"mode": "closed_loop", "detours": True, "perception": False}
    learned = cfg(policy="learned", policy_options={"prompt": "one"}, ablate="language")
    assert learned.job_policy_options() == {"prompt": "one", "ablate": "language"}
    assert learned.job_params() == {"mode": "paper", "detours": False}
    # the rules read neither the photo nor the words: nothing to ablate in their options
    assert cfg(ablate="image").job_policy_options() == {}


def test_an_action_resolution_sets_the_jobs_action_set_and_scales_the_robots_step():
    floor = {"d_step_m": 0.05}
    want = {"mode": "paper", "detours": False, "action_set": "coarse", "d_step_m": 0.1}
    assert cfg(actions="coarse").job_params(floor) == want
    assert cfg(actions="fine").job_params(floor)["d_step_m"] == 0.025
    assert cfg(actions="fine").job_params({"d_step_m": 0.02})["d_step_m"] == 0.01  # the table arm's
    assert cfg(actions="continuous").job_params(floor)["d_step_m"] == 0.05
    # base: the robot's own step, no override
    assert cfg().job_params(floor) == {"mode": "paper", "detours": False}
    # a user's own --param wins over the study's step
    assert cfg(actions="coarse", params={"d_step_m": 0.2}).job_params(floor)["d_step_m"] == 0.2


@pytest.mark.parametrize(("kw", "field"), [
    ({"ablate": "sketch"}, "ablate"),  # the rules decide from the sketch alone
    ({"ablate": "everything"}, "ablate"), ({"robot": "nao"}, "robot"), ({"mode": "fast"}, "mode"),
    ({"perturb": "people"}, "perturb"), ({"workers": 0}, "workers"), ({"shard": (2, 2)}, "shard")])
def test_bad_settings_are_refused_with_their_field(kw, field):
    with pytest.raises(ValidationError) as e:
        cfg(**kw).check()
    assert e.value.field == field and e.value.code == "invalid_value"


def test_each_worker_gets_its_share_of_the_cores_for_torch():
    # two workers on two cores each with torch's default thread per core ran the learned
    # lane 6x slower than one worker: a worker takes cores / workers threads, torch loaded or not
    import os
    import subprocess
    import sys

    code = ("import os, torch; from anyuser.benchmark.runner import share_cores; "
            "n = share_cores({w}); print(n, torch.get_num_threads(), os.environ['OMP_NUM_THREADS'])")
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    cores = os.cpu_count() or 1
    for w in (1, 2, 64):
        out = subprocess.run([sys.executable, "-c", code.format(w=w)], capture_output=True, text=True,
                             env=env, check=True).stdout.split()
        want = max(1, cores // w)
        assert out == [str(want), str(want), str(want)]
