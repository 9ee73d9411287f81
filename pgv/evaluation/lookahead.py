"""Exit labels without ground truth: does a FOA row's physical point leave the image within K frames? (design §10).

On a real dive there is no truth to carry a point forward, but the video's *future* frames are there. For every
pair of consecutive video frames ``(t, t + 1)`` :func:`frame_motions` estimates the image motion as a homography
``M_t`` (frame ``t`` pixels -> frame ``t + 1`` pixels) from many features spread over the whole frame: Shi–Tomasi
corners tracked by pyramidal Lucas–Kanade, kept when the forward–backward error is small (Kalal et al. 2010), and
a RANSAC fit (``cv2.findHomography``; Fischler & Bolles 1981). :func:`lookahead_frames_to_exit` carries each row's
position with ``M_t, M_{t+1}, …`` and reports the first ``d`` at which it is outside the image: the row "leaves
within K frames" when ``d <= K``. Nothing here looks at the texture at the point itself, so a point on a flat patch
(where its own LK track would be lost before it exits) is followed as well as a corner.

A row's fate is **unknown** (NaN), not negative, when it cannot be followed through ``t + K``: a frame pair whose
motion could not be estimated (too few features or inliers: a flat, black or blurred frame, a cut) comes before the
exit, or ``t + K`` is past the last frame of the video (all such rows, as in
:func:`pgv.evaluation.labels.frames_to_exit`, so that the exit rate of the last frames is not inflated).

A homography is the exact image motion of a plane (the synthetic reef) or of any scene under a pure rotation; on a
real reef with relief it is the dominant motion, and a point on a fish moving on its own is carried with the
background. :func:`label_agreement` measures the labels against the truth's on synthetic dives.

Pixel conventions: :mod:`pgv.perceptibility.camera` (image ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.evaluation.labels import is_positive_count
from pgv.evaluation.metrics import apply_homography

__all__ = [
    "FrameMotions",
    "LabelAgreement",
    "LookaheadParams",
    "frame_motions",
    "label_agreement",
    "lookahead_frames_to_exit",
    "video_motions",
]


@dataclass(frozen=True)
class LookaheadParams:
    """How frame-to-frame motion is estimated (:func:`frame_motions`).

    Attributes
    ----------
    max_side : int
        Frames are halved (2 × 2 means) until their longer side is at most this, pixels; the homography is
        scaled back to full-resolution pixels.
    max_corners : int
        Shi–Tomasi corners per frame (``cv2.goodFeaturesToTrack``).
    quality : float
        Corner quality level, relative to the best corner.
    min_distance_px : float
        Minimum distance between corners, pixels of the halved frame.
    lk_window : int
        Lucas–Kanade window side, pixels of the halved frame (odd).
    lk_levels : int
        Pyramid levels above the base.
    fb_max_px : float
        Largest forward–backward error of a corner track, pixels of the halved frame.
    ransac_px : float
        RANSAC reprojection threshold, pixels of the halved frame. 0.5 px: on the evaluation suite's dives, ten
        chained motions at 0.5 px carry points near the image corners to within a median 2.6–2.7 px of the truth
        while the target is distant and 0.8–0.9 px in the last 2 s of the approach, against 5.1–5.5 and 1.4 px at
        1.5 px (looser thresholds let slightly wrong tracks pull the fit), with the same unknown fraction on the
        real clips; the labels came one frame late on the borderline exits.
    min_inliers : int
        Fewest RANSAC inliers for a frame pair's motion to count as known.
    """

    max_side: int = 640
    max_corners: int = 500
    quality: float = 0.005
    min_distance_px: float = 8.0
    lk_window: int = 21
    lk_levels: int = 3
    fb_max_px: float = 1.0
    ransac_px: float = 0.5
    min_inliers: int = 40

    def __post_init__(self) -> None:
        if self.max_side < 32:
            raise ValueError(f"max_side must be >= 32 pixels, got {self.max_side!r}")
        if self.max_corners < 4 or self.min_inliers < 4:
            raise ValueError("max_corners and min_inliers must be >= 4 (a homography needs 4 points)")
        if self.lk_window < 3 or self.lk_window % 2 == 0:
            raise ValueError(f"lk_window must be an odd integer >= 3, got {self.lk_window!r}")
        for name in ("quality", "min_distance_px", "fb_max_px", "ransac_px"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class FrameMotions:
    """Frame-to-frame homographies of a stretch of video (:func:`frame_motions`).

    Attributes
    ----------
    first_frame : int
        Video frame index of the first frame; ``H[k]`` maps frame ``first_frame + k`` to the next.
    H : (F - 1, 3, 3) ndarray, float
        Full-resolution pixel homographies (NaN where unknown).
    valid : (F - 1,) ndarray, bool
        Whether each frame pair's motion is known.
    inliers : (F - 1,) ndarray, int
        RANSAC inliers of each pair (0 where it failed).
    width, height : int
        Frame size, pixels.
    """

    first_frame: int
    H: NDArray[np.float64]
    valid: NDArray[np.bool_]
    inliers: NDArray[np.int64]
    width: int
    height: int

    @property
    def last_frame(self) -> int:
        """Video frame index of the last frame covered."""
        return self.first_frame + len(self.valid)


def _small(gray: NDArray[np.uint8], max_side: int) -> tuple[NDArray[np.uint8], float]:
    scale = 1.0
    while max(gray.shape) > max_side:
        gray = cv2.resize(gray, (gray.shape[1] // 2, gray.shape[0] // 2), interpolation=cv2.INTER_AREA)
        scale *= 0.5
    return gray, scale


def _pair_motion(a: NDArray[np.uint8], b: NDArray[np.uint8], p: LookaheadParams) -> tuple[NDArray | None, int]:
    """Homography a -> b (pixels of these images) and its inlier count, or (None, inliers)."""
    corners = cv2.goodFeaturesToTrack(a, p.max_corners, p.quality, p.min_distance_px)
    if corners is None or len(corners) < p.min_inliers:
        return None, 0
    lk = {"winSize": (p.lk_window, p.lk_window), "maxLevel": p.lk_levels,
          "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)}
    forward, ok1, _ = cv2.calcOpticalFlowPyrLK(a, b, corners, None, **lk)
    back, ok2, _ = cv2.calcOpticalFlowPyrLK(b, a, forward, None, **lk)
    good = (ok1.ravel() == 1) & (ok2.ravel() == 1)
    good &= np.linalg.norm((back - corners).reshape(-1, 2), axis=1) <= p.fb_max_px
    if good.sum() < p.min_inliers:
        return None, int(good.sum())
    H, inlier = cv2.findHomography(corners[good], forward[good], cv2.RANSAC, p.ransac_px, maxIters=2000,
                                   confidence=0.999)
    n_in = 0 if inlier is None else int(inlier.sum())
    if H is None or n_in < p.min_inliers or not np.all(np.isfinite(H)):
        return None, n_in
    return H, n_in


def frame_motions(
    frames: Iterable[tuple[int, NDArray[np.uint8]]], params: LookaheadParams | None = None
) -> FrameMotions:
    """Homography between every pair of consecutive frames (module docstring).

    Parameters
    ----------
    frames : iterable of (int, (H, W) or (H, W, 3) ndarray uint8)
        Consecutive video frames ``(index, image)`` (BGR or grayscale), indices increasing by 1.
    params : LookaheadParams, optional

    Returns
    -------
    FrameMotions

    Raises
    ------
    ValueError
        If there is no frame, the indices are not consecutive, or the frames change size.
    """
    p = params or LookaheadParams()
    H: list[NDArray[np.float64]] = []
    inliers: list[int] = []
    first = previous_index = None
    previous: NDArray[np.uint8] | None = None
    size = (0, 0)
    scale = 1.0
    for index, image in frames:
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if first is None:
            first, size = int(index), (gray.shape[1], gray.shape[0])
        elif index != previous_index + 1:  # type: ignore[operator]
            raise ValueError(f"frames must be consecutive, got {previous_index} then {index}")
        elif (gray.shape[1], gray.shape[0]) != size:
            raise ValueError(f"frame {index} is {gray.shape[1]}x{gray.shape[0]}, not {size[0]}x{size[1]}")
        small, scale = _small(gray, p.max_side)
        if previous is not None:
            M, n_in = _pair_motion(previous, small, p)
            if M is None:
                H.append(np.full((3, 3), np.nan))
            else:
                S = np.diag([scale, scale, 1.0])  # full -> small pixels (pixel centres at integers: halving
                # maps x to (x - 0.5) / 2, which the mean over corners absorbs at sub-pixel level)
                H.append(np.linalg.inv(S) @ M @ S)
            inliers.append(n_in)
        previous, previous_index = small, int(index)
    if first is None:
        raise ValueError("frame_motions needs at least one frame")
    Hs = np.array(H, dtype=float).reshape(-1, 3, 3)
    valid = np.isfinite(Hs).all(axis=(1, 2))
    return FrameMotions(first, Hs, valid, np.array(inliers, dtype=np.int64), size[0], size[1])


def video_motions(
    video: str | os.PathLike[str], first: int, last: int, params: LookaheadParams | None = None
) -> FrameMotions:
    """:func:`frame_motions` of video frames ``first .. last`` (inclusive, clipped to the video).

    Raises
    ------
    pgv.errors.InputError
        If the video cannot be read.
    """
    from pgv.video.source import VideoSource

    source = VideoSource(video, start=max(0, int(first)), end=int(last) + 1)
    return frame_motions(((f.index, f.image) for f in source), params)


def lookahead_frames_to_exit(frames: ArrayLike, xy: ArrayLike, motions: FrameMotions, horizon: int) -> NDArray:
    """Frames until each row's point leaves the image, carried by the frame-to-frame motions (module docstring).

    Parameters
    ----------
    frames : (N,) array_like of int
        Video frame index ``t`` of each row.
    xy : (N, 2) array_like, float, pixels (x, y)
    motions : FrameMotions
        Covering the rows' frames and the ``horizon`` frames after them.
    horizon : int
        ``K``, frames (``>= 1``).

    Returns
    -------
    (N,) ndarray, float, frames
        The first ``d`` in ``1 … K`` with the point outside frame ``t + d``; ``inf`` if it stays in through
        ``t + K``; NaN (unknown) if a motion before its exit is unknown, ``t + K`` is past the covered frames, or the
        position at ``t`` is outside the image.

    Raises
    ------
    ValueError
        If ``horizon`` is not a positive integer or the rows are malformed.
    """
    if not is_positive_count(horizon):
        raise ValueError(f"horizon must be a positive number of frames, got {horizon!r}")
    K = int(horizon)
    f = np.asarray(frames, dtype=np.int64).reshape(-1)
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    if p.shape[0] != f.size:
        raise ValueError(f"frames and xy must describe the same rows, got {f.size} and {p.shape[0]}")
    low = np.array([-0.5, -0.5])
    high = np.array([motions.width - 0.5, motions.height - 0.5])

    def inside(q: NDArray[np.float64]) -> NDArray[np.bool_]:
        with np.errstate(invalid="ignore"):
            return np.isfinite(q).all(axis=1) & (q >= low).all(axis=1) & (q <= high).all(axis=1)

    result = np.full(f.size, np.nan)
    rows = np.flatnonzero((f >= motions.first_frame) & (f + K <= motions.last_frame) & inside(p))
    position = p[rows].copy()
    pending = np.ones(rows.size, dtype=bool)  # neither exited nor unknown yet
    for d in range(1, K + 1):
        pair = f[rows] + d - 1 - motions.first_frame
        known = motions.valid[pair]
        pending &= known
        at = np.flatnonzero(pending)
        if at.size:
            position[at] = apply_homography(motions.H[pair[at]], position[at])
            out = at[~inside(position[at])]
            result[rows[out]] = d
            pending[out] = False
    result[rows[pending]] = np.inf
    return result


@dataclass(frozen=True)
class LabelAgreement:
    """Look-ahead exit labels against the truth's on the same rows (:func:`label_agreement`).

    Attributes
    ----------
    rows : int
        Rows whose truth label is known.
    labelled : float
        Fraction of those the look-ahead labels (not unknown).
    agreement : float
        Fraction of the rows labelled by both on which "leaves within K" agrees.
    exits : int
        Rows the truth says leave within K.
    exits_found : float
        Fraction of those the look-ahead labels as leaving within K (unknown counts as not found).
    false_exits : int
        Rows labelled as leaving by the look-ahead that the truth says stay.
    """

    rows: int
    labelled: float
    agreement: float
    exits: int
    exits_found: float
    false_exits: int


def label_agreement(lookahead: ArrayLike, truth: ArrayLike, horizon: int) -> LabelAgreement:
    """Compare look-ahead and truth frames-to-exit (both NaN where unknown) as "leaves within ``horizon``"."""
    a = np.asarray(lookahead, dtype=float).reshape(-1)
    t = np.asarray(truth, dtype=float).reshape(-1)
    if a.shape != t.shape:
        raise ValueError(f"lookahead and truth must have the same rows, got {a.size} and {t.size}")
    known = ~np.isnan(t)
    both = known & ~np.isnan(a)
    exits = known & (t <= horizon)
    n = int(known.sum())
    with np.errstate(invalid="ignore"):
        agree = (a[both] <= horizon) == (t[both] <= horizon)
        found = np.sum(a[exits] <= horizon)
        false_exits = int(np.sum(both & (a <= horizon) & ~(t <= horizon)))
    return LabelAgreement(
        rows=n,
        labelled=float(both.sum() / n) if n else math.nan,
        agreement=float(agree.mean()) if agree.size else math.nan,
        exits=int(exits.sum()),
        exits_found=float(found / exits.sum()) if exits.any() else math.nan,
        false_exits=false_exits,
    )
