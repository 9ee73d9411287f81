"""Evaluate a run folder, with or without its dive's truth file (design §10, ``pgv evaluate``), per segment and overall.

:func:`evaluate_run` reads a complete run (:func:`pgv.reports.runfolder.load_run`) and, when given, a truth
(:func:`pgv.synthetic.truth.read_truth`), checks that they belong together, computes every metric of
:mod:`pgv.evaluation.labels` row by row on the whole run, and aggregates them over each segment's rows and
frames and over the whole run. Without a truth (a real dive) the exit labels come from the video's own future frames
(:mod:`pgv.evaluation.lookahead`), and the report holds what can be measured without ground truth: the rules', the
velocity predictor's and the run's removals' exit prediction against those labels, the unknown fraction, the FOA
track lengths, the hull-centre jitter. With a truth and the video at hand it holds both, and the look-ahead labels'
agreement with the truth's. :func:`write_evaluation` writes the result as ``RUN/evaluation.json``;
:func:`format_report` renders it as a table.

Choices (each metric is defined in :mod:`pgv.evaluation.labels`):

* Rows are computed on the whole run and then selected by segment, so a track that crosses a segment boundary
  keeps its first plane point and its velocity; a segment's track lengths count its own rows only.
* Rates are per analyzed frame (the frames in ``overall.csv``); exit horizons are in video frames.
* Every rule is recomputed on each frame's FOAs with the run's intrinsics and task (or ``task``); ``full6`` takes
  each FOA's depth from the truth. The FOAs themselves are those of the run's own rule (``parameters.rule``),
  whose removals decided which FOAs were replaced: the other rules are scored on the same frames, not on the
  run they would have produced.
* The rules and the velocity predictor are scored on the hull-vertex rows (what the rules classify), and the
  velocity predictor also on all rows.
* The servo metrics use the truth's intrinsics (the true angles), over the analyzed frames.
* The run's removals (its rule *and* removal policy, :mod:`pgv.perceptibility.policy`) are scored per FOA
  (:func:`pgv.evaluation.labels.removal_scores`): of the ids with a hull-vertex row that leaves within K frames,
  the fraction removed before leaving; of the removals, the fraction that would have left within K frames. As a
  row predictor (``run``), its score is the removed flag itself.
* Hull-centre jitter: the distance the servo's aim point (``hull_cx_px``, ``hull_cy_px``) moves between
  consecutive analyzed frames, pixels.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from pgv.atomic import write_text_atomic
from pgv.errors import InputError, UsageError
from pgv.evaluation.labels import (
    DEFAULT_HORIZON_FRAMES,
    DEFAULT_SWITCH_TOLERANCE_PX,
    DEFAULT_VELOCITY_WINDOW,
    classify_rows,
    frames_to_exit,
    identity_switches,
    is_positive_count,
    on_target,
    prediction_scores,
    removal_scores,
    target_offsets,
    track_errors,
    track_lengths,
    velocity_frames_to_exit,
)
from pgv.evaluation.lookahead import (
    FrameMotions,
    LookaheadParams,
    label_agreement,
    lookahead_frames_to_exit,
    video_motions,
)
from pgv.evaluation.metrics import lagged_drift
from pgv.perceptibility.camera import Camera
from pgv.perceptibility.classify import RULES
from pgv.perceptibility.jacobian import TASKS
from pgv.reports.layout import EVALUATION_NAME
from pgv.reports.runfolder import RunData, load_run
from pgv.synthetic import depth_at_pixels
from pgv.synthetic.truth import DiveTruth, read_truth

__all__ = [
    "EVALUATION_NAME", "LOOKAHEAD_PREDICTORS", "PREDICTORS", "evaluate_run", "evaluation_json", "format_report",
    "write_evaluation",
]

#: File written into the run folder.
#: Format version of evaluation.json, bumped when a field changes meaning.
EVALUATION_FORMAT = 2
#: The predictors of "leaves the field of view within K frames": the rules and the velocity predictor.
PREDICTORS = (*RULES, "velocity")
#: The predictors scored against look-ahead labels: those, and the run's own removals.
LOOKAHEAD_PREDICTORS = (*PREDICTORS, "run")
_FPS_RTOL = 1e-3


def _check_together(run: RunData, truth: DiveTruth, truth_path: Path) -> None:
    """Raise :class:`InputError` (one line) unless the run analyzed the video the truth describes."""
    video = run.manifest["input"]
    name = str(video.get("name") or Path(str(video["path"])).name)
    where = f"{truth_path} does not belong to run {run.path}"
    if truth.video != name:
        raise InputError(f"{where}: it is the truth of {truth.video}, the run analyzed {name}")
    size, truth_size = run.image_size, (truth.camera.width, truth.camera.height)
    if size != truth_size:
        raise InputError(
            f"{where}: frames are {truth_size[0]}x{truth_size[1]} in the truth, {size[0]}x{size[1]} in the run"
        )
    if int(video["frames"]) != len(truth):
        raise InputError(f"{where}: {len(truth)} frames in the truth, {video['frames']} in the video")
    if not math.isclose(float(video["fps"]), truth.fps, rel_tol=_FPS_RTOL):
        raise InputError(f"{where}: {truth.fps:g} frames/s in the truth, {float(video['fps']):g} in the video")
    if not np.array_equal(truth.frame, np.arange(len(truth))):
        raise InputError(f"{truth_path}: frames are not numbered 0 to {len(truth) - 1} in order")


def _row_depths(truth: DiveTruth, frames: NDArray[np.int64], xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Depth of the reef (metres) at each FOA row's pixel, from the truth."""
    depths = np.empty(len(frames))
    for frame in np.unique(frames):
        rows = frames == frame
        depths[rows] = depth_at_pixels(truth.H[frame], xy[rows])
    return depths


def _distribution(values: NDArray[np.float64]) -> dict[str, Any]:
    """Median, 90th percentile and count of the finite values."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return {"median": math.nan, "p90": math.nan, "n": 0}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "n": int(v.size)}


def _fraction(flags: NDArray[np.bool_]) -> float:
    return float(np.mean(flags)) if flags.size else math.nan


def _track_summary(ids: NDArray[np.int64]) -> dict[str, Any]:
    """Distribution of the rows per FOA id: count, median, mean, p90, fraction of one-row tracks."""
    lengths = track_lengths(ids).astype(float)
    if lengths.size == 0:
        return {"tracks": 0, "median": math.nan, "mean": math.nan, "p90": math.nan, "single_frame_fraction": math.nan}
    return {"tracks": int(lengths.size), "median": float(np.median(lengths)), "mean": float(lengths.mean()),
            "p90": float(np.percentile(lengths, 90)), "single_frame_fraction": float(np.mean(lengths == 1))}


def _jitter(hull: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance the hull centre moves between consecutive rows of ``hull`` (F, 2), pixels; NaN after a gap."""
    if len(hull) < 2:
        return np.zeros(0)
    return np.linalg.norm(np.diff(hull, axis=0), axis=1)


def _run_camera(run: RunData) -> Camera:
    """The intrinsics the analysis used (``run.json`` ``camera``)."""
    c = run.manifest["camera"]
    return Camera(int(c["width"]), int(c["height"]), float(c["fx"]), float(c["fy"]), float(c["cx"]), float(c["cy"]))


class _RunRows:
    """Every per-row and per-frame quantity of one run against its truth, for selection by segment."""

    def __init__(self, run: RunData, truth: DiveTruth, *, horizon: int, task: str, switch_tolerance_px: float,
                 velocity_window: int) -> None:
        foas = pd.concat([s.foas.assign(segment=k) for k, s in run.segments.items()], ignore_index=True)
        overall = pd.concat([s.overall.assign(segment=k) for k, s in run.segments.items()], ignore_index=True)
        self.horizon = horizon
        self.segment = foas["segment"].to_numpy()
        self.frame_segment = overall["segment"].to_numpy()
        frames = foas["frame"].to_numpy(dtype=np.int64)
        ids = foas["foa_id"].to_numpy(dtype=np.int64)
        xy = foas[["x_px", "y_px"]].to_numpy(dtype=float)
        self.frames = frames
        self.ids = ids
        self.run_vertex = foas["is_vertex"].to_numpy(dtype=bool)
        self.run_removed = foas["removed"].to_numpy(dtype=bool)
        self.analyzed = overall["frame"].to_numpy(dtype=np.int64)
        if max(frames.max(initial=-1), self.analyzed.max(initial=-1)) >= len(truth):
            raise InputError(f"run {run.path} has frames past the {len(truth)} of the truth")
        self.error = track_errors(frames, ids, xy, truth.H)
        self.drift_segment, self.drift = self._drift(frames, ids, xy, truth)
        self.switched = identity_switches(frames, ids, xy, truth.H, tolerance_px=switch_tolerance_px)
        self.on_target = on_target(frames, xy, list(truth.target_polygon_px))
        self.exit_in = frames_to_exit(frames, xy, truth.H, truth.camera, horizon)
        depths = _row_depths(truth, frames, xy) if task == "full6" else None
        self.classes = classify_rows(frames, xy, _run_camera(run), task, depths)
        self.velocity_exit_in = velocity_frames_to_exit(frames, ids, xy, truth.camera, window=velocity_window)
        offsets = target_offsets([truth.target_polygon_px[f] for f in self.analyzed], truth.camera)
        self.centring_px = np.linalg.norm(offsets, axis=1)
        normalized = offsets / np.array([truth.camera.fx, truth.camera.fy])
        self.centring_deg = np.degrees(np.arctan(np.linalg.norm(normalized, axis=1)))  # off-axis angle
        self.yaw_deg = np.abs(np.degrees(truth.camera.angle_of(offsets)[:, 0]))
        hull = overall[["hull_cx_px", "hull_cy_px"]].to_numpy(dtype=float)
        self.aim_px = np.linalg.norm(hull - truth.camera.to_pixels(offsets), axis=1)

    def _drift(self, frames: NDArray[np.int64], ids: NDArray[np.int64], xy: NDArray[np.float64],
               truth: DiveTruth) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """10-frame drift (:func:`pgv.evaluation.metrics.lagged_drift`) of the rows that have a partner, by segment."""
        segments, drifts = [], []
        for k in np.unique(self.segment):
            rows = self.segment == k
            d = lagged_drift(frames[rows], ids[rows], xy[rows], truth.H, lag=10)
            segments.append(np.full(d.size, k))
            drifts.append(d)
        return np.concatenate(segments or [np.zeros(0, np.int64)]), np.concatenate(drifts or [np.zeros(0)])

    def metrics(self, segment: int | None) -> dict[str, Any]:
        """Every metric over one segment's rows and frames (``None``: the whole run)."""
        rows = np.ones(self.frames.size, bool) if segment is None else self.segment == segment
        at = np.ones(self.analyzed.size, bool) if segment is None else self.frame_segment == segment
        n_frames = int(at.sum())
        lengths = track_lengths(self.ids[rows])
        vertex = rows & self.classes.is_vertex
        velocity_score = -self.velocity_exit_in
        velocity_predicted = self.velocity_exit_in <= self.horizon

        def scored(sel: NDArray[np.bool_], score: NDArray[np.float64], predicted: NDArray[np.bool_]) -> dict:
            return asdict(prediction_scores(self.exit_in[sel], self.horizon, score[sel], predicted[sel]))

        on_vertices = {rule: scored(vertex, self.classes.score[rule], self.classes.removed[rule]) for rule in RULES}
        on_vertices["velocity"] = scored(vertex, velocity_score, velocity_predicted)
        switches = int(self.switched[rows].sum())
        return {
            "frames": n_frames,
            "foa_rows": int(rows.sum()),
            "tracking": {
                "reprojection_error_px": _distribution(self.error[rows]),
                "identity_switches": switches,
                "identity_switches_per_100_frames": 100.0 * switches / n_frames if n_frames else math.nan,
                "tracks": int(lengths.size),
                "mean_track_length_frames": float(lengths.mean()) if lengths.size else math.nan,
                "median_track_length_frames": float(np.median(lengths)) if lengths.size else math.nan,
                "drift_10_frames_px": _distribution(
                    self.drift if segment is None else self.drift[self.drift_segment == segment]
                ),
            },
            "removal": asdict(removal_scores(self.ids[rows], self.run_vertex[rows], self.run_removed[rows],
                                             self.exit_in[rows], self.horizon)),
            "attention": {"on_target_fraction": _fraction(self.on_target[rows])},
            "classification": {
                "vertex_rows": on_vertices,
                "all_rows": {"velocity": scored(rows, velocity_score, velocity_predicted)},
            },
            "servo": {
                "target_in_view_fraction": _fraction(np.isfinite(self.centring_px[at])),
                "centring_error_px": _distribution(self.centring_px[at]),
                "centring_error_deg": _distribution(self.centring_deg[at]),
                "yaw_error_deg": _distribution(self.yaw_deg[at]),
                "aim_error_px": _distribution(self.aim_px[at]),
            },
        }


class _LookaheadRows:
    """The run's rows against exit labels from the video's future frames (:mod:`pgv.evaluation.lookahead`)."""

    def __init__(self, run: RunData, video: Path, *, horizon: int, task: str, velocity_window: int,
                 params: LookaheadParams | None, motions: FrameMotions | None) -> None:
        foas = pd.concat([s.foas.assign(segment=k) for k, s in run.segments.items()], ignore_index=True)
        overall = pd.concat([s.overall.assign(segment=k) for k, s in run.segments.items()], ignore_index=True)
        self.horizon = horizon
        self.segment = foas["segment"].to_numpy()
        self.frame_segment = overall["segment"].to_numpy()
        self.frames = foas["frame"].to_numpy(dtype=np.int64)
        self.ids = foas["foa_id"].to_numpy(dtype=np.int64)
        xy = foas[["x_px", "y_px"]].to_numpy(dtype=float)
        self.is_vertex = foas["is_vertex"].to_numpy(dtype=bool)
        self.removed = foas["removed"].to_numpy(dtype=bool)
        self.hull = overall[["hull_cx_px", "hull_cy_px"]].to_numpy(dtype=float)
        self.n_removed = overall["n_removed"].to_numpy(dtype=float)
        self.n_vertices = overall["n_vertices"].to_numpy(dtype=float)
        analyzed = overall["frame"].to_numpy(dtype=np.int64)
        first = int(min(self.frames.min(initial=analyzed.min(initial=0)), analyzed.min(initial=0)))
        last = int(max(self.frames.max(initial=-1), analyzed.max(initial=-1))) + horizon
        covered = motions is not None and motions.first_frame <= first and motions.last_frame >= min(
            last, int(run.manifest["input"]["frames"]) - 1)
        self.motions = motions if covered else video_motions(video, first, last, params)
        self.exit_in = lookahead_frames_to_exit(self.frames, xy, self.motions, horizon)
        camera = _run_camera(run)
        self.classes = classify_rows(self.frames, xy, camera, task) if task != "full6" else None
        self.velocity_exit_in = velocity_frames_to_exit(self.frames, self.ids, xy, camera, window=velocity_window)

    def motion_summary(self) -> dict[str, Any]:
        """How much of the video's motion could be estimated."""
        m = self.motions
        return {"first_frame": m.first_frame, "last_frame": m.last_frame, "pairs": int(m.valid.size),
                "pairs_known_fraction": _fraction(m.valid),
                "median_inliers": float(np.median(m.inliers)) if m.inliers.size else math.nan}

    def metrics(self, segment: int | None) -> dict[str, Any]:
        """The look-ahead metrics over one segment's rows and frames (``None``: the whole run)."""
        rows = np.ones(self.frames.size, bool) if segment is None else self.segment == segment
        at = np.ones(self.frame_segment.size, bool) if segment is None else self.frame_segment == segment
        vertex = rows & self.is_vertex
        K = self.horizon

        def scored(score: NDArray[np.float64], predicted: NDArray[np.bool_]) -> dict:
            return asdict(prediction_scores(self.exit_in[vertex], K, score[vertex], predicted[vertex]))

        predictors: dict[str, Any] = {}
        if self.classes is not None:
            predictors.update({r: scored(self.classes.score[r], self.classes.removed[r]) for r in RULES})
        predictors["velocity"] = scored(-self.velocity_exit_in, self.velocity_exit_in <= K)
        predictors["run"] = scored(self.removed.astype(float), self.removed)
        known_vertex = vertex & ~np.isnan(self.exit_in)
        with np.errstate(invalid="ignore"):
            leaves = self.exit_in <= K
        n_vertex = int(vertex.sum())
        vertices = self.n_vertices[at]
        return {
            "frames": int(at.sum()),
            "foa_rows": int(rows.sum()),
            "vertex_rows": n_vertex,
            "unknown_fraction": float(np.isnan(self.exit_in[vertex]).mean()) if n_vertex else math.nan,
            "unknown_fraction_all_rows": float(np.isnan(self.exit_in[rows]).mean()) if rows.any() else math.nan,
            "exit_rate": float(leaves[known_vertex].mean()) if known_vertex.any() else math.nan,
            "predictors": predictors,
            "removal": asdict(removal_scores(self.ids[rows], self.is_vertex[rows], self.removed[rows],
                                             self.exit_in[rows], K)),
            "removed_per_frame": float(self.n_removed[at].mean()) if at.any() else math.nan,
            "removed_fraction_of_vertices": float(self.n_removed[at].sum() / vertices.sum()) if vertices.sum()
            else math.nan,
            "tracks": _track_summary(self.ids[rows]),
            "hull_jitter_px": _distribution(_jitter(self.hull[at])),
        }


def _run_video(run: RunData, video: str | os.PathLike[str] | None) -> Path | None:
    """The analyzed video: ``video`` if given, else the path the manifest recorded if it is still there."""
    if video is not None:
        path = Path(video)
        if not path.is_file():
            raise InputError(f"video not found: {path}")
        return path
    recorded = run.manifest["input"].get("path")
    return Path(str(recorded)) if recorded and Path(str(recorded)).is_file() else None


def _check_video(run: RunData, video: Path) -> None:
    """Raise :class:`InputError` unless ``video`` is the one the run analyzed (its recorded hash, when there is one)."""
    from pgv.reports.manifest import file_sha256

    expected = run.manifest["input"].get("sha256")
    if expected and file_sha256(video) != expected:
        raise InputError(f"{video} is not the video run {run.path} analyzed (its SHA-256 differs)")


def evaluate_run(
    run_dir: str | os.PathLike[str],
    truth_path: str | os.PathLike[str] | None = None,
    *,
    horizon: int = DEFAULT_HORIZON_FRAMES,
    task: str | None = None,
    switch_tolerance_px: float = DEFAULT_SWITCH_TOLERANCE_PX,
    velocity_window: int = DEFAULT_VELOCITY_WINDOW,
    video: str | os.PathLike[str] | None = None,
    lookahead: bool = True,
    lookahead_params: LookaheadParams | None = None,
    motions: FrameMotions | None = None,
) -> dict[str, Any]:
    """Every metric of a run, against its truth when given and against look-ahead labels, per segment and overall.

    Parameters
    ----------
    run_dir : path
        A complete run folder.
    truth_path : path, optional
        The dive's truth file (``DIVE.truth.json``); without it only the look-ahead metrics are computed.
    horizon : int
        ``K``: "leaves the field of view within K frames", video frames.
    task : {"rot2", "yaw", "full6"}, optional
        Task space for recomputing the rules; default the run's.
    switch_tolerance_px : float
        Jump between consecutive reports of an id that counts as an identity switch, pixels.
    velocity_window : int
        Reports over which the velocity predictor differentiates the tracked positions.
    video : path, optional
        The analyzed video, for the look-ahead labels; default the path recorded in the run's manifest.
    lookahead : bool
        Compute the look-ahead labels (always, without a truth; with a truth, when the video is found).
    lookahead_params : LookaheadParams, optional
        How frame-to-frame motion is estimated (:class:`pgv.evaluation.lookahead.LookaheadParams`).
    motions : FrameMotions, optional
        The video's frame-to-frame motions, if already estimated (:func:`pgv.evaluation.lookahead.video_motions`
        of this video, covering the run's frames and K more): several runs of one video share them.

    Returns
    -------
    dict
        ``{"format", "run", "truth", "video", "settings", "overall", "segments", "lookahead"}``. With a truth,
        ``overall`` and each entry of ``segments`` (with its ``index``) hold ``frames``, ``foa_rows``, ``tracking``
        (``reprojection_error_px`` {median, p90, n}, ``identity_switches``, ``identity_switches_per_100_frames``,
        ``tracks``, ``mean_track_length_frames``, ``median_track_length_frames``, ``drift_10_frames_px``),
        ``removal`` (:class:`pgv.evaluation.labels.RemovalScores` against the truth), ``attention``
        (``on_target_fraction``), ``classification`` (``vertex_rows``: each of :data:`PREDICTORS`, ``all_rows``:
        ``velocity``; each {auc, precision, recall, rows, exits, predicted}) and ``servo``
        (``target_in_view_fraction``, and {median, p90, n} of ``centring_error_px``, ``centring_error_deg``
        (off-axis angle), ``yaw_error_deg`` and ``aim_error_px`` (hull centre to target centre)); without, they are
        None. ``lookahead`` (None when not computed) holds ``motions`` (how many frame pairs' motion is known),
        ``overall`` and ``segments`` (``unknown_fraction``, ``exit_rate``, ``predictors``: each of
        :data:`LOOKAHEAD_PREDICTORS`, ``removal``, ``removed_per_frame``, ``tracks``, ``hull_jitter_px``) and,
        with a truth, ``agreement`` (:class:`pgv.evaluation.lookahead.LabelAgreement` on all rows and on the
        vertex rows). Undefined values are NaN (``null`` in the JSON file).

    Raises
    ------
    InputError
        If the run is not complete, the truth cannot be read, they do not belong together, or (without a truth)
        the video is not found or not the run's.
    UsageError
        For a bad horizon, task, tolerance or window.
    """
    if not is_positive_count(horizon):
        raise UsageError(f"the horizon K must be a positive number of frames, got {horizon!r}")
    if not (math.isfinite(switch_tolerance_px) and switch_tolerance_px > 0):
        raise UsageError(f"the identity-switch tolerance must be a positive pixel count, got {switch_tolerance_px!r}")
    if not is_positive_count(velocity_window):
        raise UsageError(f"the velocity window must be a positive number of reports, got {velocity_window!r}")
    if task is not None and task not in TASKS:
        raise UsageError(f"task must be one of {', '.join(TASKS)}; got {task!r}")
    if truth_path is None and not lookahead:
        raise UsageError("without a truth file there is nothing to evaluate but the look-ahead")
    run = load_run(run_dir)
    truth = None
    if truth_path is not None:
        truth = read_truth(truth_path)
        _check_together(run, truth, Path(truth_path))
    parameters = run.manifest.get("parameters", {})
    task = str(parameters.get("task", "rot2")) if task is None else task
    removal = parameters.get("removal") or {}
    report: dict[str, Any] = {
        "format": EVALUATION_FORMAT,
        "run": str(run.path),
        "truth": None if truth_path is None else str(truth_path),
        "video": None,
        "settings": {
            "horizon_frames": int(horizon),
            "task": task,
            "run_rule": parameters.get("rule"),
            "run_policy": removal.get("policy", "every"),
            "switch_tolerance_px": float(switch_tolerance_px),
            "velocity_window_reports": int(velocity_window),
        },
        "overall": None,
        "segments": None,
        "lookahead": None,
    }
    rows = None
    if truth is not None:
        rows = _RunRows(run, truth, horizon=int(horizon), task=task, switch_tolerance_px=float(switch_tolerance_px),
                        velocity_window=int(velocity_window))
        report["overall"] = rows.metrics(None)
        report["segments"] = [{"index": k, **rows.metrics(k)} for k in sorted(run.segments)]
    path = _run_video(run, video) if lookahead else None
    if lookahead and path is None and truth is None:
        raise InputError(f"the video of run {run.path} is not found at {run.manifest['input'].get('path')}; "
                         "give it with --video")
    if path is not None:
        _check_video(run, path)
        ahead = _LookaheadRows(run, path, horizon=int(horizon), task=task, velocity_window=int(velocity_window),
                               params=lookahead_params, motions=motions)
        report["video"] = str(path)
        report["lookahead"] = {
            "motions": ahead.motion_summary(),
            "overall": ahead.metrics(None),
            "segments": [{"index": k, **ahead.metrics(k)} for k in sorted(run.segments)],
        }
        if rows is not None:
            vertex = ahead.is_vertex
            report["lookahead"]["agreement"] = {
                "all_rows": asdict(label_agreement(ahead.exit_in, rows.exit_in, int(horizon))),
                "vertex_rows": asdict(label_agreement(ahead.exit_in[vertex], rows.exit_in[vertex], int(horizon))),
            }
    return report


def _jsonable(value: Any) -> Any:
    """NaN and infinities become ``None`` (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def evaluation_json(report: dict[str, Any]) -> str:
    """The report as JSON text (2-space indent, ``null`` for undefined values, trailing newline)."""
    return json.dumps(_jsonable(report), indent=2, allow_nan=False) + "\n"


def write_evaluation(report: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write :func:`evaluation_json` of ``report`` to ``path`` atomically.

    Raises
    ------
    InputError
        If the file cannot be written.
    """
    out = Path(path)
    try:
        write_text_atomic(out, evaluation_json(report))
    except OSError as exc:
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from exc
    return out


def _cell(value: Any, kind: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if kind == "%":
        return f"{100 * value:.1f}%"
    if kind == "d":
        return str(int(value))
    return f"{value:.{kind}f}"


def _truth_table(report: dict[str, Any]) -> list[str]:
    """The truth metrics: one line per metric, columns ``overall`` and each segment."""
    k = report["settings"]["horizon_frames"]
    scopes = [("overall", report["overall"])] + [(f"seg {s['index']}", s) for s in report["segments"]]
    lines: list[tuple[str, str, Any]] = [
        ("frames analyzed", "d", lambda m: m["frames"]),
        ("FOA rows", "d", lambda m: m["foa_rows"]),
        ("tracking", "", None),
        ("  reprojection error median (px)", "2", lambda m: m["tracking"]["reprojection_error_px"]["median"]),
        ("  reprojection error p90 (px)", "2", lambda m: m["tracking"]["reprojection_error_px"]["p90"]),
        ("  identity switches / 100 frames", "2", lambda m: m["tracking"]["identity_switches_per_100_frames"]),
        ("  mean track length (frames)", "1", lambda m: m["tracking"]["mean_track_length_frames"]),
        ("  median track length (frames)", "1", lambda m: m["tracking"]["median_track_length_frames"]),
        ("  10-frame drift median (px)", "2", lambda m: m["tracking"]["drift_10_frames_px"]["median"]),
        ("attention", "", None),
        ("  FOA rows on the target", "%", lambda m: m["attention"]["on_target_fraction"]),
        (f"leaves the view within {k} frames (hull vertices)", "", None),
        ("  vertex rows scored", "d", lambda m: m["classification"]["vertex_rows"]["velocity"]["rows"]),
        ("  exit rate", "%", lambda m: _rate(m["classification"]["vertex_rows"]["velocity"])),
    ]
    for metric, label in (("auc", "ROC AUC"), ("precision", "precision"), ("recall", "recall")):
        for name in PREDICTORS:
            lines.append((f"  {label} {name}", "2" if metric == "auc" else "%",
                          lambda m, n=name, x=metric: m["classification"]["vertex_rows"][n][x]))
    lines += [
        ("the run's removals", "", None),
        ("  exit events (ids)", "d", lambda m: m["removal"]["exit_events"]),
        ("  removed before leaving", "%", lambda m: m["removal"]["recall"]),
        ("  removals that leave within K", "%", lambda m: m["removal"]["precision"]),
        ("  base rate (vertex rows)", "%", lambda m: m["removal"]["base_rate"]),
        (f"leaves the view within {k} frames (all FOA rows)", "", None),
        ("  exit rate", "%", lambda m: _rate(m["classification"]["all_rows"]["velocity"])),
        ("  ROC AUC velocity", "2", lambda m: m["classification"]["all_rows"]["velocity"]["auc"]),
        ("servo", "", None),
        ("  target in view", "%", lambda m: m["servo"]["target_in_view_fraction"]),
        ("  centring error median (px)", "1", lambda m: m["servo"]["centring_error_px"]["median"]),
        ("  centring error p90 (px)", "1", lambda m: m["servo"]["centring_error_px"]["p90"]),
        ("  centring error median (deg)", "2", lambda m: m["servo"]["centring_error_deg"]["median"]),
        ("  yaw error median (deg)", "2", lambda m: m["servo"]["yaw_error_deg"]["median"]),
        ("  hull centre to target median (px)", "1", lambda m: m["servo"]["aim_error_px"]["median"]),
    ]
    settings = report["settings"]
    return [
        f"pgv evaluate: {report['run']} against {report['truth']}",
        f"task {settings['task']} (run rule {settings['run_rule']}, policy {settings['run_policy']}), K = {k} frames, "
        f"switch tolerance {settings['switch_tolerance_px']:g} px",
        *_table(lines, scopes),
    ]


def _table(lines: list[tuple[str, str, Any]], scopes: list[tuple[str, dict[str, Any]]]) -> list[str]:
    width = max(len(label) for label, _, _ in lines)
    out = [f"{'':<{width}}" + "".join(f"{name:>10}" for name, _ in scopes)]
    for label, kind, get in lines:
        cells = "" if get is None else "".join(f"{_cell(get(m), kind):>10}" for _, m in scopes)
        out.append(f"{label:<{width}}{cells}".rstrip())
    return out


def _lookahead_table(report: dict[str, Any]) -> list[str]:
    """The look-ahead metrics: one line per metric, columns ``overall`` and each segment."""
    ahead = report["lookahead"]
    k = report["settings"]["horizon_frames"]
    scopes = [("overall", ahead["overall"])] + [(f"seg {s['index']}", s) for s in ahead["segments"]]
    lines: list[tuple[str, str, Any]] = [
        ("frames analyzed", "d", lambda m: m["frames"]),
        ("FOA tracks", "", None),
        ("  tracks", "d", lambda m: m["tracks"]["tracks"]),
        ("  median track length (frames)", "1", lambda m: m["tracks"]["median"]),
        ("  mean track length (frames)", "1", lambda m: m["tracks"]["mean"]),
        ("  one-frame tracks", "%", lambda m: m["tracks"]["single_frame_fraction"]),
        ("  removed per frame", "2", lambda m: m["removed_per_frame"]),
        ("  removed / hull vertices", "%", lambda m: m["removed_fraction_of_vertices"]),
        ("  hull-centre jitter median (px)", "2", lambda m: m["hull_jitter_px"]["median"]),
        ("  hull-centre jitter p90 (px)", "2", lambda m: m["hull_jitter_px"]["p90"]),
        (f"leaves the image within {k} frames (look-ahead, hull vertices)", "", None),
        ("  vertex rows", "d", lambda m: m["vertex_rows"]),
        ("  unknown", "%", lambda m: m["unknown_fraction"]),
        ("  exit rate (base rate)", "%", lambda m: m["exit_rate"]),
        ("  exit events (ids)", "d", lambda m: m["removal"]["exit_events"]),
        ("  removed before leaving", "%", lambda m: m["removal"]["recall"]),
        ("  removals that leave within K", "%", lambda m: m["removal"]["precision"]),
    ]
    names = list(ahead["overall"]["predictors"])
    for metric, label in (("auc", "ROC AUC"), ("precision", "precision"), ("recall", "recall")):
        for name in names:
            lines.append((f"  {label} {name}", "2" if metric == "auc" else "%",
                          lambda m, n=name, x=metric: m["predictors"][n][x]))
    motions = ahead["motions"]
    out = [
        f"look-ahead labels from the video's frames {motions['first_frame']}-{motions['last_frame']} "
        f"({report['video']}): motion known for {100 * motions['pairs_known_fraction']:.1f}% of frame pairs "
        f"(median {_cell(motions['median_inliers'], '0')} inliers)",
        *_table(lines, scopes),
    ]
    for scope, a in (ahead.get("agreement") or {}).items():
        out.append(
            f"agreement with the truth ({scope.replace('_', ' ')}): labelled {_cell(a['labelled'], '%')} of "
            f"{a['rows']}, agree on {_cell(a['agreement'], '%')}, found {_cell(a['exits_found'], '%')} of "
            f"{a['exits']} exits, {a['false_exits']} false exits"
        )
    return out


def format_report(report: dict[str, Any]) -> str:
    """The report as plain-text tables: the truth metrics (if any), then the look-ahead metrics (if any)."""
    out: list[str] = []
    if report.get("overall") is not None:
        out += _truth_table(report)
    if report.get("lookahead") is not None:
        if out:
            out.append("")
        else:
            settings = report["settings"]
            out.append(f"pgv evaluate: {report['run']} (no truth), task {settings['task']} (run rule "
                       f"{settings['run_rule']}, policy {settings['run_policy']}), K = "
                       f"{settings['horizon_frames']} frames")
        out += _lookahead_table(report)
    return "\n".join(out) + "\n"


def _rate(scores: dict[str, Any]) -> float:
    return scores["exits"] / scores["rows"] if scores["rows"] else math.nan
