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

__all__ = ["PDServo", "PitchServo", "ServoError", "YawServo", "servo_error"]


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

    def step(self, error_px: float, dt: float) -> float:
        """One control step.

        Parameters
        ----------
        error_px : float
            The error component, pixels.
        dt : float
            Time since the previous step, seconds, > 0.

        Returns
        -------
        float
            ``kp·e + kd·(e - e_previous)/dt``.

        Raises
        ------
        ValueError
            If ``dt`` is not a positive finite number, or the error is not finite (e.g. a NaN hull centre when
            there are no FOAs: call :meth:`reset` and command nothing instead).
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        if not math.isfinite(error_px):
            raise ValueError(f"error_px must be finite, got {error_px!r}")
        error = float(error_px)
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

    def step(self, error_px: float, dt: float) -> float:
        """One control step on ``ey``; parameters and errors as :meth:`PDServo.step`."""
        return -super().step(error_px, dt)


def _gain(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite non-negative number, got {value!r}")
    return float(value)
