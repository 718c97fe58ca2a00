"""The public contract after the restructure: hookspecs documented and exercised, robot
options, optional abilities as protocols, macro colours and turns from the macro specs,
the deprecated ``anyuser.job`` alias, duplicate entry-point names, params derived once."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import sys
import types
from pathlib import Path

import pytest

from anyuser import CommandSpec, EncoderSpec, MacroSpec, RobotSpec, hookimpl, hookspecs
from anyuser.errors import DuplicateNameError, ValidationError
from anyuser.macro import nearest_turn
from anyuser.params import PARAM_RANGES, ExecutionParams
from anyuser.plugins import create_plugin_manager
from anyuser.policy.vocab import TURN_BIG_DEG, TURN_SMALL_DEG, VOCABULARY, turn_for
from anyuser.robot import HasCamera, HasHaltHook, HasScenery, HasToolFootprint, Robot

ROOT = Path(__file__).resolve().parents[2]
HOOKS = {n: f for n, f in inspect.getmembers(hookspecs, inspect.isfunction) if n.startswith("anyuser_")}
SPEC_OF = {"anyuser_register_robots": (RobotSpec("r", "d", lambda **kw: None, "mobile"), "robots"),
           "anyuser_register_macros": (MacroSpec("m", "d", lambda: None), "macros"),
           "anyuser_register_encoders": (EncoderSpec("e", "d", "text", lambda **kw: None, 8), "encoders"),
           "anyuser_register_commands": (CommandSpec("c", "d", lambda p: None, lambda a: 0), "commands")}


def test_every_hookspec_is_documented_and_exercised(make_catalog):
    assert set(HOOKS) == set(SPEC_OF), "a new hookspec needs a case here"
    docs = (ROOT / "examples" / "plugin_template" / "README.md").read_text() + \
        (ROOT / "docs" / "design.md").read_text()
    for name, fn in HOOKS.items():
        assert fn.__doc__ and "register(" in fn.__doc__, f"{name} has no docstring saying how to register"
        assert name in docs, f"{name} is not documented for plugin authors"
        assert list(inspect.signature(fn).parameters) == ["register"]
        spec, family = SPEC_OF[name]

        def impl(register, _spec=spec):
            register(_spec)

        plugin = types.SimpleNamespace(**{name: hookimpl(impl)})
        cat = make_catalog(("p", plugin))
        reg = getattr(cat, family).get(spec.name)
        assert reg.spec is spec and reg.plugin == "p"


def test_robot_options_are_declared_and_checked():
    made = {}
    spec = RobotSpec("r", "d", lambda **kw: made.update(kw) or "robot", "mobile",
                     options={"seed": "scene seed", "time_scale": "pacing"})
    assert spec.create(seed=3) == "robot" and made == {"seed": 3}
    with pytest.raises(ValidationError) as e:
        spec.create(sede=3)
    assert (e.value.code, e.value.field) == ("unknown_option", "options.sede")
    assert "seed, time_scale" in e.value.message

    def picky(**kw):
        raise ValueError("seed must be positive")

    with pytest.raises(ValidationError) as e:
        dataclasses.replace(spec, factory=picky).create(seed=-1)
    assert e.value.code == "invalid_option" and "seed must be positive" in e.value.message


def test_every_shipped_robot_takes_time_scale(anyuser_catalog):
    # the README offers --option time_scale=1 for every robot
    # (each translator's pacing is tested with the robot: test_planar_translator, the kinematic
    # robot's tests and the AIDAL's; here: every robot declares it, so create() accepts it)
    for name, reg in anyuser_catalog.robots.items():
        assert "time_scale" in reg.spec.options, name


def test_kinematic_robot_abilities_are_protocols(anyuser_catalog):
    robot = anyuser_catalog.robot("kinematic").create(boxes=[{"name": "b", "center_xy": [1, 0],
                                                              "size_xy": [0.2, 0.2]}])
    assert isinstance(robot, Robot) and isinstance(robot, HasScenery)
    assert not isinstance(robot, HasCamera) and not isinstance(robot, HasToolFootprint)
    assert [round(p.area, 3) for p in robot.scenery_footprints()] == [0.04]

    class Hooked:
        halt_requested = None

    assert isinstance(Hooked(), HasHaltHook) and not isinstance(object(), HasHaltHook)


def test_turns_come_from_the_macro_specs_and_agree_with_rule_r2(anyuser_catalog):
    turns = anyuser_catalog.turns()
    assert turns == {"forward": 0.0, "turn_p45": 45.0, "turn_n45": -45.0, "turn_p90": 90.0,
                     "turn_n90": -90.0}
    assert set(anyuser_catalog.action_set("base").tokens) == set(VOCABULARY)
    for token, deg in turns.items():
        assert turn_for(deg)[0] == token  # each registered angle lies in the band named after it
    for dpsi in [x / 4 for x in range(-720, 721)]:  # R2's bands are the nearest registered turn
        assert nearest_turn(dpsi, turns)[0] == turn_for(dpsi)[0], dpsi
    assert nearest_turn(TURN_BIG_DEG, turns)[0] == "turn_p90"
    assert nearest_turn(-TURN_SMALL_DEG, turns)[0] == "turn_n45"
    assert nearest_turn(10.0, {}) == ("forward", 0.0)


def test_macro_colours_come_from_the_specs(anyuser_catalog):
    from anyuser.viz.plots import macro_color

    for name, reg in anyuser_catalog.macros.items():
        assert reg.spec.color is not None and macro_color(name, anyuser_catalog) == reg.spec.color
    other = macro_color("not_a_macro", anyuser_catalog)
    assert other == macro_color("not_a_macro", anyuser_catalog) and other != macro_color("none")


def test_params_message_is_derived_from_execution_params():
    from anyuser.wire.messages import ParamsMsg

    assert set(ParamsMsg.__struct_fields__) == {f.name for f in dataclasses.fields(ExecutionParams)}
    assert set(PARAM_RANGES) < set(ParamsMsg.__struct_fields__)


def test_duplicate_entry_point_names_raise_our_error(monkeypatch):
    import importlib.metadata as md

    import anyuser.plugins as plugins

    mod = types.ModuleType("dup_plugin")
    ep = md.EntryPoint("twin", "dup_plugin", "anyuser")
    monkeypatch.setitem(sys.modules, "dup_plugin", mod)
    monkeypatch.setattr(plugins, "_entry_points", lambda: [ep, ep])
    with pytest.raises(DuplicateNameError, match="twin"):
        create_plugin_manager(env={})


def test_the_old_job_module_is_a_deprecated_alias():
    sys.modules.pop("anyuser.job", None)
    with pytest.warns(DeprecationWarning, match="anyuser.wire"):
        job = importlib.import_module("anyuser.job")
    import anyuser.wire as wire

    assert job.parse_job is wire.parse_job and job.Job is wire.Job


def test_no_module_outside_the_layering_contract():
    # every core module belongs to a layer of the import-linter contract in pyproject.toml
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]
    # (a package whose modules sit in several layers is named by them: execution.executor)
    layered = {m.strip().split(".")[0] for layer in cfg["layers"] for m in layer.replace("|", ":").split(":")}
    top = {p.stem if p.is_file() else p.name for p in (ROOT / "anyuser").iterdir()
           if (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists()))}
    top -= {"__init__", "__main__"}  # the package itself, python -m
    assert top <= layered, f"not in any layer: {sorted(top - layered)}"


def test_examples_are_found_as_package_data_and_unknown_ones_are_refused(tmp_path):
    from anyuser.demos import DEFAULT_EXAMPLES, example_dir, example_names

    assert set(DEFAULT_EXAMPLES) | {"living_room"} <= set(example_names())
    assert (example_dir("living_room") / "photo.png").is_file()
    assert example_dir(str(tmp_path)) == tmp_path
    with pytest.raises(ValidationError) as e:
        example_dir("no_such_example")
    assert e.value.code == "unknown_example" and "living_room" in e.value.message


def test_demo_refuses_a_scene_without_a_robot_and_a_robot_without_a_camera(tmp_path):
    import json

    from anyuser.demo import run_example

    (tmp_path / "scene.json").write_text(json.dumps({"text": "no robot"}))
    with pytest.raises(ValidationError, match="names no robot"):
        run_example(tmp_path, tmp_path / "out")
    (tmp_path / "scene.json").write_text(json.dumps({"robot": "kinematic", "sketch_world": {"strokes": []}}))
    with pytest.raises(ValidationError) as e:
        run_example(tmp_path, tmp_path / "out")
    assert e.value.code == "no_camera"


def test_every_error_class_lives_in_errors_py():
    import pkgutil

    import anyuser
    from anyuser.errors import AnyuserError

    skip = {"anyuser.job", "anyuser.__main__"}
    for m in pkgutil.walk_packages(anyuser.__path__, "anyuser."):
        if m.name in skip:
            continue
        mod = importlib.import_module(m.name)
        for obj in vars(mod).values():
            if isinstance(obj, type) and issubclass(obj, AnyuserError):
                assert obj.__module__ == "anyuser.errors", f"{obj.__qualname__} is in {obj.__module__}"
