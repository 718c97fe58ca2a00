"""Pinhole camera, work-plane homography and pixel <-> plane grounding.

Frames: the camera frame is the OpenCV optical frame (x right, y down, z forward).
``T_world_camera`` maps camera-frame points to the world frame (4x4, metres). The
work plane is the world plane ``z = plane_z_m`` (0 for the floor, the table-top height
for a table); plane coordinates are world ``(x, y)``.

JSON format (``anyuser.camera/1``)::

    {"schema": "anyuser.camera/1", "name": "room", "width": 640, "height": 480,
     "fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5,
     "T_world_camera": [[...4 numbers...], x4], "plane_z_m": 0.0}
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np

from anyuser.errors import CameraError

CAMERA_SCHEMA = "anyuser.camera/1"
MAX_WORLD_M = 1000.0  # cameras and work planes within a kilometre of the world origin
_CAMERAS: dict[tuple[type, bytes], Any] = {}  # canonical JSON → checked camera (frozen: shared)


def homography_jacobian(H: np.ndarray, U: np.ndarray) -> np.ndarray:
    """d(x, y)/d(u, v) of the projective map ``H`` at points ``U`` (N, 2): shape (N, 2, 2)."""
    p = np.column_stack([U, np.ones(len(U))]) @ H.T
    w = p[:, 2]
    J = np.empty((len(U), 2, 2))
    for r in range(2):
        for c in range(2):
            J[:, r, c] = (H[r, c] * w - p[:, r] * H[2, c]) / (w * w)
    return J


def _as_points(a: Any, dim: int = 2) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise CameraError(f"expected points of shape (N, {dim}), got {arr.shape}")
    return arr


@dataclass(frozen=True)
class CameraModel:
    """A calibrated pinhole camera looking at a work plane.

    Attributes:
        width: Image width in px.
        height: Image height in px.
        fx: Focal length along x in px.
        fy: Focal length along y in px.
        cx: Principal point x in px.
        cy: Principal point y in px.
        T_world_camera: 4x4 pose of the camera (optical frame) in the world.
        plane_z_m: Height of the work plane in the world frame.
        name: Camera name (``room``, ``head``, ``overhead``).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    T_world_camera: np.ndarray
    plane_z_m: float = 0.0
    name: str = "camera"
    _H_image_plane: np.ndarray = field(init=False, repr=False, compare=False)
    _H_plane_image: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        T = np.asarray(self.T_world_camera, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise CameraError("T_world_camera must be a finite 4x4 matrix", field="T_world_camera")
        R = T[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
            raise CameraError("T_world_camera rotation is not orthonormal", field="T_world_camera")
        for name in ("fx", "fy"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise CameraError(f"{name} must be positive", field=name)
        if self.width <= 0 or self.height <= 0:
            raise CameraError("width and height must be positive", field="width")
        self._check_ranges(T)
        T = T.copy()
        T.setflags(write=False)
        object.__setattr__(self, "T_world_camera", T)
        T_cw = np.linalg.inv(T)
        r1, r2, r3 = T_cw[:3, 0], T_cw[:3, 1], T_cw[:3, 2]
        M = np.column_stack([r1, r2, self.plane_z_m * r3 + T_cw[:3, 3]])
        H = self.K @ M
        if abs(np.linalg.det(H)) < 1e-12:
            raise CameraError("the camera looks edge-on at the work plane", field="T_world_camera")
        object.__setattr__(self, "_H_image_plane", H)
        object.__setattr__(self, "_H_plane_image", np.linalg.inv(H))

    def _check_ranges(self, T: np.ndarray) -> None:
        """Values a real camera can have, so a camera that validates can ground a sketch: focal
        lengths up to 100× the image side (a 0.6° field of view), the principal point within half
        an image of the image, the camera and the plane within 1 km of the world's origin."""
        side = max(self.width, self.height)
        for name in ("fx", "fy"):
            if getattr(self, name) > 100 * side:
                raise CameraError(f"{name} = {getattr(self, name):g} px is over 100× the image side "
                                  f"({side} px)", code="out_of_range", field=name)
        for name, n in (("cx", self.width), ("cy", self.height)):
            v = getattr(self, name)
            if not (math.isfinite(v) and -0.5 * n <= v <= 1.5 * n):
                raise CameraError(f"{name} = {v:g} px lies over half an image outside the image "
                                  f"([{-0.5 * n:g}, {1.5 * n:g}])", code="out_of_range", field=name)
        if not math.isfinite(self.plane_z_m) or abs(self.plane_z_m) > MAX_WORLD_M:
            raise CameraError(f"plane_z_m must be within ±{MAX_WORLD_M:g} m", code="out_of_range",
                              field="plane_z_m")
        if float(np.abs(T[:3, 3]).max()) > MAX_WORLD_M or not np.allclose(T[3], [0, 0, 0, 1]):
            raise CameraError(f"T_world_camera must be a rigid transform within {MAX_WORLD_M:g} m of "
                              "the origin", code="out_of_range", field="T_world_camera")

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    @property
    def H_image_plane(self) -> np.ndarray:
        """Homography taking plane (x, y, 1) to pixel (u, v, 1) up to scale."""
        return self._H_image_plane

    @property
    def H_plane_image(self) -> np.ndarray:
        """Homography taking pixel (u, v, 1) to plane (x, y, 1) up to scale."""
        return self._H_plane_image

    def project(self, points_world: Any) -> tuple[np.ndarray, np.ndarray]:
        """Project world points (N, 3) to pixels; returns ``(uv, depth_m)``."""
        P = _as_points(points_world, 3)
        T_cw = np.linalg.inv(self.T_world_camera)
        Pc = P @ T_cw[:3, :3].T + T_cw[:3, 3]
        z = Pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack([self.fx * Pc[:, 0] / z + self.cx, self.fy * Pc[:, 1] / z + self.cy])
        return uv, z

    def plane_to_pixel(self, xy: Any) -> np.ndarray:
        """Work-plane points (N, 2) in metres to pixels (N, 2)."""
        P = _as_points(xy)
        h = np.column_stack([P, np.ones(len(P))]) @ self._H_image_plane.T
        if np.any(h[:, 2] <= 1e-12):
            raise CameraError("a plane point lies behind the camera", field="points")
        return h[:, :2] / h[:, 2:3]

    def pixel_to_plane(self, uv: Any, *, field_name: str = "points") -> np.ndarray:
        """Pixels (N, 2) to work-plane points (N, 2) in metres.

        Raises:
            CameraError: A pixel's ray does not meet the plane in front of the camera
                (it lies on or above the horizon).
        """
        U = _as_points(uv)
        h = np.column_stack([U, np.ones(len(U))]) @ self._H_plane_image.T
        # H_plane_image @ (u, v, 1) = (x, y, 1) / depth exactly (K has a unit last row), so
        # h[:, 2] is 1/depth: rays at or above the horizon give zero or negative values.
        ok = h[:, 2] > 1e-12
        if not np.all(ok):
            bad = int(np.argmin(ok))
            raise CameraError(
                f"pixel {U[bad].tolist()} does not look at the work plane (above the horizon)",
                code="point_above_horizon", field=field_name)
        return h[:, :2] / h[:, 2:3]

    def jacobian_plane_from_pixel(self, uv: Any) -> np.ndarray:
        """d(x, y)/d(u, v) of the pixel→plane map at each pixel: shape (N, 2, 2), m/px."""
        return homography_jacobian(self._H_plane_image, _as_points(uv))

    def local_scale_m_per_px(self, uv: Any) -> np.ndarray:
        """Local metric scale (metres per pixel, the square root of the Jacobian's area factor)."""
        return np.sqrt(np.abs(np.linalg.det(self.jacobian_plane_from_pixel(uv))))

    @classmethod
    def look_at(cls, eye: Sequence[float], target: Sequence[float], *, width: int, height: int,
                hfov_deg: float = 70.0, plane_z_m: float = 0.0, name: str = "camera") -> CameraModel:
        """A camera at ``eye`` looking at ``target`` (world z up), square pixels."""
        eye_v, tgt = np.asarray(eye, float), np.asarray(target, float)
        z = tgt - eye_v
        z /= np.linalg.norm(z)
        up = np.array([0.0, 0.0, 1.0])
        if abs(z @ up) > 0.999:  # looking straight down: pick image "up" along world +y
            up = np.array([0.0, 1.0, 0.0])
        x = np.cross(z, up)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye_v
        f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
        return cls(width, height, f, f, (width - 1) / 2, (height - 1) / 2, T, plane_z_m, name)

    def to_dict(self) -> dict[str, Any]:
        """The ``anyuser.camera/1`` JSON object."""
        return {"schema": CAMERA_SCHEMA, "name": self.name, "width": self.width,
                "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx,
                "cy": self.cy, "T_world_camera": self.T_world_camera.tolist(),
                "plane_z_m": self.plane_z_m}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CameraModel:
        """Parse an ``anyuser.camera/1`` object.

        Raises:
            CameraError: With the offending field.
        """
        if not isinstance(d, Mapping):
            raise CameraError("camera must be a JSON object", field="camera")
        try:  # the same camera comes with job after job: checked and inverted once
            key = msgspec.json.encode(d, order="sorted")
        except (TypeError, msgspec.EncodeError):  # (numpy values: not from the wire)
            return cls._from_mapping(d)
        if b"null" in key:  # (NaN encodes as null: such a camera is checked as it is)
            return cls._from_mapping(d)
        cam = _CAMERAS.get((cls, key))
        if cam is None:
            cam = _CAMERAS[(cls, key)] = cls._from_mapping(d)
            while len(_CAMERAS) > 64:
                try:
                    _CAMERAS.pop(next(iter(_CAMERAS)), None)
                except (RuntimeError, StopIteration):  # another thread changed it meanwhile
                    break
        return cam

    @classmethod
    def _from_mapping(cls, d: Mapping[str, Any]) -> CameraModel:
        if d.get("schema", CAMERA_SCHEMA) != CAMERA_SCHEMA:
            raise CameraError(f"unsupported camera schema {d.get('schema')!r}; expected "
                              f"{CAMERA_SCHEMA!r}", code="unsupported_schema", field="schema")
        try:
            for key in ("width", "height", "fx", "fy", "cx", "cy", "T_world_camera"):
                if key not in d:
                    raise CameraError(f"missing camera field {key!r}", code="missing_field",
                                      field=key)
            T = np.asarray(d["T_world_camera"], dtype=float)
            fx, fy, cx, cy = (float(d[k]) for k in ("fx", "fy", "cx", "cy"))
            plane = float(d.get("plane_z_m", 0.0))
            if not all(math.isfinite(v) for v in (fx, fy, cx, cy, plane)):
                raise CameraError("camera numbers must be finite", code="non_finite", field="fx")
            return cls(int(d["width"]), int(d["height"]), fx, fy, cx, cy, T, plane,
                       str(d.get("name", "camera")))
        except (TypeError, ValueError) as exc:
            raise CameraError(f"malformed camera: {exc}", field="camera") from exc

