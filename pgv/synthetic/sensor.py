"""The camera's sensor and processing: vignetting, white balance, exposure, noise and the tone curve.

Radiance (linear, BGR) becomes an 8-bit BGR frame in the steps of a simple camera pipeline:

1. vignetting ``1 - vignetting · (ρ / ρ_corner)²`` (ρ: distance from the image centre) and white-balance gains;
2. exposure ``exposure · (target_level / mean) ** auto_exposure``: partial auto-exposure on the frame mean,
   so that the dark close reef and the bright hazy distance both stay readable;
3. sensor noise, Gaussian with variance ``read_noise² + shot_noise² · signal``;
4. tone curve ``1 - exp(-x)`` (linear at the bottom, soft shoulder, never clips), gamma ``1 / gamma`` and an
   S-curve ``z + contrast · z (1 - z) (2z - 1)`` for the punch of a diving camera, applied as one lookup table.

Lossy video compression happens later, when the frames are encoded (``pgv.video.source``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["Sensor", "SensorParams"]

RGB = tuple[float, float, float]

#: Extra rows and columns of each pre-drawn noise tile, so that frames can take shifted crops of it.
_NOISE_MARGIN = 64
#: Tone lookup table: index = linear exposed signal · _LUT_SCALE (16 bits, so signals up to 8 are mapped).
_LUT_SCALE = 8192.0


@dataclass(frozen=True)
class SensorParams:
    """Camera response.

    Parameters
    ----------
    exposure : float
        Gain on the radiance before the tone curve.
    auto_exposure : float
        0: fixed exposure; 1: every frame's mean brought to ``target_level``; between: partial.
    target_level : float
        Frame mean (linear, after white balance) that auto-exposure aims at.
    white_balance_rgb : RGB
        Per-channel gains (a diving camera's partial correction of the blue cast).
    vignetting : float
        Relative darkening at the image corners.
    read_noise : float
        Standard deviation of the signal-independent noise, linear units (0 with ``shot_noise = 0`` disables noise).
    shot_noise : float
        Standard deviation of the signal-dependent noise at signal 1.
    gamma : float
        Display gamma of the output.
    contrast : float
        Strength of the S-curve in [0, 1] (0: none).
    noise_tiles : int
        Pre-drawn unit-noise tiles; each frame uses a random shifted crop of one (drawing fresh noise costs more
        than the rest of the frame).
    """

    exposure: float = 1.0
    auto_exposure: float = 0.4
    target_level: float = 0.22
    white_balance_rgb: RGB = (1.3, 1.0, 0.85)
    vignetting: float = 0.25
    read_noise: float = 0.006
    shot_noise: float = 0.012
    gamma: float = 2.2
    contrast: float = 0.7
    noise_tiles: int = 3

    def __post_init__(self) -> None:
        for name in ("exposure", "target_level", "gamma"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        for name in ("auto_exposure", "vignetting", "contrast"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")
        for name in ("read_noise", "shot_noise"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        if len(self.white_balance_rgb) != 3 or not all(g > 0 for g in self.white_balance_rgb):
            raise ValueError(f"white_balance_rgb must be three positive gains, got {self.white_balance_rgb!r}")
        if int(self.noise_tiles) != self.noise_tiles or self.noise_tiles < 1:
            raise ValueError(f"noise_tiles must be a positive integer, got {self.noise_tiles!r}")

    @property
    def noisy(self) -> bool:
        """Whether any sensor noise is added."""
        return self.read_noise > 0 or self.shot_noise > 0


class Sensor:
    """Turns radiance into 8-bit frames (module docstring).

    Parameters
    ----------
    params : SensorParams
    width, height : int
        Frame size, pixels.
    rng : numpy.random.Generator
        Source of the noise tiles.
    """

    def __init__(self, params: SensorParams, width: int, height: int, rng: np.random.Generator) -> None:
        self.params = params
        self.width, self.height = width, height
        x = (np.arange(width, dtype=np.float32) - (width - 1) / 2) / (width / 2)
        y = (np.arange(height, dtype=np.float32) - (height - 1) / 2) / (height / 2)
        rho2 = (x[None, :] ** 2 + y[:, None] ** 2) / 2.0
        vignette = 1.0 - params.vignetting * rho2
        self._gain = cv2.merge([vignette * np.float32(g) for g in params.white_balance_rgb[::-1]])
        self._tiles = [
            rng.standard_normal((height + _NOISE_MARGIN, width + _NOISE_MARGIN, 3), dtype=np.float32)
            for _ in range(params.noise_tiles if params.noisy else 0)
        ]
        signal = np.arange(65536) / _LUT_SCALE
        z = (1.0 - np.exp(-signal)) ** (1.0 / params.gamma)
        z += params.contrast * z * (1.0 - z) * (2.0 * z - 1.0)
        self._lut = np.round(255.0 * z).astype(np.uint8)

    def capture(self, radiance: NDArray[np.float32], rng: np.random.Generator) -> NDArray[np.uint8]:
        """One frame.

        Parameters
        ----------
        radiance : (height, width, 3) ndarray, float32, BGR, linear
        rng : numpy.random.Generator
            Chooses this frame's noise (tile, shift and sign).

        Returns
        -------
        (height, width, 3) ndarray, uint8, BGR
        """
        p = self.params
        x = cv2.multiply(radiance, self._gain)
        mean = float(np.mean(cv2.mean(x)[:3]))
        gain = p.exposure * (p.target_level / max(mean, 1e-6)) ** p.auto_exposure
        x *= np.float32(gain)
        if self._tiles:  # noise at the exposed level
            tile = self._tiles[int(rng.integers(len(self._tiles)))]
            dy, dx = (int(v) for v in rng.integers(0, _NOISE_MARGIN, 2))
            unit = tile[dy : dy + self.height, dx : dx + self.width]
            sigma = np.maximum(x, 0) * np.float32(p.shot_noise**2)
            sigma += np.float32(p.read_noise**2)
            cv2.sqrt(sigma, sigma)
            sigma *= unit if rng.integers(2) else -unit
            x += sigma
        x *= np.float32(_LUT_SCALE)
        np.clip(x, 0.0, 65535.0, out=x)
        return np.take(self._lut, x.astype(np.uint16))
