"""Pinhole camera: intrinsics and the one place that converts pixel <-> centred coordinates.

Conventions (used by every module of pgv; design §2)
-------------------------------------------------
* **Pixel coordinates** ``(x, y)``: origin at the top-left pixel's centre, x to the right, y down, in pixels.
  Pixel centres lie on integers, as in OpenCV, so the image spans ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``.
  Every file pgv writes carries pixel coordinates.
* **Centred coordinates** ``(u, v) = (x - cx, y - cy)``, in pixels, used by all the math
  (interaction matrices, perceptibility). The default principal point is the image centre,
  ``cx = (W - 1) / 2``, ``cy = (H - 1) / 2``.
* **Normalized coordinates** ``(u / fx, v / fy)``, dimensionless.
* **Camera frame**: x right, y down, z forward along the optical axis (right-handed). Velocities are
  ``(vx, vy, vz, ωx, ωy, ωz)`` in m/s and rad/s in that frame (Chaumette & Hutchinson 2006).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["DEFAULT_HFOV_DEG", "Camera"]

#: Horizontal field of view assumed when the user gives no intrinsics: a dome-port action camera (design §2).
DEFAULT_HFOV_DEG = 90.0


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics of a ``width x height`` image.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx : float
        Horizontal focal length in pixels.
    fy : float, optional
        Vertical focal length in pixels; defaults to ``fx`` (square pixels).
    cx, cy : float, optional
        Principal point in pixel coordinates; default the image centre ``((W - 1) / 2, (H - 1) / 2)``.

    Raises
    ------
    ValueError
        If the size is not positive or a focal length is not a positive finite number.
    """

    width: int
    height: int
    fx: float
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    _pp: tuple[float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if int(self.width) != self.width or int(self.height) != self.height or self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be positive integers, got {self.width}x{self.height}")
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number of pixels, got {value!r}")
        for name in ("cx", "cy"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number of pixels, got {value!r}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "fx", float(self.fx))
        object.__setattr__(self, "fy", float(self.fx if self.fy is None else self.fy))
        object.__setattr__(self, "cx", float((self.width - 1) / 2 if self.cx is None else self.cx))
        object.__setattr__(self, "cy", float((self.height - 1) / 2 if self.cy is None else self.cy))
        object.__setattr__(self, "_pp", (self.cx, self.cy))

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float = DEFAULT_HFOV_DEG) -> Camera:
        """Camera with square pixels whose horizontal field of view is ``hfov_deg``.

        ``fx = (W / 2) / tan(hfov / 2)``; e.g. 1280 px at 90° gives ``fx = 640``.

        Raises
        ------
        ValueError
            If ``hfov_deg`` is not in (0, 180).
        """
        if not (0.0 < hfov_deg < 180.0):
            raise ValueError(f"hfov_deg must be in (0, 180) degrees, got {hfov_deg!r}")
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, fx)

    @property
    def f(self) -> float:
        """Geometric-mean focal length ``sqrt(fx * fy)`` in pixels (equals ``fx`` for square pixels)."""
        return math.sqrt(self.fx * self.fy)

    @property
    def centre(self) -> NDArray[np.float64]:
        """Principal point ``(cx, cy)`` in pixel coordinates, shape ``(2,)``."""
        return np.array(self._pp, dtype=float)

    @property
    def K(self) -> NDArray[np.float64]:
        """Intrinsic matrix, shape ``(3, 3)``: ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view in degrees, ``2 atan(W / (2 fx))``."""
        return math.degrees(2.0 * math.atan(self.width / (2.0 * self.fx)))

    def to_centred(self, points_px: ArrayLike) -> NDArray[np.float64]:
        """Pixel ``(x, y)`` -> centred ``(u, v) = (x - cx, y - cy)``.

        Parameters
        ----------
        points_px : (N, 2) or (2,) array_like, pixels (x, y), origin top-left.

        Returns
        -------
        (N, 2) or (2,) ndarray, float, pixels (u, v) relative to the principal point.
        """
        return np.asarray(points_px, dtype=float) - self.centre

    def to_pixels(self, points_uv: ArrayLike) -> NDArray[np.float64]:
        """Centred ``(u, v)`` -> pixel ``(x, y)``; the inverse of :meth:`to_centred`."""
        return np.asarray(points_uv, dtype=float) + self.centre

    def to_normalized(self, points_px: ArrayLike) -> NDArray[np.float64]:
        """Pixel ``(x, y)`` -> normalized ``((x - cx) / fx, (y - cy) / fy)``, dimensionless."""
        return self.to_centred(points_px) / np.array([self.fx, self.fy])

    def angle_of(self, offset_px: ArrayLike) -> NDArray[np.float64]:
        """Angles ``(atan(u / fx), atan(v / fy))`` in radians of centred offsets ``(u, v)`` in pixels."""
        return np.arctan(np.asarray(offset_px, dtype=float) / np.array([self.fx, self.fy]))

    def contains(self, points_px: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
        """Whether pixel points lie inside the image (shrunk by ``margin`` pixels on each side), shape ``(N,)``."""
        p = np.atleast_2d(np.asarray(points_px, dtype=float))
        lo = -0.5 + margin
        return (
            (p[:, 0] >= lo)
            & (p[:, 0] <= self.width - 0.5 - margin)
            & (p[:, 1] >= lo)
            & (p[:, 1] <= self.height - 0.5 - margin)
        )

    def to_dict(self) -> dict[str, float | int]:
        """Plain dict ``{width, height, fx, fy, cx, cy}`` for manifests and truth files."""
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}
