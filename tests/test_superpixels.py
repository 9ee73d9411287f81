"""Superpixel candidates (pgv.perceptibility.superpixels): full-frame coordinates, ranking, descriptors, SLIC."""

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import pytest

from pgv.perceptibility import kernels
from pgv.perceptibility.attention import downsample, lab_for_attention
from pgv.perceptibility.params import AttentionParams, SuperpixelParams
from pgv.perceptibility.superpixels import (
    _blocks,
    _local_kmeans,
    _sums,
    _to_blocks,
    find_candidates,
    slic_labels,
)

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


def _kmeans_as_first_written(lab, saliency, step, compactness, n_iter):
    """_local_kmeans as first written, every array new: the value stack from cv2.merge, the minimum by .min()."""
    h, w = lab.shape[:2]
    blocks = _blocks(h, w, step)
    values = np.empty((blocks.own.shape[0], 7, step * step), np.float32)
    values[:, :3] = blocks.xy1
    _to_blocks(cv2.merge([lab, saliency]), blocks.cells, step, out=values[:, 3:])
    sums = _sums(values, blocks.own, blocks)
    ratio2 = (compactness / step) ** 2
    weight = np.array([ratio2, ratio2, 0.0, 1.0, 1.0, 1.0], np.float32)
    for _ in range(n_iter):
        count = sums[:, 2]
        centres = (sums[:, :6] / np.maximum(count, 1.0)[:, None]).astype(np.float32)
        coefficients = centres * (-2.0 * weight)
        coefficients[:, 2] = np.where(count > 0, (centres * centres) @ weight, 1e30)
        distance = np.matmul(coefficients[blocks.centres], values[:, :6])
        sums = _sums(values, (distance == distance.min(axis=1)[:, None, :]).astype(np.float32), blocks)
    return sums[:-1]


@pytest.mark.parametrize(
    ("shape", "step", "n_iter"), [((72, 128), 8, 2), ((96, 128), 8, 3), ((8, 8), 8, 1), ((30, 5), 5, 0)]
)
def test_local_kmeans_is_bit_identical_to_its_first_formulation(shape, step, n_iter, monkeypatch):
    # The numpy implementation (the reference of the compiled one, tests/test_kernels.py).
    monkeypatch.setattr(kernels, "compiled", None)
    rng = np.random.default_rng(9)
    lab = rng.normal(0.0, 0.5, (*shape, 3)).astype(np.float32)
    lab[: shape[0] // 2, : shape[1] // 3] = (0.3, -0.2, 0.1)  # ties between equidistant centres
    saliency = rng.random(shape, dtype=np.float32)
    sums, _ = _local_kmeans(lab, saliency, step=step, compactness=0.4, n_iter=n_iter)
    assert sums.tobytes() == _kmeans_as_first_written(lab, saliency, step, 0.4, n_iter).tobytes()


def _fields(candidates):
    return [candidates.xy, candidates.colour, candidates.saliency, candidates.area, candidates.saliency_map]


def test_candidates_of_consecutive_frames_are_new_arrays():
    first = find_candidates(_scene((90, 160), seed=1, blob=(80, 45), radius=5))
    kept = [array.copy() for array in _fields(first)]
    second = find_candidates(_scene((90, 160), seed=2, blob=(30, 60), radius=5))  # same size: same work arrays
    for array, copy in zip(_fields(first), kept, strict=True):
        np.testing.assert_array_equal(array, copy)
        assert not any(np.shares_memory(array, other) for other in _fields(second))


def test_work_arrays_do_not_carry_over_between_sizes():
    # 32 x 48 at step 8 and 36 x 52 at step 4 pad to the same 40 x 56 image, with borders of 4 and 2 pixels.
    rng = np.random.default_rng(10)
    small, other = (rng.normal(0.0, 0.5, (*shape, 3)).astype(np.float32) for shape in [(32, 48), (36, 52)])
    with ThreadPoolExecutor(1) as pool:  # a new thread starts with no work arrays at all
        fresh = pool.submit(slic_labels, small, step=8, compactness=0.4, n_iter=2).result()
    slic_labels(other, step=4, compactness=0.4, n_iter=2)
    np.testing.assert_array_equal(slic_labels(small, step=8, compactness=0.4, n_iter=2), fresh)


def test_threads_analyzing_at_once_get_the_results_of_one_thread():
    frames = [_scene((180, 320), seed=s, blob=(40 + 25 * s, 90), radius=8) for s in range(8)]
    alone = [find_candidates(frame) for frame in frames]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(find_candidates, frames * 3))
    for k, candidates in enumerate(together):
        for array, expected in zip(_fields(candidates), _fields(alone[k % len(frames)]), strict=True):
            assert array.tobytes() == expected.tobytes()


def _label_overlap(labels, reference):
    """Achievable segmentation accuracy: the fraction of pixels in the reference segment that best covers their own."""
    n = int(reference.max()) + 1
    joint = np.bincount((labels * n + reference).ravel(), minlength=(int(labels.max()) + 1) * n).reshape(-1, n)
    return joint.max(axis=1).sum() / labels.size


def _boundary_recall(reference, labels, tolerance_px=1):
    """Fraction of the reference's boundary pixels within ``tolerance_px`` of a boundary of ``labels``."""
    from skimage.segmentation import find_boundaries

    wanted = find_boundaries(reference, mode="inner")
    found = find_boundaries(labels, mode="inner").astype(np.uint8)
    found = cv2.dilate(found, np.ones((2 * tolerance_px + 1,) * 2, np.uint8)) > 0
    return (wanted & found).sum() / wanted.sum()


def test_slic_agrees_with_scikit_image_on_the_sample_reef():
    """pgv's SLIC against ``skimage.segmentation.slic`` on the same stretched lαβ images of the bundled sample.

    The same seeds (a grid of ``n_segments`` cells), the same compactness (scikit-image rescales the image to [0, 1]
    first, so its m is pgv's divided by the image's range), no connectivity step; scikit-image runs its default 10
    iterations, pgv its 2. pgv's segmentation must find >= 92% of scikit-image's boundaries (within 1 px) and cover
    it with a label overlap >= 0.74, and beat the plain grid (0 iterations) on both by a clear margin.
    """
    from skimage.segmentation import slic

    from pgv.perceptibility.superpixels import mask_image
    from pgv.video.source import VideoSource

    attention, superpixels = AttentionParams(), SuperpixelParams()
    sample = VideoSource(Path(__file__).resolve().parents[1] / "sample_data" / "reef_approach.mp4")
    recalls, overlaps, grid_recalls, grid_overlaps = [], [], [], []
    for frame in sample:
        if frame.index % 60:
            continue
        mask = mask_image(frame.image, attention_params=attention, superpixel_params=superpixels)
        lab = lab_for_attention(mask.bgr, params=attention)
        cells = (lab.shape[0] // mask.step) * (lab.shape[1] // mask.step)
        reference = slic(lab.astype(np.float64), n_segments=cells, compactness=superpixels.compactness / float(
            lab.max() - lab.min()), enforce_connectivity=False, convert2lab=False, channel_axis=-1, start_label=0)
        assert int(reference.max()) + 1 == cells  # the same grid of seeds
        for iterations, recall, overlap in ((superpixels.n_iter, recalls, overlaps), (0, grid_recalls, grid_overlaps)):
            labels = slic_labels(lab, step=mask.step, compactness=superpixels.compactness, n_iter=iterations)
            recall.append(_boundary_recall(reference, labels))
            overlap.append(_label_overlap(labels, reference))
    assert len(recalls) == 4
    print(f"pgv vs scikit-image SLIC: boundary recall {np.round(recalls, 3)}, label overlap {np.round(overlaps, 3)}; "
          f"grid {np.round(grid_recalls, 3)}, {np.round(grid_overlaps, 3)}")
    assert min(recalls) >= 0.92
    assert min(overlaps) >= 0.74
    assert min(np.subtract(recalls, grid_recalls)) >= 0.08
    assert min(np.subtract(overlaps, grid_overlaps)) >= 0.05
