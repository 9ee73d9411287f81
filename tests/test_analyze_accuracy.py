"""The analyzer against ground truth (issue 4): FOAs on the target, and FOAs that follow physical points.

Acceptance: in segments 2 and 3 at least 90% of FOA rows lie inside the target polygon, and the median
10-frame drift (pgv.evaluation.metrics.lagged_drift) is at most 3 px. Checked on the bundled sample and on a
freshly generated dive of another seed; the whole-track error is printed beside them (``pytest -s``). On real
footage the FOAs' frame-to-frame motion must agree with pyramidal Lucas–Kanade flow within 2 px (median).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from dives import make_run

from pgv.evaluation.metrics import lagged_drift, points_in_polygon, track_error
from pgv.perceptibility.params import AnalysisParams
from pgv.run import analyze_video
from pgv.synthetic.truth import read_truth

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "reef_approach.mp4"
REAL = ROOT.parent / "shared" / "real" / "aquarium_rockwall_fish.mp4"

ON_TARGET_MIN = 0.90
DRIFT_MEDIAN_MAX_PX = 3.0
LK_AGREEMENT_MEDIAN_MAX_PX = 2.0


def _foas(run: Path) -> pd.DataFrame:
    return pd.concat(
        [pd.read_csv(run / f"segment_{k}" / "foas.csv").assign(segment=k) for k in (1, 2, 3)], ignore_index=True
    )


def _accuracy(run: Path, truth_path: Path) -> dict[int, tuple[float, float, float]]:
    """Per segment: (fraction of FOA rows on the target, median 10-frame drift px, median whole-track error px)."""
    truth = read_truth(truth_path)
    foas = _foas(run)
    out = {}
    for k, seg in foas.groupby("segment"):
        xy = seg[["x_px", "y_px"]].to_numpy()
        rows_by_frame = seg.groupby("frame").indices.items()
        inside = np.concatenate([points_in_polygon(xy[rows], truth.target_polygon_px[f]) for f, rows in rows_by_frame])
        drift = lagged_drift(seg.frame, seg.foa_id, xy, truth.H, lag=10)
        whole = track_error(seg.frame, seg.foa_id, xy, truth.H)
        out[int(k)] = (float(inside.mean()), float(np.median(drift)), float(np.median(whole)))
    return out


def _check(run: Path, truth: Path) -> None:
    acc = _accuracy(run, truth)
    for k, (on_target, drift, whole) in sorted(acc.items()):
        print(f"{run.name} segment {k}: on target {on_target:.1%}, median 10-frame drift {drift:.2f} px, "
              f"median whole-track error {whole:.2f} px")
    for k in (2, 3):
        on_target, drift, _ = acc[k]
        assert on_target >= ON_TARGET_MIN, f"segment {k}: only {on_target:.1%} of FOA rows on the target"
        assert drift <= DRIFT_MEDIAN_MAX_PX, f"segment {k}: median 10-frame drift {drift:.2f} px"


def test_sample_dive_keeps_foas_on_target_and_on_physical_points(tmp_path):
    run = tmp_path / "sample"
    analyze_video(SAMPLE, run, AnalysisParams())
    _check(run, SAMPLE.with_suffix("").with_suffix(".truth.json"))


@pytest.mark.slow
def test_generated_dive_of_another_seed(tmp_path):
    run, _, truth = make_run(tmp_path, seed=3, duration_s=8.0)
    _check(run, truth)


def _lk_disagreement(video: Path, foas: pd.DataFrame) -> np.ndarray:
    """Per FOA seen in consecutive frames: |reported displacement − LK displacement of its point| in px."""
    cap = cv2.VideoCapture(str(video))
    by_frame = {f: g.set_index("foa_id")[["x_px", "y_px"]] for f, g in foas.groupby("frame")}
    errors: list[np.ndarray] = []
    previous = None
    frame = 0
    while True:
        ok, image = cap.read()
        if not ok:
            break
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if previous is not None and frame - 1 in by_frame and frame in by_frame:
            a, b = by_frame[frame - 1], by_frame[frame]
            common = a.index.intersection(b.index)
            if len(common):
                p0 = a.loc[common].to_numpy(np.float32).reshape(-1, 1, 2)
                p1, status, _ = cv2.calcOpticalFlowPyrLK(previous, gray, p0, None, winSize=(21, 21), maxLevel=3)
                good = status.ravel() == 1
                errors.append(np.linalg.norm(b.loc[common].to_numpy()[good] - p1.reshape(-1, 2)[good], axis=1))
        previous = gray
        frame += 1
    cap.release()
    return np.concatenate(errors) if errors else np.empty(0)


@pytest.mark.real
@pytest.mark.skipif(not REAL.is_file(), reason="real footage ../shared/real/ is not present")
def test_real_footage_runs_and_foas_follow_physical_points(tmp_path):
    run = tmp_path / "real"
    result = analyze_video(REAL, run, AnalysisParams())
    assert result.status == "complete"
    overall = pd.concat([pd.read_csv(run / f"segment_{k}" / "overall.csv") for k in (1, 2, 3)])
    assert len(overall) == result.frames
    assert (overall.n_foas >= 3).mean() >= 0.90
    disagreement = _lk_disagreement(REAL, _foas(run))
    assert disagreement.size > 1000
    print(f"real footage: LK disagreement median {np.median(disagreement):.3f} px, "
          f"p90 {np.percentile(disagreement, 90):.3f} px over {disagreement.size} FOA steps")
    assert np.median(disagreement) <= LK_AGREEMENT_MEDIAN_MAX_PX
