"""Underwater saliency (perceptibility.attention): warm targets on water-tinted noise, N(·), flat frames."""

import cv2
import numpy as np
import pytest

from perceptibility.attention import normalization_operator, processing_size, saliency_map
from perceptibility.params import AttentionParams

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
