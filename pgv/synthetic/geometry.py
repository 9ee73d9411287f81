"""Camera pose over the reef plane, the plane-to-image homography, and plane <-> pixel mapping.

Conventions (design §2, :mod:`pgv.perceptibility.camera`)
--------------------------------------------------
* **Reef plane**: the plane ``Z = 0`` of a right-handed world frame whose X axis points right and Y axis down as
  seen by the camera at rest, and whose Z axis points into the reef. **Plane coordinates** ``(X, Y)`` are in
  metres; the target centre is the origin.
* **Camera pose**: position ``C`` of the camera centre in the world frame (metres) and the camera-to-world
  rotation ``R = R_y(yaw) · R_x(pitch) · R_z(roll)``. At ``yaw = pitch = roll = 0`` the camera frame (x right,
  y down, z forward) is parallel to the world frame, so the camera looks straight at the reef along +Z.
  Positive **yaw** turns the optical axis right (towards +X; a positive rotation about the camera's y axis,
  i.e. ``ωy > 0``), positive **pitch** turns it up (towards −Y), positive **roll** turns the camera clockwise
  about its optical axis as seen from behind it.
* **Homography** ``H`` (3 × 3) maps plane points to pixels: ``[x, y, 1]·w = H [X, Y, 1]`` with
  ``H = K Rᵀ [e₁ | e₂ | −C]``. It is *not* normalized: the third homogeneous coordinate ``w`` of a projected plane
  point is that point's depth along the optical axis in metres (positive in front of the camera).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.perceptibility.camera import Camera

__all__ = [
    "CameraPose",
    "backproject_pixels",
    "clip_plane_polygon",
    "depth_at_centre",
    "depth_at_pixels",
    "pixel_footprint",
    "plane_range_map",
    "plane_to_image_homography",
    "project_plane_points",
    "rotation_matrix",
]

#: Plane points closer to the camera's principal plane than this (metres) count as not visible.
MIN_DEPTH_M = 1e-3


def rotation_matrix(yaw_deg: float, pitch_deg: float, roll_deg: float) -> NDArray[np.float64]:
    """Camera-to-world rotation ``R_y(yaw) · R_x(pitch) · R_z(roll)``, shape ``(3, 3)``; angles in degrees."""
    psi, theta, phi = (math.radians(a) for a in (yaw_deg, pitch_deg, roll_deg))
    cy, sy = math.cos(psi), math.sin(psi)
    cp, sp = math.cos(theta), math.sin(theta)
    cr, sr = math.cos(phi), math.sin(phi)
    r_yaw = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    r_pitch = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    r_roll = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    return r_yaw @ r_pitch @ r_roll


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is and where it looks, in the reef-plane world frame (module conventions).

    Parameters
    ----------
    position_m : (3,) array_like, float, metres (X, Y, Z)
        Camera centre; the reef is at ``Z = 0`` and the camera in front of it has ``Z < 0``.
    yaw_deg, pitch_deg, roll_deg : float
        Orientation in degrees.
    """

    position_m: tuple[float, float, float]
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self) -> None:
        position = tuple(float(v) for v in np.asarray(self.position_m, dtype=float).reshape(-1))
        if len(position) != 3 or not all(math.isfinite(v) for v in position):
            raise ValueError(f"position_m must be 3 finite numbers, got {self.position_m!r}")
        for name in ("yaw_deg", "pitch_deg", "roll_deg"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "position_m", position)

    @property
    def rotation(self) -> NDArray[np.float64]:
        """Camera-to-world rotation, shape ``(3, 3)``; its third column is the optical axis in the world frame."""
        return rotation_matrix(self.yaw_deg, self.pitch_deg, self.roll_deg)


def plane_to_image_homography(camera: Camera, pose: CameraPose) -> NDArray[np.float64]:
    """Homography ``H = K Rᵀ [e₁ | e₂ | −C]`` from plane coordinates (metres) to pixels, shape ``(3, 3)``.

    Scaled so that the third homogeneous coordinate of ``H [X, Y, 1]`` is the depth of ``(X, Y)`` along the
    optical axis in metres.
    """
    r_t = pose.rotation.T
    c = np.asarray(pose.position_m)
    basis = np.column_stack([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], -c])
    return camera.K @ r_t @ basis


def _homogeneous(points: ArrayLike, name: str) -> NDArray[np.float64]:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {p.shape}")
    return np.column_stack([p, np.ones(len(p))])


def _check_homography(H: ArrayLike) -> NDArray[np.float64]:
    h = np.asarray(H, dtype=float)
    if h.shape != (3, 3) or not np.all(np.isfinite(h)):
        raise ValueError(f"H must be a finite (3, 3) matrix, got shape {h.shape}")
    return h


def project_plane_points(H: ArrayLike, xy_m: ArrayLike) -> NDArray[np.float64]:
    """Project plane points into the image.

    Parameters
    ----------
    H : (3, 3) array_like
        Plane-to-image homography (:func:`plane_to_image_homography`, or a truth file's ``H``).
    xy_m : (N, 2) array_like, float, metres (X, Y)
        Points on the reef plane.

    Returns
    -------
    (N, 2) ndarray, float, pixels (x, y)
        Image positions; NaN for points behind the camera (depth below ``MIN_DEPTH_M``).
    """
    p = _homogeneous(xy_m, "xy_m") @ _check_homography(H).T
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = p[:, :2] / p[:, 2:3]
    xy[p[:, 2] < MIN_DEPTH_M] = np.nan
    return xy


def backproject_pixels(H: ArrayLike, xy_px: ArrayLike) -> NDArray[np.float64]:
    """Back-project pixels onto the reef plane: the inverse of :func:`project_plane_points`.

    Parameters
    ----------
    H : (3, 3) array_like
        Plane-to-image homography.
    xy_px : (N, 2) array_like, float, pixels (x, y)

    Returns
    -------
    (N, 2) ndarray, float, metres (X, Y)
        Where each pixel's ray meets the plane; NaN where it meets it behind the camera or not at all.
    """
    q = _homogeneous(xy_px, "xy_px") @ np.linalg.inv(_check_homography(H)).T
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = q[:, :2] / q[:, 2:3]
    # q_w = 1 / depth (module docstring), so a ray that meets the plane in front has q_w > 0.
    xy[~(q[:, 2] > 0)] = np.nan
    return xy


def depth_at_pixels(H: ArrayLike, xy_px: ArrayLike) -> NDArray[np.float64]:
    """Depth along the optical axis (metres) of the plane point seen at each pixel, shape ``(N,)``.

    ``inv(H) [x, y, 1] = [X, Y, 1] / Z``, so the depth is the reciprocal of the third coordinate; NaN (or inf)
    where the ray does not meet the plane in front of the camera.
    """
    q_w = _homogeneous(xy_px, "xy_px") @ np.linalg.inv(_check_homography(H))[2]
    with np.errstate(divide="ignore"):
        depth = 1.0 / q_w
    depth[~(q_w > 0)] = np.nan
    return depth


def depth_at_centre(H: ArrayLike, camera: Camera) -> float:
    """Depth of the reef plane along the optical axis at the principal point ``(cx, cy)``, metres."""
    return float(depth_at_pixels(H, camera.centre[None, :])[0])


def pixel_footprint(H: ArrayLike, xy_px: ArrayLike) -> NDArray[np.float64]:
    """Side of the plane patch that one pixel covers (metres per pixel), shape ``(N,)``.

    The square root of the area scale ``|det J|`` of the back-projection at each pixel, where ``J`` is the 2 × 2
    Jacobian of pixel -> plane coordinates. It sets the texture level of detail (:mod:`.texture`).
    """
    g = np.linalg.inv(_check_homography(H))
    q = _homogeneous(xy_px, "xy_px") @ g.T
    xy = q[:, :2] / q[:, 2:3]
    j00 = (g[0, 0] - xy[:, 0] * g[2, 0]) / q[:, 2]
    j01 = (g[0, 1] - xy[:, 0] * g[2, 1]) / q[:, 2]
    j10 = (g[1, 0] - xy[:, 1] * g[2, 0]) / q[:, 2]
    j11 = (g[1, 1] - xy[:, 1] * g[2, 1]) / q[:, 2]
    return np.sqrt(np.abs(j00 * j11 - j01 * j10))


def plane_range_map(H: ArrayLike, camera: Camera) -> NDArray[np.float32]:
    """Distance from the camera centre to the reef along every pixel's ray, shape ``(height, width)``, metres.

    Range = depth · ``sqrt(1 + u²/fx² + v²/fy²)`` with centred ``(u, v)``. Pixels whose ray misses the plane in
    front of the camera get ``inf``.
    """
    g_w = np.linalg.inv(_check_homography(H))[2]
    x = np.arange(camera.width, dtype=np.float64)
    y = np.arange(camera.height, dtype=np.float64)
    q_w = g_w[0] * x[None, :] + g_w[1] * y[:, None] + g_w[2]
    u = (x - camera.cx) / camera.fx
    v = (y - camera.cy) / camera.fy
    ray = np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2)
    with np.errstate(divide="ignore"):
        rng_m = np.where(q_w > 0, ray / q_w, np.inf)
    return rng_m.astype(np.float32)


def clip_plane_polygon(H: ArrayLike, polygon_m: ArrayLike, width: int, height: int) -> NDArray[np.float64]:
    """The visible part of a plane polygon, in pixels: projected and clipped to the image rectangle.

    Clipping (Sutherland–Hodgman) runs in homogeneous image coordinates, where the image rectangle
    ``[-0.5, W - 0.5] x [-0.5, H - 0.5]`` and the near limit ``depth >= MIN_DEPTH_M`` are linear constraints,
    so parts of the polygon behind the camera are cut off correctly before the perspective division.

    Parameters
    ----------
    H : (3, 3) array_like
        Plane-to-image homography.
    polygon_m : (N, 2) array_like, float, metres (X, Y)
        Polygon vertices in order (convex or not).
    width, height : int
        Image size in pixels.

    Returns
    -------
    (M, 2) ndarray, float, pixels (x, y)
        The clipped outline; ``(0, 2)`` when no part of the polygon is in view.
    """
    p = _homogeneous(polygon_m, "polygon_m") @ _check_homography(H).T
    constraints = (  # each row l: keep l · (x_h, y_h, w, 1) >= 0
        (0.0, 0.0, 1.0, -MIN_DEPTH_M),
        (1.0, 0.0, 0.5, 0.0),
        (-1.0, 0.0, width - 0.5, 0.0),
        (0.0, 1.0, 0.5, 0.0),
        (0.0, -1.0, height - 0.5, 0.0),
    )
    for c in constraints:
        if len(p) == 0:
            break
        side = p @ np.asarray(c[:3]) + c[3]
        kept = []
        for i in range(len(p)):
            j = (i + 1) % len(p)
            if side[i] >= 0:
                kept.append(p[i])
            if (side[i] >= 0) != (side[j] >= 0):
                t = side[i] / (side[i] - side[j])
                kept.append(p[i] + t * (p[j] - p[i]))
        p = np.array(kept).reshape(-1, 3)
    return p[:, :2] / p[:, 2:3]
