"""PD visual servo on the hull-centre error (paper Section V, VI; design §7).

Sign convention (written once)
------------------------------
Commands are camera angular rates in rad/s about the axes of :mod:`pgv.perceptibility.camera` (x right, y down,
z forward); the error is the hull centre minus the principal point, ``e = (ex, ey)`` in pixels.

* **Yaw**: a positive yaw rate is ``ωy > 0``, a rotation about +y (pointing down), which turns the optical axis
  from +z towards +x: the camera turns right. By the interaction matrix (:mod:`pgv.perceptibility.jacobian`)
  ``u̇ = -(f² + u²)/f · ωy``, so a hull centre to the right (``ex > 0``) needs ``ωy > 0``:
  :class:`YawServo` commands ``ωy = kp·ex + kd·dex/dt``, which with ``kp, kd >= 0`` turns the camera towards the
  hull centre and shrinks ``|ex|``.
* **Pitch**: a positive pitch rate is ``ωx > 0``, a rotation about +x (pointing right), which turns the optical
  axis from +z towards -y: the camera turns up, and points move down, ``v̇ = (f² + v²)/f · ωx``. A hull centre
  below the centre (``ey > 0``) needs ``ωx < 0``: :class:`PitchServo` commands ``ωx = -(kp·ey + kd·dey/dt)``.

Gains are non-negative: the sign lives in the convention, not in the gains.
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.perceptibility.camera import Camera

__all__ = [
    "AIMS", "DERIVATIVES", "PDServo", "PitchServo", "ServoError", "YawServo", "matched_motion_rate", "salient_centre",
    "servo_error",
]

#: Aim points of the servo error: ``hull``, the centre of the kept FOAs' hull (the paper); ``salient``, the centroid
#: of the mask's salient superpixels (:func:`salient_centre`).
AIMS: tuple[str, ...] = ("hull", "salient")

#: Sources of the PD law's error rate: ``hull`` differences the hull-centre error from frame to frame;
#: ``foas`` is the image motion of the FOAs matched in both frames (:func:`matched_motion_rate`).
DERIVATIVES: tuple[str, ...] = ("hull", "foas")


class ServoError(NamedTuple):
    """Visual error of the hull centre (design §7)."""

    #: ``(ex, ey)`` = hull centre - principal point, pixels, shape ``(2,)``.
    px: NDArray[np.float64]
    #: ``(atan(ex / fx), atan(ey / fy))``, radians, shape ``(2,)``.
    rad: NDArray[np.float64]


def servo_error(hull_centre_px: ArrayLike, camera: Camera) -> ServoError:
    """Error between the hull centre and the image centre, in pixels and as angles (design §7).

    Parameters
    ----------
    hull_centre_px : (2,) array_like, pixels (x, y)
        E.g. :func:`pgv.perceptibility.hull.hull_centre`; NaN (no FOAs) gives a NaN error.
    camera : Camera

    Returns
    -------
    ServoError
        ``px``: ``(ex, ey)`` pixels; ``rad``: ``(atan(ex / fx), atan(ey / fy))`` radians.

    Raises
    ------
    ValueError
        If ``hull_centre_px`` does not have shape ``(2,)``.
    """
    centre = np.asarray(hull_centre_px, dtype=float)
    if centre.shape != (2,):
        raise ValueError(f"hull_centre_px must have shape (2,), got {centre.shape}")
    error = camera.to_centred(centre)
    return ServoError(error, camera.angle_of(error))


def salient_centre(xy: ArrayLike, saliency: ArrayLike, area: ArrayLike, fraction: float) -> NDArray[np.float64]:
    """Centroid of the salient superpixels of a frame, weighted by saliency and area (design §7).

    The FOAs track the physical points they were placed on, which may all lie on one side of the target; their hull
    centre then stays off the target's centre, by an image offset that grows as 1/distance while the camera closes
    in. The salient superpixels of the frame cover the salient object itself, so their centroid does not depend on
    where the FOAs started.

    Parameters
    ----------
    xy : (n, 2) array_like, float, pixels (x, y)
        Superpixel centroids (:class:`pgv.perceptibility.superpixels.Candidates`).
    saliency : (n,) array_like, float, >= 0
        Their mean saliency.
    area : (n,) array_like, float, square pixels, >= 0
        Their areas.
    fraction : float
        A superpixel counts when its saliency is at least ``fraction`` times the frame's highest; in [0, 1].

    Returns
    -------
    (2,) ndarray, float, pixels (x, y)
        ``sum(w·xy) / sum(w)`` with ``w = saliency·area`` over the superpixels that count; NaN when there is none
        (no superpixel, or no saliency or area above 0).

    Raises
    ------
    ValueError
        If the shapes do not match or ``fraction`` is not in [0, 1].
    """
    xy_ = np.asarray(xy, dtype=float)
    sal, area_ = np.asarray(saliency, dtype=float).reshape(-1), np.asarray(area, dtype=float).reshape(-1)
    if xy_.shape != (sal.size, 2) or area_.shape != sal.shape:
        raise ValueError(f"xy must have shape (n, 2) and saliency, area (n,), got {xy_.shape}, {sal.shape}, "
                         f"{area_.shape}")
    if not (math.isfinite(fraction) and 0.0 <= fraction <= 1.0):
        raise ValueError(f"fraction must be in [0, 1], got {fraction!r}")
    if sal.size == 0 or not np.nanmax(sal) > 0:
        return np.full(2, np.nan)
    keep = sal >= fraction * np.nanmax(sal)
    weight = sal[keep] * area_[keep]
    total = weight.sum()
    if not total > 0:
        return np.full(2, np.nan)
    return np.asarray((xy_[keep] * weight[:, None]).sum(axis=0) / total, dtype=float)


def matched_motion_rate(
    previous_ids: ArrayLike, previous_xy: ArrayLike, ids: ArrayLike, xy: ArrayLike, dt: float
) -> NDArray[np.float64] | None:
    """Mean image velocity of the FOAs present in two consecutive frames (design §7).

    Under a camera rotation every point of a distant target moves by about the same image displacement, so the
    mean displacement of the matched FOAs estimates the rate of the hull-centre error without the jumps of the hull
    centre itself when FOAs are added, lost or removed (the centre of another set of points).

    Parameters
    ----------
    previous_ids : (m,) array_like, int
        FOA IDs of the previous frame.
    previous_xy : (m, 2) array_like, float, pixels (x, y)
        Their positions in the previous frame.
    ids : (n,) array_like, int
        FOA IDs of this frame.
    xy : (n, 2) array_like, float, pixels (x, y)
        Their positions in this frame.
    dt : float
        Time between the two frames, seconds, > 0.

    Returns
    -------
    (2,) ndarray, float, pixels/second, or None
        ``mean(xy_t - xy_{t-1}) / dt`` over the IDs in both frames (with finite positions); ``None`` when no FOA is in
        both.

    Raises
    ------
    ValueError
        If ``dt`` is not a positive finite number, or the IDs and positions do not match in shape.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
    p_ids, ids_ = np.asarray(previous_ids).reshape(-1), np.asarray(ids).reshape(-1)
    p_xy, xy_ = np.asarray(previous_xy, dtype=float), np.asarray(xy, dtype=float)
    if p_xy.shape != (p_ids.size, 2) or xy_.shape != (ids_.size, 2):
        raise ValueError(f"positions must have shape (n, 2) matching the IDs, got {p_xy.shape} for {p_ids.size} "
                         f"and {xy_.shape} for {ids_.size} IDs")
    _, i_prev, i_now = np.intersect1d(p_ids, ids_, assume_unique=True, return_indices=True)
    motion = xy_[i_now] - p_xy[i_prev]
    motion = motion[np.all(np.isfinite(motion), axis=1)]
    if motion.shape[0] == 0:
        return None
    return motion.mean(axis=0) / dt


class PDServo:
    """Discrete PD law ``r = kp·e + kd·de/dt`` on one error component (design §7).

    The derivative term is 0 on the first step and on the first step after :meth:`reset`.

    Parameters
    ----------
    kp : float
        Proportional gain, command units per pixel (rad/s per px for the angular servos); finite, >= 0.
    kd : float
        Derivative gain, command units per pixel/second (rad per px); finite, >= 0.

    Raises
    ------
    ValueError
        If a gain is not a finite non-negative number.
    """

    def __init__(self, kp: float, kd: float = 0.0) -> None:
        self._kp = _gain("kp", kp)
        self._kd = _gain("kd", kd)
        self._previous: float | None = None

    @property
    def kp(self) -> float:
        """Proportional gain."""
        return self._kp

    @property
    def kd(self) -> float:
        """Derivative gain."""
        return self._kd

    def __repr__(self) -> str:
        return f"{type(self).__name__}(kp={self._kp!r}, kd={self._kd!r})"

    def step(self, error_px: float, dt: float, rate_px_s: float | None = None) -> float:
        """One control step.

        Parameters
        ----------
        error_px : float
            The error component, pixels.
        dt : float
            Time since the previous step, seconds, > 0.
        rate_px_s : float, optional
            The error's rate of change, pixels/second, if the caller measured it (e.g.
            :func:`matched_motion_rate`, the image motion of the points behind the error); ``None`` differences
            the error: ``(e - e_previous)/dt``, 0 on the first step and on the first step after :meth:`reset`.

        Returns
        -------
        float
            ``kp·e + kd·ė``.

        Raises
        ------
        ValueError
            If ``dt`` is not a positive finite number, or the error or the given rate is not finite (e.g. a NaN
            hull centre when there are no FOAs: call :meth:`reset` and command nothing instead).
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        if not math.isfinite(error_px):
            raise ValueError(f"error_px must be finite, got {error_px!r}")
        error = float(error_px)
        if rate_px_s is not None:
            if not math.isfinite(rate_px_s):
                raise ValueError(f"rate_px_s must be finite, got {rate_px_s!r}")
            rate = float(rate_px_s)
        else:
            rate = 0.0 if self._previous is None else (error - self._previous) / dt
        self._previous = error
        return self._kp * error + self._kd * rate

    def reset(self) -> None:
        """Forget the previous error, so that the next step has no derivative term."""
        self._previous = None


class YawServo(PDServo):
    """Yaw-rate servo: ``ωy = kp·ex + kd·dex/dt`` in rad/s, ``ex`` in pixels (module docstring for the sign)."""


class PitchServo(PDServo):
    """Pitch-rate servo: ``ωx = -(kp·ey + kd·dey/dt)`` in rad/s, ``ey`` in pixels (module docstring for the sign)."""

    def step(self, error_px: float, dt: float, rate_px_s: float | None = None) -> float:
        """One control step on ``ey``; parameters and errors as :meth:`PDServo.step`."""
        return -super().step(error_px, dt, rate_px_s)


def _gain(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite non-negative number, got {value!r}")
    return float(value)
