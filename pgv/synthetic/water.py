"""Underwater image formation: range-dependent attenuation, backscatter and surface caustics.

Per colour channel c, the radiance reaching the camera from a reef point at range r (metres along the ray) is

    I_c = J_c · E_c · S(x, t) · exp(-β_c r)  +  B∞_c · (1 - exp(-β_c r))

(the simplified model of Jaffe 1990 and McGlamery 1975, with one coefficient for the direct and the backscattered
light; Akkaynak & Treibitz 2018 discuss when they differ). ``J`` is the reef albedo, ``E`` the ambient daylight
at the reef (blue-green: red is absorbed on the way down), ``S`` the surface-caustic illumination pattern with its
flicker, ``β_c = a_c + turbidity · b_c`` the attenuation (absorption ``a``, strongest in red; scattering ``b``
from suspended particles) and ``B∞_c = E_c · turbidity · b_c / β_c`` the veiling light of an infinitely deep
water column, towards which distant reef fades. Channels are BGR, as in OpenCV; parameters are RGB.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.synthetic.trajectory import SmoothWander

__all__ = ["Water", "WaterParams"]

RGB = tuple[float, float, float]

#: Caustic network: cells across a tile, relative width of the spectral ring that makes them, and line width in
#: units of the band-limited noise's standard deviation.
_CAUSTIC_CELLS, _CAUSTIC_RING_WIDTH, _CAUSTIC_LINE_WIDTH = 4.0, 0.4, 0.5
#: The two drifting caustic layers: scale and rotation (radians) of each.
_CAUSTIC_LAYERS = ((1.0, 0.0), (1.37, 1.1))
#: Sinusoids in the flicker signal.
_FLICKER_COMPONENTS = 4


@dataclass(frozen=True)
class WaterParams:
    """The water column and its light.

    Parameters
    ----------
    turbidity : float
        Scale of the particle scattering (0: clear water, absorption only; 1: a typical reef; 3: murky).
    absorption_rgb_per_m : RGB
        Absorption coefficients of the water, 1/m (red strongest, blue weakest).
    scattering_rgb_per_m : RGB
        Scattering coefficients at turbidity 1, 1/m.
    ambient_rgb : RGB
        Ambient daylight at the reef, relative (blue-green: a few metres of water above).
    caustic_strength : float
        Relative modulation of the illumination by surface caustics (0 disables them).
    caustic_cell_m : float
        Typical size of a caustic network cell on the reef, metres.
    caustic_speed_m_s : float
        Drift speed of the caustic pattern, m/s.
    caustic_tile_px : int
        Side of the periodic caustic pattern, texels (one tile spans ``_CAUSTIC_CELLS`` cells).
    flicker_strength : float
        Relative amplitude of the global brightness flicker of the caustics (0 disables it).
    flicker_band_hz : (float, float)
        Frequency band of the flicker, Hz.
    """

    turbidity: float = 1.0
    absorption_rgb_per_m: RGB = (0.30, 0.05, 0.035)
    scattering_rgb_per_m: RGB = (0.045, 0.05, 0.055)
    ambient_rgb: RGB = (0.55, 0.85, 1.0)
    caustic_strength: float = 0.15
    caustic_cell_m: float = 0.35
    caustic_speed_m_s: float = 0.12
    caustic_tile_px: int = 256
    flicker_strength: float = 0.04
    flicker_band_hz: tuple[float, float] = (0.3, 1.5)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.turbidity) and 0 <= self.turbidity <= 10):
            raise ValueError(f"turbidity must be in [0, 10], got {self.turbidity!r}")
        for name in ("absorption_rgb_per_m", "scattering_rgb_per_m", "ambient_rgb"):
            value = getattr(self, name)
            if len(value) != 3 or not all(math.isfinite(v) and v >= 0 for v in value):
                raise ValueError(f"{name} must be three non-negative numbers, got {value!r}")
        for name in ("caustic_strength", "flicker_strength"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")
        if not (self.caustic_cell_m > 0 and self.caustic_speed_m_s >= 0):
            raise ValueError(
                f"caustic_cell_m must be positive and caustic_speed_m_s non-negative, "
                f"got {self.caustic_cell_m!r} and {self.caustic_speed_m_s!r}"
            )
        if self.caustic_tile_px < 32 or self.caustic_tile_px & (self.caustic_tile_px - 1):
            raise ValueError(f"caustic_tile_px must be a power of two >= 32, got {self.caustic_tile_px!r}")

    @property
    def attenuation_rgb_per_m(self) -> NDArray[np.float64]:
        """``β = a + turbidity · b``, 1/m, RGB, shape ``(3,)``."""
        return np.asarray(self.absorption_rgb_per_m) + self.turbidity * np.asarray(self.scattering_rgb_per_m)

    @property
    def veiling_light_rgb(self) -> NDArray[np.float64]:
        """``B∞ = E · turbidity · b / β``, RGB, shape ``(3,)``: the colour of deep water."""
        beta = self.attenuation_rgb_per_m
        scatter = self.turbidity * np.asarray(self.scattering_rgb_per_m)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(beta > 0, scatter / beta, 0.0)
        return np.asarray(self.ambient_rgb) * ratio


def _caustic_tile(rng: np.random.Generator, size: int) -> NDArray[np.float32]:
    """A periodic caustic network, mean 1: bright thin lines along the zero crossings of band-limited noise."""
    freq = np.fft.fftfreq(size) * size
    radius = np.hypot(freq[None, :], freq[:, None])
    ring = np.exp(-(((radius - _CAUSTIC_CELLS) / (_CAUSTIC_RING_WIDTH * _CAUSTIC_CELLS)) ** 2))
    spectrum = np.fft.fft2(rng.standard_normal((size, size))) * ring
    noise = np.real(np.fft.ifft2(spectrum))
    noise /= noise.std()
    lines = np.exp(-((noise / _CAUSTIC_LINE_WIDTH) ** 2))
    return (lines / lines.mean()).astype(np.float32)


def _periodic_pyramid(tile: NDArray[np.float32]) -> list[NDArray[np.float32]]:
    """``tile`` and its 2× reductions down to 8 texels, each still periodic."""
    levels = [tile]
    while levels[-1].shape[0] > 8:
        t = levels[-1]
        pad = np.pad(t, 4, mode="wrap")
        levels.append(np.ascontiguousarray(cv2.pyrDown(pad)[2:-2, 2:-2]))
    return levels


class Water:
    """Applies the water model of the module docstring to rendered albedo.

    Parameters
    ----------
    params : WaterParams
    rng : numpy.random.Generator
        Source of the caustic pattern and the flicker.
    """

    def __init__(self, params: WaterParams, rng: np.random.Generator) -> None:
        self.params = params
        self._beta_bgr = params.attenuation_rgb_per_m[::-1].astype(np.float32)
        self._veil_bgr = params.veiling_light_rgb[::-1].astype(np.float32)
        self._ambient_bgr = np.asarray(params.ambient_rgb[::-1], dtype=np.float32)
        self._caustics = _periodic_pyramid(_caustic_tile(rng, params.caustic_tile_px))
        angle = rng.uniform(0, 2 * math.pi, 2)
        self._drift = params.caustic_speed_m_s * np.column_stack([np.cos(angle), np.sin(angle)])
        self._flicker = SmoothWander(rng, params.flicker_band_hz, _FLICKER_COMPONENTS)

    @property
    def ambient_bgr(self) -> NDArray[np.float32]:
        """``E`` in BGR order, shape ``(3,)``."""
        return self._ambient_bgr

    def illumination(
        self, H_inv: NDArray[np.float64], width: int, height: int, footprint_m: float, time_s: float
    ) -> NDArray[np.float32] | float:
        """Caustic illumination ``S`` on the reef as seen in the image, mean about 1.

        Parameters
        ----------
        H_inv : (3, 3) ndarray
            Image-to-plane homography (inverse of the plane-to-image ``H``).
        width, height : int
            Image size, pixels.
        footprint_m : float
            Pixel footprint on the reef at the image centre, metres; selects the caustic pyramid level.
        time_s : float
            Time, seconds (the pattern drifts and flickers).

        Returns
        -------
        (height, width) ndarray, float32, or a float when the caustics are disabled.
        """
        p = self.params
        flicker = 1.0 + p.flicker_strength * self._flicker(time_s)
        if p.caustic_strength == 0:
            return flicker
        period_m = _CAUSTIC_CELLS * p.caustic_cell_m
        texel_m = period_m / p.caustic_tile_px
        k = int(np.clip(math.floor(math.log2(max(footprint_m / texel_m, 1.0))), 0, len(self._caustics) - 1))
        tile = self._caustics[k]
        layers = []
        for i, (scale, angle) in enumerate(_CAUSTIC_LAYERS):
            n = tile.shape[0] / period_m * scale
            c, s = math.cos(angle) * n, math.sin(angle) * n
            off = self._drift[i] * time_s * n
            to_tile = np.array([[c, -s, off[0]], [s, c, off[1]], [0.0, 0.0, 1.0]])
            layers.append(
                cv2.warpPerspective(
                    tile,
                    to_tile @ H_inv,
                    (width, height),
                    flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                    borderMode=cv2.BORDER_WRAP,
                )
            )
        pattern = layers[0]
        pattern += layers[1]
        # 0.5 · (l0 + l1) has mean 1; S = 1 + strength · (pattern - 1), times the flicker.
        pattern *= np.float32(0.5 * p.caustic_strength * flicker)
        pattern += np.float32((1.0 - p.caustic_strength) * flicker)
        return pattern

    def apply(
        self, albedo: NDArray[np.float32], range_m: NDArray[np.float32], illumination: NDArray[np.float32] | float
    ) -> NDArray[np.float32]:
        """Radiance at the camera, ``J E S exp(-βr) + B∞ (1 - exp(-βr))``.

        Parameters
        ----------
        albedo : (h, w, 3) ndarray, float32, BGR
            Reef albedo ``J`` seen at each pixel.
        range_m : (h, w) ndarray, float32, metres
            Range along each pixel's ray (:func:`.geometry.plane_range_map`); ``inf`` shows open water.
        illumination : (h, w) ndarray, float32, or float
            ``S`` from :meth:`illumination`.

        Returns
        -------
        (h, w, 3) ndarray, float32, BGR radiance (about 0..1).
        """
        r = np.minimum(range_m, np.float32(1e4))
        transmission = cv2.exp(cv2.merge([r * -b for b in self._beta_bgr]))
        if isinstance(illumination, np.ndarray):
            light = cv2.merge([illumination * e for e in self._ambient_bgr])
            radiance = cv2.multiply(albedo, light)
        else:
            radiance = cv2.multiply(albedo, (*(float(e * illumination) for e in self._ambient_bgr), 0.0))
        veil = (*(float(v) for v in self._veil_bgr), 0.0)
        radiance = cv2.subtract(radiance, veil)
        radiance = cv2.multiply(radiance, transmission)
        return cv2.add(radiance, veil)
