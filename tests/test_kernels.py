"""The compiled loops (pgv.perceptibility._kernels) against their numpy references (pgv.perceptibility.kernels)."""

import dataclasses
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from pgv.perceptibility import kernels
from pgv.perceptibility.attention import _map_stack, _normalization_factors, lab_for_attention
from pgv.perceptibility.params import AttentionParams
from pgv.perceptibility.superpixels import _local_kmeans, find_candidates, mask_image

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "reef_approach.mp4"


@pytest.fixture(scope="module")
def sample_frames():
    """The bundled sample's frames as the analysis decodes them (YUV planes), decoded once for this file."""
    from pgv.video.source import VideoSource

    return list(VideoSource(SAMPLE).yuv_frames())


def test_the_installed_package_has_its_compiled_loops():
    # make test builds the extension; an installation that could not would run on numpy (and say so in run.json).
    if os.environ.get(kernels.KERNELS_VARIABLE, "").lower() == "numpy":
        pytest.skip("PGV_KERNELS=numpy")
    assert kernels.compiled is not None and kernels.implementation() == "compiled"


def test_pgv_kernels_numpy_selects_the_numpy_implementations():
    code = "import pgv.run; from pgv.perceptibility import kernels; print(kernels.implementation())"
    env = {**os.environ, kernels.KERNELS_VARIABLE: "numpy"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "numpy"


def _both_kmeans(lab, saliency, **kw):
    compiled = _local_kmeans(lab, saliency, **kw)
    with kernels.using("numpy"):
        reference = _local_kmeans(lab, saliency, **kw)
    return compiled, reference


@pytest.fixture
def native():
    """The compiled module; the test is skipped in an installation without it."""
    if kernels.compiled is None:
        pytest.skip("no compiled loops in this installation")
    return kernels.compiled


@pytest.mark.parametrize(("shape", "step", "n_iter"), [((72, 128), 8, 2), ((96, 128), 8, 3), ((8, 8), 8, 1),
                                                       ((30, 5), 5, 0), ((63, 112), 7, 2), ((40, 40), 20, 4)])
def test_kmeans_sums_match_the_numpy_version(shape, step, n_iter):
    # Random colours: no pixel is within round-off of two seeds, so every membership is the same and the sums
    # agree to float32 round-off (the counts exactly).
    rng = np.random.default_rng(shape[0] * 31 + step)
    lab = rng.normal(0.0, 0.5, (*shape, 3)).astype(np.float32)
    saliency = rng.random(shape, dtype=np.float32)
    (sums, labels), (ref_sums, ref_labels) = _both_kmeans(lab, saliency, step=step, compactness=0.4, n_iter=n_iter,
                                                          want_labels=True)
    assert sums.shape == ref_sums.shape == ((shape[0] // step) * (shape[1] // step), 7)
    np.testing.assert_array_equal(sums[:, 2], ref_sums[:, 2])
    np.testing.assert_allclose(sums, ref_sums, rtol=1e-5, atol=1e-4)
    np.testing.assert_array_equal(labels, ref_labels)
    assert labels.dtype == ref_labels.dtype == np.intp


def test_kmeans_counts_a_pixel_equidistant_from_two_seeds_in_both():
    # Two flat halves: the column between them is at exactly the same distance from the seeds either side (the
    # distances are exact in float32 for these values), so both implementations count it in both.
    lab = np.zeros((16, 32, 3), np.float32)
    lab[:, 16:] = 0.5
    saliency = np.ones((16, 32), np.float32)
    (sums, labels), (ref_sums, ref_labels) = _both_kmeans(lab, saliency, step=8, compactness=0.4, n_iter=2,
                                                          want_labels=True)
    np.testing.assert_array_equal(sums, ref_sums)
    np.testing.assert_array_equal(labels, ref_labels)
    assert sums[:, 2].sum() >= lab.shape[0] * lab.shape[1]


def test_kmeans_on_real_mask_images_agrees_with_the_numpy_version(sample_frames):
    # Every 10th frame of the bundled sample, as the analysis sees it: the same superpixel of almost every pixel
    # (measured: >= 99.97% of the pixels of each frame, the rest within round-off of two seeds) and the same
    # candidates.
    params = AttentionParams()
    agreement = []
    for frame in sample_frames[::10]:
        mask = mask_image(frame.image, attention_params=params)
        lab = lab_for_attention(mask.bgr, params=params)
        saliency = np.random.default_rng(frame.index).random(lab.shape[:2], dtype=np.float32)
        (sums, labels), (ref_sums, ref_labels) = _both_kmeans(lab, saliency, step=mask.step, compactness=0.4,
                                                              n_iter=2, want_labels=True)
        agreement.append((labels == ref_labels).mean())
        assert np.abs(sums[:, 2] - ref_sums[:, 2]).sum() <= 0.002 * lab.shape[0] * lab.shape[1]
    assert len(agreement) >= 10 and min(agreement) >= 0.998 and np.mean(agreement) >= 0.9995


def test_candidates_are_those_of_the_numpy_version(monkeypatch, sample_frames):
    # A pixel that chooses another seed moves its two superpixels' centroids by a fraction of a pixel and can swap
    # two candidates of almost equal saliency in the ranking: nearly all candidates are the same (measured: 280 of
    # 286 on these 8 frames), every one within 1 px of one of the other's, and the most relevant point is kept.
    frames = sample_frames[5::40]
    compiled = [find_candidates(f.image.to_bgr()) for f in frames]
    monkeypatch.setattr(kernels, "compiled", None)
    reference = [find_candidates(f.image.to_bgr()) for f in frames]
    same = total = 0
    for got, want in zip(compiled, reference, strict=True):
        assert abs(len(got) - len(want)) <= 1
        distance = np.linalg.norm(got.xy[:, None, :] - want.xy[None, :, :], axis=2).min(axis=1)
        assert distance.max() < 1.0
        same += int((distance < 1e-6).sum())
        total += len(got)
        np.testing.assert_allclose(got.most_relevant, want.most_relevant, atol=0.5)
        np.testing.assert_allclose(got.saliency_map, want.saliency_map, atol=1e-6)
    assert total > 200 and same >= 0.95 * total


@pytest.mark.parametrize("threshold", [0.0, 0.1, 0.5, 1.0])
def test_normalization_factors_are_those_of_the_numpy_version_bit_for_bit(threshold, monkeypatch):
    # Plateaus, ties between neighbours, all-zero maps, maps of one row or one column, one pixel.
    rng = np.random.default_rng(int(threshold * 10))
    cases = []
    for trial in range(60):
        n, h, w = int(rng.integers(1, 20)), int(rng.integers(1, 25)), int(rng.integers(1, 40))
        stack = _map_stack(n, h, w)
        values = rng.random((n, h, w)).astype(np.float32)
        if trial % 3 == 0:
            values = np.round(values * 4) / 4
        if trial % 5 == 0:
            values[0] = 0.0
        stack[:, :h] = values
        cases.append((stack, h))
    got = [_normalization_factors(s, h, peak_threshold=threshold) for s, h in cases]
    monkeypatch.setattr(kernels, "compiled", None)
    for (stack, h), factors in zip(cases, got, strict=True):
        assert factors.tobytes() == _normalization_factors(stack, h, peak_threshold=threshold).tobytes()


def test_threshold_compares_as_the_numpy_version_at_the_boundary(monkeypatch):
    # A local maximum exactly at, one float32 step above, and just below threshold x peak in double precision.
    peak = np.float32(0.7)
    limit = 0.3 * float(peak)
    at = np.float32(limit)
    above, below = np.nextafter(at, np.float32(1)), np.nextafter(at, np.float32(0))
    stack = _map_stack(3, 5, 5)
    for k, v in enumerate((at, above, below)):
        stack[k, :5] = 0.0
        stack[k, 0, 0] = peak
        stack[k, 3, 3] = v
    got = _normalization_factors(stack, 5, peak_threshold=0.3)
    monkeypatch.setattr(kernels, "compiled", None)
    assert got.tobytes() == _normalization_factors(stack, 5, peak_threshold=0.3).tobytes()
    assert got[1] < 1.0 and got[2] == 1.0  # the maximum above the threshold counts, the one below does not


def test_compiled_loops_refuse_bad_sizes(native):
    lab = np.zeros((16, 16, 3), np.float32)
    saliency = np.zeros((16, 16), np.float32)
    sums = np.empty((4, 7))
    work = np.empty((11, 16, 16), np.float32)
    with pytest.raises(ValueError, match="sums"):
        native.local_kmeans(lab, saliency, 16, 16, 8, 0.4, 2, np.empty((3, 7)), None, work)
    with pytest.raises(ValueError, match="work"):
        native.local_kmeans(lab, saliency, 16, 16, 8, 0.4, 2, sums, None, work[:5])
    with pytest.raises(ValueError, match="bad sizes"):
        native.local_kmeans(lab, saliency, 16, 16, 5, 0.4, 2, sums, None, work)
    with pytest.raises(ValueError, match="maps"):
        native.normalization_sums(np.zeros((2, 5, 5), np.float32), 2, 6, 5, 5, 0.1, np.empty((2, 3)))
    with pytest.raises(TypeError):
        native.normalization_sums(np.zeros((2, 5, 5), np.float32), 2, 5, 5, 5, 0.1, np.empty((2, 3)).tobytes())
    with pytest.raises(ValueError, match="multiples"):
        _local_kmeans(np.zeros((15, 16, 3), np.float32), np.zeros((15, 16), np.float32), step=8, compactness=0.4,
                      n_iter=1)


def test_threads_share_no_work_array():
    # The loops release the GIL and write into the calling thread's work arrays: 4 threads at once give what
    # one thread gives.
    rng = np.random.default_rng(3)
    images = [(rng.normal(0, 0.5, (72, 128, 3)).astype(np.float32), rng.random((72, 128), dtype=np.float32))
              for _ in range(8)]
    alone = [_local_kmeans(lab, sal, step=8, compactness=0.4, n_iter=2)[0] for lab, sal in images]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda a: _local_kmeans(*a, step=8, compactness=0.4, n_iter=2)[0], images * 4))
    for k, sums in enumerate(together):
        np.testing.assert_array_equal(sums, alone[k % len(images)])


def test_select_switches_and_refuses_unknown_names():
    before = kernels.implementation()
    try:
        assert kernels.select("numpy") == "numpy" and kernels.compiled is None
        assert kernels.select("compiled") == ("compiled" if kernels._BUILT is not None else "numpy")
        with pytest.raises(ValueError, match="kernels must be one of compiled, numpy"):
            kernels.select("fast")
    finally:
        kernels.select(before)
    with kernels.using("numpy") as name:
        assert name == "numpy" == kernels.implementation()
    assert kernels.implementation() == before
    with pytest.raises(RuntimeError), kernels.using("numpy"):  # restored when the block raises too
        raise RuntimeError
    assert kernels.implementation() == before


def test_run_json_records_the_implementation(tmp_path, monkeypatch):
    import json

    from pgv.perceptibility.params import AnalysisParams
    from pgv.run import analyze_video

    for name in ("numpy", "compiled"):
        monkeypatch.setattr(kernels, "compiled", None if name == "numpy" else kernels._BUILT)
        analyze_video(SAMPLE, tmp_path / name, AnalysisParams(stride=10), prefetch="thread")
        assert json.loads((tmp_path / name / "run.json").read_text())["kernels"] == kernels.implementation()


@pytest.mark.parametrize("shape", [(72, 128), (96, 128), (63, 126), (128, 56), (9, 16), (40, 40), (1, 3)])
def test_saliency_matches_the_numpy_and_opencv_version(shape, monkeypatch):
    # Steps 4-6 compiled against cv2.resize / absdiff and the numpy sums: OpenCV's bilinear and area resampling
    # (integer and fractional factors: 63 x 126 averages 3.94 x 3.94 pixels) to float32 round-off, and so the map.
    from pgv.perceptibility.attention import saliency_from_lab

    rng = np.random.default_rng(shape[0] + shape[1])
    lab = rng.normal(0.0, 0.5, (*shape, 3)).astype(np.float32)
    lab[shape[0] // 3 : shape[0] // 2, shape[1] // 4 : shape[1] // 3] += 2.0  # one salient patch
    params = AttentionParams()
    got = saliency_from_lab(lab, params=params)
    monkeypatch.setattr(kernels, "compiled", None)
    want = saliency_from_lab(lab, params=params)
    assert got.shape == want.shape and got.dtype == want.dtype == np.float32
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-6)


def test_saliency_of_real_mask_images_matches_and_flat_images_stay_zero(monkeypatch, sample_frames):
    from pgv.perceptibility.attention import saliency_from_lab

    params = AttentionParams()
    labs = [lab_for_attention(mask_image(f.image, attention_params=params).bgr, params=params)
            for f in sample_frames[::12]]
    labs.append(np.zeros((72, 128, 3), np.float32))
    got = [saliency_from_lab(lab, params=params) for lab in labs]
    monkeypatch.setattr(kernels, "compiled", None)
    for lab, saliency in zip(labs, got, strict=True):
        np.testing.assert_allclose(saliency, saliency_from_lab(lab, params=params), rtol=0, atol=1e-6)
    assert not got[-1].any()


def test_saliency_with_a_centre_below_the_sum_level_uses_the_numpy_path(monkeypatch):
    # sum_level 3 < centre level 4: that feature map is enlarged to the sum level, which the compiled pass does not
    # do; the numpy path runs and gives the same map.
    from pgv.perceptibility.attention import saliency_from_lab

    params = AttentionParams(sum_level=3)
    lab = np.random.default_rng(2).normal(0.0, 0.5, (72, 128, 3)).astype(np.float32)
    got = saliency_from_lab(lab, params=params)
    monkeypatch.setattr(kernels, "compiled", None)
    np.testing.assert_array_equal(got, saliency_from_lab(lab, params=params))


def test_centre_surround_refuses_bad_arguments(native):
    level = np.zeros((8, 8, 3), np.float32)
    out = np.empty((4, 4), np.float32)
    with pytest.raises(ValueError, match="bad pairs"):
        native.centre_surround([level, level[:4, :4].copy()], [8, 8, 4, 4], [0, 5], 4, 4, 0.1, (1, 1, 1), out)
    with pytest.raises(ValueError, match="bad pairs"):  # a centre smaller than the sum level
        native.centre_surround([level, level[:2, :2].copy()], [8, 8, 2, 2], [1, 0], 4, 4, 0.1, (1, 1, 1), out)
    with pytest.raises(ValueError, match="levels"):
        native.centre_surround([level], [8, 9], [0, 0], 4, 4, 0.1, (1, 1, 1), out)
    with pytest.raises(ValueError, match="out"):
        native.centre_surround([level], [8, 8], [0, 0], 4, 4, 0.1, (1, 1, 1), out[:2])
    with pytest.raises(ValueError, match="bad sizes"):  # one image for a list of levels: 8 "levels", 1 shape
        native.centre_surround(level, [8, 8], [0, 0], 4, 4, 0.1, (1, 1, 1), out)
    with pytest.raises(TypeError):
        native.centre_surround([level], 8, [0, 0], 4, 4, 0.1, (1, 1, 1), out)


@pytest.mark.parametrize(
    ("shape", "params"),
    [
        ((72, 128), AttentionParams(peak_threshold=0.0, tint_damping=1.0)),
        ((96, 128), AttentionParams(weight_intensity=-0.0, weight_red_cyan=7.0)),
        ((9, 9), AttentionParams()),
        ((1, 1), AttentionParams()),
        ((3, 200), AttentionParams(base_level=0, centre_levels=(1, 2), sum_level=1)),
        ((72, 128), AttentionParams(centre_levels=(2,), surround_deltas=(1,))),
    ],
)
def test_saliency_matches_the_numpy_version_for_other_parameters(shape, params, monkeypatch):
    from pgv.perceptibility.attention import saliency_from_lab

    lab = np.random.default_rng(shape[1]).normal(0.0, 0.5, (*shape, 3)).astype(np.float32)
    got = saliency_from_lab(lab, params=params)
    monkeypatch.setattr(kernels, "compiled", None)
    np.testing.assert_allclose(got, saliency_from_lab(lab, params=params), rtol=0, atol=2e-6)


def test_saliency_of_a_float64_image_is_that_of_its_float32_copy_in_both_paths(monkeypatch):
    # The feature maps are float32 work arrays: a float64 image is converted first. (Before, the numpy path wrote
    # its float64 maps beside the work arrays, which kept whatever they held, and the compiled one refused it.)
    from pgv.perceptibility.attention import saliency_from_lab

    lab = np.random.default_rng(4).normal(0.0, 0.5, (72, 128, 3))
    params = AttentionParams()
    got = saliency_from_lab(lab, params=params)
    np.testing.assert_array_equal(got, saliency_from_lab(lab.astype(np.float32), params=params))
    monkeypatch.setattr(kernels, "compiled", None)
    reference = saliency_from_lab(lab, params=params)
    np.testing.assert_array_equal(reference, saliency_from_lab(lab.astype(np.float32), params=params))
    np.testing.assert_allclose(got, reference, rtol=0, atol=2e-6)


# --- the rot2 classification (classify_rot2) ------------------------------------------------------------------------

def _camera():
    from pgv.perceptibility.camera import Camera

    return Camera.from_hfov(1280, 720)


def _point_sets(seed, count):
    """FOAs of every kind the hull and the sums meet: spread over the image, integer grids (duplicates, collinear
    triples, ties), collinear sets with one point a hair off the line, points far outside the image (one vertex then
    holds almost all of det(JᵀJ)), and rings with more than 128 vertices (numpy's pairwise sums split)."""
    rng = np.random.default_rng(seed)
    for t in range(count):
        n = int(rng.integers(0, 40))
        kind = t % 5
        if kind == 0:
            points = rng.random((n, 2)) * [1280, 720]
        elif kind == 1:
            points = np.round(rng.random((n, 2)) * [6, 4]) * 40.0 + 500.0
        elif kind == 2:
            s = rng.random(n)
            points = np.column_stack([s * 1000.0, s * 500.0 + 3.0])
            if n > 3:
                points[n // 2, 1] += 10.0 ** -rng.uniform(4, 8)
        elif kind == 3:
            points = rng.random((n, 2)) * 20.0 + [630.0, 350.0]
            if n:
                points[0] = [640.0 + 10 ** rng.uniform(2, 6.5), 360.0 + rng.choice([-1, 1]) * 10 ** rng.uniform(1, 6)]
        else:
            n = int(rng.integers(100, 300))
            angle = np.sort(rng.random(n)) * 2 * np.pi
            points = np.column_stack([640 + 300 * np.cos(angle), 360 + 300 * np.sin(angle)])
        yield t, points


@pytest.mark.usefixtures("native")
def test_rot2_classification_is_the_numpy_versions(monkeypatch):
    # The same hull (vertices, order and centre to the bit), status, threshold and removed vertices; the
    # perceptibilities (closed forms and Cauchy-Binet against the SVDs) to round-off.
    from pgv.perceptibility.classify import RULES, classify_vertices

    camera = _camera()
    compiled, reference = [], []
    for t, points in _point_sets(11, 2500):
        compiled.append(classify_vertices(points, camera, RULES[t % 3]))
    monkeypatch.setattr(kernels, "compiled", None)
    for t, points in _point_sets(11, 2500):
        reference.append(classify_vertices(points, camera, RULES[t % 3]))
    vertices_seen = 0
    for t, (got, want) in enumerate(zip(compiled, reference, strict=True)):
        assert got.status == want.status
        np.testing.assert_array_equal(got.vertices, want.vertices)
        assert got.vertices.dtype == want.vertices.dtype == np.intp
        assert got.centre.tobytes() == want.centre.tobytes()
        np.testing.assert_array_equal(got.removed, want.removed)
        # Far outside the image the SVD of a point's rounded 2 x 2 block loses digits its closed form keeps (the
        # next test holds the compiled values to exact arithmetic there).
        rtol = 1e-9 if t % 5 == 3 else 1e-13
        for name in ("individual", "overall", "perceptibility_without", "threshold"):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=rtol, atol=0, err_msg=name)
        vertices_seen = max(vertices_seen, len(got.vertices))
    assert vertices_seen > 128


@pytest.mark.usefixtures("native")
def test_rot2_classification_with_non_square_pixels_and_an_offset_centre(monkeypatch):
    # fx != fy and a principal point off the image centre: the closed forms take both focal lengths.
    from pgv.perceptibility.camera import Camera
    from pgv.perceptibility.classify import classify_vertices

    camera = Camera(1280, 720, 900.0, fy=650.0, cx=600.0, cy=380.0)
    sets = [points for _, points in _point_sets(31, 500)]
    compiled = [classify_vertices(points, camera, "paper") for points in sets]
    monkeypatch.setattr(kernels, "compiled", None)
    for points, got in zip(sets, compiled, strict=True):
        want = classify_vertices(points, camera, "paper")
        np.testing.assert_array_equal(got.removed, want.removed)
        assert got.centre.tobytes() == want.centre.tobytes()
        np.testing.assert_allclose(got.individual, want.individual, rtol=1e-9, atol=0)
        np.testing.assert_allclose(got.perceptibility_without, want.perceptibility_without, rtol=1e-9, atol=0)


def _exact_omega(normalized, fx, fy, leave_out=None):
    """sqrt(det(JᵀJ)) of the rot2 rows of exactly these normalized coordinates, in rational arithmetic."""
    from fractions import Fraction

    a = b = d = Fraction(0)
    for i, (x, y) in enumerate(normalized.tolist()):
        if i == leave_out:
            continue
        x, y = Fraction(x), Fraction(y)
        for row in ((fx * x * y, -fx * (1 + x * x)), (fy * (1 + y * y), -fy * x * y)):
            a, b, d = a + row[0] * row[0], b + row[0] * row[1], d + row[1] * row[1]
    return float(a * d - b * b) ** 0.5


@pytest.mark.usefixtures("native")
def test_rot2_perceptibilities_are_exact_to_round_off():
    # Against rational arithmetic on the same normalized coordinates, the far-out vertices included (the
    # leave-one-out of a vertex holding 99% of det(JᵀJ) or more is summed afresh, nothing subtracted).
    from fractions import Fraction

    from pgv.perceptibility.classify import classify_vertices

    camera = _camera()
    fx, fy = Fraction(camera.fx), Fraction(camera.fy)
    worst = 0.0
    for _, points in _point_sets(5, 200):
        if not 3 <= len(points) <= 40:
            continue
        result = classify_vertices(points, camera, "contribution")
        normalized = camera.to_normalized(points)
        exact = _exact_omega(normalized, fx, fy)
        worst = max(worst, abs(result.overall - exact) / exact)
        for j, value in zip(result.vertices, result.perceptibility_without, strict=True):
            exact = _exact_omega(normalized, fx, fy, leave_out=int(j))
            worst = max(worst, abs(value - exact) / exact)
        for value, (x, y) in zip(result.individual, normalized.tolist(), strict=True):
            exact = float(fx * fy * (1 + Fraction(x) ** 2 + Fraction(y) ** 2))
            worst = max(worst, abs(value - exact) / exact)
    assert worst < 1e-12


@pytest.mark.usefixtures("native")
def test_rot2_points_beyond_the_bound_take_the_numpy_path(monkeypatch):
    from pgv.perceptibility.classify import COMPILED_MAX_NORMALIZED, classify_vertices

    camera = _camera()
    far = 640.0 + 2 * COMPILED_MAX_NORMALIZED * camera.fx
    points = np.array([[100.0, 100.0], [900.0, 120.0], [500.0, 600.0], [far, 50.0]])
    got = classify_vertices(points, camera, "paper", depths=[1.0, 2.0, 3.0, 4.0])
    monkeypatch.setattr(kernels, "compiled", None)
    want = classify_vertices(points, camera, "paper", depths=[1.0, 2.0, 3.0, 4.0])
    for name in ("individual", "perceptibility_without", "centre", "vertices", "removed"):
        assert getattr(got, name).tobytes() == getattr(want, name).tobytes()
    assert got.overall == want.overall and got.threshold == want.threshold


@pytest.mark.usefixtures("native")
def test_rot2_sets_of_more_points_than_the_bound_take_the_numpy_path(monkeypatch):
    from pgv.perceptibility.classify import COMPILED_MAX_POINTS, classify_vertices

    camera = _camera()
    points = np.random.default_rng(2).random((COMPILED_MAX_POINTS + 1, 2)) * [1280, 720]
    got = classify_vertices(points, camera, "contribution")
    monkeypatch.setattr(kernels, "compiled", None)
    want = classify_vertices(points, camera, "contribution")
    for name in ("individual", "perceptibility_without", "vertices", "removed", "centre"):
        assert getattr(got, name).tobytes() == getattr(want, name).tobytes()
    assert got.overall == want.overall


@pytest.mark.usefixtures("native")
def test_rot2_classification_validates_depths_it_does_not_use():
    from pgv.perceptibility.classify import classify_vertices

    with pytest.raises(ValueError, match="depth"):
        classify_vertices([[1.0, 2.0], [30.0, 4.0], [5.0, 60.0]], _camera(), depths=[1.0, -2.0, 3.0])


@pytest.mark.usefixtures("native")
def test_hull_is_the_python_chains_to_the_bit(monkeypatch):
    from pgv.perceptibility import hull

    sets = [points for _, points in _point_sets(23, 2000)]
    compiled = [hull.hull_vertices_and_centre(points) for points in sets]
    monkeypatch.setattr(kernels, "compiled", None)
    for points, (vertices, centre) in zip(sets, compiled, strict=True):
        want_vertices, want_centre = hull.hull_vertices_and_centre(points)
        assert vertices.dtype == want_vertices.dtype == np.intp
        np.testing.assert_array_equal(vertices, want_vertices)
        assert centre.tobytes() == want_centre.tobytes()


def test_hull_refuses_bad_sizes(native):
    with pytest.raises(ValueError, match="vertices"):
        native.hull(np.zeros((4, 2)), 4, 1e-9, np.empty(3, np.int64), np.empty(2))
    with pytest.raises(ValueError, match="centre"):
        native.hull(np.zeros((4, 2)), 4, 1e-9, np.empty(4, np.int64), np.empty(3))


def test_classify_rot2_refuses_bad_sizes(native):
    xy, vertices = np.zeros((4, 2)), np.array([0, 1, 2], np.int64)
    individual, without = np.empty(4), np.empty(3)
    with pytest.raises(ValueError, match="normalized"):
        native.classify_rot2(np.zeros((3, 2)), 4, 1e3, 1e3, 1e-12, vertices, 3, individual, without)
    with pytest.raises(ValueError, match="vertices"):
        native.classify_rot2(xy, 4, 1e3, 1e3, 1e-12, vertices[:2], 3, individual, without)
    with pytest.raises(ValueError, match="without"):
        native.classify_rot2(xy, 4, 1e3, 1e3, 1e-12, vertices, 3, individual, np.empty(4))
    with pytest.raises(ValueError, match="n >= 0"):
        native.classify_rot2(xy, -1, 1e3, 1e3, 1e-12, vertices, 3, individual, without)
    with pytest.raises(ValueError, match="outside"):
        native.classify_rot2(xy, 4, 1e3, 1e3, 1e-12, np.array([0, 1, 4], np.int64), 3, individual, without)


# --- the tracker's gated matching cost (gated_cost) -----------------------------------------------------------------


@pytest.mark.usefixtures("native")
@pytest.mark.parametrize("seed", range(6))
def test_gated_cost_is_the_numpy_versions_to_the_bit(seed, monkeypatch):
    # Random descriptors and positions, some identical (zero distance), some costs on the gate exactly.
    from pgv.perceptibility.params import TrackingParams
    from pgv.perceptibility.tracking import _NO_MATCH, _gated_cost

    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(0, 25)), int(rng.integers(0, 200))
    colour_a = np.tanh(rng.normal(0, 1, (n, 3)).astype(np.float32))
    colour_b = np.tanh(rng.normal(0, 1, (m, 3)).astype(np.float32))
    xy_a, xy_b = rng.uniform(0, 1280, (n, 2)), rng.uniform(0, 1280, (m, 2))
    if n and m:
        colour_b[0], xy_b[0] = colour_a[0], xy_a[0]
    params = TrackingParams(colour_weight=float(rng.uniform(0.1, 1)), position_weight=float(rng.uniform(0.1, 1)),
                            colour_scale=0.25, gate=float(rng.uniform(0.5, 3)))
    scale = float(rng.uniform(5, 40))
    got = _gated_cost(colour_a, colour_b, xy_a, xy_b, position_scale=scale, params=params)
    monkeypatch.setattr(kernels, "compiled", None)
    want = _gated_cost(colour_a, colour_b, xy_a, xy_b, position_scale=scale, params=params)
    assert got.shape == want.shape == (n, m) and got.tobytes() == want.tobytes()
    kept = want[(want < _NO_MATCH) & (want > 0)]
    if kept.size:  # the gate itself: a cost equal to it is kept in both
        on_gate = dataclasses.replace(params, gate=float(np.sort(kept)[kept.size // 2]))
        monkeypatch.setattr(kernels, "compiled", kernels._BUILT)
        got = _gated_cost(colour_a, colour_b, xy_a, xy_b, position_scale=scale, params=on_gate)
        monkeypatch.setattr(kernels, "compiled", None)
        want = _gated_cost(colour_a, colour_b, xy_a, xy_b, position_scale=scale, params=on_gate)
        assert got.tobytes() == want.tobytes() and (want == on_gate.gate).any()


def test_gated_cost_refuses_bad_sizes(native):
    a, b = np.zeros((2, 3), np.float32), np.zeros((4, 3), np.float32)
    with pytest.raises(ValueError, match="xy_b"):
        native.gated_cost(a, b, np.zeros((2, 2)), np.zeros((3, 2)), 2, 4, 1.0, 1.0, 1.0, 1.0, 1.0, 1e9,
                          np.empty((2, 4)))
    with pytest.raises(ValueError, match="out"):
        native.gated_cost(a, b, np.zeros((2, 2)), np.zeros((4, 2)), 2, 4, 1.0, 1.0, 1.0, 1.0, 1.0, 1e9,
                          np.empty((4, 2, 2)))
