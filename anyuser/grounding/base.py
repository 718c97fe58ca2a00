"""What a grounding is: the protocol every way of putting a photo's pixels on the work plane
meets (:class:`anyuser.grounding.camera.CameraModel`, a calibrated camera;
:class:`anyuser.grounding.homography.PlaneHomography`, point pairs or a registration). Code that
segments, plans or draws on a photo asks only for this."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Grounding(Protocol):
    """A photo's pixels ↔ work-plane metres.

    Attributes:
        width: Image width (px).
        height: Image height (px).
        plane_z_m: The work plane's height in the world (0: the floor).
        name: Where the photo came from (a camera's name, ``photo``).
    """

    @property
    def width(self) -> int: ...

    @property
    def height(self) -> int: ...

    @property
    def plane_z_m(self) -> float: ...

    @property
    def name(self) -> str: ...

    def pixel_to_plane(self, uv: Any, *, field_name: str = "points") -> np.ndarray:
        """Pixels (N×2) to work-plane points (N×2, metres); a pixel that does not look at the
        plane raises :class:`anyuser.errors.CameraError` naming ``field_name``."""
        ...

    def plane_to_pixel(self, xy: Any) -> np.ndarray:
        """Work-plane points (N×2, metres) to pixels (N×2)."""
        ...

    def jacobian_plane_from_pixel(self, uv: Any) -> np.ndarray:
        """d(plane)/d(pixel) at each pixel (N×2×2)."""
        ...

    def local_scale_m_per_px(self, uv: Any) -> np.ndarray:
        """Metres per pixel at each pixel (N): the square root of the Jacobian's determinant."""
        ...


def renamed_camera(grounding: Any, camera: Any, where: str) -> Any:
    """The grounding a caller passed, under its new name or, for one release (removed in 0.3),
    under its old one, ``camera=`` (with a DeprecationWarning): it was called ``camera`` though
    it holds any grounding (a camera model, a plane homography)."""
    if camera is None:
        return grounding
    import warnings

    warnings.warn(f"{where}(camera=...) is deprecated: pass grounding=...", DeprecationWarning, stacklevel=3)
    if grounding is not None:
        raise TypeError(f"{where}() got both grounding= and its old name camera=")
    return camera
