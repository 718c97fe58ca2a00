"""Frozen specs that plugins register. Importing this module is cheap by design."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Generic, Literal, TypeVar

from anyuser.errors import ValidationError

PlatformKind = Literal["mobile", "arm"]
EncoderKind = Literal["sketch", "vision", "text"]
MacroCategory = Literal["path", "turn", "interaction", "area"]


def _frozen_mapping(value: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(value))


@dataclass(frozen=True)
class RobotSpec:
    """One robot type.

    Attributes:
        name: Registry name (``kuka_iiwa``).
        description: One line for ``anyuser plugins``.
        factory: ``factory(**options) -> Robot``; heavy imports (SAPIEN, placo) go inside it.
        platform: ``mobile`` (planar base) or ``arm`` (fixed manipulator).
        work_plane: ``floor`` or ``table``: the plane sketches are grounded on.
        tool_width_m: Width of the cleaning tool, used for coverage lane spacing.
        default_params: Overrides of :class:`anyuser.robot.ExecutionParams` fields.
        urdf_path: Absolute path of the robot's URDF, if it has one.
        cameras: Names of the cameras the robot serves photos from.
        options: The options a user may pass (``anyuser serve --option K=V``, a demo scene's
            ``robot_options``): name → one-line description. :meth:`create` refuses others.
    """

    name: str
    description: str
    factory: Callable[..., Any]
    platform: PlatformKind
    work_plane: Literal["floor", "table"] = "floor"
    tool_width_m: float = 0.30
    default_params: Mapping[str, Any] = field(default_factory=dict)
    urdf_path: str | None = None
    cameras: tuple[str, ...] = ()
    options: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "default_params", _frozen_mapping(self.default_params))
        object.__setattr__(self, "cameras", tuple(self.cameras))
        object.__setattr__(self, "options", _frozen_mapping(self.options))

    @property
    def execution_defaults(self) -> dict[str, Any]:
        """The robot's execution parameters over the paper's: ``tool_width_m``, then
        :attr:`default_params` (which may refine it)."""
        return {"tool_width_m": self.tool_width_m, **self.default_params}

    def create(self, **options: Any) -> Any:
        """Build the robot from user options, each checked against :attr:`options` first.

        Raises:
            ValidationError: An option this robot does not declare (code ``unknown_option``,
                the message lists the valid ones), or the factory rejected a value
                (code ``invalid_option``).
        """
        for key in options:
            if key not in self.options:
                valid = ", ".join(sorted(self.options)) or "(none)"
                raise ValidationError(f"robot {self.name!r} has no option {key!r}; valid: {valid}",
                                      code="unknown_option", field=f"options.{key}")
        try:
            return self.factory(**options)
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"robot {self.name!r}: {exc}", code="invalid_option",
                                  field="options") from exc


@dataclass(frozen=True)
class MacroSpec:
    """One macro-action token of the policy vocabulary.

    Attributes:
        name: The token (``forward``, ``turn_p45``, ...).
        description: One line.
        factory: ``factory() -> Macro``.
        category: ``path``, ``turn``, ``interaction`` or ``area``.
        turn_deg: Signed discrete rotation the macro starts with (0 for non-turns). The
            macros of category ``path`` and ``turn`` are the robot's admissible headings
            changes (``MacroContext.turns``).
        color: RGB the macro is drawn in (overlays, plots, recordings, the tablet); None:
            a stable colour derived from the name.
        action_sets: The action resolutions (:class:`ActionSet`) the token belongs to: the
            paper's ``base`` (0°, ±45°, ±90°) unless the plugin says otherwise. A plugin adds
            a resolution by naming it here on its tokens.
        regressed: A turn whose angle is not fixed but regressed per segment (the policy's
            ``Decision.yaw_deg``): the ``continuous`` resolution. ``turn_deg`` is then unused.
    """

    name: str
    description: str
    factory: Callable[[], Any]
    category: MacroCategory = "path"
    turn_deg: float = 0.0
    color: tuple[int, int, int] | None = None
    action_sets: tuple[str, ...] = ("base",)
    regressed: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "action_sets", tuple(self.action_sets))
        if self.regressed and self.category != "turn":
            raise ValidationError(f"macro {self.name!r}: only a turn can be regressed",
                                  code="invalid_value", field="regressed")


@dataclass(frozen=True)
class ActionSet:
    """The tokens of one action resolution: what a policy may answer and what the robot's
    turns are (the paper's action-resolution study: ``base``, ``coarse``, ``fine``,
    ``continuous``). Built by :meth:`anyuser.plugins.Catalog.action_set` from the macros
    that name it.

    Attributes:
        name: The resolution's name.
        tokens: Every token in it, interactions and areas included.
        turns: The discrete heading changes (deg) of its ``path`` and ``turn`` tokens
            (``forward``: 0).
        regressed: Its regressed turn's token (any angle), or None.
    """

    name: str
    tokens: tuple[str, ...]
    turns: Mapping[str, float]
    regressed: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "tokens", tuple(self.tokens))
        object.__setattr__(self, "turns", _frozen_mapping(self.turns))

    @property
    def smallest_turn_deg(self) -> float | None:
        """The smallest non-zero discrete turn, None when there is none."""
        angles = [abs(a) for a in self.turns.values() if abs(a) > 1e-6]
        return min(angles) if angles else None

    def nearest(self, dpsi_deg: float) -> tuple[str, float]:
        """The admissible heading change for ``dpsi_deg``: (token, angle in degrees).

        A regressed turn takes the angle itself (``forward`` only for no change at all).
        Otherwise the nearest discrete angle; a tie goes to the larger one, so with the
        paper's 0°/±45°/±90° this is rule R2's bands exactly (67.5° is a 90° turn)."""
        if self.regressed is not None:
            if abs(dpsi_deg) < 1e-9 and "forward" in self.turns:
                return "forward", 0.0
            return self.regressed, float(dpsi_deg)
        if not self.turns:
            return "forward", 0.0
        token = min(self.turns, key=lambda t: (abs(dpsi_deg - self.turns[t]), -abs(self.turns[t])))
        return token, float(self.turns[token])

    def band_edges_deg(self) -> list[float]:
        """Where :meth:`nearest` changes its answer: the midpoints between admissible angles
        (rule R2's band edges for the base set: ±22.5°, ±67.5°), ascending."""
        angles = sorted(set(self.turns.values()))
        return [(a + b) / 2 for a, b in itertools.pairwise(angles)]

    def confidence(self, dpsi_deg: float) -> float:
        """How far ``dpsi_deg`` lies from the edge of its band: 0.5 on an edge (the midpoint
        between two admissible angles) up to 1 half the smallest gap away (rule R2's
        confidence for the base set; a regressed turn has no bands: 1)."""
        angles = sorted(set(self.turns.values()))
        if self.regressed is not None or len(angles) < 2:
            return 1.0
        pairs = list(itertools.pairwise(angles))
        edges = self.band_edges_deg()
        scale = min(b - a for a, b in pairs) / 2
        margin = min(abs(dpsi_deg - e) for e in edges)
        return 0.5 + 0.5 * min(1.0, margin / scale)

    def small_turn(self, sign: float) -> tuple[str, float]:
        """The smallest turn to one side (``sign`` ≥ 0: left): the safest move that still
        progresses past an obstacle too low to pass under (rule R4). A regressed set turns by
        the paper's small turn, 45°."""
        side = [(t, a) for t, a in self.turns.items() if abs(a) > 1e-6 and (a > 0) == (sign >= 0)]
        if side:
            token, deg = min(side, key=lambda ta: abs(ta[1]))
            return token, float(deg)
        if self.regressed is not None:
            return self.regressed, 45.0 if sign >= 0 else -45.0
        return "forward", 0.0


@dataclass(frozen=True)
class EncoderSpec:
    """One encoder (sketch, vision or text) for the learned policy.

    Attributes:
        name: Registry name.
        description: One line.
        kind: ``sketch``, ``vision`` or ``text``.
        factory: ``factory(**options) -> torch.nn.Module``; import torch inside.
        output_dim: Dimension of the feature vector the encoder produces.
    """

    name: str
    description: str
    kind: EncoderKind
    factory: Callable[..., Any]
    output_dim: int


@dataclass(frozen=True)
class CommandSpec:
    """One ``anyuser`` subcommand a plugin adds (``anyuser sim-ros2``), as thin as the
    built-in ones: parse, build a config, call one library function, render.

    Attributes:
        name: The subcommand (``sim-ros2``); a built-in command's name is refused.
        help: One line for ``anyuser --help``.
        add_arguments: ``add_arguments(parser)`` declares its options on an
            :class:`argparse.ArgumentParser`; keep it cheap (no heavy imports).
        run: ``run(args) -> exit code``; heavy imports go inside. It raises
            :class:`~anyuser.errors.AnyuserError` for the CLI to render, never prints errors.
    """

    name: str
    help: str
    add_arguments: Callable[[Any], None]
    run: Callable[[Any], int]


SpecT = TypeVar("SpecT", RobotSpec, MacroSpec, EncoderSpec, CommandSpec)


@dataclass(frozen=True)
class Registration(Generic[SpecT]):
    """A spec together with where it came from.

    Attributes:
        spec: The registered spec.
        plugin: Plugin (entry-point) name that registered it.
        distribution: Distribution that ships the plugin.
        version: That distribution's version.
    """

    spec: SpecT
    plugin: str
    distribution: str
    version: str

    @property
    def name(self) -> str:
        return self.spec.name
