"""Marine snow: particles drifting in the water near the camera.

Particles live in a box that travels with the camera (camera frame, :mod:`.geometry`): ``x`` and ``y`` cover
the view frustum out to ``far_m`` and ``z`` spans ``[near_m, far_m]``. Each particle has a fixed world position
at time 0 and drifts with the current plus its own small velocity; its camera-frame position is wrapped into
the box. So the field is a pure function of the pose and the time (renderable frame by frame, in any order), and
as the camera advances particles stream outwards from the focus of expansion, leave at the near face and come
back, faint and tiny, at the far face. Particles fade in over the far end and out towards the near face so that
wrapping never pops. Near particles are out of focus: drawn larger and fainter (a thin-lens circle of confusion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility.camera import Camera
from pgv.synthetic.geometry import CameraPose

__all__ = ["MarineSnow", "SnowParams"]

#: Sub-pixel bits of the circle centres and radii given to ``cv2.circle``.
_SHIFT = 4
#: Smallest radius a particle is drawn with, pixels; smaller ones are drawn this size and fainter.
_MIN_RADIUS_PX = 0.7


@dataclass(frozen=True)
class SnowParams:
    """The particle field.

    Parameters
    ----------
    density_per_m3 : float
        Particles per cubic metre at turbidity 1 (scaled by the turbidity; 0 disables marine snow).
    near_m, far_m : float
        Depth range of the particle box, metres.
    fade_m : float
        Depth over which particles fade in at the far face and out at the near face, metres.
    diameter_m : (float, float)
        Particle diameter range (log-uniform), metres.
    opacity : float
        Opacity of an in-focus particle that covers a whole pixel.
    albedo : float
        Reflectance of a particle in the ambient daylight (its colour is ``albedo · E``, :mod:`.water`).
    current_m_s : (float, float, float)
        Mean drift of the water in the world frame, m/s.
    jitter_m_s : float
        Standard deviation of each particle's own velocity, m/s.
    focus_m : float
        Focus distance of the camera, metres.
    aperture_m : float
        Effective aperture diameter for the circle of confusion, metres.
    """

    density_per_m3: float = 25.0
    near_m: float = 0.15
    far_m: float = 4.0
    fade_m: float = 0.6
    diameter_m: tuple[float, float] = (0.001, 0.008)
    opacity: float = 0.9
    albedo: float = 0.8
    current_m_s: tuple[float, float, float] = (0.05, 0.015, 0.0)
    jitter_m_s: float = 0.02
    focus_m: float = 2.0
    aperture_m: float = 0.006

    def __post_init__(self) -> None:
        if not (math.isfinite(self.density_per_m3) and self.density_per_m3 >= 0):
            raise ValueError(f"density_per_m3 must be non-negative, got {self.density_per_m3!r}")
        if not (0 < self.near_m < self.far_m and self.fade_m > 0):
            raise ValueError(
                f"need 0 < near_m < far_m and fade_m > 0, got {self.near_m!r}, {self.far_m!r}, {self.fade_m!r}"
            )
        lo, hi = self.diameter_m
        if not 0 < lo <= hi:
            raise ValueError(f"diameter_m must be a range (low, high) with 0 < low <= high, got {self.diameter_m!r}")
        for name in ("opacity", "albedo"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")


class MarineSnow:
    """Renders the particle field's opacity for a pose and a time (module docstring).

    Parameters
    ----------
    params : SnowParams
    camera : Camera
    turbidity : float
        Scales the particle density.
    rng : numpy.random.Generator
        Source of the particles.
    """

    def __init__(self, params: SnowParams, camera: Camera, turbidity: float, rng: np.random.Generator) -> None:
        self.params = params
        self.camera = camera
        p = params
        half_x = p.far_m * (camera.width / 2 + 2) / camera.fx
        half_y = p.far_m * (camera.height / 2 + 2) / camera.fy
        self._lo = np.array([-half_x, -half_y, p.near_m])
        self._size = np.array([2 * half_x, 2 * half_y, p.far_m - p.near_m])
        n = round(p.density_per_m3 * turbidity * float(np.prod(self._size)))
        self._start = self._lo + rng.uniform(0, 1, (n, 3)) * self._size
        self._velocity = np.asarray(p.current_m_s) + rng.normal(0, p.jitter_m_s, (n, 3))
        self._diameter = np.exp(rng.uniform(math.log(p.diameter_m[0]), math.log(p.diameter_m[1]), n))

    def __len__(self) -> int:
        return len(self._diameter)

    def opacity(self, pose: CameraPose, time_s: float) -> NDArray[np.uint8] | None:
        """Opacity of the particles at each pixel (0..255), shape ``(height, width)``; None if there are none."""
        if not len(self):
            return None
        p, cam = self.params, self.camera
        world = self._start + self._velocity * time_s - np.asarray(pose.position_m)
        q = world @ pose.rotation  # rows: Rᵀ (p - C), camera frame
        q = self._lo + np.mod(q - self._lo, self._size)
        z = q[:, 2]
        x = cam.fx * q[:, 0] / z + cam.cx
        y = cam.fy * q[:, 1] / z + cam.cy
        sharp = 0.5 * self._diameter * cam.fx / z
        blur = 0.5 * p.aperture_m * cam.fx * np.abs(1.0 / z - 1.0 / p.focus_m)
        radius = np.sqrt(sharp**2 + blur**2)
        # The particle's light spreads over its blurred disc.
        drawn = np.maximum(radius, _MIN_RADIUS_PX)
        alpha = p.opacity * (sharp / drawn) ** 2
        fade = np.clip((p.far_m - z) / p.fade_m, 0, 1) * np.clip((z - p.near_m) / p.fade_m, 0, 1)
        alpha *= fade
        visible = (
            (alpha * 255 >= 1)
            & (x > -drawn - 1)
            & (x < cam.width + drawn)
            & (y > -drawn - 1)
            & (y < cam.height + drawn)
        )
        layer = np.zeros((cam.height, cam.width), np.uint8)
        scale = 1 << _SHIFT
        order = np.argsort(-z[visible])  # far first, near on top
        for xi, yi, ri, ai in zip(
            (x[visible][order] * scale).round().astype(int).tolist(),
            (y[visible][order] * scale).round().astype(int).tolist(),
            (drawn[visible][order] * scale).round().astype(int).tolist(),
            (alpha[visible][order] * 255).round().astype(int).tolist(),
            strict=True,
        ):
            cv2.circle(layer, (xi, yi), ri, ai, -1, cv2.LINE_AA, _SHIFT)
        return layer
