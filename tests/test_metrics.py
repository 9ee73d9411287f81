"""Drift and on-target metrics on constructed cases where the answer is known."""

import numpy as np
import pytest

from pgv.evaluation.metrics import apply_homography, lagged_drift, points_in_polygon, track_error


def _homographies(n_frames, rng):
    """A camera translating and zooming over a plane: H_t = K-like scale/shift per frame."""
    Hs = []
    for t in range(n_frames):
        s = 100.0 + 5.0 * t
        Hs.append(np.array([[s, 0.02 * t, 320.0 + 3.0 * t], [0.01 * t, s, 180.0 - 2.0 * t], [0.0, 1e-4 * t, 1.0]]))
    return np.array(Hs)


def _perfect_tracks(Hs, rng, n_ids=5):
    plane = rng.uniform(-1, 1, size=(n_ids, 2))
    frames, ids, xy = [], [], []
    for t in range(Hs.shape[0]):
        frames += [t] * n_ids
        ids += list(range(n_ids))
        xy.append(apply_homography(Hs[t], plane))
    return np.array(frames), np.array(ids), np.concatenate(xy)


def test_perfect_tracks_have_zero_drift_and_error():
    rng = np.random.default_rng(0)
    Hs = _homographies(30, rng)
    f, i, xy = _perfect_tracks(Hs, rng)
    d = lagged_drift(f, i, xy, Hs, lag=10)
    assert d.size == 20 * 5
    assert np.max(d) < 1e-8
    assert np.max(track_error(f, i, xy, Hs)) < 1e-8


def test_constant_offset_after_first_frames_is_measured():
    rng = np.random.default_rng(1)
    # pure image translation: an offset carried from t-10 to t stays the same offset
    Hs = np.array([[[100.0, 0, 320 + 3.0 * t], [0, 100.0, 180 - 2.0 * t], [0, 0, 1]] for t in range(30)])
    f, i, xy = _perfect_tracks(Hs, rng)
    xy = xy.copy()
    xy[f >= 15] += np.array([3.0, 4.0])  # every point jumps 5 px at frame 15
    d = lagged_drift(f, i, xy, Hs, lag=10)
    late = f[f >= 10]
    expected = np.where((late >= 15) & (late - 10 < 15), 5.0, 0.0)
    assert d == pytest.approx(expected, abs=1e-6)


def test_rows_without_partner_are_skipped():
    Hs = _homographies(20, np.random.default_rng(2))
    d = lagged_drift(np.array([0, 5, 12]), np.array([1, 1, 1]), np.zeros((3, 2)), Hs, lag=10)
    assert d.size == 0


def test_points_in_polygon():
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)
    pts = np.array([[5, 5], [15, 5], [0, 5], [10, 10], [-1, -1]], dtype=float)
    assert points_in_polygon(pts, square).tolist() == [True, False, True, True, False]
    assert not points_in_polygon(pts, square[:2]).any()
