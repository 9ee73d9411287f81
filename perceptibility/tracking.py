"""Focus-of-attention (FOA) tracking: N points matched frame to frame by colour and position (design §5).

:class:`FoaTracker` is a plain stateful object (no I/O, no drawing). Per frame, after
:func:`pgv.perceptibility.superpixels.find_candidates`:

1. ``update(candidates, gray)`` matches the previous FOAs to the new candidates. The cost of a pair is
   ``colour_weight · |Δ tanh(colour)| / colour_scale + position_weight · |Δxy| / (position_scale_steps · step)``,
   colour in stretched lαβ (units of the frame's colour band), ``step`` the superpixel grid step in pixels. The
   tanh keeps in-band colours as they are and saturates outliers: a rare warm target's stretched colour is large
   and swings with its superpixel's mix of target and background, yet it stays "very warm". The one-to-one
   assignment of least total cost comes from :func:`pgv.perceptibility.assignment.linear_sum_assignment` (shortest
   augmenting paths, the same pairs as ``scipy.optimize.linear_sum_assignment``); a pair above
   ``gate`` is no match and an unmatched FOA is lost; IDs are stable while matched (paper Section II, after
   Maldonado-Ramírez & Torres-Méndez 2016, extended to several FOAs). When no FOA is left (the first frame), the
   top candidates are taken in decreasing saliency with ``min_spacing_px`` between them (inhibition of return).
2. The caller classifies the FOAs (design §3), then ``replace(removed_ids, candidates)`` drops the removed FOAs and
   fills the set back to ``n_foas`` with unused candidates closest to the most relevant point, again with the
   minimum spacing (design §5.3, paper Section V). New FOAs get new, increasing IDs, never reused. Call it every
   frame, with no IDs when nothing was classified: it also replaces the FOAs lost in step 1.

Only candidates with saliency at least ``min_saliency_fraction`` of the frame's top candidate may become FOAs,
and a FOA whose position leaves the mask's ROI is lost, so FOAs stay on the salient target.

pgv's extension of the paper: sub-pixel positions
-------------------------------------------------
Superpixel centroids jitter by a fair fraction of a superpixel as the segmentation changes from frame to frame,
which would swamp the perceptibility of the FOAs' motion. So when the caller passes ``gray`` — the **full-frame**
grayscale image, same pixel grid as the candidates, halved (:meth:`FoaTracker.lk_image`) until its longer side is
at most ``lk_max_side``, or that halved image, made beforehand (possibly in another thread) — each FOA's new
position is predicted by pyramidal Lucas–Kanade (``cv2.calcOpticalFlowPyrLK``, Bouguet 2001) from the previous
frame, which the tracker keeps, and checked by tracking it back (forward–backward error at most ``lk_fb_max_px``;
Kalal, Mikolajczyk & Matas 2010). The predicted position enters the position term of the matching cost; the
identity stays descriptor-based, as in the paper; a matched FOA *reports* the LK position, so it follows the
physical point instead of the centroid. If LK fails for a matched FOA, it moves to its candidate's centroid
(``lk_fallback_to_candidate``) or is lost. A matched FOA's colour descriptor follows its candidate's with rate
``colour_smoothing``. Without ``gray``, positions are the matched centroids (the paper's method). Everything is
deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility import kernels
from pgv.perceptibility.assignment import euclidean_distances, linear_sum_assignment
from pgv.perceptibility.params import TrackingParams
from pgv.perceptibility.superpixels import Candidates

__all__ = ["FoaSet", "FoaTracker", "LkImage"]

# Cost given to gated pairs so the assignment first maximizes the number of valid matches.
_NO_MATCH = 1e9


@dataclass(frozen=True, eq=False)
class FoaSet:
    """The FOAs of one frame, as parallel arrays (read-only).

    Attributes
    ----------
    ids : (n,) ndarray, int64
        Stable identities, increasing with creation time.
    xy : (n, 2) ndarray, float64, pixels (x, y), origin top-left, of the full frame
    colour : (n, 3) ndarray, float32
        Colour descriptor, stretched lαβ.
    saliency : (n,) ndarray, float32, in [0, 1]
        Mean saliency of the superpixel each FOA was matched to (or created from) this frame.
    is_new : (n,) ndarray, bool
        Created this frame (initialization or replacement).
    refined : (n,) ndarray, bool
        Position from Lucas–Kanade this frame (False: a superpixel centroid).
    lost_ids : (k,) ndarray, int64
        FOAs lost this frame: unmatched, beyond the gate, out of the ROI, or LK failure without fallback.
    removed_ids : (r,) ndarray, int64
        FOAs removed by :meth:`FoaTracker.replace` this frame (classification, design §5.3).
    """

    ids: NDArray[np.int64]
    xy: NDArray[np.float64]
    colour: NDArray[np.float32]
    saliency: NDArray[np.float32]
    is_new: NDArray[np.bool_]
    refined: NDArray[np.bool_]
    lost_ids: NDArray[np.int64]
    removed_ids: NDArray[np.int64]

    def __post_init__(self) -> None:
        for name in ("ids", "xy", "colour", "saliency", "is_new", "refined", "lost_ids", "removed_ids"):
            getattr(self, name).setflags(write=False)

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @property
    def new_ids(self) -> NDArray[np.int64]:
        """IDs of the FOAs created this frame, ``ids[is_new]``."""
        return self.ids[self.is_new]

    @classmethod
    def empty(cls) -> FoaSet:
        """A set with no FOAs."""
        return _foa_set(np.empty(0, np.int64), np.empty((0, 2)), np.empty((0, 3), np.float32), np.empty(0, np.float32))

    def subset(self, keep: NDArray[np.bool_], *, removed_ids: NDArray[np.int64] | None = None) -> FoaSet:
        """The FOAs where ``keep`` is True, same lost IDs; ``removed_ids`` replaces the removed ones if given."""
        return FoaSet(
            ids=self.ids[keep],
            xy=self.xy[keep],
            colour=self.colour[keep],
            saliency=self.saliency[keep],
            is_new=self.is_new[keep],
            refined=self.refined[keep],
            lost_ids=self.lost_ids.copy(),
            removed_ids=self.removed_ids.copy() if removed_ids is None else removed_ids,
        )


def _foa_set(
    ids: NDArray[np.int64],
    xy: NDArray[np.float64],
    colour: NDArray[np.float32],
    saliency: NDArray[np.float32],
    *,
    is_new: NDArray[np.bool_] | None = None,
    refined: NDArray[np.bool_] | None = None,
    lost_ids: NDArray[np.int64] | None = None,
) -> FoaSet:
    n = ids.shape[0]
    return FoaSet(
        ids=np.asarray(ids, np.int64),
        xy=np.asarray(xy, np.float64).reshape(n, 2),
        colour=np.asarray(colour, np.float32).reshape(n, 3),
        saliency=np.asarray(saliency, np.float32),
        is_new=np.zeros(n, bool) if is_new is None else is_new,
        refined=np.zeros(n, bool) if refined is None else refined,
        lost_ids=np.empty(0, np.int64) if lost_ids is None else np.asarray(lost_ids, np.int64),
        removed_ids=np.empty(0, np.int64),
    )


def _gated_cost(
    colour_a: NDArray[np.float32], colour_b: NDArray[np.float32], xy_a: NDArray[np.float64],
    xy_b: NDArray[np.float64], *, position_scale: float, params: TrackingParams,
) -> NDArray[np.float64]:
    """The matching cost of FOAs (rows) and candidates (columns), gated (module docstring, step 1).

    Parameters
    ----------
    colour_a, colour_b : (n, 3), (m, 3) ndarray, float32
        The colour descriptors, through ``tanh``.
    xy_a, xy_b : (n, 2), (m, 2) ndarray, float64, pixels
        The FOAs' predicted positions and the candidates' positions.
    position_scale : float, pixels
        ``position_scale_steps`` superpixel steps.
    params : TrackingParams

    Returns
    -------
    (n, m) ndarray, float64
        ``colour_weight · |Δcolour| / colour_scale + position_weight · |Δxy| / position_scale``, and ``_NO_MATCH``
        where that exceeds ``gate``. Compiled where pgv's loops were built (:mod:`pgv.perceptibility.kernels`), with
        the same float64 operations in the same order: the same costs to the bit.
    """
    native = kernels.compiled
    if native is not None and colour_a.dtype == colour_b.dtype == np.float32:
        n, m = xy_a.shape[0], xy_b.shape[0]
        out = np.empty((n, m))
        native.gated_cost(
            np.ascontiguousarray(colour_a), np.ascontiguousarray(colour_b),
            np.ascontiguousarray(xy_a, np.float64), np.ascontiguousarray(xy_b, np.float64), n, m,
            float(params.colour_weight), float(params.colour_scale), float(params.position_weight),
            float(position_scale), float(params.gate), _NO_MATCH, out,
        )
        return out
    colour = euclidean_distances(colour_a, colour_b)
    position = euclidean_distances(xy_a, xy_b)
    cost = params.colour_weight * colour / params.colour_scale + params.position_weight * position / position_scale
    return np.where(cost <= params.gate, cost, _NO_MATCH)


@dataclass(frozen=True, eq=False)
class LkImage:
    """A grayscale frame at the resolution Lucas–Kanade runs at (:meth:`FoaTracker.lk_image`).

    Attributes
    ----------
    image : (h, w) ndarray, uint8
        The full-frame grayscale image averaged over ``scale × scale`` blocks.
    scale : int
        Power of two; full-frame pixel ``x`` is at ``(x + 0.5) / scale − 0.5`` in ``image``.
    """

    image: NDArray[np.uint8]
    scale: int


class FoaTracker:
    """N FOAs tracked over a video by colour + position matching with LK refinement (module docstring).

    Parameters
    ----------
    params : TrackingParams, optional
        Defaults to ``TrackingParams()``.

    Examples
    --------
    >>> tracker = FoaTracker()
    >>> for frame, roi in frames_and_rois:                      # doctest: +SKIP
    ...     candidates = find_candidates(frame, roi)
    ...     foas = tracker.update(candidates, gray=cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    ...     removed = classify(foas)                            # design §3, the caller's
    ...     foas = tracker.replace(removed, candidates)
    """

    def __init__(self, params: TrackingParams | None = None) -> None:
        self.params = TrackingParams() if params is None else params
        self._foas = FoaSet.empty()
        self._next_id = 0
        self._lk_image: LkImage | None = None
        self._candidates: Candidates | None = None
        self._used = np.empty(0, np.intp)

    @property
    def foas(self) -> FoaSet:
        """The current FOAs (after the last :meth:`update` or :meth:`replace`)."""
        return self._foas

    def update(self, candidates: Candidates, gray: NDArray[np.uint8] | LkImage | None = None) -> FoaSet:
        """Match the FOAs to this frame's candidates (module docstring, step 1).

        Parameters
        ----------
        candidates : Candidates
            This frame's candidates (:func:`pgv.perceptibility.superpixels.find_candidates`).
        gray : (H, W) ndarray, uint8, or LkImage, optional
            This frame's full-frame grayscale image, or :meth:`lk_image` of it; enables the Lucas–Kanade
            refinement.

        Returns
        -------
        FoaSet
            The matched FOAs (IDs kept), or freshly initialized ones when none was left; ``lost_ids`` lists
            the FOAs lost this frame.

        Raises
        ------
        ValueError
            If ``gray`` is not a 2-D uint8 image.
        """
        p = self.params
        lk_image = gray if gray is None or isinstance(gray, LkImage) else self.lk_image(gray)
        previous = self._foas
        lk_active = (
            lk_image is not None
            and self._lk_image is not None
            and (self._lk_image.image.shape, self._lk_image.scale) == (lk_image.image.shape, lk_image.scale)
        )
        predicted, tracked = previous.xy, np.zeros(len(previous), bool)
        if lk_active:
            predicted, tracked = self._track(self._lk_image, lk_image, previous.xy)
        self._lk_image = lk_image

        rows, cols = self._match(previous, predicted, candidates)
        new_xy = np.where(tracked[rows, None], predicted[rows], candidates.xy[cols])
        alive = candidates.contains(new_xy) & (tracked[rows] | p.lk_fallback_to_candidate | (not lk_active))
        if len(candidates):
            # Attention has moved on from a FOA whose superpixel is no longer salient: it is lost too.
            alive &= candidates.saliency[cols] >= p.keep_saliency_fraction * float(candidates.saliency.max())
        rows, cols, new_xy = rows[alive], cols[alive], new_xy[alive]
        kept = np.zeros(len(previous), bool)
        kept[rows] = True
        colour = (1.0 - p.colour_smoothing) * previous.colour[rows] + p.colour_smoothing * candidates.colour[cols]
        foas = _foa_set(
            previous.ids[rows],
            new_xy,
            colour,
            candidates.saliency[cols],
            refined=tracked[rows],
            lost_ids=previous.ids[~kept],
        )
        if len(foas) == 0:  # first frame, or everything lost: start again from the most salient candidates
            cols = self._pick(candidates, np.argsort(-candidates.saliency, kind="stable"), foas.xy)
            foas = self._append(foas, candidates, cols)
        self._candidates, self._used = candidates, cols
        self._foas = foas
        return foas

    def replace(self, remove_ids: Iterable[int], candidates: Candidates) -> FoaSet:
        """Remove FOAs and refill the set to ``n_foas`` near the most relevant point (design §5.3).

        Parameters
        ----------
        remove_ids : iterable of int
            IDs of current FOAs to remove (the classified vertices; may be empty).
        candidates : Candidates
            The same candidates as given to this frame's :meth:`update`; those already matched are not reused.

        Returns
        -------
        FoaSet
            Kept FOAs followed by the new ones (``is_new``); ``removed_ids`` lists the removed FOAs and
            ``lost_ids`` is carried over from :meth:`update`.

        Raises
        ------
        ValueError
            If an ID is not a current FOA.
        """
        remove = {int(i) for i in remove_ids}
        current = self._foas.ids.tolist()
        unknown = remove.difference(current)
        if unknown:
            raise ValueError(f"remove_ids {sorted(unknown)} are not current FOAs (current: {current})")
        if not remove and self._foas.removed_ids.size == 0:  # nothing removed: the set as it is (read-only arrays)
            kept = self._foas
        else:
            kept = self._foas.subset(
                np.array([i not in remove for i in current], bool), removed_ids=np.array(sorted(remove), np.int64)
            )
        used = self._used if candidates is self._candidates else np.empty(0, np.intp)
        if len(candidates):
            chosen = np.empty(0, np.intp)
            if len(kept) < self.params.n_foas:  # room for new FOAs (otherwise _pick takes none)
                free = np.ones(len(candidates), bool)
                free[used] = False
                unused = np.flatnonzero(free)
                distance = np.linalg.norm(candidates.xy[unused] - candidates.xy[0], axis=1)
                chosen = self._pick(candidates, unused[np.argsort(distance, kind="stable")], kept.xy)
            self._used = np.concatenate([used, chosen])
            self._candidates = candidates
            if chosen.size:
                kept = self._append(kept, candidates, chosen)
        self._foas = kept
        return kept

    def lk_image(self, gray: NDArray[np.uint8]) -> LkImage:
        """The full-frame grayscale ``gray`` halved (2 × 2 means) until its longer side is at most ``lk_max_side``.

        Depends only on ``gray`` and the parameters, never on the tracker's state: another thread may make the
        images of the coming frames while :meth:`update` works on this one.

        Raises
        ------
        ValueError
            If ``gray`` is not a non-empty 2-D uint8 image.
        """
        if gray.ndim != 2 or gray.dtype != np.uint8 or gray.size == 0:
            raise ValueError(f"gray must be a non-empty (H, W) uint8 image, got {gray.shape} {gray.dtype}")
        scale = 1
        image = gray
        while max(image.shape) > self.params.lk_max_side and min(image.shape) >= 2:
            h, w = image.shape[0] // 2, image.shape[1] // 2
            image = cv2.resize(image[: 2 * h, : 2 * w], (w, h), interpolation=cv2.INTER_AREA)
            scale *= 2
        return LkImage(image.copy() if image is gray else image, scale)

    def _track(
        self, previous: LkImage, current: LkImage, xy: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Forward–backward pyramidal LK of full-frame points; returns new positions and which are reliable."""
        p = self.params
        if xy.shape[0] == 0:
            return xy, np.zeros(0, bool)
        s = current.scale
        points = (xy + 0.5) / s - 0.5  # pixel centres of the halved image (2 × 2 means)
        # LK only reads around the points: crop both frames to the points' box plus the search range.
        h, w = current.image.shape
        margin = p.lk_window * 2**p.lk_levels
        xs, ys = points[:, 0].tolist(), points[:, 1].tolist()  # ~10 points: the box in Python floats
        x0, y0 = max(math.floor(min(xs)) - margin, 0), max(math.floor(min(ys)) - margin, 0)
        x1, y1 = min(math.ceil(max(xs)) + margin + 1, w), min(math.ceil(max(ys)) + margin + 1, h)
        offset = np.array([x0, y0], np.float32)
        start = (points - offset).astype(np.float32).reshape(-1, 1, 2)
        window = (p.lk_window, p.lk_window)
        before, after = previous.image[y0:y1, x0:x1], current.image[y0:y1, x0:x1]
        forward, ok_f, _ = cv2.calcOpticalFlowPyrLK(before, after, start, None, winSize=window, maxLevel=p.lk_levels)
        back, ok_b, _ = cv2.calcOpticalFlowPyrLK(after, before, forward, None, winSize=window, maxLevel=p.lk_levels)
        gap = (back - start).reshape(-1, 2)
        fb_error = np.sqrt(gap[:, 0] * gap[:, 0] + gap[:, 1] * gap[:, 1]) * s  # np.linalg.norm's float32 sum, cheaper
        new_xy = (forward.reshape(-1, 2).astype(np.float64) + offset + 0.5) * s - 0.5
        ok = (ok_f.ravel() == 1) & (ok_b.ravel() == 1) & (fb_error <= p.lk_fb_max_px) & np.isfinite(new_xy).all(axis=1)
        return np.where(ok[:, None], new_xy, xy), ok

    def _match(
        self, previous: FoaSet, predicted: NDArray[np.float64], candidates: Candidates
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Gated one-to-one assignment of FOAs (rows) to candidates (columns) by the colour + position cost."""
        p = self.params
        if len(previous) == 0 or len(candidates) == 0:
            return np.empty(0, np.intp), np.empty(0, np.intp)
        gated = _gated_cost(np.tanh(previous.colour), np.tanh(candidates.colour), predicted, candidates.xy,
                            position_scale=p.position_scale_steps * candidates.step_px, params=p)
        rows, cols = linear_sum_assignment(gated)
        valid = gated[rows, cols] < _NO_MATCH
        return rows[valid], cols[valid]

    def _pick(self, candidates: Candidates, order: NDArray[np.intp], occupied: NDArray[np.float64]) -> NDArray[np.intp]:
        """Greedily take eligible candidates in ``order``, each ``min_spacing_px`` from all taken and occupied."""
        p = self.params
        wanted = p.n_foas - occupied.shape[0]
        if wanted <= 0 or len(candidates) == 0:
            return np.empty(0, np.intp)
        threshold = p.min_saliency_fraction * float(candidates.saliency.max())
        order = order[(candidates.saliency[order] >= threshold) & (candidates.saliency[order] > 0)]
        points = candidates.xy[order]
        spacing2 = p.min_spacing_px**2
        free = np.ones(order.shape[0], bool)
        if occupied.shape[0]:
            free &= (((points[:, None, :] - occupied[None, :, :]) ** 2).sum(axis=2) >= spacing2).all(axis=1)
        chosen: list[int] = []
        for k in np.flatnonzero(free):
            if not free[k]:
                continue
            chosen.append(int(order[k]))
            if len(chosen) == wanted:
                break
            free &= ((points - points[k]) ** 2).sum(axis=1) >= spacing2
        return np.array(chosen, np.intp)

    def _append(self, foas: FoaSet, candidates: Candidates, chosen: NDArray[np.intp]) -> FoaSet:
        """``foas`` followed by new FOAs at the ``chosen`` candidates, with fresh IDs."""
        ids = np.arange(self._next_id, self._next_id + chosen.shape[0], dtype=np.int64)
        self._next_id += chosen.shape[0]
        return FoaSet(
            ids=np.concatenate([foas.ids, ids]),
            xy=np.concatenate([foas.xy, candidates.xy[chosen]]),
            colour=np.concatenate([foas.colour, candidates.colour[chosen]]),
            saliency=np.concatenate([foas.saliency, candidates.saliency[chosen]]),
            is_new=np.concatenate([foas.is_new, np.ones(chosen.shape[0], bool)]),
            refined=np.concatenate([foas.refined, np.zeros(chosen.shape[0], bool)]),
            lost_ids=foas.lost_ids.copy(),
            removed_ids=foas.removed_ids.copy(),
        )
