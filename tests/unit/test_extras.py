"""A feature whose optional dependency is missing says which extra brings it (the core itself
needs neither torch nor SAPIEN: tests/e2e/test_dist.py installs it without them)."""

from __future__ import annotations

import sys

import pytest

from anyuser.errors import AnyuserError, MissingExtraError, require


def test_require_names_the_extra():
    with pytest.raises(MissingExtraError, match=r"pip install 'anyuser\[extra_x\]'") as exc:
        require("no_such_module_for_anyuser", extra="extra_x", what="a feature")
    assert isinstance(exc.value, AnyuserError) and exc.value.code == "missing_extra"
    assert exc.value.extra == "extra_x" and exc.value.module == "no_such_module_for_anyuser"
    assert require("math", extra="none", what="sums") is sys.modules["math"]


def test_the_learned_policy_without_torch_names_anyuser_learned(monkeypatch, tmp_path):
    from anyuser.policy.base import get_policy

    monkeypatch.setitem(sys.modules, "torch", None)  # as if it were not installed
    with pytest.raises(MissingExtraError, match=r"the learned policy needs torch.*anyuser\[learned\]"):
        get_policy("learned", checkpoint=str(tmp_path / "never-loaded.pt"))


def test_a_sapien_world_without_sapien_names_anyuser_sim(monkeypatch):
    from anyuser.sim.world import SimWorld

    monkeypatch.setitem(sys.modules, "sapien", None)
    with pytest.raises(MissingExtraError, match=r"anyuser\[sim\]"):
        SimWorld()


@pytest.mark.parametrize("argv", [["model", "train", "--data", "x", "--out", "y"],
                                  ["model", "pretrain-vision", "--data", "x", "--out", "y"],
                                  ["model", "export", "x.pt", "--out", "y.pt"]])
def test_training_commands_without_torch_name_anyuser_learned(monkeypatch, capsys, argv):
    # (issue 24) they failed with a bare ModuleNotFoundError deep inside the training code
    from anyuser.cli import main

    monkeypatch.setitem(sys.modules, "torch", None)
    assert main(argv) != 0
    err = capsys.readouterr().err
    assert "anyuser[learned]" in err and "Traceback" not in err
