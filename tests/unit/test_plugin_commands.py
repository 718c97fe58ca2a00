"""Plugins add ``anyuser`` subcommands through ``anyuser_register_commands``."""

from __future__ import annotations

import types

import pytest

import anyuser.plugins as plugins
from anyuser import CommandSpec, hookimpl
from anyuser.cli import main
from anyuser.errors import DuplicateNameError
from anyuser.plugins import Catalog, create_plugin_manager


def _plugin(name: str, command: str, calls: list) -> types.ModuleType:
    mod = types.ModuleType(name)

    def add(p):
        p.add_argument("--times", type=int, default=1)

    def run(args):
        calls.append(args.times)
        return 0

    @hookimpl
    def anyuser_register_commands(register):
        register(CommandSpec(command, "says hello", add, run))

    mod.anyuser_register_commands = anyuser_register_commands
    return mod


@pytest.fixture
def catalog_with(monkeypatch):
    def use(*mods: types.ModuleType) -> None:
        cat = Catalog(*create_plugin_manager(entry_points=False, plugins=[(m.__name__, m) for m in mods]))
        monkeypatch.setattr(plugins, "_default", cat)

    return use


def test_a_plugin_command_is_parsed_and_run(catalog_with, capsys):
    calls: list = []
    catalog_with(_plugin("hello_plugin", "hello", calls))
    assert main(["hello", "--times", "3"]) == 0
    assert calls == [3]
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "says hello (plugin hello_plugin)" in capsys.readouterr().out


def test_a_plugin_may_not_take_a_built_in_command(catalog_with, capsys):
    catalog_with(_plugin("greedy", "serve", []))
    assert main(["version"]) == 2
    err = capsys.readouterr().err
    assert "greedy" in err and "'serve'" in err and "built in" in err


def test_two_plugins_may_not_register_one_command():
    mods = [_plugin("one", "hello", []), _plugin("two", "hello", [])]
    with pytest.raises(DuplicateNameError, match="command 'hello' is registered twice"):
        Catalog(*create_plugin_manager(entry_points=False, plugins=[(m.__name__, m) for m in mods]))


def test_sim_ros2_is_registered_by_the_ros2_plugin():
    reg = Catalog.load().commands.get("sim-ros2")
    assert reg.distribution == "anyuser-robot-ros2"
