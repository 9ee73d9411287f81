"""Image Jacobian (interaction matrix) of point features, in pixels (paper Eq. 2 and Eq. 3; design §2).

Convention (written once; every formula in pgv cites it)
--------------------------------------------------------
ViSP's ``vpFeaturePoint::interaction`` (Chaumette & Hutchinson 2006): for a static scene point seen at
normalized coordinates ``(x, y) = (u / fx, v / fy)`` with depth ``Z`` (metres, along the optical axis), and the
camera moving with velocity ``(vx, vy, vz, ωx, ωy, ωz)`` in its own frame (x right, y down, z forward; m/s and
rad/s; see :mod:`pgv.perceptibility.camera`), the image velocity of the point in pixels per second is
``(u̇, v̇) = L · (vx, vy, vz, ωx, ωy, ωz)`` with::

    L = [ fx ]   [ -1/Z    0    x/Z    x·y      -(1 + x²)    y ]
        [ fy ] ∘ [   0   -1/Z   y/Z   1 + y²      -x·y      -x ]

(row 1 scaled by ``fx``, row 2 by ``fy``). With square pixels (``fx = fy = f``) this is design §2's ``L``, e.g. the
``ωy`` column is ``(-(f² + u²)/f, -u·v/f)``: turning the camera right (``ωy > 0``) moves every point left.

Hutchinson, Hager & Corke (1996), the source of the paper's Eq. 2, write the same matrix with the opposite
overall sign. As printed, the paper's Eq. 2 also garbles three rotation entries (row 1 ``ωy``, row 2 ``ωx`` and
``ωy``; its rotation block would be singular at the image centre) and its Eq. 3 is garbled too; the rotation-only
block used here (task ``rot2``) is::

    J_rot(u, v) = [ u·v/f       -(f² + u²)/f ]      |det J_rot| = f² + u² + v²   (= fx·fy·(1 + x² + y²))
                  [ (f² + v²)/f  -u·v/f      ]

A global sign never changes a perceptibility (it multiplies ``det`` by ``(±1)^m`` and leaves ``JᵀJ``, ``JJᵀ``
unchanged). Stacked matrices interleave rows point by point: ``(u̇₀, v̇₀, u̇₁, v̇₁, …)``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.perceptibility.camera import Camera
from pgv.perceptibility.params import TASK_COMPONENTS

__all__ = ["TASKS", "VELOCITY_COMPONENTS", "as_depths", "as_points", "interaction_matrix", "task_dimension"]

#: Camera velocity components, in the column order of the full interaction matrix ``L``.
VELOCITY_COMPONENTS: tuple[str, ...] = ("vx", "vy", "vz", "wx", "wy", "wz")

#: Task spaces: task name -> the velocity components it keeps (the columns of its Jacobian); defined, with the task
#: names, in :data:`pgv.perceptibility.params.TASK_COMPONENTS`.
TASKS: Mapping[str, tuple[str, ...]] = TASK_COMPONENTS

_NEEDS_DEPTH = frozenset(("vx", "vy", "vz"))


def as_points(points_px: ArrayLike) -> NDArray[np.float64]:
    """Validate an array of image points.

    Parameters
    ----------
    points_px : (N, 2) array_like, pixels (x, y)
        An empty sequence is accepted as ``N = 0``.

    Returns
    -------
    (N, 2) ndarray, float

    Raises
    ------
    ValueError
        If the shape is not ``(N, 2)`` or a coordinate is not finite.
    """
    points = np.asarray(points_px, dtype=float)
    if points.size == 0:
        return points.reshape(0, 2)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points_px must have shape (N, 2), got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points_px must be finite, got NaN or infinite coordinates")
    return points


def as_depths(depths: ArrayLike, n: int) -> NDArray[np.float64]:
    """Validate per-point depths: shape ``(n,)``, metres, finite and positive.

    Raises
    ------
    ValueError
        If the shape is not ``(n,)`` or a depth is not a positive finite number.
    """
    z = np.asarray(depths, dtype=float)
    if z.shape != (n,):
        raise ValueError(f"depths must have shape ({n},) (one per point), got {z.shape}")
    bad = ~(np.isfinite(z) & (z > 0))
    if bad.any():
        raise ValueError(f"depths must be positive finite metres, got {z[bad][0]!r} at index {int(np.argmax(bad))}")
    return z


def task_dimension(task: str) -> int:
    """Task-space dimension ``m`` (the number of Jacobian columns) of ``task``.

    Raises
    ------
    ValueError
        If ``task`` is not one of :data:`TASKS`.
    """
    return len(_task_columns(task))


def _task_columns(task: str) -> tuple[str, ...]:
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}, got {task!r}")
    return TASKS[task]


def interaction_matrix(
    points_px: ArrayLike, camera: Camera, task: str = "rot2", depths: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Stacked interaction matrix of point features, in pixels (Eq. 2, Eq. 3; convention in the module docstring).

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y), origin top-left
        Image positions of the points; converted to centred/normalized coordinates by ``camera``.
    camera : Camera
        Intrinsics (``fx``, ``fy``, principal point).
    task : {"rot2", "yaw", "full6"}
        Task space, i.e. which velocity columns to keep (:data:`TASKS`).
    depths : (n,) array_like, metres, optional
        Depth ``Z`` of each point along the optical axis. Required by ``full6``; ignored by the rotation-only
        tasks (but validated when given).

    Returns
    -------
    (2n, m) ndarray, float
        Rows ``(u̇₀, v̇₀, u̇₁, v̇₁, …)`` in px/s per unit velocity, columns the components of ``TASKS[task]``:
        pixels per radian for rotations, pixels per metre for translations.

    Raises
    ------
    ValueError
        For an unknown task, badly shaped or non-finite points, or missing / non-positive depths for ``full6``.
    """
    columns = _task_columns(task)
    points = as_points(points_px)
    n = len(points)
    if depths is None and _NEEDS_DEPTH.intersection(columns):
        raise ValueError(f"task {task!r} needs depths (one positive depth in metres per point), got None")
    x, y = camera.to_normalized(points).T
    inv_z = None if depths is None else 1.0 / as_depths(depths, n)
    # Only the kept columns of L, each as its (ẋ, ẏ) rows per unit of the velocity component (normalized), then
    # rows to pixels: u̇ = fx·ẋ, v̇ = fy·ẏ. J[2i + r, c] = L[c][r][i] · (fx, fy)[r], rows interleaved point by point.
    J = np.empty((n, 2, len(columns)))
    for c, component in enumerate(columns):
        dx, dy = _normalized_column(component, x, y, inv_z)
        J[:, 0, c] = dx * camera.fx
        J[:, 1, c] = dy * camera.fy
    return J.reshape(2 * n, len(columns))


def _normalized_column(
    component: str, x: NDArray[np.float64], y: NDArray[np.float64], inv_z: NDArray[np.float64] | None
) -> tuple[NDArray[np.float64] | float, NDArray[np.float64] | float]:
    """Column ``component`` of the normalized ``L`` (module docstring): ``(ẋ, ẏ)`` per unit velocity, each ``(n,)``.

    ``x, y`` are the normalized coordinates, ``inv_z`` is ``1 / Z`` in 1/metres (None only when no translation
    column is asked for). A zero entry is returned as the float ``0.0``.
    """
    if component == "wx":
        return x * y, 1.0 + y * y
    if component == "wy":
        return -(1.0 + x * x), -(x * y)
    if component == "wz":
        return y, -x
    assert inv_z is not None
    if component == "vx":
        return -inv_z, 0.0
    if component == "vy":
        return 0.0, -inv_z
    return x * inv_z, y * inv_z
