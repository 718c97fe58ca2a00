"""What an encoder plugin provides (φ_S, φ_V, φ_L) and how the core creates one.

Encoders are ``torch.nn.Module``s registered by plugins (``anyuser_register_encoders`` with an
:class:`anyuser.specs.EncoderSpec`). The core relies only on these protocols:

* **sketch** (φ_S): ``forward(points)`` with ``points`` B×P×2 (a segment's ordered points,
  normalised to [-1, 1]², resampled to P) → :class:`SketchOutput`-like dict: ``feature``
  B×D, ``kp_logits`` B×P×4 (none/start/end/corner per point), ``kp_offset`` B×P×2.
* **vision** (φ_V): ``forward(images)`` with ``images`` B×3×S×S float in [0, 1] → ``(cls,
  patches)``: B×D and B×N×D (N = ``grid``², a patch grid in row-major order).
* **text** (φ_L): ``encode(texts)`` with a list of strings → B×D (no gradient when frozen).

Every encoder has ``output_dim`` (its spec's), ``frozen`` (True: parameters never train and
``forward`` builds no graph). ``anyuser.testing.encoders.EncoderContract`` checks all of it.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from anyuser.errors import ValidationError

KP_TYPES = ("none", "start", "end", "corner")  # per-point keypoint classes of φ_S


@runtime_checkable
class Encoder(Protocol):
    output_dim: int
    frozen: bool


def create_encoder(kind: str, name: str, catalog: Any = None, **options: Any) -> Any:
    """Build the encoder ``name`` of ``kind`` from the plugin catalog.

    Raises:
        UnknownNameError: No encoder of that name.
        ValidationError: It is not of that kind (``wrong_kind``), or its factory refused the
            options (``invalid_option``).
    """
    from anyuser.plugins import get_catalog

    reg = (catalog or get_catalog()).encoders.get(name)
    spec = reg.spec
    if spec.kind != kind:
        raise ValidationError(f"encoder {name!r} is a {spec.kind} encoder, not a {kind} encoder",
                              code="wrong_kind", field="encoder")
    try:
        enc = spec.factory(**options)
    except TypeError as exc:
        if "argument" not in str(exc):
            raise
        raise ValidationError(f"encoder {name!r}: {exc}", code="invalid_option", field="encoder") from None
    if getattr(enc, "output_dim", None) != spec.output_dim:
        raise ValidationError(f"encoder {name!r} produces {getattr(enc, 'output_dim', None)} features but "
                              f"registered {spec.output_dim}", code="plugin_error", field="encoder")
    return enc
