"""Superpixel candidates (perceptibility.superpixels): full-frame coordinates, ranking, descriptors, SLIC."""

import dataclasses

import numpy as np
import pytest

from perceptibility.attention import downsample, lab_for_attention
from perceptibility.params import AttentionParams, SuperpixelParams
from perceptibility.superpixels import find_candidates, slic_labels

WATER = np.array([150.0, 135.0, 70.0])  # BGR
WARM = np.array([60.0, 110.0, 230.0])


def _scene(shape=(360, 640), seed=0, blob=(452, 197), radius=14):
    rng = np.random.default_rng(seed)
    image = WATER + rng.normal(0.0, 5.0, (*shape, 3))
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    image[(xx - blob[0]) ** 2 + (yy - blob[1]) ** 2 <= radius**2] = WARM
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def test_candidates_lie_in_the_roi_in_full_frame_coordinates_sorted_by_saliency():
    roi = (300, 100, 560, 300)  # offset box containing the blob at (452, 197)
    candidates = find_candidates(_scene(), roi)
    x0, y0, x1, y1 = roi
    assert len(candidates) > 50
    assert (candidates.xy[:, 0] >= x0 - 0.5).all() and (candidates.xy[:, 0] <= x1 - 0.5).all()
    assert (candidates.xy[:, 1] >= y0 - 0.5).all() and (candidates.xy[:, 1] <= y1 - 0.5).all()
    assert np.all(np.diff(candidates.saliency) <= 0)
    assert np.hypot(*(candidates.most_relevant - (452, 197))) < candidates.step_px
    assert candidates.roi == roi
    assert candidates.saliency_map.shape[1] / candidates.saliency_map.shape[0] == pytest.approx(260 / 200, rel=0.1)
    assert candidates.area.sum() == pytest.approx(260 * 200, rel=0.05)


@pytest.mark.parametrize("roi", [(300, 100, 560, 300), (380, 150, 540, 260), (0, 0, 640, 360)])
def test_top_candidate_is_on_the_blob_whatever_the_roi(roi):
    top = find_candidates(_scene(), roi).most_relevant
    assert np.hypot(*(top - (452, 197))) < 14  # inside the blob, in full-frame pixels


def test_uniform_frame_gives_a_regular_grid_of_zero_saliency():
    roi = (40, 20, 280, 200)
    candidates = find_candidates(np.full((240, 320, 3), 90, np.uint8), roi)
    assert len(candidates) > 0
    np.testing.assert_array_equal(candidates.saliency, 0.0)
    # The grid cells' centroids are symmetric about the ROI centre ((x0 + x1 − 1) / 2, (y0 + y1 − 1) / 2).
    np.testing.assert_allclose(candidates.xy.mean(axis=0), (159.5, 109.5), atol=1e-6)
    np.testing.assert_allclose(candidates.colour, 0.0, atol=1e-4)


def test_descriptor_of_a_uniform_region_equals_its_colour():
    image = np.empty((90, 160, 3), np.uint8)
    image[:, :67] = (170, 120, 40)
    image[:, 67:] = (40, 90, 200)
    params = AttentionParams()
    lab = lab_for_attention(downsample(image, (160, 90)), params=params)
    left, right = lab[0, 0], lab[0, -1]
    candidates = find_candidates(image)
    pure_left = candidates.xy[:, 0] < 55
    pure_right = candidates.xy[:, 0] > 80
    assert pure_left.sum() >= 30 and pure_right.sum() >= 50
    np.testing.assert_allclose(candidates.colour[pure_left], np.broadcast_to(left, (pure_left.sum(), 3)), atol=1e-5)
    np.testing.assert_allclose(candidates.colour[pure_right], np.broadcast_to(right, (pure_right.sum(), 3)), atol=1e-5)


def test_slic_adheres_to_a_colour_edge_off_the_grid():
    rng = np.random.default_rng(4)
    lab = np.zeros((90, 160, 3), np.float32)
    lab[:, 67:] = (0.6, -0.3, 0.4)  # the edge at x = 67 is not on the 10-px grid
    lab += rng.normal(0, 0.02, lab.shape).astype(np.float32)
    labels = slic_labels(lab, step=10, compactness=0.4, n_iter=3)
    assert labels.shape == (90, 160)
    side = np.zeros(labels.max() + 1)
    np.add.at(side, labels[:, 67:].ravel(), 1)
    total = np.bincount(labels.ravel(), minlength=side.size)
    used = total > 0
    purity = np.maximum(side[used], total[used] - side[used]).sum() / total.sum()
    assert purity > 0.98
    grid = slic_labels(lab, step=10, compactness=0.4, n_iter=0)
    assert np.unique(grid).size == 144  # 0 iterations: the seeding grid itself


def test_slic_refuses_sizes_off_the_grid():
    with pytest.raises(ValueError, match="multiples of step"):
        slic_labels(np.zeros((95, 160, 3), np.float32), step=10, compactness=0.4, n_iter=1)


@pytest.mark.parametrize("shape", [(16, 16), (1, 1), (2, 300), (720, 1280)])
def test_tiny_and_odd_frames_never_raise(shape):
    image = np.random.default_rng(5).integers(0, 256, (*shape, 3), dtype=np.uint8)
    candidates = find_candidates(image)
    assert len(candidates) >= 1
    assert np.isfinite(candidates.xy).all() and (candidates.saliency <= 1).all()


@pytest.mark.parametrize("roi", [(0, 0, 0, 10), (10, 10, 5, 20), (0, 0, 641, 100), (-1, 0, 10, 10), (0, 0, 10.5, 10)])
def test_bad_rois_are_refused(roi):
    with pytest.raises(ValueError, match="roi"):
        find_candidates(np.zeros((360, 640, 3), np.uint8), roi)


def test_candidates_are_read_only():
    candidates = find_candidates(_scene((90, 160), blob=(80, 45), radius=5))
    with pytest.raises(ValueError, match="read-only"):
        candidates.xy[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        candidates.step_px = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value"), [("n_segments", 0), ("compactness", 0.0), ("n_iter", -1), ("min_area_fraction", 1.0)]
)
def test_superpixel_params_name_the_bad_field(field, value):
    with pytest.raises(ValueError, match=field):
        SuperpixelParams(**{field: value})
