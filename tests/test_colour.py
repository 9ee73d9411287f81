"""Ruderman lαβ of known colours and the per-frame channel stretch (pgv.perceptibility.colour)."""

import cv2
import numpy as np
import pytest

from pgv.perceptibility.colour import _BGR_TO_LMS, _LMS_TO_LAB, bgr_to_lab, stretch_lab


def _lab_of(bgr):
    return bgr_to_lab(np.array([[bgr]], np.uint8))[0, 0]


@pytest.mark.parametrize("level", [1, 37, 128, 255])
def test_greys_are_achromatic(level):
    lightness, alpha, beta = _lab_of((level, level, level))
    assert abs(alpha) < 1e-6 and abs(beta) < 1e-6
    # l = (log L + log M + log S) / sqrt(3) with L = M = S = level + 1.
    assert lightness == pytest.approx(np.sqrt(3) * np.log10(level + 1), rel=1e-5)


def test_black_is_the_origin():
    np.testing.assert_array_equal(_lab_of((0, 0, 0)), np.zeros(3, np.float32))


def test_opponent_signs_follow_the_documented_convention():
    red, green, blue, yellow = (_lab_of(c) for c in [(0, 0, 255), (0, 255, 0), (255, 0, 0), (0, 255, 255)])
    assert red[2] > 0.1 and green[2] < -0.05  # β: red positive, green/cyan negative
    assert yellow[1] > 0.3 and blue[1] < -0.3  # α: yellow positive, blue negative
    cyan = _lab_of((255, 255, 0))
    assert cyan[2] < 0 and cyan[1] < 0  # water tint: negative on both


def test_lab_is_float32_and_keeps_the_shape():
    image = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    lab = bgr_to_lab(image)
    assert lab.dtype == np.float32 and lab.shape == (7, 5, 3)
    np.testing.assert_allclose(lab[3, 2], _lab_of(tuple(image[3, 2])), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize(
    "bad", [np.zeros((4, 4), np.uint8), np.zeros((4, 4, 3), np.float32), np.zeros((0, 4, 3), np.uint8)]
)
def test_bad_images_are_refused(bad):
    with pytest.raises(ValueError, match="image_bgr"):
        bgr_to_lab(bad)


def test_stretch_maps_the_robust_band_to_unit_width():
    rng = np.random.default_rng(1)
    lab = np.stack(
        [rng.uniform(3.0, 3.5, 10_000), rng.normal(-0.05, 0.01, 10_000), rng.normal(-0.03, 0.004, 10_000)], axis=1
    ).astype(np.float32)[:, None, :]
    out = stretch_lab(lab, low_percentile=1.0, high_percentile=99.0, min_range=1e-3)
    p1, p50, p99 = np.percentile(out[:, 0, :], [1, 50, 99], axis=0)
    np.testing.assert_allclose(p99 - p1, 1.0, atol=0.02)  # every channel spans one unit between the percentiles
    np.testing.assert_allclose(p50, 0.0, atol=0.02)  # centred on the frame's typical colour (the water tint)
    assert out.dtype == np.float32


def test_stretch_keeps_outliers_beyond_the_band():
    lab = np.zeros((100, 1, 3), np.float32)
    lab[:, 0, 2] = np.linspace(-0.05, -0.01, 100)
    lab[0, 0, 2] = 0.2  # one warm outlier, beyond the 99th percentile
    out = stretch_lab(lab, low_percentile=2.0, high_percentile=98.0, min_range=1e-3)
    assert out[0, 0, 2] > 4.0


def test_stretch_of_a_flat_frame_uses_the_floor_and_stays_flat():
    lab = np.full((9, 9, 3), [3.0, -0.02, 0.01], np.float32)
    out = stretch_lab(lab, min_range=0.02)
    np.testing.assert_allclose(out, 0.0, atol=1e-6)
    noisy = lab + np.random.default_rng(2).normal(0, 0.001, lab.shape).astype(np.float32)
    assert np.abs(stretch_lab(noisy, min_range=0.02)).max() < 0.3  # noise is not blown up to full range


@pytest.mark.parametrize(("low", "high", "floor"), [(50, 50, 0.1), (-1, 99, 0.1), (1, 101, 0.1), (1, 99, 0.0)])
def test_stretch_refuses_bad_settings(low, high, floor):
    with pytest.raises(ValueError, match=r"percentile|min_range"):
        stretch_lab(np.zeros((2, 2, 3), np.float32), low_percentile=low, high_percentile=high, min_range=floor)


def _stretch_as_first_written(lab, low, high, floor):
    """stretch_lab's first formulation: the interleaved sample sorted along axis 0, the matrix by column_stack."""
    pixels = lab.reshape(-1, 3)
    sample = np.sort(pixels[:: max(1, pixels.shape[0] // 2048)], axis=0)
    last = sample.shape[0] - 1
    lo, mid, hi = (sample[round(q / 100 * last)] for q in (low, 50.0, high))
    scale = 1.0 / np.maximum(hi - lo, floor)
    affine = np.column_stack([np.diag(scale), -mid * scale]).astype(np.float32)
    return cv2.transform(lab, affine).reshape(lab.shape)


@pytest.mark.parametrize("shape", [(72, 128), (1, 1), (7, 5), (100, 1), (301, 300)])
def test_stretch_is_bit_identical_to_its_first_formulation(shape):
    rng = np.random.default_rng(4)
    lab = rng.normal(0.0, 0.05, (*shape, 3)).astype(np.float32)
    lab[rng.random(lab.shape) < 0.2] = 0.0  # ties, and zeros of both signs, in the order statistics
    lab[rng.random(lab.shape) < 0.1] = -0.0
    for low, high, floor in [(5.0, 95.0, 0.01), (0.0, 100.0, 1e-6), (37.5, 38.0, np.float64(0.01))]:
        out = stretch_lab(lab, low_percentile=low, high_percentile=high, min_range=floor)
        assert out.tobytes() == _stretch_as_first_written(lab, low, high, floor).tobytes()


def test_lab_matches_the_float64_formula_within_float32_round_off():
    # Every colour of an 8-bit image (a random 72 x 128 one and the 256 greys) against Eqs. 4-6 in float64 with
    # numpy's log10: OpenCV's natural logarithm, scaled, is as close as float32 arithmetic allows.
    rng = np.random.default_rng(5)
    image = rng.integers(0, 256, (72, 128, 3), dtype=np.uint8)
    greys = np.repeat(np.arange(256, dtype=np.uint8)[None, :, None], 3, axis=2)
    for img in (image, greys):
        lms = img.astype(np.float64) @ _BGR_TO_LMS.astype(np.float64).T
        expected = np.log10(lms + 1.0) @ _LMS_TO_LAB.astype(np.float64).T
        np.testing.assert_allclose(bgr_to_lab(img), expected, rtol=0, atol=2e-6)
    # Greys keep α = β = 0 to round-off, and black is exactly (0, 0, 0).
    assert np.abs(bgr_to_lab(greys)[..., 1:]).max() < 1e-6
    assert not bgr_to_lab(np.zeros((1, 1, 3), np.uint8)).any()
