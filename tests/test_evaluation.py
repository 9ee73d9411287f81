"""The metrics of ``pgv evaluate`` on constructed cases where the answer is known (design §10)."""

import itertools
import math

import numpy as np
import pytest

from pgv.evaluation.labels import (
    classify_rows,
    frames_to_exit,
    identity_switches,
    on_target,
    polygon_centroid,
    precision_recall,
    prediction_scores,
    roc_auc,
    target_offsets,
    track_errors,
    track_lengths,
    velocity_frames_to_exit,
)
from pgv.evaluation.metrics import apply_homography
from pgv.perceptibility import Camera, classify_vertices
from pgv.synthetic.geometry import CameraPose, plane_to_image_homography

CAMERA = Camera(160, 120, 80.0)


def approach(n_frames: int, start_m: float = 4.0, end_m: float = 1.0, sway_deg: float = 6.0) -> np.ndarray:
    """Homographies of a camera approaching the reef plane with a yaw sway, shape (F, 3, 3)."""
    poses = [
        CameraPose((0.0, 0.0, -(start_m + (end_m - start_m) * t / (n_frames - 1))), yaw_deg=sway_deg * math.sin(t / 5))
        for t in range(n_frames)
    ]
    return np.array([plane_to_image_homography(CAMERA, p) for p in poses])


def sliding(n_frames: int, step_px: float) -> np.ndarray:
    """Homographies that shift the image right by ``step_px`` per frame (1 px per cm, origin at (20, 60))."""
    return np.array([[[100.0, 0, 20 + step_px * t], [0, 100.0, 60.0], [0, 0, 1]] for t in range(n_frames)])


def perfect_rows(Hs: np.ndarray, plane: np.ndarray):
    """Rows of FOAs that follow the plane points exactly in every frame."""
    frames = np.repeat(np.arange(len(Hs)), len(plane))
    ids = np.tile(np.arange(len(plane)), len(Hs))
    xy = np.concatenate([apply_homography(H, plane) for H in Hs])
    return frames, ids, xy


# ---------------------------------------------------------------------------------------------- tracking


def test_a_perfect_track_has_zero_error_and_no_switch():
    Hs = approach(30)
    plane = np.random.default_rng(0).uniform(-0.3, 0.3, (6, 2))
    frames, ids, xy = perfect_rows(Hs, plane)
    error = track_errors(frames, ids, xy, Hs)
    assert np.isnan(error[frames == 0]).all()  # each track's first row is left out
    assert np.nanmax(error) < 1e-9
    assert not identity_switches(frames, ids, xy, Hs, tolerance_px=0.5).any()
    assert track_lengths(ids).tolist() == [30] * 6


def test_an_id_that_jumps_to_another_point_is_one_switch():
    Hs = approach(20)
    plane = np.array([[0.0, 0.0], [0.2, 0.1]])
    frames, ids, xy = perfect_rows(Hs, plane[:1])
    xy[frames >= 12] = np.concatenate([apply_homography(H, plane[1:]) for H in Hs[12:]])
    switched = identity_switches(frames, ids, xy, Hs, tolerance_px=2.0)
    assert np.flatnonzero(switched).tolist() == [12]
    error = track_errors(frames, ids, xy, Hs)
    assert np.nanmax(error[frames < 12]) < 1e-9 and np.all(error[frames >= 12] > 2.0)


def test_small_jitter_is_not_a_switch_but_is_measured():
    Hs = sliding(15, 3.0)
    frames, ids, xy = perfect_rows(Hs, np.array([[0.05, -0.05]]))
    xy = xy + np.where(frames % 2 == 0, 1.0, -1.0)[:, None] * np.array([0.6, 0.8])  # ±1 px alternately
    assert not identity_switches(frames, ids, xy, Hs, tolerance_px=3.0).any()
    assert identity_switches(frames, ids, xy, Hs, tolerance_px=1.5).sum() == 14
    error = track_errors(frames, ids, xy, Hs)
    np.testing.assert_allclose(error[1:], np.where(frames[1:] % 2 == 0, 0.0, 2.0), atol=1e-9)


def test_rows_past_the_truth_are_refused():
    with pytest.raises(ValueError, match="past the truth"):
        track_errors([0, 5], [0, 0], np.zeros((2, 2)), approach(5))


# ---------------------------------------------------------------------------------------------- exit labels


def test_a_point_that_exits_at_frame_e_is_labelled_for_the_k_frames_before():
    step, n_frames, horizon = 5.0, 40, 6
    Hs = sliding(n_frames, step)
    x = 20 + step * np.arange(n_frames)  # the plane origin's x in each frame
    exit_frame = int(np.argmax(x > CAMERA.width - 0.5))
    frames = np.arange(exit_frame)  # the FOA is reported while in view
    xy = np.column_stack([x[frames], np.full(exit_frame, 60.0)])
    d = frames_to_exit(frames, xy, Hs, CAMERA, horizon)
    assert d[exit_frame - horizon :].tolist() == list(range(horizon, 0, -1))
    assert np.isinf(d[: exit_frame - horizon]).all()
    exits = d <= horizon
    assert np.flatnonzero(exits).tolist() == list(range(exit_frame - horizon, exit_frame))


def test_rows_too_close_to_the_end_are_unknown():
    Hs = sliding(10, 0.0)
    d = frames_to_exit(np.arange(10), np.tile([20.0, 60.0], (10, 1)), Hs, CAMERA, 3)
    assert np.isinf(d[:7]).all() and np.isnan(d[7:]).all()


def test_a_point_behind_the_camera_is_out_of_view():
    Hs = sliding(5, 0.0)
    Hs[3] = -Hs[3]  # the same pixels, but w < 0: the point is behind the camera
    d = frames_to_exit([0, 1], [[20.0, 60.0], [20.0, 60.0]], Hs, CAMERA, 3)
    assert d.tolist() == [3.0, 2.0]


def test_horizon_must_be_positive():
    with pytest.raises(ValueError, match="horizon"):
        frames_to_exit([0], [[1.0, 1.0]], sliding(3, 0.0), CAMERA, 0)


def test_velocity_predictor_extrapolates_the_tracked_motion():
    frames = np.arange(10)
    xy = np.column_stack([100.0 + 2.0 * frames, np.full(10, 60.0)])
    tte = velocity_frames_to_exit(frames, np.zeros(10), xy, CAMERA, window=3)
    assert np.isinf(tte[0])
    assert tte[1:] == pytest.approx((CAMERA.width - 0.5 - xy[1:, 0]) / 2.0)
    at_rest = velocity_frames_to_exit(frames, np.zeros(10), np.tile([50.0, 50.0], (10, 1)), CAMERA)
    assert np.isinf(at_rest).all()
    # Moving up and left: the nearer border wins, in frames of the video even with a stride of 2.
    stride = velocity_frames_to_exit([0, 2], [7, 7], [[30.0, 20.0], [28.0, 16.0]], CAMERA)
    assert stride[1] == pytest.approx((16.0 + 0.5) / 2.0)


# ---------------------------------------------------------------------------------------------- scores


def test_auc_of_perfect_inverted_and_constant_predictors():
    labels = np.array([0, 0, 1, 0, 1, 1], dtype=bool)
    perfect = labels.astype(float)
    assert roc_auc(perfect, labels) == 1.0
    assert roc_auc(-perfect, labels) == 0.0
    assert roc_auc(np.zeros(6), labels) == 0.5
    assert roc_auc([0.0, 1.0, 1.0, 2.0], [False, False, True, True]) == 0.875  # one tie counted one half
    assert math.isnan(roc_auc([1.0, 2.0], [True, True]))
    assert roc_auc([-np.inf, 3.0, np.inf], [False, False, True]) == 1.0


def test_auc_is_the_fraction_of_correctly_ordered_pairs():
    rng = np.random.default_rng(3)
    scores = rng.integers(0, 5, 40).astype(float)
    labels = rng.random(40) < 0.4
    pairs = list(itertools.product(scores[labels], scores[~labels]))
    expected = np.mean([1.0 if p > n else 0.5 if p == n else 0.0 for p, n in pairs])
    assert roc_auc(scores, labels) == pytest.approx(expected, abs=1e-12)


def test_precision_and_recall():
    predicted = np.array([1, 1, 1, 0, 0, 0], dtype=bool)
    labels = np.array([1, 0, 0, 1, 0, 0], dtype=bool)
    assert precision_recall(predicted, labels) == pytest.approx((1 / 3, 1 / 2))
    p, r = precision_recall(np.zeros(3, bool), np.zeros(3, bool))
    assert math.isnan(p) and math.isnan(r)


def test_prediction_scores_leave_out_unknown_rows():
    d = np.array([1.0, np.inf, np.nan, 4.0, np.inf])
    result = prediction_scores(d, 3, score=[2.0, 0.0, 9.0, 1.0, 0.0], predicted=[1, 0, 1, 1, 0])
    assert (result.rows, result.exits, result.predicted) == (4, 1, 2)
    assert result.auc == 1.0 and result.precision == 0.5 and result.recall == 1.0


def test_classify_rows_reproduces_each_rule_and_scores_its_margin():
    rng = np.random.default_rng(4)
    xy = rng.uniform((10, 10), (150, 110), (3 * 8, 2))
    frames = np.repeat([0, 1, 2], 8)
    xy[16:] = [[20, 20], [40, 40], [60, 60], [80, 80], [100, 100], [30, 30], [50, 50], [70, 70]]  # collinear
    rows = classify_rows(frames, xy, CAMERA)
    for frame in (0, 1):
        sel = frames == frame
        for rule in ("paper", "contribution", "individual"):
            c = classify_vertices(xy[sel], CAMERA, rule=rule)
            assert np.array_equal(rows.removed[rule][sel], c.is_removed)
            assert np.array_equal(rows.is_vertex[sel], c.is_vertex)
            margin = rows.score[rule][sel]
            assert np.array_equal(margin[c.is_vertex] > 1e-9, c.is_removed[c.is_vertex])
            assert np.isnan(margin[~c.is_vertex]).all()
    np.testing.assert_allclose(rows.score["contribution"], -rows.score["paper"])
    assert not rows.is_vertex[16:].any()  # a degenerate frame classifies nothing


def test_on_an_approach_outer_vertices_exit_and_the_literal_rule_anticipates_the_wrong_ones():
    """Pure zoom: the outermost points leave first; ω₋ⱼ is lowest for them (design §3 note)."""
    Hs = approach(40, start_m=2.5, end_m=0.5, sway_deg=0.0)
    angles = np.linspace(0, 2 * np.pi, 9)[:-1]
    plane = np.column_stack([np.cos(angles), np.sin(angles)]) * np.linspace(0.3, 1.5, 8)[:, None] * [1.0, 0.6]
    frames, ids, xy = perfect_rows(Hs[:34], plane)
    keep = CAMERA.contains(xy)
    frames, ids, xy = frames[keep], ids[keep], xy[keep]
    d = frames_to_exit(frames, xy, Hs, CAMERA, 5)
    rows = classify_rows(frames, xy, CAMERA)
    v = rows.is_vertex
    scores = {rule: prediction_scores(d[v], 5, rows.score[rule][v], rows.removed[rule][v]) for rule in rows.score}
    assert scores["contribution"].exits > 0
    assert scores["contribution"].auc > 0.8
    assert scores["paper"].auc == pytest.approx(1.0 - scores["contribution"].auc)
    tte = velocity_frames_to_exit(frames, ids, xy, CAMERA)
    assert prediction_scores(d, 5, -tte, tte <= 5).auc > 0.8


# ---------------------------------------------------------------------------------------------- attention, servo


def test_on_target_per_frame():
    square = np.array([[10, 10], [50, 10], [50, 50], [10, 50]], dtype=float)
    polygons = [square, square + 100.0, np.zeros((0, 2))]
    xy = [[30, 30], [30, 30], [130, 130], [30, 30]]
    assert on_target([0, 1, 1, 2], xy, polygons).tolist() == [True, False, True, False]


def test_target_offsets_and_angles_of_a_known_polygon():
    centre = CAMERA.centre + np.array([20.0, -10.0])
    square = centre + np.array([[-5, -5], [5, -5], [5, 5], [-5, 5]], dtype=float)
    triangle = np.array([[0, 0], [6, 0], [0, 3]], dtype=float)
    np.testing.assert_allclose(polygon_centroid(triangle), [2.0, 1.0])
    assert np.isnan(polygon_centroid([[0, 0], [1, 1], [2, 2]])).all()
    offsets = target_offsets([square, np.zeros((0, 2))], CAMERA)
    np.testing.assert_allclose(offsets[0], [20.0, -10.0])
    assert np.isnan(offsets[1]).all()
    np.testing.assert_allclose(np.degrees(CAMERA.angle_of(offsets[0])), np.degrees(np.arctan([0.25, -0.125])))
