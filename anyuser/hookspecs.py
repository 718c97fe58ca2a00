"""The hooks a plugin may implement. Every hook takes one typed ``register`` callback."""

from __future__ import annotations

from collections.abc import Callable

import pluggy

from anyuser.specs import CommandSpec, EncoderSpec, MacroSpec, RobotSpec

PROJECT = "anyuser"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

RegisterRobot = Callable[[RobotSpec], None]
RegisterMacro = Callable[[MacroSpec], None]
RegisterEncoder = Callable[[EncoderSpec], None]
RegisterCommand = Callable[[CommandSpec], None]


@hookspec
def anyuser_register_robots(register: RegisterRobot) -> None:
    """Call ``register(RobotSpec(...))`` once for each robot type the plugin provides."""


@hookspec
def anyuser_register_macros(register: RegisterMacro) -> None:
    """Call ``register(MacroSpec(...))`` once for each macro token the plugin provides."""


@hookspec
def anyuser_register_encoders(register: RegisterEncoder) -> None:
    """Call ``register(EncoderSpec(...))`` once for each encoder the plugin provides."""


@hookspec
def anyuser_register_commands(register: RegisterCommand) -> None:
    """Call ``register(CommandSpec(...))`` once for each ``anyuser`` subcommand the plugin adds."""
