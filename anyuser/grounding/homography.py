"""Grounding a photo from any camera by four (or more) coplanar points: the paper's
pixel-to-metre homography, with the local metric scale from the Jacobian of its inverse.

A user with a phone has no camera model; four points on the floor (or the table top) whose
plane coordinates are known (the corners of a rug of known size, tape marks the robot has
seen) give the plane homography H: pixel → plane. :class:`PlaneHomography` offers the same
grounding interface as :class:`anyuser.grounding.camera.CameraModel` (``pixel_to_plane``,
``plane_to_pixel``, ``local_scale_m_per_px``), so segmentation and execution take either.

The fit is the normalised direct linear transform (Hartley): both point sets are shifted
to their centroid and scaled to mean distance √2, the 2n × 9 system is solved by SVD, and the
scaling undone. Written out in numpy (about twenty lines) rather than taken from OpenCV, so
the core needs no OpenCV (SAPIEN's ``opencv-python`` and ``opencv-python-headless`` cannot
share an environment). Degenerate input (fewer than four points, three of four on a line,
a point set with no area) is refused, never guessed around.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from anyuser.errors import CameraError
from anyuser.grounding.base import Grounding
from anyuser.grounding.camera import homography_jacobian

MIN_POINTS = 4
MIN_TRIANGLE_FRAC = 2e-3  # a triangle of three of the points, relative to the set's spread²


def _normaliser(P: np.ndarray) -> np.ndarray:
    c = P.mean(axis=0)
    d = float(np.mean(np.hypot(*(P - c).T)))
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def _cross(u: np.ndarray, v: np.ndarray) -> float:
    return float(u[0] * v[1] - u[1] * v[0])


def _check_spread(P: np.ndarray, what: str, field_name: str) -> None:
    spread = float(np.ptp(P, axis=0).max()) ** 2
    if spread <= 0:
        raise CameraError(f"the {what} all coincide", code="degenerate_plane_points", field=field_name)
    n = len(P)
    # at least four points in general position: some four with no three on a line
    quads = itertools.combinations(range(n), 4) if n <= 8 else [tuple(range(4))]
    for q in quads:
        tri = [abs(_cross(P[b] - P[a], P[c] - P[a])) / 2 for a, b, c in itertools.combinations(q, 3)]
        if min(tri) >= MIN_TRIANGLE_FRAC * spread:
            return
    raise CameraError(f"three of the {what} lie (nearly) on one line: four points in general position "
                      "are needed", code="degenerate_plane_points", field=field_name)


def fit_homography(src: Any, dst: Any, *, field_name: str = "plane_points") -> np.ndarray:
    """The 3 × 3 homography taking ``src`` (N, 2) to ``dst`` (N, 2), N ≥ 4, least squares.

    Raises:
        CameraError: ``degenerate_plane_points``: too few points, or not in general position.
    """
    S, D = np.asarray(src, float).reshape(-1, 2), np.asarray(dst, float).reshape(-1, 2)
    if len(S) < MIN_POINTS or len(S) != len(D):
        raise CameraError(f"{MIN_POINTS} or more point pairs are needed, got {min(len(S), len(D))}",
                          code="degenerate_plane_points", field=field_name)
    if not (np.isfinite(S).all() and np.isfinite(D).all()):
        raise CameraError("plane points must be finite", code="non_finite", field=field_name)
    _check_spread(S, "image points", field_name)
    _check_spread(D, "plane points", field_name)
    Ts, Td = _normaliser(S), _normaliser(D)
    s = np.column_stack([S, np.ones(len(S))]) @ Ts.T
    d = np.column_stack([D, np.ones(len(D))]) @ Td.T
    z = np.zeros((len(S), 3))
    A = np.vstack([np.hstack([-s, z, d[:, :1] * s]), np.hstack([z, -s, d[:, 1:2] * s])])
    _, sv, Vt = np.linalg.svd(A)
    if sv[-2] <= 1e-9 * sv[0]:
        raise CameraError("the point pairs do not determine a plane mapping", code="degenerate_plane_points",
                          field=field_name)
    H = np.linalg.inv(Td) @ Vt[-1].reshape(3, 3) @ Ts
    return H / H[2, 2] if abs(H[2, 2]) > 1e-12 else H


@dataclass(frozen=True)
class PlaneHomography:
    """A photo grounded on the work plane by point pairs (image px ↔ plane metres).

    Attributes:
        width: Image width in px.
        height: Image height in px.
        pixels: The image points (N, 2).
        plane: Their work-plane coordinates (N, 2), metres.
        plane_z_m: Height of the work plane (0: the floor).
        name: Where the photo came from.
        source: How the pairs were found: ``plane_points`` (given by the user) or
            ``registration`` (matched to a robot snapshot, :mod:`anyuser.grounding.registration`).
        quality: The registration's figures (``source == "registration"``).
        H: The pixel → plane mapping when it was estimated elsewhere (a registration's
            robust fit); ``pixels``/``plane`` are then its support points. None: fitted
            to the pairs here.
    """

    width: int
    height: int
    pixels: np.ndarray
    plane: np.ndarray
    plane_z_m: float = 0.0
    name: str = "photo"
    source: str = "plane_points"
    quality: dict[str, Any] | None = field(default=None, compare=False)
    H: np.ndarray | None = field(default=None, repr=False, compare=False)
    _H: np.ndarray = field(init=False, repr=False, compare=False)
    _Hinv: np.ndarray = field(init=False, repr=False, compare=False)
    _side: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.H is None:
            H = fit_homography(self.pixels, self.plane)
        else:
            H = np.asarray(self.H, float)
            if H.shape != (3, 3) or not np.isfinite(H).all() or abs(np.linalg.det(H)) < 1e-15:
                raise CameraError("the plane mapping must be a finite, invertible 3x3 matrix",
                                  code="degenerate_plane_points", field="plane_points")
            H = H / H[2, 2] if abs(H[2, 2]) > 1e-12 else H
        object.__setattr__(self, "_H", H)
        object.__setattr__(self, "_Hinv", np.linalg.inv(H))
        # the sign of w at the given points: the side of the horizon the plane is on
        w = np.column_stack([np.asarray(self.pixels, float), np.ones(len(self.pixels))]) @ H[2]
        object.__setattr__(self, "_side", float(np.sign(np.median(w))) or 1.0)

    @classmethod
    def from_pairs(cls, width: int, height: int, pairs: Sequence[tuple[Sequence[float], Sequence[float]]],
                   **kw: Any) -> PlaneHomography:
        """From ``[(pixel, plane), ...]`` pairs."""
        pixels = np.array([p for p, _ in pairs], float)
        return cls(width, height, pixels, np.array([q for _, q in pairs], float), **kw)

    @classmethod
    def from_matrix(cls, width: int, height: int, H: Any, support_px: Any, **kw: Any) -> PlaneHomography:
        """From a pixel → plane matrix estimated elsewhere and pixels known to see the plane
        (they fix the side of the horizon the plane is on)."""
        Hm = np.asarray(H, float).reshape(3, 3)
        S = np.asarray(support_px, float).reshape(-1, 2)
        if not len(S):
            raise CameraError("no pixel is known to see the plane", code="degenerate_plane_points",
                              field="plane_points")
        h = np.column_stack([S, np.ones(len(S))]) @ Hm.T
        return cls(width, height, S, h[:, :2] / h[:, 2:3], H=Hm, **kw)

    @property
    def H_plane_image(self) -> np.ndarray:
        """Homography taking pixel (u, v, 1) to plane (x, y, 1) up to scale."""
        return self._H

    def pixel_to_plane(self, uv: Any, *, field_name: str = "points") -> np.ndarray:
        """Pixels (N, 2) to work-plane points (N, 2), metres.

        Raises:
            CameraError: ``point_above_horizon``: a pixel beyond the plane's horizon line.
        """
        U = np.asarray(uv, float).reshape(-1, 2)
        h = np.column_stack([U, np.ones(len(U))]) @ self._H.T
        ok = h[:, 2] * self._side > 1e-12
        if not np.all(ok):
            bad = int(np.argmin(ok))
            raise CameraError(f"pixel {U[bad].tolist()} lies beyond the plane's horizon",
                              code="point_above_horizon", field=field_name)
        return h[:, :2] / h[:, 2:3]

    def plane_to_pixel(self, xy: Any) -> np.ndarray:
        """Work-plane points (N, 2) to pixels (N, 2)."""
        P = np.asarray(xy, float).reshape(-1, 2)
        h = np.column_stack([P, np.ones(len(P))]) @ self._Hinv.T
        return h[:, :2] / h[:, 2:3]

    def jacobian_plane_from_pixel(self, uv: Any) -> np.ndarray:
        """d(x, y)/d(u, v) at each pixel, shape (N, 2, 2), m/px."""
        return homography_jacobian(self._H, np.asarray(uv, float).reshape(-1, 2))

    def local_scale_m_per_px(self, uv: Any) -> np.ndarray:
        """Metres per pixel at each pixel (square root of the Jacobian's area factor)."""
        return np.sqrt(np.abs(np.linalg.det(self.jacobian_plane_from_pixel(uv))))

    @property
    def rms_px(self) -> float:
        """Reprojection error of the given points (px, root mean square): the fit's quality."""
        e = self.plane_to_pixel(self.plane) - np.asarray(self.pixels, float)
        return float(np.sqrt(np.mean((e ** 2).sum(axis=1))))


# What a sketch can be grounded through (a calibrated camera, or point pairs): the protocol
# both meet, anyuser.grounding.base.Grounding (re-exported here, where it was a Union)
__all__ = ["Grounding", "PlaneHomography", "fit_homography"]
