"""Look-ahead exit labels (pgv/evaluation/lookahead.py): chained frame-to-frame homographies, unknown where the
motion cannot be followed, agreement with the truth's labels."""

import math

import cv2
import numpy as np
import pytest

from pgv.evaluation.labels import removal_scores
from pgv.evaluation.lookahead import frame_motions, label_agreement, lookahead_frames_to_exit

W, H, SHIFT = 160, 96, 3


def _frames(n, black=()):
    """Crops of one textured image moving 3 px left per frame (the camera pans right); ``black`` frames are flat."""
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.integers(0, 256, (H + 20, W + SHIFT * n + 20), dtype=np.uint8), (5, 5), 1.5)
    out = []
    for k in range(n):
        image = texture[10:10 + H, 10 + SHIFT * k:10 + SHIFT * k + W].copy()
        out.append((k, np.zeros_like(image) if k in black else image))
    return out


def test_the_motion_of_a_pan_is_recovered_and_a_point_exits_when_it_crosses_the_border():
    motions = frame_motions(_frames(12))
    assert motions.valid.all() and motions.first_frame == 0 and motions.last_frame == 11
    centre = cv2.perspectiveTransform(np.array([[[80.0, 48.0]]]), motions.H[0])[0, 0]
    assert centre == pytest.approx([80.0 - SHIFT, 48.0], abs=0.05)
    # x = 10 reaches x < -0.5 after 4 frames (10 - 3·4 = -2); x = 100 stays in for 5 frames; a point outside: NaN.
    d = lookahead_frames_to_exit([0, 0, 0, 8, 0], [[10, 50], [100, 50], [-5, 50], [10, 50], [10.0, 50]], motions, 5)
    assert d[0] == 4 and math.isinf(d[1]) and math.isnan(d[2])
    assert math.isnan(d[3])  # 8 + 5 is past the last frame


def test_rows_whose_future_motion_is_unknown_are_unknown_not_negatives():
    motions = frame_motions(_frames(12, black={6}))
    assert motions.valid.tolist() == [True] * 5 + [False, False] + [True] * 4
    d = lookahead_frames_to_exit([2, 2, 0], [[7, 50], [100, 50], [100, 50]], motions, 6)
    assert d[0] == 3  # exits before the flat frame: known
    assert math.isnan(d[1]) and math.isnan(d[2])  # the flat frame comes before either would exit


def test_frames_must_be_consecutive_and_of_one_size():
    frames = _frames(3)
    with pytest.raises(ValueError, match="consecutive"):
        frame_motions([frames[0], frames[2]])
    with pytest.raises(ValueError, match="needs at least one frame"):
        frame_motions([])


def test_label_agreement_counts_unknown_as_unlabelled_and_not_found():
    truth = np.array([1, 3, np.inf, np.inf, np.nan, 2])
    ahead = np.array([1, np.nan, np.inf, 4, 2, 9])
    a = label_agreement(ahead, truth, 5)
    assert a.rows == 5 and a.labelled == pytest.approx(4 / 5)
    assert a.agreement == pytest.approx(2 / 4)  # rows 0 and 2 agree; row 3 is a false exit, row 5 a missed one
    assert a.exits == 3 and a.exits_found == pytest.approx(1 / 3) and a.false_exits == 1


def test_removal_scores_count_exit_events_per_foa():
    ids = np.array([1, 1, 1, 2, 2, 3, 3, 4])
    vertex = np.array([1, 1, 1, 1, 1, 1, 1, 0], bool)
    removed = np.array([0, 0, 1, 0, 0, 0, 1, 0], bool)
    exit_in = np.array([20, 8, 7, 9, np.nan, np.inf, np.inf, 3])
    s = removal_scores(ids, vertex, removed, exit_in, 10)
    assert (s.exit_events, s.caught, s.recall) == (2, 1, 0.5)  # ids 1 and 2 leave; 1 was removed; 4 is no vertex
    assert (s.removals, s.precision) == (2, 0.5)  # id 3's removal did not anticipate an exit
    assert s.vertex_rows == 6 and s.base_rate == pytest.approx(3 / 6)
