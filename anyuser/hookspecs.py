"""The hooks a plugin may implement. Every hook takes one typed ``register`` callback."""

from __future__ import annotations

from collections.abc import Callable

import pluggy

from anyuser.specs import EncoderSpec, MacroSpec, RobotSpec

PROJECT = "anyuser"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def anyuser_register_robots(register: Callable[[RobotSpec], None]) -> None:
    """Call ``register(RobotSpec(...))`` once for each robot type the plugin provides."""


@hookspec
def anyuser_register_macros(register: Callable[[MacroSpec], None]) -> None:
    """Call ``register(MacroSpec(...))`` once for each macro token the plugin provides."""


@hookspec
def anyuser_register_encoders(register: Callable[[EncoderSpec], None]) -> None:
    """Call ``register(EncoderSpec(...))`` once for each encoder the plugin provides."""
