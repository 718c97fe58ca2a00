"""Frozen specs that plugins register. Importing this module is cheap by design."""

from __future__ import annotations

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
    """

    name: str
    description: str
    factory: Callable[[], Any]
    category: MacroCategory = "path"
    turn_deg: float = 0.0
    color: tuple[int, int, int] | None = None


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


SpecT = TypeVar("SpecT", RobotSpec, MacroSpec, EncoderSpec)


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
