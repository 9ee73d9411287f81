"""Does it work? The metrics of ``pgv evaluate``: a run's FOAs, rules and servo against a synthetic dive's truth.

Pure functions over arrays (design §10); :mod:`pgv.evaluation.report` reads the files and aggregates. The truth gives,
for every frame ``t`` of the video, the homography ``H_t`` from reef-plane coordinates (metres) to pixels, scaled
so that the third homogeneous coordinate of a projected plane point is its depth (positive in front of the
camera; :mod:`pgv.synthetic.geometry`), and the visible outline of the target region in pixels.
Homographies and polygons are indexed by video frame; FOA rows carry their video frame index (``foas.csv``).
Pixel conventions: :mod:`pgv.perceptibility.camera`.

Metrics
-------
* **Reprojection error** of a FOA row: distance (px) between the reported position and the position of the plane
  point its track started on, carried to this frame by the truth (:func:`pgv.evaluation.metrics.track_error`).
  Each track's first row is 0 by construction and is left out (NaN). A tracker that follows physical points
  has zero error whatever the camera does.
* **Identity switch**: a row whose previous report of the same id, carried to this frame by the truth, is more
  than a tolerance (px) from the reported position: between two consecutive reports the id started following
  another physical point. The truth has no discrete scene points to match ids against (the reef is a continuous
  plane), so the standard tracking-benchmark definition does not apply; this is its analogue for points on a plane.
* **Track length**: the number of rows (analyzed frames) of each id.
* **On target**: a row whose position lies inside (or on) the target polygon of its frame.
* **Exit label** (the question of the paper's Section IV-A: is a vertex "most likely to leave the field of
  view"?): back-project the row's position with ``H_t`` to its plane point and project it with
  ``H_{t+1}, …, H_{t+K}``; :func:`frames_to_exit` is the first ``d`` at which it is outside the image (or
  behind the camera). The row *exits within K frames* when that ``d <= K``. Rows with ``t + K`` past the last
  frame are unknown (NaN) and left out, all of them, including those whose exit is already seen: keeping only
  the exits there would inflate the exit rate of the last frames.
* **Predictors** of that label, each a score (higher = more likely to exit) and a binary prediction:

  - the classification rules (:data:`pgv.perceptibility.classify.RULES`), recomputed on each frame's FOAs by
    :func:`classify_rows`; the prediction is "removed", the score the signed relative margin past the rule's
    threshold ``τ`` (so frames with different numbers of FOAs compare): ``ω₋ⱼ/τ − 1`` for ``paper``,
    ``1 − ω₋ⱼ/τ`` for ``contribution`` (its exact opposite, so their AUCs sum to 1 on the same rows), and
    ``ωⱼ/τ − 1`` with ``ωⱼ`` the vertex's own perceptibility for ``individual``. Removed ⇔ score > 0
    (up to :data:`pgv.perceptibility.classify.EQUAL_RTOL`). Only hull vertices are classified.
  - the velocity predictor (:func:`velocity_frames_to_exit`): from the tracked image motion, the time for the
    FOA to reach the image border moving straight on; score ``−frames_to_exit``, prediction ``frames_to_exit <= K``.
    It uses only past reports of the id, as the vehicle could.

* **ROC AUC** (:func:`roc_auc`): the probability that a random exiting row scores above a random staying one,
  ties counted one half (the Mann–Whitney statistic from average ranks); NaN when either class is absent.
  **Precision** and **recall** (:func:`precision_recall`) of a binary prediction.
* **Target offset** (:func:`target_offsets`): area centroid of the visible target polygon minus the principal
  point, px; NaN when the target is out of view. It is the servo's true error (design §7: the servo steers the
  image centre towards the hull centre, meant to stand for the target).

References
----------
Paper Section IV-A steps 4-5 and Section V (the rules); design §3 (the rules and their note), §10 (evaluation).
J. A. Hanley and B. J. McNeil, "The meaning and use of the area under a ROC curve", Radiology 143, 1982 (AUC as
the Mann–Whitney statistic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.evaluation.defaults import DEFAULT_HORIZON_FRAMES, DEFAULT_SWITCH_TOLERANCE_PX, DEFAULT_VELOCITY_WINDOW
from pgv.evaluation.metrics import apply_homography, points_in_polygon, track_error
from pgv.perceptibility.camera import Camera
from pgv.perceptibility.classify import RULES, classify_vertices
from pgv.perceptibility.policy import frames_to_border

__all__ = [
    "DEFAULT_HORIZON_FRAMES",
    "DEFAULT_SWITCH_TOLERANCE_PX",
    "DEFAULT_VELOCITY_WINDOW",
    "PredictionScores",
    "RemovalScores",
    "RowClassification",
    "classify_rows",
    "frames_to_exit",
    "identity_switches",
    "is_positive_count",
    "on_target",
    "polygon_centroid",
    "precision_recall",
    "prediction_scores",
    "removal_scores",
    "roc_auc",
    "target_offsets",
    "track_errors",
    "track_lengths",
    "velocity_frames_to_exit",
]



def _rows(frames: ArrayLike, xy: ArrayLike, ids: ArrayLike | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """Validate FOA rows: ``(N,)`` int frames, ``(N, 2)`` finite float positions, ``(N,)`` int ids."""
    f = np.asarray(frames, dtype=np.int64).reshape(-1)
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    i = np.zeros(f.size, dtype=np.int64) if ids is None else np.asarray(ids, dtype=np.int64).reshape(-1)
    if not (p.shape[0] == f.size == i.size):
        raise ValueError(f"frames, ids and xy must describe the same rows, got {f.size}, {i.size} and {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        raise ValueError("xy must be finite pixel positions, got NaN or infinite coordinates")
    if np.any(f < 0):
        raise ValueError(f"frames must be 0-based frame indices, got {int(f.min())}")
    return f, p, i


def _check_truth_frames(frames: NDArray[np.int64], n_truth: int) -> None:
    if frames.size and frames.max() >= n_truth:
        raise ValueError(f"frame {int(frames.max())} is past the truth, which has {n_truth} frames")


def _previous_report(frames: NDArray[np.int64], ids: NDArray[np.int64], back: int) -> NDArray[np.int64]:
    """Index of the report of the same id ``back`` reports earlier (or its first, if fewer), or -1 for a first."""
    order = np.lexsort((frames, ids))
    sorted_ids = ids[order]
    starts = np.r_[0, np.flatnonzero(np.diff(sorted_ids)) + 1]
    counts = np.diff(np.r_[starts, sorted_ids.size])
    position = np.arange(order.size) - np.repeat(starts, counts)  # rank of each sorted row within its id
    partner = np.full(order.size, -1, dtype=np.int64)
    has = position > 0
    rank_back = np.arange(order.size) - np.minimum(position, back)
    partner[order[has]] = order[rank_back[has]]
    return partner


def is_positive_count(value: object) -> bool:
    """Whether ``value`` is a whole number ``>= 1`` (an int, or a float such as 10.0; never a bool)."""
    try:
        return not isinstance(value, bool) and int(value) == value and value >= 1  # type: ignore[call-overload,operator]
    except (TypeError, ValueError, OverflowError):
        return False


def track_errors(
    frames: ArrayLike, ids: ArrayLike, xy: ArrayLike, homographies: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Reprojection error of every FOA row against its track's first plane point (module docstring).

    Parameters
    ----------
    frames : (N,) array_like of int
        Video frame index of each row.
    ids : (N,) array_like of int
        FOA id of each row.
    xy : (N, 2) array_like, float, pixels (x, y)
        Reported positions.
    homographies : (F, 3, 3) ndarray
        Plane (metres) -> image (pixels) homography of every video frame.

    Returns
    -------
    (N,) ndarray, float, pixels
        NaN on each id's first row.
    """
    f, p, i = _rows(frames, xy, ids)
    _check_truth_frames(f, len(homographies))
    error = track_error(f, i, p, homographies)
    error[_previous_report(f, i, 1) < 0] = np.nan
    return error


def identity_switches(
    frames: ArrayLike, ids: ArrayLike, xy: ArrayLike, homographies: NDArray[np.float64], *, tolerance_px: float
) -> NDArray[np.bool_]:
    """Rows where the id jumped to another physical point since its previous report (module docstring).

    Parameters
    ----------
    frames, ids, xy, homographies
        As :func:`track_errors`.
    tolerance_px : float
        Largest jump (pixels, at the later frame) that still counts as following the same point.

    Returns
    -------
    (N,) ndarray, bool
        True on the first row after each switch; False on each id's first row.

    Raises
    ------
    ValueError
        If ``tolerance_px`` is not a positive finite number, or the rows are malformed.
    """
    if not (math.isfinite(tolerance_px) and tolerance_px > 0):
        raise ValueError(f"tolerance_px must be a positive number of pixels, got {tolerance_px!r}")
    f, p, i = _rows(frames, xy, ids)
    _check_truth_frames(f, len(homographies))
    previous = _previous_report(f, i, 1)
    now = np.flatnonzero(previous >= 0)
    then = previous[now]
    plane = apply_homography(np.linalg.inv(homographies[f[then]]), p[then])
    carried = apply_homography(homographies[f[now]], plane)
    switched = np.zeros(f.size, dtype=bool)
    with np.errstate(invalid="ignore"):
        switched[now] = ~(np.linalg.norm(carried - p[now], axis=1) <= tolerance_px)
    return switched


def track_lengths(ids: ArrayLike) -> NDArray[np.int64]:
    """Number of rows of each distinct id, in increasing id order, shape ``(n_ids,)``."""
    return np.unique(np.asarray(ids, dtype=np.int64), return_counts=True)[1].astype(np.int64)


def on_target(frames: ArrayLike, xy: ArrayLike, polygons: list[NDArray[np.float64]]) -> NDArray[np.bool_]:
    """Whether each FOA row lies inside (or on) the target polygon of its frame.

    Parameters
    ----------
    frames : (N,) array_like of int
    xy : (N, 2) array_like, float, pixels (x, y)
    polygons : list of (M, 2) ndarray, pixels (x, y)
        Visible target outline of every video frame (``(0, 2)`` when out of view), indexed by frame.

    Returns
    -------
    (N,) ndarray, bool
    """
    f, p, _ = _rows(frames, xy)
    _check_truth_frames(f, len(polygons))
    inside = np.zeros(f.size, dtype=bool)
    for frame in np.unique(f):
        rows = f == frame
        inside[rows] = points_in_polygon(p[rows], polygons[frame])
    return inside


def _in_view(H: NDArray[np.float64], plane: NDArray[np.float64], camera: Camera) -> NDArray[np.bool_]:
    """Whether plane points (N, 2) are in front of cameras (N, 3, 3) and inside the image."""
    homogeneous = np.einsum("nij,nj->ni", H, np.column_stack([plane, np.ones(len(plane))]))
    in_front = homogeneous[:, 2] > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        pixels = homogeneous[:, :2] / homogeneous[:, 2:3]
    return in_front & camera.contains(pixels)


def frames_to_exit(
    frames: ArrayLike, xy: ArrayLike, homographies: NDArray[np.float64], camera: Camera, horizon: int
) -> NDArray[np.float64]:
    """True number of frames until each FOA row's plane point leaves the image (module docstring, exit label).

    Parameters
    ----------
    frames : (N,) array_like of int
        Video frame index ``t`` of each row.
    xy : (N, 2) array_like, float, pixels (x, y)
        Reported positions.
    homographies : (F, 3, 3) ndarray
        Plane -> image homography of every video frame, scaled so that ``w`` is the depth (module docstring).
    camera : Camera
        The truth's intrinsics: the image the point must stay in (:meth:`Camera.contains`).
    horizon : int
        ``K``, frames (``>= 1``).

    Returns
    -------
    (N,) ndarray, float, frames
        The first ``d`` in ``1 … K`` with the point outside frame ``t + d``; ``inf`` if it stays in view through
        ``t + K``; NaN if ``t + K`` is past the last frame or the position at ``t`` is not a view of the plane
        (in front of the camera and inside the image).
        "Exits within K frames" is ``frames_to_exit(...) <= K``.

    Raises
    ------
    ValueError
        If ``horizon`` is not a positive integer, or the rows are malformed.
    """
    if not is_positive_count(horizon):
        raise ValueError(f"horizon must be a positive number of frames, got {horizon!r}")
    horizon = int(horizon)
    f, p, _ = _rows(frames, xy)
    n_truth = len(homographies)
    _check_truth_frames(f, n_truth)
    result = np.full(f.size, np.nan)
    known = f + horizon <= n_truth - 1
    rows = np.flatnonzero(known)
    plane = apply_homography(np.linalg.inv(homographies[f[rows]]), p[rows])
    # A position that is not a view of the plane at t (its ray meets the plane behind the camera) has no label.
    seen = np.isfinite(plane).all(axis=1)
    seen[seen] = _in_view(homographies[f[rows[seen]]], plane[seen], camera)
    rows, plane = rows[seen], plane[seen]
    result[rows] = np.inf
    for d in range(horizon, 0, -1):  # backwards, so the earliest exit is written last
        out = ~_in_view(homographies[f[rows] + d], plane, camera)
        result[rows[out]] = d
    return result


def velocity_frames_to_exit(
    frames: ArrayLike, ids: ArrayLike, xy: ArrayLike, camera: Camera, *, window: int = DEFAULT_VELOCITY_WINDOW
) -> NDArray[np.float64]:
    """Predicted number of frames until each FOA reaches the image border, from its tracked image motion.

    The velocity of a row is the finite difference of its position and that of the same id ``window`` reports
    earlier (or the id's first report, if fewer), divided by the frames between them; the FOA is assumed to move
    on in a straight line at that velocity. Only past reports are used.

    Parameters
    ----------
    frames : (N,) array_like of int
        Video frame index of each row.
    ids : (N,) array_like of int
    xy : (N, 2) array_like, float, pixels (x, y)
    camera : Camera
        Its image rectangle ``[-0.5, W - 0.5] x [-0.5, H - 0.5]`` is the border.
    window : int
        Reports of the same id over which the velocity is taken (``>= 1``).

    Returns
    -------
    (N,) ndarray, float, frames
        ``inf`` for an id's first report (no motion known yet) and for a FOA at rest; 0 on the border.

    Raises
    ------
    ValueError
        If ``window`` is not a positive integer, or the rows are malformed.
    """
    if not is_positive_count(window):
        raise ValueError(f"window must be a positive number of reports, got {window!r}")
    f, p, i = _rows(frames, xy, ids)
    previous = _previous_report(f, i, int(window))
    result = np.full(f.size, np.inf)
    now = np.flatnonzero(previous >= 0)
    then = previous[now]
    velocity = (p[now] - p[then]) / (f[now] - f[then])[:, None]  # px per frame
    result[now] = frames_to_border(p[now], velocity, camera.width, camera.height)  # the removal policy's d_j
    return result


@dataclass(frozen=True)
class RowClassification:
    """Every rule's classification of every FOA row, recomputed frame by frame (:func:`classify_rows`).

    Attributes
    ----------
    is_vertex : (N,) ndarray, bool
        Whether the row is a hull vertex of its frame (the rows the rules classify).
    removed : dict of str to (N,) ndarray, bool
        Per rule (:data:`pgv.perceptibility.classify.RULES`), whether it removed the row.
    score : dict of str to (N,) ndarray, float
        Per rule, the signed relative margin past its threshold (module docstring): removed ⇔ score > 0.
        NaN on rows that are not vertices.
    """

    is_vertex: NDArray[np.bool_]
    removed: dict[str, NDArray[np.bool_]]
    score: dict[str, NDArray[np.float64]]


def classify_rows(
    frames: ArrayLike, xy: ArrayLike, camera: Camera, task: str = "rot2", depths: ArrayLike | None = None
) -> RowClassification:
    """Apply every classification rule to each frame's FOAs (Section IV-A; :func:`classify_vertices`).

    Parameters
    ----------
    frames : (N,) array_like of int
        Frame of each row; the rows of one frame are that frame's FOAs.
    xy : (N, 2) array_like, float, pixels (x, y)
    camera : Camera
        The intrinsics the analysis used.
    task : {"rot2", "yaw", "full6"}
    depths : (N,) array_like, metres, optional; required by ``full6``.

    Returns
    -------
    RowClassification
    """
    f, p, _ = _rows(frames, xy)
    z = None if depths is None else np.asarray(depths, dtype=float).reshape(-1)
    is_vertex = np.zeros(f.size, dtype=bool)
    removed = {rule: np.zeros(f.size, dtype=bool) for rule in RULES}
    score = {rule: np.full(f.size, np.nan) for rule in RULES}
    for frame in np.unique(f):
        rows = np.flatnonzero(f == frame)
        for rule in RULES:
            c = classify_vertices(p[rows], camera, rule=rule, task=task, depths=None if z is None else z[rows])
            if not c.classified:
                break
            compared = c.individual[c.vertices] if rule == "individual" else c.perceptibility_without
            # τ is the mean of non-negative values: 0 only when all are 0, i.e. tied (margin 0).
            margin = compared / c.threshold - 1.0 if c.threshold > 0 else np.zeros(len(compared))
            score[rule][rows[c.vertices]] = -margin if rule == "contribution" else margin
            removed[rule][rows[c.removed]] = True
            is_vertex[rows[c.vertices]] = True
    return RowClassification(is_vertex, removed, score)


def roc_auc(scores: ArrayLike, labels: ArrayLike) -> float:
    """Area under the ROC curve of ``scores`` for binary ``labels``, ties counted one half (module docstring).

    Parameters
    ----------
    scores : (N,) array_like, float
        Higher means more likely positive; ``±inf`` allowed, NaN not.
    labels : (N,) array_like, bool

    Returns
    -------
    float
        In [0, 1]: 1 for a perfect ranking, 0 for an inverted one, 0.5 for a constant score; NaN when there are
        no positives or no negatives.

    Raises
    ------
    ValueError
        If the shapes differ or a score is NaN.
    """
    s = np.asarray(scores, dtype=float).reshape(-1)
    y = np.asarray(labels, dtype=bool).reshape(-1)
    if s.shape != y.shape:
        raise ValueError(f"scores and labels must have the same length, got {s.size} and {y.size}")
    if np.isnan(s).any():
        raise ValueError("scores must not be NaN")
    n_pos = int(y.sum())
    n_neg = y.size - n_pos
    if n_pos == 0 or n_neg == 0:
        return math.nan
    from scipy.stats import rankdata  # here: scipy.stats costs ~0.8 s to import, and only the AUC needs it

    ranks = rankdata(s)  # average ranks: ties count one half
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def precision_recall(predicted: ArrayLike, labels: ArrayLike) -> tuple[float, float]:
    """Precision and recall of a binary prediction.

    Parameters
    ----------
    predicted, labels : (N,) array_like, bool

    Returns
    -------
    (float, float)
        ``TP / (TP + FP)`` (NaN when nothing is predicted) and ``TP / (TP + FN)`` (NaN when there are no positives).
    """
    pred = np.asarray(predicted, dtype=bool).reshape(-1)
    y = np.asarray(labels, dtype=bool).reshape(-1)
    if pred.shape != y.shape:
        raise ValueError(f"predicted and labels must have the same length, got {pred.size} and {y.size}")
    tp = int(np.sum(pred & y))
    n_pred, n_pos = int(pred.sum()), int(y.sum())
    return (tp / n_pred if n_pred else math.nan, tp / n_pos if n_pos else math.nan)


@dataclass(frozen=True)
class PredictionScores:
    """How well a predictor anticipates "exits within K frames" on a set of rows (:func:`prediction_scores`).

    Attributes
    ----------
    auc, precision, recall : float
        NaN when undefined (module docstring).
    rows : int
        Rows scored (with a known label).
    exits : int
        Rows whose point does exit within K frames.
    predicted : int
        Rows predicted to exit.
    """

    auc: float
    precision: float
    recall: float
    rows: int
    exits: int
    predicted: int


def prediction_scores(
    frames_to_exit_true: ArrayLike, horizon: int, score: ArrayLike, predicted: ArrayLike
) -> PredictionScores:
    """Score one predictor on rows whose label is known.

    Parameters
    ----------
    frames_to_exit_true : (N,) array_like, float, frames
        From :func:`frames_to_exit`; NaN rows (unknown label) are left out.
    horizon : int
        ``K``: the label is ``frames_to_exit_true <= K``.
    score : (N,) array_like, float
        The predictor's score (higher = more likely to exit); must not be NaN on known rows.
    predicted : (N,) array_like, bool
        The predictor's binary prediction.

    Returns
    -------
    PredictionScores
    """
    truth = np.asarray(frames_to_exit_true, dtype=float).reshape(-1)
    known = ~np.isnan(truth)
    labels = truth[known] <= horizon
    s = np.asarray(score, dtype=float).reshape(-1)[known]
    pred = np.asarray(predicted, dtype=bool).reshape(-1)[known]
    precision, recall = precision_recall(pred, labels)
    return PredictionScores(roc_auc(s, labels), precision, recall, int(known.sum()), int(labels.sum()), int(pred.sum()))


def polygon_centroid(polygon: ArrayLike) -> NDArray[np.float64]:
    """Area centroid of a simple polygon (shoelace), shape ``(2,)``, in the polygon's units.

    ``(NaN, NaN)`` for fewer than 3 vertices or zero area.
    """
    poly = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if len(poly) < 3:
        return np.full(2, np.nan)
    origin = poly[0]  # relative coordinates keep the cross products small
    x, y = (poly - origin).T
    x_next, y_next = np.roll(x, -1), np.roll(y, -1)
    cross = x * y_next - x_next * y
    area2 = cross.sum()
    if abs(area2) <= 1e-12 * max(float(np.ptp(x) * np.ptp(y)), 1e-300):
        return np.full(2, np.nan)
    return origin + np.array([np.sum((x + x_next) * cross), np.sum((y + y_next) * cross)]) / (3.0 * area2)


def target_offsets(polygons: list[NDArray[np.float64]], camera: Camera) -> NDArray[np.float64]:
    """Target centre minus the principal point, for each polygon (module docstring).

    Parameters
    ----------
    polygons : list of (M, 2) ndarray, pixels (x, y)
        Visible target outline per frame; ``(0, 2)`` when out of view.
    camera : Camera

    Returns
    -------
    (F, 2) ndarray, float, pixels (u, v)
        NaN rows where the target is out of view. ``camera.angle_of`` turns them into angles.
    """
    centres = np.array([polygon_centroid(poly) for poly in polygons]).reshape(-1, 2)
    return camera.to_centred(centres)


@dataclass(frozen=True)
class RemovalScores:
    """How well a run's removals anticipated its hull vertices' exits (:func:`removal_scores`).

    Attributes
    ----------
    exit_events : int
        FOA ids with at least one hull-vertex row whose point leaves the image within K frames (known label).
    caught : int
        Of those, the ids the run removed (a FOA's removal is its last row: it is replaced at once), i.e. removed
        before their point left the image.
    recall : float
        ``caught / exit_events`` (NaN without events).
    removals : int
        Removed rows with a known label.
    precision : float
        Fraction of those whose point leaves within K frames (NaN without removals).
    base_rate : float
        Fraction of the hull-vertex rows with a known label whose point leaves within K frames.
    vertex_rows : int
        Hull-vertex rows with a known label.
    """

    exit_events: int
    caught: int
    recall: float
    removals: int
    precision: float
    base_rate: float
    vertex_rows: int


def removal_scores(
    ids: ArrayLike, is_vertex: ArrayLike, removed: ArrayLike, frames_to_exit_rows: ArrayLike, horizon: int
) -> RemovalScores:
    """Event recall and precision of a run's removals against exit labels (truth or look-ahead).

    Parameters
    ----------
    ids : (N,) array_like of int
    is_vertex, removed : (N,) array_like of bool
        The run's ``is_vertex`` and ``removed`` columns.
    frames_to_exit_rows : (N,) array_like, float
        Frames until the row's point leaves the image (NaN unknown): :func:`frames_to_exit` or
        :func:`pgv.evaluation.lookahead.lookahead_frames_to_exit`.
    horizon : int
        ``K``.

    Returns
    -------
    RemovalScores
    """
    i = np.asarray(ids, dtype=np.int64).reshape(-1)
    v = np.asarray(is_vertex, dtype=bool).reshape(-1)
    r = np.asarray(removed, dtype=bool).reshape(-1)
    d = np.asarray(frames_to_exit_rows, dtype=float).reshape(-1)
    if not (i.size == v.size == r.size == d.size):
        raise ValueError(f"ids, is_vertex, removed and labels must describe the same rows, got {i.size}, {v.size}, "
                         f"{r.size} and {d.size}")
    known = ~np.isnan(d)
    with np.errstate(invalid="ignore"):
        leaves = known & (d <= horizon)
    events = np.unique(i[v & leaves])
    caught = int(np.isin(events, np.unique(i[r])).sum())
    removals = r & known
    vertex_known = v & known
    return RemovalScores(
        exit_events=int(events.size),
        caught=caught,
        recall=caught / events.size if events.size else math.nan,
        removals=int(removals.sum()),
        precision=float(leaves[removals].mean()) if removals.any() else math.nan,
        base_rate=float(leaves[vertex_known].mean()) if vertex_known.any() else math.nan,
        vertex_rows=int(vertex_known.sum()),
    )
