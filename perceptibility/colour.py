"""Ruderman lαβ colour and the per-frame channel stretch used by attention and superpixels (design §4).

Conventions
-----------
* Input images are OpenCV BGR, ``uint8``. Arrays out are ``float32``, channels last, in the order (l, α, β).
* lαβ (Ruderman, Cronin & Chiao 1998, as used by Reinhard et al. 2001): linear RGB (0–255) → LMS cone space,
  ``log10(LMS + 1)``, then ``l = (L + M + S)/√3`` (achromatic), ``α = (L + M − 2S)/√6`` (yellow–blue:
  **positive = yellow**, negative = blue) and ``β = (L − M)/√2`` (red–cyan: **positive = red**, negative =
  green/cyan). The "+1" makes black map to (0, 0, 0); the RGB → LMS rows are scaled to sum to 1 so any grey
  maps to α = β = 0 exactly (Reinhard's published rows sum to 0.997–1.000).
* Stretch: underwater colour lives in narrow bands (on real reef footage β spans ~0.03), so each channel is
  rescaled by the band it actually covers in this frame, between robust low/high percentiles:
  ``(c − median) / (P_high − P_low)``, a deviation from the frame's typical (water) colour in units of the band
  width; the band is floored at ``min_range`` so that a flat channel's noise is not blown up and a uniform frame
  stays uniform without dividing by zero. Values outside the band are kept, not clipped: rare warm targets are
  exactly those outliers. The default band (5th–95th percentile) leaves out a target covering a few percent of
  the image, so the band does not swing as the target moves.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility.params import AttentionParams

__all__ = ["bgr_to_lab", "check_bgr_image", "stretch_lab"]

# RGB -> LMS (Reinhard et al. 2001, Eq. 4), columns reordered for BGR input, rows scaled to sum to 1.
_RGB_TO_LMS = np.array([[0.3811, 0.5783, 0.0402], [0.1967, 0.7244, 0.0782], [0.0241, 0.1288, 0.8444]])
_BGR_TO_LMS = (_RGB_TO_LMS / _RGB_TO_LMS.sum(axis=1, keepdims=True))[:, ::-1].astype(np.float32)
# log LMS -> lαβ (Reinhard et al. 2001, Eq. 6).
_LMS_TO_LAB = (
    np.diag([1 / np.sqrt(3), 1 / np.sqrt(6), 1 / np.sqrt(2)]) @ np.array([[1, 1, 1], [1, 1, -2], [1, -1, 0]])
).astype(np.float32)
# The same from natural logarithms: log10 x = ln x / ln 10, the division folded into the matrix. OpenCV's float
# logarithm (cv2.log, vectorized) takes 13 us on a 128 x 72 x 3 image against 200-300 us for numpy's float32 log10,
# and is as accurate (both within 2e-7 of the exact log10 of a float32 in 1..256).
_LN_LMS_TO_LAB = (
    np.diag([1 / np.sqrt(3), 1 / np.sqrt(6), 1 / np.sqrt(2)])
    @ np.array([[1, 1, 1], [1, 1, -2], [1, -1, 0]])
    / np.log(10.0)
).astype(np.float32)

# Percentiles are estimated on at most this many pixels (a regular subsample): robust and ~25× cheaper.
_STRETCH_SAMPLES = 2048
# Diagonal of the 3 x 4 affine matrix of the stretch.
_DIAGONAL = (np.arange(3), np.arange(3))


def check_bgr_image(image_bgr: NDArray[np.uint8]) -> None:
    """Raise ``ValueError`` unless ``image_bgr`` is a non-empty (H, W, 3) uint8 array."""
    if not (image_bgr.ndim == 3 and image_bgr.shape[2] == 3 and image_bgr.dtype == np.uint8 and image_bgr.size):
        raise ValueError(
            f"image_bgr must be a non-empty (H, W, 3) uint8 array, got {image_bgr.shape} {image_bgr.dtype}"
        )


def bgr_to_lab(image_bgr: NDArray[np.uint8]) -> NDArray[np.float32]:
    """Convert a BGR image to Ruderman lαβ.

    Parameters
    ----------
    image_bgr : (H, W, 3) ndarray, uint8
        OpenCV BGR image.

    Returns
    -------
    (H, W, 3) ndarray, float32
        Channels (l, α, β) in log10 units; black is (0, 0, 0), greys have α = β = 0.

    Raises
    ------
    ValueError
        If the image is not a non-empty (H, W, 3) uint8 array.

    References
    ----------
    Ruderman, Cronin & Chiao, "Statistics of cone responses to natural images", JOSA A 15(8), 1998.
    Reinhard, Ashikhmin, Gooch & Shirley, "Color transfer between images", IEEE CG&A 21(5), 2001, Eqs. 4–6.
    """
    check_bgr_image(image_bgr)
    values = image_bgr.astype(np.float32)
    lms = cv2.transform(values, _BGR_TO_LMS)
    cv2.log(np.add(lms, 1.0, out=values), dst=lms)  # LMS + 1 into the spent input: one temporary fewer
    return cv2.transform(lms, _LN_LMS_TO_LAB).reshape(image_bgr.shape)


def stretch_lab(
    lab: NDArray[np.float32],
    *,
    low_percentile: float = AttentionParams.stretch_low_percentile,
    high_percentile: float = AttentionParams.stretch_high_percentile,
    min_range: float = AttentionParams.stretch_min_range,
) -> NDArray[np.float32]:
    """Stretch each lαβ channel over the range actually present in the frame (module docstring).

    Parameters
    ----------
    lab : (H, W, 3) ndarray, float32
        lαβ image from :func:`bgr_to_lab`.
    low_percentile, high_percentile : float
        Robust range limits, percent (0–100), estimated on a regular subsample of at most 2048 pixels.
        Defaults: :class:`~pgv.perceptibility.params.AttentionParams`.
    min_range : float
        Floor of each channel's range, lαβ units.

    Returns
    -------
    (H, W, 3) ndarray, float32
        Stretched (l, α, β): each centred on the frame median, the band ``[P_low, P_high]`` one unit wide.

    Raises
    ------
    ValueError
        If the percentiles are not ``0 <= low < high <= 100`` or ``min_range <= 0``.
    """
    if not 0 <= low_percentile < high_percentile <= 100:
        raise ValueError(f"need 0 <= low_percentile < high_percentile <= 100, got {low_percentile}, {high_percentile}")
    if not min_range > 0:
        raise ValueError(f"min_range must be > 0, got {min_range!r}")
    pixels = lab.reshape(-1, 3)
    if pixels.shape[0] == 0:
        return lab.copy()
    # The sample channel-planar, each row sorted on its own: the same sort of the same values as sorting the
    # interleaved sample along its axis 0 (so the same order statistics, bit for bit), ~2.5x cheaper.
    sample = np.ascontiguousarray(pixels[:: max(1, pixels.shape[0] // _STRETCH_SAMPLES)].T)
    sample.sort(axis=1)
    last = sample.shape[1] - 1
    lo, mid, hi = (sample[:, round(q / 100 * last)] for q in (low_percentile, 50.0, high_percentile))
    scale = 1.0 / np.maximum(hi - lo, min_range)
    # One affine cv2.transform: numpy broadcasting over a length-3 last axis is ~20x slower.
    affine = np.zeros((3, 4), np.float32)
    affine[_DIAGONAL] = scale  # cast as .astype(np.float32) would
    affine[:, 3] = -mid * scale
    return cv2.transform(lab, affine).reshape(lab.shape)
