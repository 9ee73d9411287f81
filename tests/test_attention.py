"""Underwater saliency (pgv.perceptibility.attention): warm targets on water-tinted noise, N(·), flat frames."""

from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import pytest

from pgv.perceptibility import kernels
from pgv.perceptibility.attention import (
    _AFTER,
    _BEFORE,
    _map_stack,
    _normalization_factors,
    lab_for_attention,
    normalization_operator,
    processing_size,
    saliency_from_lab,
    saliency_map,
)
from pgv.perceptibility.params import AttentionParams

# Blue-green water (BGR) and two blobs at the same RGB distance from it: one warm, one bluer.
WATER = np.array([150.0, 135.0, 70.0])
WARM = WATER + np.array([-50.0, -20.0, 120.0]) * 0.8
BLUE = WATER + np.array([120.0, -20.0, -50.0]) * 0.8


def _water(shape=(180, 320), sigma=6.0, seed=0):
    rng = np.random.default_rng(seed)
    return WATER + rng.normal(0.0, sigma, (*shape, 3))


def _disc(image, centre, radius, colour):
    yy, xx = np.mgrid[: image.shape[0], : image.shape[1]]
    image[(xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= radius**2] = colour
    return image


def _u8(image):
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def test_the_maximum_lies_on_a_small_warm_blob():
    image = _u8(_disc(_water(), (231, 58), 8, WARM))
    saliency = saliency_map(image)
    y, x = np.unravel_index(np.argmax(saliency), saliency.shape)
    assert np.hypot(x - 231, y - 58) <= 8
    assert saliency.shape == image.shape[:2] and saliency.dtype == np.float32


def test_underwater_weights_favour_a_warm_blob_over_an_equally_contrasted_blue_one():
    assert np.linalg.norm(WARM - WATER) == pytest.approx(np.linalg.norm(BLUE - WATER))
    image = _u8(_disc(_disc(_water(), (240, 60), 8, WARM), (80, 120), 8, BLUE))
    saliency = saliency_map(image)
    assert saliency[52:69, 232:249].max() > 1.4 * saliency[112:129, 72:89].max()
    # It is the adaptation that does it: with equal weights and no tint damping the blue blob wins.
    plain = AttentionParams(weight_intensity=1.0, weight_yellow_blue=1.0, weight_red_cyan=1.0, tint_damping=1.0)
    plain_saliency = saliency_map(image, params=plain)
    assert plain_saliency[52:69, 232:249].max() < plain_saliency[112:129, 72:89].max()


@pytest.mark.parametrize("level", [0, 128, 255])
def test_uniform_frames_give_an_all_zero_map(level):
    saliency = saliency_map(np.full((90, 160, 3), level, np.uint8))
    assert saliency.dtype == np.float32 and saliency.shape == (90, 160)
    np.testing.assert_array_equal(saliency, 0.0)


@pytest.mark.parametrize("shape", [(360, 640), (31, 17), (16, 16), (1, 1), (3, 200)])
def test_any_image_gives_a_map_in_the_unit_range(shape):
    image = np.random.default_rng(3).integers(0, 256, (*shape, 3), dtype=np.uint8)
    saliency = saliency_map(image)
    assert saliency.shape == shape and saliency.dtype == np.float32
    assert saliency.min() >= 0.0 and saliency.max() <= 1.0
    assert np.isfinite(saliency).all()


def test_normalization_operator_promotes_a_single_peak_and_suppresses_two_equal_ones():
    single = np.zeros((40, 40), np.float32)
    single[10, 10] = 1.0
    single[30, 30] = 0.05  # below the 10 % peak threshold: not counted
    np.testing.assert_array_equal(normalization_operator(single, peak_threshold=0.1), single)
    double = np.zeros((40, 40), np.float32)
    double[10, 10] = double[30, 30] = 1.0
    np.testing.assert_array_equal(normalization_operator(double, peak_threshold=0.1), 0.0)
    uneven = np.zeros((40, 40), np.float32)
    uneven[10, 10], uneven[30, 30] = 1.0, 0.5
    assert normalization_operator(uneven, peak_threshold=0.1).max() == pytest.approx(0.25)  # (1 − 0.5)²


def test_normalization_operator_counts_a_plateau_once():
    plateau = cv2.GaussianBlur(np.zeros((40, 40), np.float32), (3, 3), 0)
    plateau[10:14, 10:14] = 1.0  # a flat-topped peak: 16 tied maxima that are one peak
    plateau[30, 30] = 0.5
    assert normalization_operator(plateau, peak_threshold=0.1).max() == pytest.approx(0.25)


def test_normalization_operator_of_a_zero_map_is_zero():
    zero = np.zeros((8, 8), np.float32)
    np.testing.assert_array_equal(normalization_operator(zero, peak_threshold=0.1), zero)


def test_processing_size_never_enlarges_and_rounds_to_the_grid():
    assert processing_size(1280, 720, long_side=160) == (160, 90)
    assert processing_size(100, 50, long_side=160) == (100, 50)
    assert processing_size(240, 240, long_side=160, multiple=13) == (156, 156)
    assert processing_size(5, 3, long_side=160, multiple=4) == (4, 4)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("long_side", 4),
        ("centre_levels", ()),
        ("centre_levels", (1, 2)),
        ("surround_deltas", (0,)),
        ("weight_red_cyan", -1.0),
        ("tint_damping", 1.5),
        ("peak_threshold", 1.0),
        ("stretch_high_percentile", 101.0),
        ("stretch_min_range", 0.0),
        ("long_side", 160.5),
        ("weight_intensity", float("nan")),
    ],
)
def test_attention_params_name_the_bad_field(field, value):
    with pytest.raises(ValueError, match=field):
        AttentionParams(**{field: value})


def test_attention_params_defaults_follow_itti_and_the_underwater_ordering():
    p = AttentionParams()
    assert p.centre_levels == (2, 3, 4) and p.surround_deltas == (3, 4) and p.sum_level == 4
    assert p.weight_intensity < p.weight_yellow_blue < p.weight_red_cyan
    assert p.n_levels == 7  # processing image = Itti level 2, coarsest surround = level 8


def test_one_grey_level_on_a_flat_frame_is_still_contrast():
    image = np.full((90, 160, 3), 128, np.uint8)
    image[40:44, 100:104] = 129
    saliency = saliency_map(image)
    y, x = np.unravel_index(np.argmax(saliency), saliency.shape)
    assert saliency.max() == 1.0 and abs(x - 101.5) <= 4 and abs(y - 41.5) <= 4


def _factors_as_first_written(stack, h, peak_threshold):
    """N(·)'s factors as first written, all in numpy arrays (the module computes the last steps in Python floats)."""
    if stack.shape[0] == 0:
        return np.ones(0, np.float32)
    tall = stack.reshape(-1, stack.shape[2])
    is_max = (cv2.dilate(tall, _BEFORE) < tall) & (cv2.dilate(tall, _AFTER) <= tall)
    maps = stack[:, :h]
    peak = maps.max(axis=(1, 2)).astype(np.float64)
    is_max = is_max.reshape(stack.shape)[:, :h] & (maps > (peak_threshold * peak)[:, None, None])
    count = is_max.sum(axis=(1, 2))
    total = np.where(is_max, maps, 0.0).sum(axis=(1, 2), dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = (1.0 - (total - peak) / (count - 1) / peak) ** 2
    return np.where((peak > 0.0) & (count > 1), factor, 1.0).astype(np.float32)


def _saliency_as_first_written(lab, params):
    """saliency_from_lab as first written: every feature map area-resized, the channels summed in a loop."""
    h, w = lab.shape[:2]
    damping = params.tint_damping - 1.0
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
        if c + delta - params.base_level <= top
    ]
    features = _map_stack(len(pairs), sum_h, sum_w, 3)
    for k, (centre_level, surround_level) in enumerate(pairs):
        centre = pyramid[centre_level]
        surround = cv2.resize(pyramid[surround_level], (centre.shape[1], centre.shape[0]))
        cv2.resize(cv2.absdiff(centre, surround), (sum_w, sum_h), dst=features[k, :sum_h], interpolation=cv2.INTER_AREA)
    planes = np.ascontiguousarray(features.transpose(0, 3, 1, 2)).reshape(-1, sum_h + 1, sum_w)
    weighted = planes[:, :sum_h] * _factors_as_first_written(planes, sum_h, params.peak_threshold)[:, None, None]
    conspicuity = _map_stack(3, sum_h, sum_w)
    conspicuity[:, :sum_h] = weighted.reshape(len(pairs), 3, sum_h, sum_w).sum(axis=0)
    factors = _factors_as_first_written(conspicuity, sum_h, params.peak_threshold)
    weights = np.array([params.weight_intensity, params.weight_yellow_blue, params.weight_red_cyan])
    combined = np.zeros((sum_h, sum_w), np.float32)
    for plane, factor, weight in zip(conspicuity[:, :sum_h], factors, weights / weights.sum(), strict=True):
        combined += plane * factor * np.float32(weight)
    saliency = cv2.resize(combined, (w, h), interpolation=cv2.INTER_LINEAR).reshape(h, w)
    peak = float(saliency.max())
    return np.zeros((h, w), np.float32) if peak <= 1e-3 else np.clip(saliency / peak, 0.0, 1.0)


@pytest.mark.parametrize("threshold", [0.0, 0.1, 0.5])
def test_normalization_factors_are_bit_identical_to_their_array_formulation(threshold):
    rng = np.random.default_rng(6)
    for n, h, w in [(18, 18, 32), (3, 18, 32), (1, 1, 1), (5, 7, 3), (2, 40, 1)]:
        stack = _map_stack(n, h, w)
        stack[:, :h] = rng.random((n, h, w)) ** rng.uniform(1.0, 8.0, (n, 1, 1))
        stack[:2, :h][rng.random((min(n, 2), h, w)) < 0.5] = 0.0  # ties, plateaus, an all-zero map
        if n > 2:
            stack[2, :h] = 0.0
        expected = _factors_as_first_written(stack, h, threshold)
        assert _normalization_factors(stack, h, peak_threshold=threshold).tobytes() == expected.tobytes()


@pytest.mark.parametrize(
    ("shape", "params"),
    [
        ((72, 128), AttentionParams()),
        ((72, 128), AttentionParams(peak_threshold=0.0, tint_damping=1.0)),
        ((96, 128), AttentionParams(weight_intensity=-0.0, weight_red_cyan=7.0)),  # −0.0 passes the ">= 0" check
        ((37, 53), AttentionParams(sum_level=3)),
        ((9, 9), AttentionParams()),
        ((1, 1), AttentionParams()),
        ((3, 200), AttentionParams(base_level=0, centre_levels=(1, 2), sum_level=1)),
    ],
)
def test_saliency_is_bit_identical_to_its_first_formulation(shape, params, monkeypatch):
    # The numpy implementation (the reference of the compiled one, tests/test_kernels.py).
    monkeypatch.setattr(kernels, "compiled", None)
    image = _u8(_disc(_water(shape, seed=7), (shape[1] // 3, shape[0] // 2), max(1, shape[0] // 10), WARM))
    lab = lab_for_attention(image, params=params)
    assert saliency_from_lab(lab, params=params).tobytes() == _saliency_as_first_written(lab, params).tobytes()


def test_saliency_maps_of_consecutive_calls_are_new_arrays():
    params = AttentionParams()
    images = [_u8(_disc(_water((72, 128), seed=s), (20 + 30 * s, 36), 5, WARM)) for s in range(3)]
    labs = [lab_for_attention(image, params=params) for image in images]
    maps = [saliency_from_lab(lab, params=params) for lab in labs]
    kept = [m.copy() for m in maps]
    saliency_from_lab(labs[0], params=params)  # the work arrays are used again: the maps returned stay as they were
    for i, m in enumerate(maps):
        np.testing.assert_array_equal(m, kept[i])
        assert not any(np.shares_memory(m, other) for other in maps[i + 1 :])


def test_work_arrays_do_not_carry_over_between_sizes_or_threads():
    params = AttentionParams(peak_threshold=0.0)
    labs = [lab_for_attention(_u8(_water(shape, seed=8)), params=params) for shape in [(72, 128), (40, 40), (72, 128)]]
    first, other, again = (saliency_from_lab(lab, params=params) for lab in labs)
    np.testing.assert_array_equal(first, again)
    with ThreadPoolExecutor(1) as pool:  # a new thread starts with no work arrays at all
        fresh = pool.submit(saliency_from_lab, labs[1], params=params).result()
    assert fresh.tobytes() == other.tobytes()
