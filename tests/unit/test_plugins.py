from __future__ import annotations

import json
import subprocess
import sys
import types

import pytest

from anyuser import MacroSpec, RobotSpec, hookimpl
from anyuser.errors import DuplicateNameError, PluginError, UnknownNameError
from anyuser.plugins import Catalog, create_plugin_manager
from anyuser.registry import Registry

STANDARD = {"forward", "turn_p45", "turn_n45", "turn_p90", "turn_n90", "check_under", "cover_area"}


def _robot_plugin(name: str) -> types.SimpleNamespace:
    @hookimpl
    def anyuser_register_robots(register):
        register(RobotSpec(name, "test robot", lambda **kw: None, "mobile"))

    return types.SimpleNamespace(anyuser_register_robots=anyuser_register_robots)


def test_registry_raises_on_duplicate_and_unknown():
    r: Registry[int] = Registry("robot")
    r.add("a", 1)
    with pytest.raises(DuplicateNameError):
        r.add("a", 2)
    with pytest.raises(UnknownNameError) as e:
        r.get("b")
    assert e.value.known == ["a"] and "known: a" in e.value.message
    assert e.value.code == "unknown_robot"


def test_catalog_collects_with_provenance(make_catalog):
    cat = make_catalog(("mine", _robot_plugin("r1")))
    reg = cat.robots.get("r1")
    assert reg.plugin == "mine" and reg.spec.platform == "mobile"


def test_duplicate_across_plugins_raises(make_catalog):
    with pytest.raises(DuplicateNameError, match="r1"):
        make_catalog(("a", _robot_plugin("r1")), ("b", _robot_plugin("r1")))


def test_wrong_spec_type_raises(make_catalog):
    @hookimpl
    def anyuser_register_robots(register):
        register(MacroSpec("x", "not a robot", lambda: None))

    with pytest.raises(PluginError, match="RobotSpec"):
        make_catalog(("bad", types.SimpleNamespace(anyuser_register_robots=anyuser_register_robots)))


def test_entry_points_find_the_standard_macros(anyuser_catalog):
    assert STANDARD <= set(anyuser_catalog.macros.names())
    for name in STANDARD:
        reg = anyuser_catalog.macros.get(name)
        assert reg.distribution == "anyuser-macros-standard"
    assert "kinematic" in anyuser_catalog.robots
    assert anyuser_catalog.robot("kinematic").platform == "mobile"
    with pytest.raises(UnknownNameError, match="known: "):
        anyuser_catalog.macro("fly")


def test_environment_switches():
    pm, infos = create_plugin_manager(env={"ANYUSER_DISABLE_PLUGINS": "macros_standard"})
    assert "macros_standard" not in infos and "kinematic" in infos
    pm, infos = create_plugin_manager(env={"ANYUSER_LOAD_PLUGINS": "anyuser-macros-standard"})
    assert set(infos) == {"macros_standard"}
    assert Catalog(pm, infos).robots.names() == []
    pm, infos = create_plugin_manager(env={"ANYUSER_LOAD_PLUGINS": ""})
    assert infos == {}
    with pytest.raises(PluginError, match="unknown plugins: nope"):
        create_plugin_manager(env={"ANYUSER_LOAD_PLUGINS": "nope"})


def test_plugins_cli_is_light_and_complete():
    code = ("import sys, json, io, contextlib\n"
            "from anyuser.cli import main\n"
            "buf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf): rc = main(['plugins', '--json'])\n"
            "heavy = sorted(m for m in ('torch', 'sapien', 'placo', 'pinocchio') if m in sys.modules)\n"
            "print(json.dumps({'rc': rc, 'heavy': heavy, 'out': json.loads(buf.getvalue())}))\n")
    out = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout)
    assert out["rc"] == 0 and out["heavy"] == []
    rows = out["out"]["plugins"]
    macros = {r["name"]: r for r in rows if r["family"] == "macro"}
    assert STANDARD <= set(macros)
    assert {macros[m]["distribution"] for m in STANDARD} == {"anyuser-macros-standard"}
    robot = next(r for r in rows if r["name"] == "kinematic")
    assert {"platform", "urdf_path", "version"} <= set(robot)


def test_a_misspelled_hook_is_refused_by_name():
    marked = types.ModuleType("typo_marked")

    @hookimpl
    def anyuser_register_robot(register):  # the hook is anyuser_register_robots
        pass

    marked.anyuser_register_robot = anyuser_register_robot
    with pytest.raises(PluginError, match=r"anyuser_register_robot.*anyuser_register_robots") as exc:
        create_plugin_manager(entry_points=False, plugins=[("typo_marked", marked)])
    assert exc.value.field == "typo_marked"
    unmarked = types.ModuleType("typo_unmarked")
    unmarked.anyuser_register_macro = lambda register: None
    with pytest.raises(PluginError, match=r"typo_unmarked.*anyuser_register_macro\(\), which is no hook"):
        create_plugin_manager(entry_points=False, plugins=[("typo_unmarked", unmarked)])
    forgot = types.ModuleType("no_marker")
    forgot.anyuser_register_macros = lambda register: None
    with pytest.raises(PluginError, match=r"without @anyuser\.hookimpl"):
        create_plugin_manager(entry_points=False, plugins=[("no_marker", forgot)])


def test_tracing_logs_each_hook_call(caplog, monkeypatch):
    pm, infos = create_plugin_manager()
    monkeypatch.setenv("ANYUSER_TRACE_PLUGINS", "1")
    with caplog.at_level("WARNING", logger="anyuser.plugins"):
        Catalog(pm, infos)
    said = [r.getMessage() for r in caplog.records]
    assert any(m.startswith("plugin hook: macros_standard.anyuser_register_macros(register) registered")
               and "cover_area" in m for m in said), said
    monkeypatch.setenv("ANYUSER_TRACE_PLUGINS", "0")
    caplog.clear()
    Catalog(pm, infos)
    assert not caplog.records
