"""Removal policies (perceptibility/policy.py): every-frame, persistence, anticipation; their defaults per rule."""

import math

import numpy as np
import pytest

from pgv.perceptibility import Camera, classify_vertices
from pgv.perceptibility.params import DEFAULT_POLICY, AnalysisParams, RemovalParams
from pgv.perceptibility.policy import RemovalPolicy, column_median, frames_to_border, rule_margins

W, H = 200, 100


def decide(policy, ids, xy, flagged, margin=None):
    n = len(ids)
    margin = np.zeros(n) if margin is None else np.asarray(margin, float)
    return policy.decide(np.asarray(ids), np.asarray(xy, float), np.asarray(flagged, bool), margin)


def test_every_removes_what_the_rule_flags():
    policy = RemovalPolicy(RemovalParams(policy="every"), W, H)
    d = decide(policy, [1, 2, 3], [[10, 10], [50, 50], [90, 20]], [True, False, True])
    assert d.removed.tolist() == [True, False, True]


def test_persist_waits_for_consecutive_flags_and_restarts_after_a_gap():
    policy = RemovalPolicy(RemovalParams(policy="persist", persist_frames=3), W, H)
    xy = [[10, 10], [50, 50]]
    flags = [[True, True], [True, False], [True, True], [False, True], [True, True]]
    removed = [decide(policy, [1, 2], xy, f).removed.tolist() for f in flags]
    assert removed == [[False, False], [False, False], [True, False], [False, False], [False, True]]
    assert decide(policy, [1, 2], xy, [True, True]).streak.tolist() == [2, 4]


def test_anticipate_removes_a_vertex_about_to_cross_the_border_only():
    policy = RemovalPolicy(RemovalParams(policy="anticipate", horizon_frames=5, velocity_window=1, margin_gain=0), W, H)
    # id 1 moves right at 10 px/frame from x = 120; id 2 rests; id 3 moves right too but is not a hull vertex (NaN
    # margin); id 4 moves right, is a vertex, and is not flagged by the rule.
    margin = [0.5, 0.5, np.nan, -0.2]
    flags = [True, True, False, False]
    decide(policy, [1, 2, 3, 4], [[120, 50], [190, 50], [120, 20], [120, 80]], flags, margin)
    d = decide(policy, [1, 2, 3, 4], [[130, 50], [190, 50], [130, 20], [130, 80]], flags, margin)
    assert d.velocity[0] == pytest.approx([10, 0]) and d.frames_to_exit[0] == pytest.approx((199.5 - 130) / 10)
    assert not d.removed.any()  # 6.95 frames > 5
    d = decide(policy, [1, 2, 3, 4], [[150, 50], [190, 50], [150, 20], [150, 80]], flags, margin)
    assert d.removed.tolist() == [True, False, False, True]
    assert math.isinf(d.frames_to_exit[1])


def test_a_new_foa_borrows_the_median_velocity_and_the_margin_brings_the_exit_forward():
    policy = RemovalPolicy(RemovalParams(policy="anticipate", horizon_frames=4, velocity_window=1, margin_gain=1), W, H)
    decide(policy, [1, 2], [[20, 50], [40, 50]], [False, False])
    d = decide(policy, [1, 2, 9], [[15, 50], [35, 50], [40, 20]], [False, False, True], [np.nan, np.nan, 1.0])
    assert d.velocity[2] == pytest.approx([-5, 0])  # id 9 has no history
    assert d.frames_to_exit[2] == pytest.approx((40.5 / 5) / 2)  # margin 1 halves it
    assert d.removed.tolist() == [False, False, False]  # 4.05 > 4
    d = decide(policy, [1, 2, 9], [[10, 50], [30, 50], [34, 20]], [False, False, True], [np.nan, np.nan, 1.0])
    assert d.removed.tolist() == [False, False, True]


def test_frames_to_border_and_points_outside():
    out = frames_to_border([[10, 10], [10, 10], [-3, 10]], [[-1, 0], [0, 0], [1, 1]], W, H)
    assert out[0] == pytest.approx(10.5) and math.isinf(out[1]) and out[2] == 0


def _decide_with_numpy(policy_params, frames):
    """The policy's decisions recomputed with the array functions (frames_to_border, column_median) on numpy
    histories: the reference the per-FOA float arithmetic of RemovalPolicy.decide is held to."""
    history, streaks, out = {}, {}, []
    for ids, xy, flags, margin in frames:
        history = {i: [*history.get(i, [])[-policy_params.velocity_window:], xy[k]] for k, i in enumerate(ids)}
        streaks = {i: streaks.get(i, 0) + 1 if flags[k] else 0 for k, i in enumerate(ids)}
        velocity = np.full((len(ids), 2), np.nan)
        for k, i in enumerate(ids):
            if len(history[i]) >= 2:
                velocity[k] = (history[i][-1] - history[i][0]) / (len(history[i]) - 1)
        known = np.isfinite(velocity).all(axis=1)
        velocity[~known] = column_median(velocity[known]) if known.any() else np.zeros(2)
        push = 1.0 + policy_params.margin_gain * np.where(np.isfinite(margin), np.maximum(margin, 0.0), 0.0)
        out.append((frames_to_border(xy, velocity, W, H) / push, velocity,
                    np.array([streaks[i] for i in ids], np.int64)))
    return out


@pytest.mark.parametrize("policy", ["every", "persist", "anticipate", "hybrid"])
def test_decisions_are_those_of_the_array_functions_bit_for_bit(policy):
    # Random FOAs that come and go, move, leave the image and stop (zero velocity on an axis), over 200 frames.
    rng = np.random.default_rng(17)
    params = RemovalParams(policy=policy)
    frames, alive, next_id = [], {}, 0
    for _ in range(200):
        for i in [i for i in alive if rng.random() < 0.1]:
            del alive[i]
        while len(alive) < 8:
            alive[next_id] = rng.uniform([-20, -20], [W + 20, H + 20])
            next_id += 1
        for i in alive:
            step = rng.normal(0, 3, 2) * (rng.random(2) > 0.2)
            alive[i] = alive[i] + np.round(step, int(rng.integers(0, 3)))
        ids = sorted(alive)
        xy = np.array([alive[i] for i in ids])
        flags = rng.random(len(ids)) < 0.4
        margin = np.where(rng.random(len(ids)) < 0.6, rng.normal(0, 0.5, len(ids)), np.nan)
        frames.append((ids, xy, flags, margin))
    policy_object = RemovalPolicy(params, W, H)
    for (ids, xy, flags, margin), (exit_in, velocity, streak) in zip(frames, _decide_with_numpy(params, frames),
                                                                     strict=True):
        d = policy_object.decide(np.array(ids), xy, flags, margin)
        np.testing.assert_array_equal(d.frames_to_exit, exit_in)
        np.testing.assert_array_equal(d.velocity, velocity)
        np.testing.assert_array_equal(d.streak, streak)
        assert d.frames_to_exit.dtype == np.float64 and d.streak.dtype == np.int64 and d.velocity.shape == xy.shape


def test_rule_margins_are_positive_exactly_on_the_removed_vertices():
    camera = Camera.from_hfov(640, 360)
    rng = np.random.default_rng(3)
    xy = rng.uniform([100, 60], [540, 300], size=(10, 2))
    for rule in ("paper", "contribution", "individual"):
        c = classify_vertices(xy, camera, rule=rule)
        m = rule_margins(c, len(xy))
        assert np.isnan(m[~c.is_vertex]).all()
        assert ((m > 0) == c.is_removed)[c.is_vertex].all()


def test_the_paper_rule_keeps_the_papers_every_frame_removal_by_default():
    assert AnalysisParams().removal.policy == DEFAULT_POLICY == "anticipate"
    assert AnalysisParams(rule="paper").removal.policy == "every"
    assert AnalysisParams.from_options(rule="paper").removal.policy == "every"
    assert AnalysisParams.from_options(rule="paper", policy="persist").removal.policy == "persist"
    given = AnalysisParams.from_options(policy="persist", persist=4, horizon=7)
    assert (given.removal.persist_frames, given.removal.horizon_frames) == (4, 7.0)
    with pytest.raises(ValueError, match="policy"):
        AnalysisParams.from_options(policy="sometimes")
    with pytest.raises(ValueError, match="persist_frames"):
        RemovalParams(persist_frames=0)
    assert AnalysisParams.from_options(mask_centre="hull").mask.centre == "hull"
    with pytest.raises(ValueError, match="mask centre"):
        AnalysisParams.from_options(mask_centre="left")


def test_hybrid_anticipates_and_refreshes_a_vertex_flagged_for_long():
    policy = RemovalPolicy(RemovalParams(policy="hybrid", horizon_frames=2, refresh_frames=3, velocity_window=1), W, H)
    removed = [decide(policy, [1, 2], [[100, 50], [190 + k, 50]], [True, True]).removed.tolist() for k in range(3)]
    # id 2 moves right 1 px/frame: 7.5 frames from the border at frame 2, then 6.5 ... ; id 1 rests
    assert removed == [[False, False], [False, False], [True, True]]
    policy = RemovalPolicy(RemovalParams(policy="hybrid", horizon_frames=10, refresh_frames=3, velocity_window=1), W, H)
    removed = [decide(policy, [1, 2], [[100, 50], [190 + k, 50]], [False, True]).removed.tolist() for k in range(2)]
    assert removed == [[False, False], [False, True]]  # id 2 is 8.5 frames from the border: anticipated


def test_column_median_is_numpys_median_bit_for_bit():
    """The sort-based median against np.median: odd and even lengths, 1-D and 2-D, floats and integers."""
    rng = np.random.default_rng(5)
    for n in range(1, 40):
        for values in (rng.normal(0, 1e3, (n, 2)), rng.normal(0, 1, n), rng.integers(0, 10**6, n)):
            expected = np.median(values, axis=0)
            got = column_median(values)
            assert np.array_equal(np.asarray(got, dtype=float), expected), (n, values)
