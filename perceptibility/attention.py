"""Underwater visual attention: an Itti–Koch–Niebur saliency map on stretched lαβ (design §4).

Recipe (every constant is a field of :class:`~pgv.perceptibility.params.AttentionParams`):

1. The mask sub-image is downsampled (area averaging) so its longer side is ``long_side`` px; all attention runs
   at this processing resolution, which Itti's pyramid calls level ``base_level``.
2. Colour: Ruderman lαβ, each channel stretched over the range present in the frame (:mod:`pgv.perceptibility.colour`).
3. Underwater adaptation: chromatic deviations towards the water tint (α or β below the frame median: bluer,
   greener/cyan) are multiplied by ``tint_damping``; warm deviations (yellow, red) are kept whole.
4. Gaussian pyramid (``cv2.pyrDown``) of l, α, β; feature maps ``|X(c) − X(c + δ)|`` for c in ``centre_levels``,
   δ in ``surround_deltas``, the surround bilinearly resized to the centre (Itti 1998, Eqs. 1–4), then
   area-averaged down to ``sum_level`` (as Walther & Koch's SaliencyToolbox does before normalizing).
5. Normalization operator N(·): a map is multiplied by ``(1 − m̄ / M)²``, M its maximum and m̄ the mean of its
   other local maxima above ``peak_threshold · M``, which promotes maps with one strong peak (Itti 1998, Sec. II).
   Unlike Itti, maps are not first rescaled to a fixed range: the stretch already puts all channels in the
   same units, and a flat (noise-only) map then stays weak instead of being amplified to full range.
6. The N(feature maps) of a channel are summed into its conspicuity map, which gets N(·) again;
   the saliency map is the weighted mean of the three (``weight_intensity`` < ``weight_yellow_blue`` <
   ``weight_red_cyan``: warm hues are rare and attenuated at depth), rescaled to [0, 1]. A map with no contrast
   at all (a uniform or black frame) is all zeros.

Steps 4–6 up to the sum level run compiled where pgv's C extension was built (:mod:`pgv.perceptibility.kernels`);
the OpenCV and numpy code below is their reference.

References
----------
Itti, Koch & Niebur, "A model of saliency-based visual attention for rapid scene analysis", IEEE TPAMI 20(11), 1998.
Walther & Koch, "Modeling attention to salient proto-objects", Neural Networks 19(9), 2006 (SaliencyToolbox).
Maldonado-Ramírez & Torres-Méndez, "Robotic visual tracking of relevant cues in underwater environments with poor
visibility conditions", Journal of Sensors, 2016.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import DTypeLike, NDArray

from pgv.perceptibility import kernels
from pgv.perceptibility.colour import bgr_to_lab, check_bgr_image, stretch_lab
from pgv.perceptibility.params import AttentionParams

# Dilation kernels over the 4 neighbours before / after a pixel in raster order (anchor at the centre).
_BEFORE = np.array([[1, 1, 1], [1, 0, 0], [0, 0, 0]], np.uint8)
_AFTER = np.array([[0, 0, 0], [0, 0, 1], [1, 1, 1]], np.uint8)

# Largest raw saliency (stretched units, i.e. fractions of the frame's colour band) that is float round-off, not
# contrast: OpenCV's vectorized and scalar paths can differ by an ulp even on a uniform frame, while one grey level
# on an otherwise flat frame gives ~0.5.
_NO_CONTRAST = 1e-3

# Work arrays of the per-frame computations (:func:`_scratch`), one cache per thread.
_LOCAL = threading.local()
# Beyond this many work arrays in one thread (many image sizes), the cache starts over.
_MAX_SCRATCH = 64

__all__ = [
    "downsample",
    "lab_for_attention",
    "normalization_operator",
    "processing_size",
    "saliency_from_lab",
    "saliency_map",
]


def _scratch(
    name: Hashable,
    shape: tuple[int, ...],
    dtype: DTypeLike = np.float32,
    init: Callable[[NDArray], object] | None = None,
) -> NDArray:
    """A work array of this thread, reused by every call with the same ``name``, ``shape`` and ``dtype``.

    Internal to :mod:`perceptibility` (attention, superpixels): at processing resolution a temporary above
    glibc's 128 KiB mmap threshold is a fresh mapping whose pages fault in on every frame, as costly as the
    arithmetic on it. The content is whatever the last user left, except what ``init`` (called once, on the new
    array) sets and no user overwrites: a caller may keep constant parts there (a border, a template) and rewrite
    only the rest. Never return a work array, or a view of one: the next call of the same size would overwrite
    it. One cache per thread, so concurrent analyses (the threads of a Dask worker) never share an array.

    Parameters
    ----------
    name : hashable
        Which work array of the caller (unique per module and purpose).
    shape : tuple of int
    dtype : numpy dtype, default float32
    init : callable, optional
        ``init(array)`` fills the constant parts of a new array (default: left uninitialized).

    Returns
    -------
    ndarray of ``shape`` and ``dtype``, C-contiguous
    """
    arrays = getattr(_LOCAL, "arrays", None)
    if arrays is None:
        arrays = _LOCAL.arrays = {}
    key = (name, shape, dtype)
    array = arrays.get(key)
    if array is None:
        if len(arrays) >= _MAX_SCRATCH:
            arrays.clear()
        array = np.empty(shape, dtype)
        if init is not None:
            init(array)
        arrays[key] = array
    return array


def processing_size(width: int, height: int, *, long_side: int, multiple: int = 1) -> tuple[int, int]:
    """Size ``(w, h)`` of the processing copy of a ``width x height`` image.

    The longer side becomes ``long_side`` (images are never enlarged) and both sides are rounded to a
    multiple of ``multiple`` (at least one multiple), so a superpixel grid tiles the image exactly.

    Raises
    ------
    ValueError
        If a size, ``long_side`` or ``multiple`` is not positive.
    """
    if width < 1 or height < 1 or long_side < 1 or multiple < 1:
        raise ValueError(f"sizes must be positive, got {width}x{height}, long_side={long_side}, multiple={multiple}")
    scale = min(1.0, long_side / max(width, height))
    return (
        max(multiple, round(width * scale / multiple) * multiple),
        max(multiple, round(height * scale / multiple) * multiple),
    )


def downsample(image: NDArray, size: tuple[int, int]) -> NDArray:
    """Resize ``image`` to ``size = (w, h)`` with area averaging (anti-aliased).

    Beyond a factor 2, a bilinear pass to twice the target size comes first: it reads only the rows it needs,
    ~7× cheaper than area averaging a whole 720p frame, and the final 2× area pass still averages noise.
    """
    w, h = size
    if image.shape[1] > 2 * w and image.shape[0] > 2 * h:
        image = cv2.resize(image, (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR)
    return cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)


def lab_for_attention(small_bgr: NDArray[np.uint8], *, params: AttentionParams) -> NDArray[np.float32]:
    """Stretched lαβ of an image already at processing resolution (module recipe, step 2).

    Returns
    -------
    (h, w, 3) ndarray, float32
        Stretched (l, α, β), the input of :func:`saliency_from_lab` and of the superpixel descriptors.
    """
    return stretch_lab(
        bgr_to_lab(small_bgr),
        low_percentile=params.stretch_low_percentile,
        high_percentile=params.stretch_high_percentile,
        min_range=params.stretch_min_range,
    )


def normalization_operator(feature: NDArray[np.float32], *, peak_threshold: float) -> NDArray[np.float32]:
    """Itti's N(·): scale a map by ``(1 − m̄ / M)²`` (module docstring, step 5).

    Parameters
    ----------
    feature : (h, w) ndarray, float32, >= 0
        A feature or conspicuity map.
    peak_threshold : float
        Local maxima below ``peak_threshold · M`` are not counted.

    Returns
    -------
    (h, w) ndarray, float32
        The weighted map; an all-zero map is returned as is (no division by zero).

    Notes
    -----
    A local maximum is a pixel >= its 8 neighbours and strictly above the 4 that precede it in raster order,
    so a plateau or two tied adjacent pixels count once: otherwise a flat-topped peak would be its own
    "other maximum" and be zeroed.
    """
    h, w = feature.shape
    stack = _map_stack(1, h, w)
    stack[0, :h] = feature
    return feature * _normalization_factors(stack, h, peak_threshold=peak_threshold)[0]


def _map_stack(n: int, h: int, w: int, channels: int = 1) -> NDArray[np.float32]:
    """``(n, h + 1, w[, channels])`` float32 stack of n maps, each followed by a row of −inf.

    Stacked this way, the maps are one image to :func:`_normalization_factors`: a −inf row is what dilation
    assumes beyond an image's border, so no map sees its neighbours.
    """
    stack = np.empty((n, h + 1, w, channels) if channels > 1 else (n, h + 1, w), np.float32)
    stack[:, h] = -np.inf
    return stack


@lru_cache(maxsize=16)
def _channel_weights(intensity: float, yellow_blue: float, red_cyan: float) -> NDArray[np.float32]:
    """Weights of the (l, α, β) conspicuity maps in the saliency map, normalized to sum 1, ``(3, 1, 1)`` float32.

    Read-only: cached per setting.
    """
    weights = np.array([intensity, yellow_blue, red_cyan])
    weights = (weights / weights.sum()).astype(np.float32).reshape(3, 1, 1)
    weights.setflags(write=False)
    return weights


def _zero_first(terms: NDArray[np.float32]) -> None:
    """Set up a new ``(4, h, w)`` stack of the saliency sum: a zero map, then the three weighted conspicuity maps."""
    terms[0] = 0.0


def _normalization_factors(stack: NDArray[np.float32], h: int, *, peak_threshold: float) -> NDArray[np.float32]:
    """N(·)'s factor ``(1 − m̄ / M)²`` of every map of a single-channel :func:`_map_stack`, shape ``(n,)``.

    1 for a map with no other local maximum above the threshold, or with no positive value (left unchanged).
    """
    n, rows, w = stack.shape
    if n == 0:
        return np.ones(0, np.float32)
    native = kernels.compiled
    if native is not None:  # the same maxima, counts and sums in one pass (pgv.perceptibility.kernels)
        found = np.empty((n, 3), np.float64)
        native.normalization_sums(np.ascontiguousarray(stack, np.float32), n, rows, h, w, float(peak_threshold), found)
        return _factors(found[:, 0].tolist(), found[:, 1].astype(np.int64).tolist(), found[:, 2].tolist())
    tall = stack.reshape(-1, w)
    is_max = (cv2.dilate(tall, _BEFORE) < tall) & (cv2.dilate(tall, _AFTER) <= tall)
    maps = stack[:, :h]
    peak = maps.max(axis=(1, 2)).astype(np.float64)
    is_max = is_max.reshape(stack.shape)[:, :h] & (maps > (peak_threshold * peak)[:, None, None])
    count = is_max.sum(axis=(1, 2)).tolist()
    total = np.where(is_max, maps, 0.0).sum(axis=(1, 2), dtype=np.float64).tolist()
    return _factors(peak.tolist(), count, total)


def _factors(peak: list[float], count: list[int], total: list[float]) -> NDArray[np.float32]:
    """``(1 − m̄ / M)²`` of each map from its maximum M, its local maxima's count and sum (M counted among them).

    In Python floats: on these few values, the same IEEE double operations as numpy's (the integer count converted
    exactly, the square a product), without a dozen tiny array calls.
    """
    factors = []
    for top, c, t in zip(peak, count, total, strict=True):
        f = 1.0 - (t - top) / (c - 1) / top if top > 0.0 and c > 1 else 1.0
        factors.append(f * f)
    return np.array(factors, np.float32)


def saliency_from_lab(lab: NDArray[np.float32], *, params: AttentionParams) -> NDArray[np.float32]:
    """Saliency map of a stretched lαβ image at processing resolution (module recipe, steps 3–6).

    Parameters
    ----------
    lab : (h, w, 3) ndarray, float32
        Output of :func:`lab_for_attention`; another float type is converted to float32 first (the feature maps
        are float32 work arrays).
    params : AttentionParams

    Returns
    -------
    (h, w) ndarray, float32, in [0, 1]
        Saliency at the same resolution; all zeros when the image has no contrast.
    """
    lab = np.asarray(lab, dtype=np.float32)
    h, w = lab.shape[:2]
    damping = params.tint_damping - 1.0
    # c + (tint_damping − 1) · min(c, 0) on α and β only: deviations towards the water tint are damped.
    channels = cv2.add(lab, cv2.multiply(cv2.min(lab, 0.0), (0.0, damping, damping, 0.0))).reshape(h, w, 3)
    pyramid = [channels]
    while len(pyramid) < params.n_levels and min(pyramid[-1].shape[:2]) > 1:
        pyramid.append(cv2.pyrDown(pyramid[-1]).reshape(-1, (pyramid[-1].shape[1] + 1) // 2, 3))
    top = len(pyramid) - 1
    sum_h, sum_w = pyramid[min(params.sum_level - params.base_level, top)].shape[:2]
    pairs = [
        (c - params.base_level, c + delta - params.base_level)
        for c in params.centre_levels
        for delta in params.surround_deltas
        if c + delta - params.base_level <= top  # else the image is too small for this surround
    ]
    weights = _channel_weights(params.weight_intensity, params.weight_yellow_blue, params.weight_red_cyan)
    native = kernels.compiled
    if native is not None and all(pyramid[c].shape[0] >= sum_h and pyramid[c].shape[1] >= sum_w for c, _ in pairs):
        # Steps 4-6 up to the sum level in one compiled pass (pgv.perceptibility.kernels): the same maps, the
        # resizes to float32 round-off of OpenCV's.
        summed = np.empty((sum_h, sum_w), np.float32)
        native.centre_surround(
            [np.ascontiguousarray(level) for level in pyramid], [n for level in pyramid for n in level.shape[:2]],
            [level for pair in pairs for level in pair], sum_h, sum_w, float(params.peak_threshold),
            tuple(weights.ravel().tolist()), summed,
        )
        return _rescaled(cv2.resize(summed, (w, h), interpolation=cv2.INTER_LINEAR).reshape(h, w))
    # Every feature map, area-averaged down to the sum level where N(·) runs (as in Walther & Koch's
    # SaliencyToolbox: a small peak keeps its energy instead of falling between bilinear samples), in one stack.
    features = _map_stack(len(pairs), sum_h, sum_w, 3)
    for k, (centre_level, surround_level) in enumerate(pairs):
        centre = pyramid[centre_level]
        surround = cv2.resize(pyramid[surround_level], (centre.shape[1], centre.shape[0]))
        if centre.shape[:2] == (sum_h, sum_w):  # cv2.resize to the same size is a copy: skip it
            cv2.absdiff(centre, surround, dst=features[k, :sum_h])
        else:
            difference = cv2.absdiff(centre, surround)
            cv2.resize(difference, (sum_w, sum_h), dst=features[k, :sum_h], interpolation=cv2.INTER_AREA)
    # Channel-planar from here on, (pair, channel, y, x): numpy reduces slowly over a trailing axis of 3.
    planes = np.ascontiguousarray(features.transpose(0, 3, 1, 2)).reshape(-1, sum_h + 1, sum_w)
    factors = _normalization_factors(planes, sum_h, peak_threshold=params.peak_threshold)
    weighted = planes[:, :sum_h] * factors[:, None, None]
    conspicuity = _map_stack(3, sum_h, sum_w)
    conspicuity[:, :sum_h] = weighted.reshape(len(pairs), 3, sum_h, sum_w).sum(axis=0)
    factors = _normalization_factors(conspicuity, sum_h, peak_threshold=params.peak_threshold)
    # Σ_c N(conspicuity_c) · weight_c, as 0 + t_l + t_α + t_β in this order: numpy's sum over the outer axis of
    # (zero map, t_l, t_α, t_β) adds exactly so (a work array of this thread keeps the zero map).
    terms = _scratch("attention.terms", (4, sum_h, sum_w), init=_zero_first)
    np.multiply(conspicuity[:, :sum_h], factors[:, None, None], out=terms[1:])
    np.multiply(terms[1:], weights, out=terms[1:])
    return _rescaled(cv2.resize(terms.sum(axis=0), (w, h), interpolation=cv2.INTER_LINEAR).reshape(h, w))


def _rescaled(saliency: NDArray[np.float32]) -> NDArray[np.float32]:
    """The saliency map (step 6) rescaled to [0, 1] in place, or all zeros when it has no contrast."""
    h, w = saliency.shape
    peak = float(saliency.max())
    if peak <= _NO_CONTRAST:
        return np.zeros((h, w), np.float32)
    return np.clip(np.divide(saliency, peak, out=saliency), 0.0, 1.0, out=saliency)


def saliency_map(image_bgr: NDArray[np.uint8], *, params: AttentionParams | None = None) -> NDArray[np.float32]:
    """Saliency map of a BGR image (design §4), computed at processing resolution and resized back.

    Parameters
    ----------
    image_bgr : (H, W, 3) ndarray, uint8
        The (mask sub-)image, OpenCV BGR.
    params : AttentionParams, optional
        Defaults to ``AttentionParams()``.

    Returns
    -------
    (H, W) ndarray, float32, in [0, 1]
        1 at the most salient place; all zeros for a uniform or black image.
    """
    params = AttentionParams() if params is None else params
    check_bgr_image(image_bgr)
    height, width = image_bgr.shape[:2]
    small = downsample(image_bgr, processing_size(width, height, long_side=params.long_side))
    saliency = saliency_from_lab(lab_for_attention(small, params=params), params=params)
    resized = cv2.resize(saliency, (width, height), interpolation=cv2.INTER_LINEAR).reshape(height, width)
    # Interpolation can fall between the samples around the peak: the map keeps its 1 at the most salient place.
    peak = float(resized.max())
    return resized / np.float32(peak) if peak > 0.0 else resized
