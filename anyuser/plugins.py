"""Plugin discovery (entry points, group ``anyuser``) and the typed getters callers use.

Callers never touch ``pm.hook``: they ask :func:`get_robots`, :func:`get_macros` or
:func:`get_encoders`, which return registries that raise on unknown names.
"""

from __future__ import annotations

import importlib.metadata as md
import logging
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import pluggy

from anyuser import hookspecs
from anyuser.errors import DuplicateNameError, PluginError, UnknownNameError
from anyuser.registry import Registry
from anyuser.specs import ActionSet, CommandSpec, EncoderSpec, MacroSpec, Registration, RobotSpec, SpecT

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "anyuser"
LOAD_ENV = "ANYUSER_LOAD_PLUGINS"
DISABLE_ENV = "ANYUSER_DISABLE_PLUGINS"
TRACE_ENV = "ANYUSER_TRACE_PLUGINS"  # "1": log each hook call and what it returned


@dataclass(frozen=True)
class PluginInfo:
    """A loaded plugin: its entry-point name and the distribution that ships it."""

    name: str
    distribution: str
    version: str


def _split(value: str | None) -> set[str] | None:
    if value is None:
        return None
    return {part.strip() for part in value.split(",") if part.strip()}


def _entry_points() -> list[md.EntryPoint]:
    return sorted(md.entry_points(group=ENTRY_POINT_GROUP), key=lambda ep: ep.name)


def create_plugin_manager(
    *,
    entry_points: bool = True,
    plugins: Iterable[tuple[str, object]] = (),
    env: Mapping[str, str] | None = None,
) -> tuple[pluggy.PluginManager, dict[str, PluginInfo]]:
    """Build a fresh plugin manager.

    Args:
        entry_points: Load plugins advertised in entry-point group ``anyuser``.
        plugins: Extra ``(name, module_or_object)`` plugins to register (tests, scripts).
        env: Environment to read ``ANYUSER_LOAD_PLUGINS`` / ``ANYUSER_DISABLE_PLUGINS`` from.

    Returns:
        The manager and, per plugin name, where it came from.

    Raises:
        PluginError: A plugin failed to import, or ``ANYUSER_LOAD_PLUGINS`` names an
            unknown plugin.
    """
    env = os.environ if env is None else env
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    infos: dict[str, PluginInfo] = {}
    if entry_points:
        wanted = _split(env.get(LOAD_ENV))
        disabled = _split(env.get(DISABLE_ENV)) or set()
        eps = _entry_points()
        if wanted is not None:
            available = {ep.name for ep in eps} | {ep.dist.name for ep in eps if ep.dist}
            missing = sorted(wanted - available)
            if missing:
                raise PluginError(
                    f"{LOAD_ENV} names unknown plugins: {', '.join(missing)}; "
                    f"installed: {', '.join(sorted(available)) or '(none)'}",
                    field=LOAD_ENV,
                )
        for ep in eps:
            dist = ep.dist.name if ep.dist else "?"
            version = ep.dist.version if ep.dist else "?"
            names = {ep.name, dist}
            if (wanted is not None and not names & wanted) or names & disabled:
                log.debug("plugin %s skipped by environment", ep.name)
                continue
            try:
                module = ep.load()
            except Exception as exc:  # a broken third-party plugin must say who it is
                raise PluginError(
                    f"plugin {ep.name!r} from {dist} {version} failed to load: {exc}",
                    field=ep.name,
                ) from exc
            _register(pm, module, ep.name, f"{dist} {version}")
            infos[ep.name] = PluginInfo(ep.name, dist, version)
    for name, obj in plugins:
        _register(pm, obj, name, "this process")
        infos[name] = PluginInfo(name, "(registered in process)", "")
    _check_pending(pm)
    return pm, infos


def _check_pending(pm: pluggy.PluginManager) -> None:
    """Every ``anyuser_*`` function a plugin defines implements a hook: a misspelled one
    (marked ``@hookimpl`` or not) would register nothing, silently."""
    known = sorted(n for n in dir(hookspecs) if n.startswith(f"{hookspecs.PROJECT}_"))
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"{exc}; the hooks are: {', '.join(known)}",
                          field=getattr(exc.plugin, "__name__", None) or pm.get_name(exc.plugin)) from None
    for _, plugin in pm.list_name_plugin():
        for attr in dir(plugin):
            if not attr.startswith(f"{hookspecs.PROJECT}_") or not callable(getattr(plugin, attr, None)):
                continue
            name = pm.get_name(plugin)
            if attr not in known:
                raise PluginError(f"plugin {name!r} defines {attr}(), which is no hook; the hooks are: "
                                  f"{', '.join(known)}", field=name)
            if pm.parse_hookimpl_opts(plugin, attr) is None:
                raise PluginError(f"plugin {name!r} defines {attr}() without @anyuser.hookimpl: "
                                  "it would be called never", field=name)


def _register(pm: pluggy.PluginManager, obj: object, name: str, origin: str) -> None:
    # pluggy says ValueError for a plugin name (or module) registered twice: two
    # distributions advertising the same entry-point name. Say which, in our hierarchy.
    try:
        pm.register(obj, name=name)
    except ValueError as exc:
        raise DuplicateNameError(f"plugin {name!r} (from {origin}) is registered twice: {exc}",
                                 field=name) from None


class Catalog:
    """Everything the loaded plugins registered, collected once.

    Args:
        pm: A plugin manager from :func:`create_plugin_manager`.
        infos: Provenance per plugin name.
    """

    def __init__(self, pm: pluggy.PluginManager, infos: Mapping[str, PluginInfo]):
        self.pm = pm
        self.infos = dict(infos)
        self.robots: Registry[Registration[RobotSpec]] = self._collect(
            "robot", pm.hook.anyuser_register_robots, RobotSpec)
        self.macros: Registry[Registration[MacroSpec]] = self._collect(
            "macro", pm.hook.anyuser_register_macros, MacroSpec)
        self.encoders: Registry[Registration[EncoderSpec]] = self._collect(
            "encoder", pm.hook.anyuser_register_encoders, EncoderSpec)
        self.commands: Registry[Registration[CommandSpec]] = self._collect(
            "command", pm.hook.anyuser_register_commands, CommandSpec)

    @classmethod
    def load(cls, **kwargs: Any) -> Catalog:
        """Create a plugin manager (see :func:`create_plugin_manager`) and collect it."""
        return cls(*create_plugin_manager(**kwargs))

    def _collect(self, family: str, hook: Any, spec_type: type[SpecT]) -> Registry[Registration[SpecT]]:
        registry: Registry[Registration[SpecT]] = Registry(family)
        trace = os.environ.get(TRACE_ENV, "") not in ("", "0")
        # Calling each implementation ourselves tells us which plugin registered what.
        for impl in reversed(hook.get_hookimpls()):
            info: PluginInfo = self.infos.get(impl.plugin_name, PluginInfo(impl.plugin_name, "?", "?"))

            def register(spec: Any, _info: PluginInfo = info) -> None:
                if not isinstance(spec, spec_type):
                    raise PluginError(
                        f"plugin {_info.name!r} registered a {type(spec).__name__} "
                        f"where a {spec_type.__name__} was expected",
                        field=_info.name,
                    )
                registry.add(spec.name, Registration(spec, _info.name, _info.distribution,
                                                     _info.version), origin=_info.name)

            before = set(registry.names()) if trace else set()
            impl.function(register=register)
            if trace:  # a warning: only the CLI shows warnings by default
                new = sorted(set(registry.names()) - before)
                log.warning("plugin hook: %s.%s(register) registered %d %s: %s", impl.plugin_name, hook.name,
                            len(new), family, ", ".join(new) or "(none)")
        return registry

    def robot(self, name: str) -> RobotSpec:
        """The robot spec called ``name``."""
        return self.robots.get(name).spec

    def macro(self, name: str) -> MacroSpec:
        """The macro spec called ``name``."""
        return self.macros.get(name).spec

    def turns(self, action_set: str = "base") -> dict[str, float]:
        """The admissible discrete heading changes of an action resolution: turn angle (deg)
        per macro of category ``path`` or ``turn`` in it (what
        :attr:`anyuser.macro.MacroContext.turns` carries)."""
        return dict(self.action_set(action_set).turns)

    def action_set_names(self) -> list[str]:
        """The action resolutions some macro names, sorted."""
        return sorted({a for _, r in self.macros.items() for a in r.spec.action_sets})

    def action_set(self, name: str = "base") -> ActionSet:
        """The macros of one action resolution (``base``, ``coarse``, ``fine``, ``continuous``).

        Raises:
            UnknownNameError: No macro names it (code ``unknown_action_set``, the known ones listed).
        """
        if name not in (known := self.action_set_names()):
            raise UnknownNameError(f"unknown action set {name!r}; known: {', '.join(known) or '(none)'}",
                                   known=known, code="unknown_action_set", field="params.action_set")
        specs = [r.spec for _, r in self.macros.items() if name in r.spec.action_sets]
        turns = {s.name: s.turn_deg for s in specs if s.category in ("path", "turn") and not s.regressed}
        regressed = next((s.name for s in specs if s.regressed), None)
        return ActionSet(name, tuple(s.name for s in specs), turns, regressed)

    def encoders_of(self, kind: str | None = None) -> Registry[Registration[EncoderSpec]]:
        """Encoders, optionally only those of one kind."""
        if kind is None:
            return self.encoders
        sub: Registry[Registration[EncoderSpec]] = Registry("encoder")
        for name, reg in self.encoders.items():
            if reg.spec.kind == kind:
                sub.add(name, reg)
        return sub


_default: Catalog | None = None


def get_catalog() -> Catalog:
    """The process-wide catalog, loaded from entry points on first use."""
    global _default
    if _default is None:
        _default = Catalog.load()
    return _default


def reset_catalog() -> None:
    """Forget the process-wide catalog (after installing a plugin, in tests)."""
    global _default
    _default = None


def get_robots() -> Registry[Registration[RobotSpec]]:
    """All registered robots."""
    return get_catalog().robots


def get_macros() -> Registry[Registration[MacroSpec]]:
    """All registered macros."""
    return get_catalog().macros


def get_encoders(kind: str | None = None) -> Registry[Registration[EncoderSpec]]:
    """Registered encoders, optionally of one kind (``sketch``, ``vision``, ``text``)."""
    return get_catalog().encoders_of(kind)

