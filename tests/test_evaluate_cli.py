"""``pgv evaluate RUN TRUTH``: metrics of a constructed run whose answers are known; one line and exit 1 for bad input.

The run is built without the analyzer: a camera approaches a reef plane head-on (no sway), its FOAs are plane
points projected exactly (zero tracking error, no switch), some inside the square target and some outside, and
the servo aims at the image centre, where the head-on target stays.
"""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.perceptibility import Camera, classify_vertices, hull_centre
from pgv.reports.manifest import write_manifest
from pgv.reports.tables import FOAS, OVERALL, REMOVED, SegmentTables, segment_dir_name
from pgv.synthetic import CameraPose, FrameTruth, clip_plane_polygon, depth_at_centre
from pgv.synthetic import plane_to_image_homography as homography
from pgv.synthetic import project_plane_points as project
from pgv.synthetic.truth import DiveTruth, write_truth

runner = CliRunner()
CAMERA = Camera.from_hfov(160, 120)
FPS, FRAMES, SEGMENT = 10.0, 30, 10
TARGET_M = np.array([[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]])
#: Plane points followed by the FOAs: 4 inside the target, 4 outside (and leaving the view on the approach).
POINTS_M = np.array(
    [[0.1, 0.1], [-0.15, 0.05], [0.05, -0.2], [-0.1, -0.1], [1.6, 0.3], [-1.4, 0.5], [0.4, -1.1], [-1.2, -0.9]]
)


def _truth(n_frames: int = FRAMES, video: str = "dive.mp4") -> DiveTruth:
    poses = [CameraPose((0.0, 0.0, -(4.0 - 3.0 * t / (n_frames - 1)))) for t in range(n_frames)]
    frames = []
    for t, pose in enumerate(poses):
        H = homography(CAMERA, pose)
        polygon = clip_plane_polygon(H, TARGET_M, CAMERA.width, CAMERA.height)
        frames.append(FrameTruth(t, t / FPS, pose, H, depth_at_centre(H, CAMERA), polygon))
    return DiveTruth.from_frames(
        frames, camera=CAMERA, fps=FPS, seed=0, video=video, target_polygon_m=TARGET_M, parameters={}
    )


def _build_run(run_dir, truth: DiveTruth, status: str = "complete"):
    """Write a run whose FOAs follow POINTS_M exactly while in view; returns the number of on-target rows."""
    on_target = 0
    segments = []
    for k in range(1, FRAMES // SEGMENT + 1):
        tables = SegmentTables(run_dir / segment_dir_name(k))
        for t in range((k - 1) * SEGMENT, k * SEGMENT):
            xy = project(truth.H[t], POINTS_M)
            ids = np.flatnonzero(CAMERA.contains(xy))
            xy = xy[ids]
            on_target += int(np.sum(ids < 4))
            c = classify_vertices(xy, CAMERA, rule="paper")
            without = np.full(len(ids), np.nan)
            without[c.vertices] = c.perceptibility_without
            common = {"frame": t, "time_s": t / FPS}
            tables.write(FOAS, [
                {**common, "foa_id": int(i), "x_px": x, "y_px": y, "saliency": 0.5, "perceptibility": c.individual[n],
                 "is_vertex": c.is_vertex[n], "removed": c.is_removed[n], "is_new": t == 0,
                 "perceptibility_without": without[n]}
                for n, (i, (x, y)) in enumerate(zip(ids, xy, strict=True))
            ])  # fmt: skip
            tables.write(REMOVED, [
                {**common, "foa_id": int(ids[n]), "x_px": xy[n, 0], "y_px": xy[n, 1], "perceptibility": c.individual[n],
                 "perceptibility_without": without[n], "threshold": c.threshold}
                for n in c.removed
            ])  # fmt: skip
            centre = hull_centre(xy)
            error = centre - CAMERA.centre
            tables.write(OVERALL, [{
                **common, "segment": k, "mask_scale": 1.0, "n_foas": len(ids), "n_vertices": len(c.vertices),
                "perceptibility": c.overall, "threshold": c.threshold, "n_removed": len(c.removed),
                "hull_cx_px": centre[0], "hull_cy_px": centre[1], "error_x_px": error[0], "error_y_px": error[1],
                "yaw_rate_cmd": 0.0, "status": c.status, "error_x_deg": 0.0, "error_y_deg": 0.0,
                "pitch_rate_cmd": 0.0, "n_lost": 0, "n_new": 0, "n_candidates": 20, "mask_x0_px": 0.0,
                "mask_y0_px": 0.0, "mask_x1_px": 160.0, "mask_y1_px": 120.0, "most_relevant_x_px": 80.0,
                "most_relevant_y_px": 60.0,
            }])  # fmt: skip
        tables.commit()
        segments.append({"index": k, "first_frame": (k - 1) * SEGMENT, "last_frame": k * SEGMENT - 1,
                         "mask_scale_start": 1.0, "mask_scale_end": 1.0})
    write_manifest(run_dir, {
        "status": status,
        "input": {"path": str(run_dir / "dive.mp4"), "name": "dive.mp4", "frames": FRAMES, "fps": FPS,
                  "width": CAMERA.width, "height": CAMERA.height},
        "camera": CAMERA.to_dict(),
        "parameters": {"rule": "paper", "task": "rot2"},
        "segments": segments,
    })  # fmt: skip
    return on_target


@pytest.fixture(scope="module")
def dive(tmp_path_factory):
    root = tmp_path_factory.mktemp("evaluate")
    truth = _truth()
    write_truth(root / "dive.truth.json", truth)
    on_target = _build_run(root / "run", truth)
    return root / "run", root / "dive.truth.json", on_target


def one_error_line(result, code=1):
    assert result.exit_code == code, result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pgv: "), result.stderr
    return lines[0]


def test_prints_the_table_and_writes_the_json(dive):
    run, truth, on_target = dive
    result = runner.invoke(app, ["evaluate", str(run), str(truth), "--k", "5"])
    assert result.exit_code == 0, result.stderr
    assert "reprojection error median (px)" in result.stdout and "ROC AUC contribution" in result.stdout
    assert result.stderr.strip() == f"pgv: evaluation written to {run / 'evaluation.json'}"
    report = json.loads((run / "evaluation.json").read_text())
    overall = report["overall"]
    assert report["settings"]["horizon_frames"] == 5 and [s["index"] for s in report["segments"]] == [1, 2, 3]
    assert overall["frames"] == FRAMES
    assert overall["tracking"]["reprojection_error_px"]["p90"] < 2e-3  # the CSVs keep 3 decimals
    assert overall["tracking"]["identity_switches"] == 0
    assert overall["tracking"]["mean_track_length_frames"] == overall["foa_rows"] / len(POINTS_M)
    assert overall["attention"]["on_target_fraction"] == pytest.approx(on_target / overall["foa_rows"])
    assert overall["servo"]["target_in_view_fraction"] == 1.0
    assert overall["servo"]["centring_error_px"]["p90"] < 1e-6  # head-on: the target stays centred
    vertices = overall["classification"]["vertex_rows"]
    assert vertices["paper"]["rows"] == vertices["velocity"]["rows"] > 0 and vertices["paper"]["exits"] > 0
    assert vertices["paper"]["auc"] == pytest.approx(1.0 - vertices["contribution"]["auc"])
    assert sum(s["foa_rows"] for s in report["segments"]) == overall["foa_rows"]


def test_json_on_stdout_and_out_elsewhere(dive, tmp_path):
    run, truth, _ = dive
    out = tmp_path / "eval.json"
    result = runner.invoke(app, ["evaluate", str(run), str(truth), "--json", "--out", str(out), "--task", "full6",
                                 "--quiet"])  # fmt: skip
    assert result.exit_code == 0, result.stderr
    assert result.stderr == ""
    assert json.loads(result.stdout) == json.loads(out.read_text())
    assert json.loads(result.stdout)["settings"]["task"] == "full6"


def test_a_truth_of_another_length_is_refused(dive, tmp_path):
    run, _, _ = dive
    write_truth(tmp_path / "short.truth.json", _truth(FRAMES - 5))
    line = one_error_line(runner.invoke(app, ["evaluate", str(run), str(tmp_path / "short.truth.json")]))
    assert "does not belong" in line and "25 frames in the truth, 30 in the video" in line


def test_a_truth_of_another_video_is_refused(dive, tmp_path):
    run, _, _ = dive
    write_truth(tmp_path / "other.truth.json", _truth(video="other.mp4"))
    line = one_error_line(runner.invoke(app, ["evaluate", str(run), str(tmp_path / "other.truth.json")]))
    assert "it is the truth of other.mp4, the run analyzed dive.mp4" in line


def test_an_incomplete_run_and_a_missing_truth_are_refused(dive, tmp_path):
    _, truth, _ = dive
    _build_run(tmp_path / "running", _truth(), status="running")
    assert "not complete" in one_error_line(runner.invoke(app, ["evaluate", str(tmp_path / "running"), str(truth)]))
    run, _, _ = dive
    assert "truth file not found" in one_error_line(runner.invoke(app, ["evaluate", str(run), str(tmp_path / "no")]))


def test_bad_options_are_usage_errors(dive):
    run, truth, _ = dive
    assert "horizon" in one_error_line(runner.invoke(app, ["evaluate", str(run), str(truth), "--k", "0"]), code=2)
    line = one_error_line(runner.invoke(app, ["evaluate", str(run), str(truth), "--task", "spin"]), code=2)
    assert "'--task'" in line and "'spin' is not one of 'rot2', 'yaw', 'full6'" in line  # a Choice option


@pytest.fixture(scope="module")
def analyzed_dive(tmp_path_factory):
    """A small generated dive and its run at default settings."""
    from dives import make_run

    return make_run(tmp_path_factory.mktemp("lookahead"), seed=3, duration_s=3.0, width=320, height=180, fps=20.0)


def test_without_a_truth_the_labels_come_from_the_video(analyzed_dive, tmp_path):
    run, video, _ = analyzed_dive
    out = tmp_path / "e.json"
    result = runner.invoke(app, ["evaluate", str(run), "--out", str(out)])
    assert result.exit_code == 0, result.stderr
    assert "(no truth)" in result.stdout and "look-ahead labels from the video's frames 0-59" in result.stdout
    report = json.loads(out.read_text())
    assert report["truth"] is None and report["overall"] is None and report["video"] == str(video.resolve())
    ahead = report["lookahead"]
    assert ahead["motions"]["pairs_known_fraction"] == 1.0
    overall = ahead["overall"]
    assert overall["vertex_rows"] > 0 and 0 < overall["unknown_fraction"] < 0.5  # the last K frames are unknown
    assert set(overall["predictors"]) == {"paper", "contribution", "individual", "velocity", "run"}
    assert overall["tracks"]["tracks"] >= 1 and overall["hull_jitter_px"]["n"] == overall["frames"] - 1
    assert "agreement" not in ahead


def test_with_a_truth_the_look_ahead_agrees_with_it(analyzed_dive):
    run, _, truth = analyzed_dive
    result = runner.invoke(app, ["evaluate", str(run), str(truth), "--json"])
    assert result.exit_code == 0, result.stderr
    report = json.loads(result.stdout)
    agreement = report["lookahead"]["agreement"]["all_rows"]
    assert agreement["labelled"] >= 0.9 and agreement["agreement"] >= 0.98
    assert report["overall"]["removal"]["vertex_rows"] > 0
    no_video = runner.invoke(app, ["evaluate", str(run), str(truth), "--no-lookahead", "--json"])
    assert no_video.exit_code == 0 and json.loads(no_video.stdout)["lookahead"] is None


def test_without_a_truth_the_video_must_be_there(dive, analyzed_dive, tmp_path):
    run, _, _ = dive  # its manifest names a video that does not exist
    assert "give it with --video" in one_error_line(runner.invoke(app, ["evaluate", str(run)]))
    other = tmp_path / "other.mp4"
    other.write_bytes(b"not the video")
    line = one_error_line(runner.invoke(app, ["evaluate", str(analyzed_dive[0]), "--video", str(other)]))
    assert "is not the video" in line


def test_a_run_folder_being_written_is_not_evaluated(dive, tmp_path):
    """Another pgv process holds the run folder (an analysis redoing it): refused, nothing written into it; with
    --out elsewhere the run is only read, and the evaluation goes ahead."""
    import shutil

    from pgv.lock import hold_folder

    run, truth, _ = dive
    copy = shutil.copytree(run, tmp_path / "run", ignore=shutil.ignore_patterns("evaluation.json"))
    with hold_folder(copy, "run folder"):
        line = one_error_line(runner.invoke(app, ["evaluate", str(copy), str(truth)]))
        assert "is being written by another pgv process" in line
        assert not (copy / "evaluation.json").exists()
        elsewhere = runner.invoke(app, ["evaluate", str(copy), str(truth), "--out", str(tmp_path / "e.json")])
        assert elsewhere.exit_code == 0, elsewhere.stderr
    assert (tmp_path / "e.json").is_file()
    assert runner.invoke(app, ["evaluate", str(copy), str(truth)]).exit_code == 0
    assert (copy / "evaluation.json").is_file()
