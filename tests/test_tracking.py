"""FOA tracking (pgv.perceptibility.tracking): matching, gate, replacement, spacing, LK refinement, real footage."""

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest

from pgv.perceptibility.params import TrackingParams
from pgv.perceptibility.superpixels import Candidates, find_candidates
from pgv.perceptibility.tracking import FoaSet, FoaTracker

REAL_CLIP = Path(__file__).resolve().parents[2] / "shared" / "real" / "aquarium_rockwall_fish.mp4"
# The test scenes' saliency is peakier than a reef's: admit weaker candidates so that N = 10 FOAs exist.
DENSE = TrackingParams(min_saliency_fraction=0.05, keep_saliency_fraction=0.0)


def _candidates(xy, saliency=None, colour=None, *, roi=(0, 0, 640, 360), step=20.0):
    """Hand-made candidates, sorted by decreasing saliency as find_candidates returns them."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    n = xy.shape[0]
    saliency = np.linspace(1.0, 0.5, n) if saliency is None else np.asarray(saliency, float)
    colour = np.zeros((n, 3)) if colour is None else np.asarray(colour, float).reshape(n, 3)
    order = np.argsort(-saliency, kind="stable")
    return Candidates(
        xy=xy[order],
        colour=colour[order].astype(np.float32),
        saliency=saliency[order].astype(np.float32),
        area=np.full(n, step * step),
        roi=roi,
        saliency_map=np.zeros((1, 1), np.float32),
        step_px=step,
    )


def _scene(seed=0, shape=(440, 760)):
    """A textured blue-green reef canvas with warm blobs, larger than the frames cut from it."""
    rng = np.random.default_rng(seed)
    texture = cv2.GaussianBlur(rng.normal(0.0, 1.0, shape).astype(np.float32), (0, 0), 2.5)
    texture *= 40.0 / texture.std()
    canvas = np.array([150.0, 135.0, 70.0], np.float32) + texture[..., None] * np.array([1.0, 0.9, 0.6], np.float32)
    for _ in range(25):
        centre = (int(rng.integers(40, shape[1] - 40)), int(rng.integers(40, shape[0] - 40)))
        colour = (float(rng.uniform(20, 80)), float(rng.uniform(80, 140)), float(rng.uniform(180, 250)))
        cv2.circle(canvas, centre, int(rng.integers(5, 12)), colour, -1, lineType=cv2.LINE_AA)
    return canvas


def _frame(canvas, shift, shape=(360, 640), origin=(60.0, 40.0)):
    """The canvas seen through a ``shape`` window, content moved by ``shift`` (x, y) pixels (sub-pixel, bilinear)."""
    m = np.array([[1.0, 0.0, shift[0] - origin[0]], [0.0, 1.0, shift[1] - origin[1]]])
    warped = cv2.warpAffine(canvas, m, (shape[1], shape[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    frame = np.clip(np.rint(warped), 0, 255).astype(np.uint8)
    return frame, cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)


def _run(tracker, canvas, shifts, roi=None, use_gray=True):
    """Track over frames moved by ``shifts``; returns the FoaSet after update and after replace, per frame."""
    history = []
    for shift in shifts:
        frame, gray = _frame(canvas, shift)
        candidates = find_candidates(frame, roi)
        updated = tracker.update(candidates, gray if use_gray else None)
        history.append((updated, tracker.replace([], candidates)))
    return history


def _positions(history, foa_id):
    return np.array([s.xy[s.ids == foa_id][0] for s, _ in history if foa_id in s.ids])


def test_first_frame_takes_the_top_candidates_with_minimum_spacing():
    xy = [(100 + 5 * k, 200) for k in range(40)]  # a dense line, saliency decreasing along it
    foas = FoaTracker(TrackingParams(n_foas=5, min_spacing_px=16.0)).update(_candidates(xy))
    assert len(foas) == 5 and foas.is_new.all() and foas.lost_ids.size == 0
    np.testing.assert_array_equal(foas.ids, np.arange(5))
    np.testing.assert_allclose(foas.xy[:, 0], [100, 120, 140, 160, 180])  # greedy, every 4th point (20 ≥ 16 px)
    gaps = np.linalg.norm(foas.xy[:, None] - foas.xy[None], axis=2)[np.triu_indices(5, 1)]
    assert gaps.min() >= 16.0


def test_only_salient_candidates_become_foas():
    xy = [(100 + 40 * k, 100) for k in range(10)]
    saliency = [1.0, 0.9, 0.8, 0.25, 0.2, 0.1, 0.05, 0.0, 0.0, 0.0]
    foas = FoaTracker(TrackingParams(n_foas=10, min_saliency_fraction=0.3)).update(_candidates(xy, saliency))
    np.testing.assert_allclose(np.sort(foas.xy[:, 0]), [100, 140, 180])


def test_uniform_frame_gives_no_foas_and_no_error():
    tracker = FoaTracker()
    frame = np.full((90, 160, 3), 100, np.uint8)
    candidates = find_candidates(frame)
    foas = tracker.update(candidates, cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    assert len(foas) == 0
    assert len(tracker.replace([], candidates)) == 0
    assert len(tracker.update(_candidates(np.empty((0, 2))))) == 0


def test_assignment_is_one_to_one_and_minimizes_the_total_cost():
    params = TrackingParams(n_foas=2, min_spacing_px=5.0, colour_weight=0.0, position_weight=1.0, gate=3.0)
    tracker = FoaTracker(params)
    first = tracker.update(_candidates([(100, 100), (110, 100)], step=10.0))
    # Greedy nearest would give both FOAs the candidate at x = 106; the optimum is 100→106, 110→120.
    second = tracker.update(_candidates([(106, 100), (120, 100)], step=10.0))
    np.testing.assert_array_equal(second.ids, first.ids)
    np.testing.assert_allclose(second.xy[:, 0], [106, 120])


def test_gate_rejects_far_and_discoloured_matches():
    params = TrackingParams(n_foas=3, min_spacing_px=5.0)
    xy = np.array([(100, 100), (200, 100), (300, 100)], float)
    tracker = FoaTracker(params)
    first = tracker.update(_candidates(xy))
    moved = tracker.update(_candidates(xy + np.array([0.0, 5 * 20.0])))  # five superpixel steps away
    np.testing.assert_array_equal(np.sort(moved.lost_ids), first.ids)
    assert moved.is_new.all() and moved.ids.min() > first.ids.max()  # everything lost: re-initialized, new IDs
    recoloured = tracker.update(_candidates(xy + np.array([0.0, 100.0]), colour=np.full((3, 3), 3.0)))
    np.testing.assert_array_equal(np.sort(recoloured.lost_ids), moved.ids)
    near = tracker.update(_candidates(xy + np.array([0.0, 105.0]), colour=np.full((3, 3), 3.0)))
    np.testing.assert_array_equal(near.ids, recoloured.ids)  # a quarter step: matched
    assert near.lost_ids.size == 0 and not near.is_new.any()


def test_replacement_picks_unused_candidates_closest_to_the_most_relevant_point():
    grid = np.array([(100 + 30 * i, 100 + 30 * j) for j in range(5) for i in range(5)], float)
    relevant = np.array([160.0, 160.0])
    # The centre is the top candidate; elsewhere saliency *grows* with distance, so nearest ≠ most salient.
    distance = np.linalg.norm(grid - relevant, axis=1)
    saliency = np.where(distance == 0, 1.0, 0.5 + 0.4 * distance / distance.max())
    candidates = _candidates(grid, saliency)
    assert np.allclose(candidates.most_relevant, relevant)
    tracker = FoaTracker(TrackingParams(n_foas=4, min_spacing_px=35.0))
    first = tracker.update(candidates)
    assert len(first) == 4
    removed = first.ids[:2]
    refilled = tracker.replace(removed, candidates)
    added = refilled.ids > first.ids.max()
    assert len(refilled) == 4 and added.sum() == 2
    np.testing.assert_array_equal(refilled.removed_ids, np.sort(removed))
    assert refilled.is_new.all()  # all four were created this frame: two by update, two by replace
    kept = refilled.xy[~added]
    # Expected: the unused candidates nearest the relevant point, each ≥ 35 px from the kept and the chosen.
    used = {tuple(p) for p in first.xy}
    expected = []
    for k in np.argsort(distance, kind="stable"):
        p = grid[k]
        if tuple(p) in used or any(np.linalg.norm(p - q) < 35.0 for q in [*kept, *expected]):
            continue
        expected.append(p)
        if len(expected) == 2:
            break
    np.testing.assert_allclose(np.sort(refilled.xy[added], axis=0), np.sort(expected, axis=0))


def test_replace_with_nothing_removed_keeps_the_set_and_still_refills_a_lost_foa():
    grid = np.array([(100 + 40 * i, 100 + 40 * j) for j in range(4) for i in range(4)], float)
    candidates = _candidates(grid, np.linspace(1.0, 0.5, len(grid)))
    tracker = FoaTracker(TrackingParams(n_foas=4, min_spacing_px=35.0))
    first = tracker.update(candidates)
    same = tracker.replace([], candidates)
    np.testing.assert_array_equal(same.ids, first.ids)
    np.testing.assert_array_equal(same.xy, first.xy)
    assert same.removed_ids.size == 0 and len(same) == 4
    after_removal = tracker.replace(first.ids[:1], candidates)
    assert after_removal.removed_ids.tolist() == [int(first.ids[0])] and len(after_removal) == 4
    again = tracker.replace([], candidates)  # a second call of the frame: nothing removed by it
    assert again.removed_ids.size == 0
    np.testing.assert_array_equal(again.ids, after_removal.ids)
    # The next frame loses the FOA whose candidate is gone (the others are far beyond the gate); replace refills
    # the set without removing anything.
    next_frame = np.vstack([again.xy[1:], grid + 1000.0])
    saliency = np.r_[np.ones(3), np.linspace(0.9, 0.6, len(grid))]
    frame_candidates = _candidates(next_frame, saliency)
    second = tracker.update(frame_candidates)
    assert len(second) == 3 and second.lost_ids.tolist() == [int(again.ids[0])]
    refilled = tracker.replace([], frame_candidates)
    assert len(refilled) == 4 and refilled.removed_ids.size == 0 and len(refilled.new_ids) == 1
    assert refilled.xy[refilled.is_new][0, 0] > 1000.0  # not a candidate already matched


def test_replace_refuses_unknown_ids():
    tracker = FoaTracker()
    candidates = _candidates([(100, 100), (200, 100)])
    tracker.update(candidates)
    with pytest.raises(ValueError, match="remove_ids"):
        tracker.replace([99], candidates)


def test_ids_are_stable_under_translation_and_follow_a_subpixel_motion():
    canvas = _scene(seed=1)
    step = np.array([0.37, -0.61])
    history = _run(FoaTracker(DENSE), canvas, [k * step for k in range(12)], roi=(160, 90, 480, 270))
    first = history[0][0]
    assert len(first) == 10
    assert all(len(after) == 10 for _, after in history)
    survivors = [i for i in first.ids if all(i in s.ids for s, _ in history)]
    assert len(survivors) >= 8
    for foa_id in survivors:
        track = _positions(history, foa_id)
        assert np.hypot(*(track[-1] - track[0] - 11 * step)) < 0.5  # 11 frames of known sub-pixel motion
    assert np.mean([s.refined[~s.is_new].mean() for s, _ in history[1:]]) > 0.9


def test_without_gray_positions_are_centroids_and_jitter_more():
    canvas = _scene(seed=1)
    step = np.array([0.37, -0.61])
    shifts = [k * step for k in range(12)]
    refined = _run(FoaTracker(), canvas, shifts, roi=(160, 90, 480, 270))
    plain = _run(FoaTracker(), canvas, shifts, roi=(160, 90, 480, 270), use_gray=False)

    def drift(history):
        errors = []
        for (a, _), (b, _) in itertools.pairwise(history):
            _, i, j = np.intersect1d(a.ids, b.ids, return_indices=True)
            errors.extend(np.linalg.norm(b.xy[j] - a.xy[i] - step, axis=1))
        return np.median(errors)

    assert not any(s.refined.any() for s, _ in plain)
    assert drift(refined) < 0.1 < drift(plain)


def test_foas_that_leave_the_roi_are_lost_and_replaced_with_new_ids():
    canvas = _scene(seed=2)
    roi = (220, 120, 420, 240)
    tracker = FoaTracker(DENSE)
    history = _run(tracker, canvas, [(4.0 * k, 0.0) for k in range(20)], roi=roi)
    lost = np.concatenate([s.lost_ids for s, _ in history])
    assert lost.size >= 5
    created = np.concatenate([after.new_ids for _, after in history])
    assert np.all(np.diff(created) > 0)  # increasing, never reused
    for updated, after in history:
        assert not np.isin(updated.lost_ids, after.ids).any()
        inside = (after.xy >= (roi[0] - 0.5, roi[1] - 0.5)) & (after.xy <= (roi[2] - 0.5, roi[3] - 0.5))
        assert inside.all()
        assert len(after) == 10


def test_lk_failure_falls_back_to_the_candidate_or_loses_the_foa():
    rng = np.random.default_rng(3)
    gray_a = cv2.GaussianBlur(rng.integers(0, 256, (360, 640), dtype=np.uint8), (0, 0), 2.0)
    gray_b = cv2.GaussianBlur(rng.integers(0, 256, (360, 640), dtype=np.uint8), (0, 0), 2.0)  # unrelated
    candidates = _candidates([(100, 100), (200, 150), (300, 200)])
    for fallback in (True, False):
        tracker = FoaTracker(TrackingParams(n_foas=3, lk_fallback_to_candidate=fallback))
        first = tracker.update(candidates, gray_a)
        second = tracker.update(candidates, gray_b)
        if fallback:
            np.testing.assert_array_equal(second.ids, first.ids)
            np.testing.assert_allclose(second.xy, first.xy)
            assert not second.refined.any()
        else:
            np.testing.assert_array_equal(np.sort(second.lost_ids), first.ids)


def test_tracking_is_deterministic():
    canvas = _scene(seed=4)
    shifts = [(1.3 * k, 0.4 * k) for k in range(6)]
    a = _run(FoaTracker(), canvas, shifts)
    b = _run(FoaTracker(), canvas, shifts)
    for (sa, ra), (sb, rb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa.ids, sb.ids)
        np.testing.assert_array_equal(ra.xy, rb.xy)


def test_foa_set_is_read_only():
    foas = FoaTracker().update(_candidates([(100, 100)]))
    assert isinstance(foas, FoaSet)
    with pytest.raises(ValueError, match="read-only"):
        foas.xy[0, 0] = 0.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("n_foas", 0),
        ("min_spacing_px", -1.0),
        ("min_saliency_fraction", 1.5),
        ("colour_scale", 0.0),
        ("gate", 0.0),
        ("colour_smoothing", 2.0),
        ("lk_window", 14),
        ("lk_levels", -1),
        ("lk_max_side", 8),
        ("lk_fb_max_px", float("inf")),
        ("n_foas", 2.5),
    ],
)
def test_tracking_params_name_the_bad_field(field, value):
    with pytest.raises(ValueError, match=field):
        TrackingParams(**{field: value})


@pytest.mark.real
@pytest.mark.skipif(not REAL_CLIP.exists(), reason="real footage not available")
def test_on_real_footage_foas_move_with_the_optical_flow():
    """On the aquarium clip, FOA displacements agree with full-resolution pyramidal LK of the same points."""
    capture = cv2.VideoCapture(str(REAL_CLIP))
    tracker = FoaTracker()
    counts, errors = [], []
    previous, previous_gray = None, None
    for _ in range(150):
        ok, frame = capture.read()
        if not ok:
            break
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        candidates = find_candidates(frame, (160, 60, 480, 300))
        foas = tracker.update(candidates, gray)
        if previous is not None:
            _, a, b = np.intersect1d(previous.ids, foas.ids, return_indices=True)
            start = previous.xy[a].astype(np.float32).reshape(-1, 1, 2)
            flow, status, _ = cv2.calcOpticalFlowPyrLK(previous_gray, gray, start, None, winSize=(21, 21), maxLevel=3)
            good = status.ravel() == 1
            reference = (flow - start).reshape(-1, 2)[good]
            errors.extend(np.linalg.norm(foas.xy[b][good] - previous.xy[a][good] - reference, axis=1))
        previous, previous_gray = tracker.replace([], candidates), gray
        counts.append(len(previous))
    capture.release()
    assert len(counts) == 150
    assert np.mean(counts) >= 9.5
    assert np.median(errors) <= 2.0


def test_a_foa_whose_superpixel_stops_being_salient_is_lost():
    params = TrackingParams(n_foas=3, min_spacing_px=5.0, min_saliency_fraction=0.3, keep_saliency_fraction=0.3)
    xy = [(100, 100), (200, 100), (300, 100)]
    tracker = FoaTracker(params)
    first = tracker.update(_candidates(xy, [1.0, 0.9, 0.8]))
    assert len(first) == 3
    # same places next frame, but the third superpixel's saliency has dropped to 0.2 of the top
    second = tracker.update(_candidates(xy, [1.0, 0.9, 0.2]))
    lost_xy = first.xy[np.isin(first.ids, second.lost_ids)]
    np.testing.assert_allclose(lost_xy, [[300, 100]])
    assert len(second) == 2
    # with retention off it is kept
    keep_all = FoaTracker(TrackingParams(n_foas=3, min_spacing_px=5.0, keep_saliency_fraction=0.0))
    keep_all.update(_candidates(xy, [1.0, 0.9, 0.8]))
    assert len(keep_all.update(_candidates(xy, [1.0, 0.9, 0.2]))) == 3
