"""Grounding a photo from any camera by registering it to a robot snapshot on the work plane.

A person's phone photo has no camera model, but the robot's own photo of the same floor
(or table) does. Points of the work plane seen in both photos are related by one plane
homography ``H_robot_user`` (user px → robot px); composed with the robot camera's
pixel → plane map it grounds every pixel of the user's photo::

    H_plane_user = H_plane_robot · H_robot_user

The matching is OpenCV's: SIFT keypoints (scale and rotation invariant, so another height,
distance and field of view are fine), restricted on the robot side to pixels the robot
knows lie on the work plane (its depth agrees with the plane, see :func:`plane_mask`);
Lowe's ratio test; a MAGSAC++ homography. The result is refused, never guessed, when the
fit is not trustworthy (:class:`RegistrationConfig` holds the thresholds, with reasons):
too few inliers, too large a reprojection error, or inliers bunched in a corner of the
photo (a homography extrapolated far from its support is unreliable).

OpenCV is imported here only: ``opencv-python`` comes with SAPIEN in the simulator setup;
without it registration raises ``registration_unavailable``.
"""

from __future__ import annotations

import io
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from anyuser.errors import RegistrationError
from anyuser.grounding.camera import CameraModel
from anyuser.grounding.homography import PlaneHomography

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RegistrationConfig:
    """Matching settings and the thresholds below which a registration is refused.

    Attributes:
        max_side_px: Photos are matched at most this large (a 12 MP phone photo is scaled
            down: SIFT is scale invariant, and the robot photo is ~640 px anyway).
        n_features: SIFT keypoints kept per photo.
        ratio: Lowe's ratio test (best / second-best descriptor distance).
        ransac_px: MAGSAC++ inlier threshold, robot photo px.
        min_inliers: Fewer distinct inliers than this: refused. A homography has 8
            degrees of freedom; 20 distinct correspondences agreeing within 3 px by chance
            among a few hundred matches is implausible (COLMAP accepts two-view geometry
            from 15). Repeated pairs are removed first (:func:`_unique`).
        max_rms_px: Inlier reprojection error (robot px, RMS) above this: refused (keypoints
            localise to ~1 px; more means the plane model does not fit, e.g. matches on
            furniture).
        min_spread: Area of the inliers' convex hull as a share of the user photo below
            this: refused (the mapping would be extrapolated over most of the photo).
        mask_tol_m: A robot pixel is on the work plane when its depth is within this (or
            1 % of the depth) of the plane's depth along its ray; rugs (6 mm) stay in.
        mask_erode_px: The plane mask is shrunk by this so keypoints on furniture edges,
            whose descriptors see the furniture, are not used.
        tilts: Vertical stretches of the user photo matched as well (see
            :func:`_user_features`): 1.6 and 2.4 undo the foreshortening of a floor seen
            at ~40° and ~25° below the horizon.
        top_m_per_px: Resolution of the robot photo's top-down view (see
            :func:`_robot_features`), coarsened so it is at most ``top_max_px`` a side.
        guided_radius_px: After a first fit, the user photo is warped into the top-down
            view and matched again, each keypoint only to robot keypoints this close
            (guided matching: the first fit need only be roughly right; the final fit is
            checked against the thresholds as any other).
        contrast: SIFT's contrast threshold (OpenCV's default 0.04 halved: floors are
            low-contrast surfaces, and false matches are the RANSAC's to reject).
        seed: OpenCV's RNG seed: the same photos give the same mapping.
    """

    max_side_px: int = 1280
    n_features: int = 5000
    ratio: float = 0.8
    ransac_px: float = 3.0
    min_inliers: int = 20
    max_rms_px: float = 2.0
    min_spread: float = 0.04
    mask_tol_m: float = 0.01
    mask_erode_px: int = 4
    tilts: tuple[float, ...] = (1.0, 1.6, 2.4)
    top_m_per_px: float = 0.004
    top_max_px: int = 1400
    guided_radius_px: float = 25.0
    contrast: float = 0.02
    seed: int = 0


@dataclass(frozen=True)
class Registration:
    """A user photo registered to a robot snapshot.

    Attributes:
        grounding: The user photo's pixel → work-plane mapping (use it as the job's camera).
        H_robot_user: User px → robot px (3 × 3).
        figures: keypoints (user, robot), matches, inliers, inlier_ratio, rms_px, rms_m,
            spread: what the thresholds were checked against.
        robot_outline_px: The robot photo's plane region seen in the user photo (a polygon
            of user px), for showing a user what was matched.
    """

    grounding: PlaneHomography
    H_robot_user: np.ndarray
    figures: dict[str, Any]
    robot_outline_px: list[list[float]]

    def report(self) -> dict[str, Any]:
        """The plan's ``grounding`` entry: ``{"method": "registration", "quality": figures}``."""
        return {"method": "registration", "quality": dict(self.figures)}


def plane_mask(camera: CameraModel, depth_m: np.ndarray, *, tol_m: float = 0.01) -> np.ndarray:
    """Pixels whose depth is the work plane's: H×W bool.

    For pixel (u, v) the ray ``K⁻¹(u, v, 1)`` meets the plane at depth ``t`` (along the
    optical axis); the pixel is on the plane when the rendered or sensed depth agrees with
    ``t`` within ``max(tol_m, 1 % of t)``.
    """
    h, w = depth_m.shape
    u, v = np.meshgrid(np.arange(w, dtype=float) + 0.0, np.arange(h, dtype=float))
    R, C = camera.T_world_camera[:3, :3], camera.T_world_camera[:3, 3]
    dz = R[2, 0] * (u - camera.cx) / camera.fx + R[2, 1] * (v - camera.cy) / camera.fy + R[2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (camera.plane_z_m - C[2]) / dz
    ok = np.isfinite(t) & (t > 0) & (depth_m > 0)
    return ok & (np.abs(depth_m - np.where(ok, t, 0)) <= np.maximum(tol_m, 0.01 * np.abs(t)))


def _gray(img: Any) -> np.ndarray:
    """PNG/JPEG bytes or an H×W(×3) array → H×W uint8."""
    if isinstance(img, bytes | bytearray | memoryview):
        from PIL import Image

        with Image.open(io.BytesIO(bytes(img))) as im:
            return np.asarray(im.convert("L"))
    a = np.asarray(img)
    if a.ndim == 3:
        a = (a[..., :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32))
    return np.clip(a, 0, 255).astype(np.uint8)


def _cv2() -> Any:
    try:
        import cv2
    except ImportError:
        raise RegistrationError("registering a photo needs OpenCV (pip install opencv-python)",
                                code="registration_unavailable", field=None) from None
    return cv2


def register(user_photo: Any, robot_photo: Any, robot_camera: CameraModel, *,
             robot_mask: np.ndarray | None = None, config: RegistrationConfig | None = None
             ) -> Registration:
    """Register a user's photo to a robot snapshot on the robot camera's work plane.

    Args:
        user_photo: The user's photo (PNG/JPEG bytes or an array), any camera, any size.
        robot_photo: The robot's photo of the same place (bytes or array).
        robot_camera: The robot photo's camera model (its work plane grounds the result).
        robot_mask: H×W bool, the robot photo's pixels on the work plane
            (:func:`plane_mask`); None: every pixel below the horizon.
        config: Thresholds and settings.

    Raises:
        RegistrationError: ``registration_failed`` (with the figures) when the photos do
            not match well enough; ``registration_unavailable`` without OpenCV.
    """
    cfg = config or RegistrationConfig()
    cv2 = _cv2()
    cv2.setRNGSeed(cfg.seed)
    user, robot = _gray(user_photo), _gray(robot_photo)
    if robot.shape != (robot_camera.height, robot_camera.width):
        raise RegistrationError(f"the robot photo is {robot.shape[1]}x{robot.shape[0]} but its camera "
                                f"is {robot_camera.width}x{robot_camera.height}", field="snapshot")
    scale = min(1.0, cfg.max_side_px / max(user.shape))
    user_small = (cv2.resize(user, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) if scale < 1
                  else user)
    if robot_mask is None:
        robot_mask = plane_mask(robot_camera, np.ones(robot.shape), tol_m=np.inf)
    mask = robot_mask.astype(np.uint8) * 255
    if cfg.mask_erode_px > 0:
        k = 2 * cfg.mask_erode_px + 1
        mask = cv2.erode(mask, np.ones((k, k), np.uint8))
    clahe = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8))  # phone exposure ≠ robot exposure
    sift = cv2.SIFT_create(nfeatures=cfg.n_features, contrastThreshold=cfg.contrast)
    user_eq = clahe.apply(user_small)
    ku, du = _user_features(cv2, sift, user_eq, cfg.tilts)
    ku = [(x / scale, y / scale) for x, y in ku]
    top = _TopView.of(cv2, clahe.apply(robot), mask, robot_camera, cfg)
    kr, dr = sift.detectAndCompute(top.robot, mask)
    kr_px = [p.pt for p in kr] + [tuple(p) for p in top.to_robot(top.kp)]
    dr = np.vstack([d for d in (dr, top.desc) if d is not None]) if (dr is not None or top.desc is not None) \
        else None
    figures: dict[str, Any] = {"keypoints_user": len(ku), "keypoints_robot": len(kr_px), "matches": 0,
                               "inliers": 0}
    if du is None or dr is None or len(ku) < 4 or len(kr_px) < 4:
        raise RegistrationError("too few keypoints to match the photos (a blank or blurred photo, "
                                "or no floor the robot sees)", figures=figures)
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    pairs = matcher.knnMatch(du, dr, k=2)
    back = {m.queryIdx: m.trainIdx for m in matcher.match(dr, du)}  # robot → its nearest user keypoint
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < cfg.ratio * p[1].distance
            and back.get(p[0].trainIdx) == p[0].queryIdx]  # ratio test, and mutual nearest
    pu, pr = _unique(np.array([ku[m.queryIdx] for m in good], np.float32).reshape(-1, 2),
                     np.array([kr_px[m.trainIdx] for m in good], np.float32).reshape(-1, 2))
    figures["matches"] = len(pu)
    H, inl = _fit(cv2, pu, pr, cfg)
    if H is not None and int(inl.sum()) >= 8 and top.desc is not None:
        # guided pass: the user photo warped into the top-down view by the first fit looks
        # like the robot's view; its keypoints are matched only to robot keypoints nearby
        for _ in range(2):
            g = _guided(cv2, sift, user_small, H @ np.diag([1 / scale, 1 / scale, 1.0]), top, cfg)
            if g is None or len(g[0]) <= len(pu[inl]):
                break
            gu, gr = _unique(g[0] / scale, g[1])
            H2, inl2 = _fit(cv2, gu, gr, cfg)
            if H2 is None or inl2.sum() <= inl.sum():
                break
            H, inl, pu, pr = H2, inl2, gu, gr
            figures["matches"] = len(gu)
            figures["guided"] = True
    if H is None:
        raise RegistrationError(f"no plane mapping fits the {len(good)} keypoint matches between the "
                                "photos: photograph the floor the robot sees", figures=figures)
    return _checked(H, pu[inl], pr[inl], len(pu), user.shape, robot_camera, cfg, figures)


def _unique(pu: np.ndarray, pr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One correspondence per user point and per robot point, to 2 px.

    The same keypoint is found in several copies of a photo (tilts, the top-down view);
    repeated pairs would count one match several times, and a homography through a few
    repeated points can gather a false "consensus" of 25 inliers at 0.1 px.
    """
    if not len(pu):
        return pu, pr
    keep = np.arange(len(pu))
    for side in (pu, pr):  # one robot point per user point, and one user point per robot point
        _, first = np.unique(np.round(side[keep] / 2), axis=0, return_index=True)
        keep = keep[np.sort(first)]
    return pu[keep], pr[keep]


def _fit(cv2: Any, pu: np.ndarray, pr: np.ndarray, cfg: RegistrationConfig
         ) -> tuple[np.ndarray | None, np.ndarray]:
    if len(pu) < 8:
        return None, np.zeros(len(pu), bool)
    H, inl = cv2.findHomography(pu, pr, cv2.USAC_MAGSAC, cfg.ransac_px, maxIters=10000, confidence=0.999)
    if H is None:
        return None, np.zeros(len(pu), bool)
    return H, inl.ravel().astype(bool)


@dataclass
class _TopView:
    """The robot photo rectified to a top-down view of the plane region it sees.

    The robot's camera model is known, so its side of the match can be taken from straight
    above (no perspective left); keypoints found there are mapped back to robot px.
    """

    robot: np.ndarray
    M: np.ndarray  # robot px → top-down px
    image: np.ndarray
    mask: np.ndarray
    kp: np.ndarray  # (N, 2) top-down px
    desc: np.ndarray | None

    @classmethod
    def of(cls, cv2: Any, robot: np.ndarray, mask: np.ndarray, cam: CameraModel, cfg: RegistrationConfig
           ) -> _TopView:
        v, u = np.nonzero(mask[::4, ::4])
        if len(u) < 16:
            return cls(robot, np.eye(3), robot, mask, np.zeros((0, 2)), None)
        xy = _apply(cam.H_plane_image, np.column_stack([u * 4.0, v * 4.0]))
        lo, hi = np.percentile(xy, 1, axis=0), np.percentile(xy, 99, axis=0)
        res = max(cfg.top_m_per_px, float(np.max(hi - lo)) / cfg.top_max_px)
        wo, ho = int((hi[0] - lo[0]) / res) + 1, int((hi[1] - lo[1]) / res) + 1
        A = np.array([[1 / res, 0, -lo[0] / res], [0, -1 / res, hi[1] / res], [0, 0, 1.0]])
        M = A @ cam.H_plane_image
        image = cv2.warpPerspective(robot, M, (wo, ho), flags=cv2.INTER_LINEAR)
        tmask = cv2.warpPerspective(mask, M, (wo, ho), flags=cv2.INTER_NEAREST)
        sift = cv2.SIFT_create(nfeatures=cfg.n_features, contrastThreshold=cfg.contrast)
        k, d = sift.detectAndCompute(image, tmask)
        return cls(robot, M, image, tmask, np.array([p.pt for p in k], float).reshape(-1, 2), d)

    def to_robot(self, P: np.ndarray) -> np.ndarray:
        return _apply(np.linalg.inv(self.M), P) if len(P) else np.zeros((0, 2))


def _guided(cv2: Any, sift: Any, user: np.ndarray, H_robot_user: np.ndarray, top: _TopView,
            cfg: RegistrationConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """Matches between the user photo warped into the top-down view and the robot's own
    top-down keypoints, each within ``guided_radius_px`` of where the first fit puts it."""
    G = top.M @ H_robot_user  # user px → top-down px
    h, w = top.image.shape
    warped = cv2.warpPerspective(user, G, (w, h), flags=cv2.INTER_LINEAR)
    valid = cv2.warpPerspective(np.full(user.shape, 255, np.uint8), G, (w, h), flags=cv2.INTER_NEAREST)
    k, d = sift.detectAndCompute(warped, cv2.bitwise_and(valid, top.mask))
    if d is None or len(k) < 8:
        return None
    ku = np.array([p.pt for p in k], np.float32)
    near = (np.linalg.norm(ku[:, None, :] - top.kp[None, :, :].astype(np.float32), axis=2)
            <= cfg.guided_radius_px).astype(np.uint8)
    pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(d, top.desc, k=2, mask=near)
    good = [p[0] for p in pairs
            if len(p) == 1 or (len(p) == 2 and p[0].distance < cfg.ratio * p[1].distance)]
    if len(good) < 8:
        return None
    pu = _apply(np.linalg.inv(G), ku[[m.queryIdx for m in good]].astype(float)).astype(np.float32)
    pr = top.to_robot(top.kp[[m.trainIdx for m in good]]).astype(np.float32)
    return pu, pr


def _checked(H: np.ndarray, pu: np.ndarray, pr: np.ndarray, n_matches: int, user_shape: tuple[int, ...],
             cam: CameraModel, cfg: RegistrationConfig, figures: dict[str, Any]) -> Registration:
    import cv2

    n = len(pu)
    proj = _apply(H, pu)
    err = np.hypot(*(proj - pr).T) if n else np.zeros(0)
    rms = float(np.sqrt(np.mean(err ** 2))) if n else float("inf")
    hull = cv2.convexHull(pu.astype(np.float32)) if n >= 3 else None
    spread = float(cv2.contourArea(hull)) / (user_shape[0] * user_shape[1]) if hull is not None else 0.0
    figures.update(inliers=n, inlier_ratio=round(n / max(n_matches, 1), 3), rms_px=round(rms, 3),
                   spread=round(spread, 4))
    if n >= 4:  # the same error on the plane, where the robot moves
        plane_user = _apply(cam.H_plane_image @ H, pu)
        plane_robot = _apply(cam.H_plane_image, pr)
        figures["rms_m"] = round(float(np.sqrt(np.mean(np.sum((plane_user - plane_robot) ** 2, axis=1)))), 4)
    problems = []
    if n < cfg.min_inliers:
        problems.append(f"{n} inliers (at least {cfg.min_inliers})")
    if rms > cfg.max_rms_px:
        problems.append(f"reprojection error {rms:.2f} px (at most {cfg.max_rms_px})")
    if spread < cfg.min_spread:
        problems.append(f"the matches cover {spread:.1%} of the photo (at least {cfg.min_spread:.0%})")
    if n >= 4 and _mirrored(H, pu):
        problems.append("the mapping mirrors the photo")
    if n >= 4 and _collapsing(H, pu):
        problems.append("the mapping collapses the photo (its scale varies more than 20-fold over the "
                        "matches)")
    if problems:
        raise RegistrationError("the photo does not register to the robot's view: " + "; ".join(problems),
                                figures=figures)
    G = cam.H_plane_image @ H
    pick = np.linspace(0, n - 1, min(n, 64)).astype(int)  # the mapping's support, for the record
    grounding = PlaneHomography(int(user_shape[1]), int(user_shape[0]), pu[pick].astype(float),
                                _apply(G, pu[pick]), plane_z_m=cam.plane_z_m, name="registered",
                                source="registration", quality=dict(figures), H=G)
    outline = _robot_outline(H, cam, user_shape)
    log.info("registered: %s", figures)
    return Registration(grounding, H, figures, outline)


def _user_features(cv2: Any, sift: Any, img: np.ndarray, tilts: tuple[float, ...]
                   ) -> tuple[list[tuple[float, float]], np.ndarray | None]:
    """SIFT on the photo and on copies stretched vertically by each tilt (ASIFT's idea, cut
    down to the one tilt direction that matters): a floor photographed from standing height
    is foreshortened along the image's vertical by 1 / sin(pitch), and SIFT tolerates only
    a factor ~1.5 of that. Keypoints are returned in the photo's own px."""
    pts: list[tuple[float, float]] = []
    descs = []
    for t in tilts:
        im = img if t == 1 else cv2.resize(img, (img.shape[1], round(img.shape[0] * t)),
                                           interpolation=cv2.INTER_LINEAR)
        k, d = sift.detectAndCompute(im, None)
        if d is not None:
            pts += [(p.pt[0], p.pt[1] / t) for p in k]
            descs.append(d)
    return pts, (np.vstack(descs) if descs else None)


def _apply(H: np.ndarray, P: np.ndarray) -> np.ndarray:
    h = np.column_stack([P, np.ones(len(P))]) @ np.asarray(H, float).T
    return h[:, :2] / h[:, 2:3]


def _mirrored(H: np.ndarray, pu: np.ndarray) -> bool:
    """The mapping reverses orientation at the inliers (a reflection: never a real view)."""
    from anyuser.grounding.camera import homography_jacobian

    J = homography_jacobian(np.asarray(H, float), pu.astype(float))
    return bool(np.median(np.linalg.det(J)) < 0)


def _collapsing(H: np.ndarray, pu: np.ndarray) -> bool:
    """The mapping's local area scale spans more than 400× over the inliers (20× in length):
    two views of one plane from 1–6 m never differ that much, a near-singular fit through
    a few points does."""
    from anyuser.grounding.camera import homography_jacobian

    det = np.abs(np.linalg.det(homography_jacobian(np.asarray(H, float), pu.astype(float))))
    lo, hi = np.percentile(det, [5, 95])
    return bool(lo <= 0 or hi / lo > 400)


def _robot_outline(H: np.ndarray, cam: CameraModel, user_shape: tuple[int, ...]) -> list[list[float]]:
    """The robot photo's border, below its horizon, drawn into the user photo (px)."""
    w, h = cam.width, cam.height
    border = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    pts = []
    for a, b in zip(border, np.roll(border, -1, axis=0), strict=True):
        for s in np.linspace(0, 1, 16, endpoint=False):
            pts.append(a + s * (b - a))
    P = np.array(pts)
    hz = np.column_stack([P, np.ones(len(P))]) @ cam.H_plane_image.T
    P = P[hz[:, 2] > 1e-9]  # only the part of the robot's view on the plane
    if len(P) < 3:
        return []
    Hinv = np.linalg.inv(H)
    q = np.column_stack([P, np.ones(len(P))]) @ Hinv.T
    q = q[q[:, 2] > 1e-9]
    out = q[:, :2] / q[:, 2:3]
    lim = 4.0 * max(user_shape)
    out = np.clip(out, -lim, lim)
    return [[round(float(x), 1), round(float(y), 1)] for x, y in out]
