"""Fractal noise fields on the nested levels of a clipmap (:mod:`.texture`), coarse to fine.

Each field channel is fractional Brownian motion built from octaves of value noise (white noise on a grid,
cubic-interpolated): an octave of wavelength ``λ`` has amplitude ``sigma · (λ / largest) ** hurst`` up to the
channel's largest wavelength, and none above it. A low Hurst exponent puts structure at every scale; a high one
gives smooth large patches; a short largest wavelength keeps the local mean of a channel steady.

Levels are built coarse to fine like a Laplacian-pyramid synthesis, so that they agree with each other: the
coarsest level grows from a small grid by repeated 2× upsampling plus one new octave per step, and every finer
level is the central half of the coarser one upsampled 2×, plus the one octave (wavelength 4 texels) that the
coarser level could not hold. A level therefore contains all octaves from the largest wavelength down to four of
its texels, and the octave it lacks (two texels) has the amplitude that :func:`missing_octave_amplitude` gives:
the natural softness for edges drawn from it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["fractal_levels", "missing_octave_amplitude", "octave_variance", "value_noise"]

#: Wavelength of the octave that each level adds, texels (grid spacing of its value noise).
OCTAVE_TEXELS = 4


def value_noise(rng: np.random.Generator, size: int, spacing: int, channels: int) -> NDArray[np.float32]:
    """White noise on a grid of ``spacing`` texels, cubic-interpolated, at a random sub-grid offset.

    Returns
    -------
    (size, size, channels) ndarray, float32, unit variance at the grid nodes.
    """
    grid = size // spacing + 4
    white = rng.standard_normal((grid, grid, channels), dtype=np.float32)
    dy, dx = rng.integers(0, spacing, 2)
    smooth = cv2.resize(white, (grid * spacing, grid * spacing), interpolation=cv2.INTER_CUBIC)
    smooth = smooth.reshape(grid * spacing, grid * spacing, channels)
    top, left = spacing + dy, spacing + dx
    return np.ascontiguousarray(smooth[top : top + size, left : left + size])


def _amplitude(wavelength_m: float, sigma: NDArray, hurst: NDArray, largest: NDArray) -> NDArray[np.float32]:
    ratio = wavelength_m / largest
    return np.where(ratio <= 1.0, sigma * ratio**hurst, 0.0).astype(np.float32)


def missing_octave_amplitude(
    texel_m: float, sigma: Sequence[float], hurst: Sequence[float], largest_wavelength_m: Sequence[float]
) -> NDArray[np.float32]:
    """Per-channel amplitude of the two-texel octave that a level of texel ``texel_m`` does not hold, shape ``(C,)``."""
    return _amplitude(2.0 * texel_m, *_channels(sigma, hurst, largest_wavelength_m))


def octave_variance(
    texel_m: float, sigma: Sequence[float], hurst: Sequence[float], largest_wavelength_m: Sequence[float]
) -> NDArray[np.float64]:
    """Per-channel variance (sum of squared octave amplitudes) that a level of texel ``texel_m`` holds, ``(C,)``."""
    sig, hur, lam = _channels(sigma, hurst, largest_wavelength_m)
    total = np.zeros_like(sig)
    wavelength = OCTAVE_TEXELS * texel_m
    while wavelength <= lam.max():
        total += _amplitude(wavelength, sig, hur, lam).astype(float) ** 2
        wavelength *= 2.0
    return total


def _channels(sigma: Sequence[float], hurst: Sequence[float], largest: Sequence[float]) -> tuple[NDArray, ...]:
    arrays = tuple(np.asarray(a, dtype=float) for a in (sigma, hurst, largest))
    if arrays[0].ndim != 1 or any(a.shape != arrays[0].shape for a in arrays) or np.any(arrays[2] <= 0):
        raise ValueError(
            f"sigma, hurst and largest_wavelength_m need one value per channel (wavelengths positive), "
            f"got {sigma!r}, {hurst!r}, {largest!r}"
        )
    return arrays


def _octave(rng: np.random.Generator, size: int, amplitude: NDArray) -> NDArray[np.float32]:
    noise = value_noise(rng, size, OCTAVE_TEXELS, len(amplitude))
    noise *= amplitude
    return noise


def _upsample2(field: NDArray[np.float32]) -> NDArray[np.float32]:
    n, channels = field.shape[0], field.shape[2]
    return cv2.resize(field, (2 * n, 2 * n), interpolation=cv2.INTER_CUBIC).reshape(2 * n, 2 * n, channels)


def _zoom2(field: NDArray[np.float32]) -> NDArray[np.float32]:
    """The central half of ``field`` upsampled 2× (texel centres stay aligned; a 2-texel margin feeds the kernel)."""
    n, margin = field.shape[0], 2
    crop = field[n // 4 - margin : 3 * n // 4 + margin, n // 4 - margin : 3 * n // 4 + margin]
    up = _upsample2(np.ascontiguousarray(crop))
    return np.ascontiguousarray(up[2 * margin : 2 * margin + n, 2 * margin : 2 * margin + n])


def fractal_levels(
    rng: np.random.Generator,
    *,
    size: int,
    texel_m: float,
    n_levels: int,
    sigma: Sequence[float],
    hurst: Sequence[float],
    largest_wavelength_m: Sequence[float],
) -> Iterator[tuple[int, NDArray[np.float32]]]:
    """Fractal fields on clipmap levels, yielded coarsest first as ``(level, field)``.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : int
        Side of every level, texels (a multiple of 8).
    texel_m : float
        Texel of level 0 (the finest), metres; level ``k`` has ``texel_m · 2**k``.
    n_levels : int
        Number of levels.
    sigma, hurst, largest_wavelength_m : sequence of float, one per channel
        Amplitude of the largest octave, Hurst exponent and largest wavelength (metres) of each channel. The
        coarsest octave generated is the largest power-of-two multiple of the coarsest level's octave that does
        not exceed the longest of the wavelengths.

    Yields
    ------
    level : int
        ``n_levels - 1`` down to 0.
    field : (size, size, C) ndarray, float32
        Only valid until the next iteration (the next level is built from it).
    """
    if size % 8 or size < 16:
        raise ValueError(f"size must be a multiple of 8 and at least 16 texels, got {size!r}")
    sig, hur, lam = _channels(sigma, hurst, largest_wavelength_m)
    top = n_levels - 1
    texel = texel_m * 2.0**top
    steps = max(0, math.floor(math.log2(float(lam.max()) / (OCTAVE_TEXELS * texel))))
    steps = min(steps, int(math.log2(size // 8)))
    n = size >> steps
    texel *= 2.0**steps
    field = _octave(rng, n, _amplitude(OCTAVE_TEXELS * texel, sig, hur, lam))
    for _ in range(steps):
        texel /= 2.0
        field = _upsample2(field)
        field += _octave(rng, field.shape[0], _amplitude(OCTAVE_TEXELS * texel, sig, hur, lam))
    yield top, field
    for level in range(top - 1, -1, -1):
        texel /= 2.0
        field = _zoom2(field)
        field += _octave(rng, size, _amplitude(OCTAVE_TEXELS * texel, sig, hur, lam))
        yield level, field
