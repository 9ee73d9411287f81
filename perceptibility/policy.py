"""Removal policies: which of the vertices a rule flags are actually removed (design §3, §5.3; paper Section IV-A).

The rule (:mod:`pgv.perceptibility.classify`) compares each hull vertex with the mean of the vertices, so on
almost every frame some vertex is past the threshold: removing every flagged vertex every frame (the paper's
Section IV-A read literally) replaces about a third of the FOAs per frame, whatever the camera does. A policy
sits between the rule and the replacement (:data:`POLICIES`):

* ``every``: the paper's procedure: every flagged vertex is removed at the frame it is flagged;
* ``persist``: a vertex is removed when it has been flagged at ``persist_frames`` consecutive analyzed frames
  (a vertex that stops being flagged, or stops being a vertex, starts counting again);
* ``anticipate``: a hull vertex is removed when its *predicted frames-to-exit* is at most ``horizon_frames``:
  the analyzed frames until it reaches the image border moving straight on at its tracked image velocity, shrunk
  by the rule's margin (below). A FOA with fewer than two reports borrows the median velocity of the FOAs that
  have them (the image motion is mostly the camera's own, common to all FOAs); with none, it is at rest;
* ``hybrid``: ``anticipate``, and also a vertex flagged at ``refresh_frames`` consecutive analyzed frames (a long
  ``persist``). FOAs follow physical points, so on an approach the hull of long-lived FOAs spreads with the image
  and its centre stays on whichever physical point it started on; the refresh replaces the outer vertices that stay
  flagged, near the most relevant point (design §5.3), so the hull, the servo's aim, stays on the salient target.

Predicted frames-to-exit of FOA ``j`` (analyzed frames)::

    d_j = min over axes of (border − x_j) / v_j   (the border the velocity points at; inf at rest; 0 past it)
    T_j = d_j / (1 + margin_gain · max(m_j, 0))

A vertex the rule does not flag (``m_j <= 0``) is removed on its own predicted exit ``d_j``: the rule's flag is not
required, since under ``rot2`` a vertex near the middle of an image edge is not among the farthest from the centre
and so is not flagged, yet it is the one about to leave when the image moves across that edge.

with ``v_j`` the finite difference of the FOA's positions ``velocity_window`` analyzed frames apart (or its first
report, if it has fewer) and ``m_j`` the rule's signed relative margin past its threshold ``τ``
(:func:`rule_margins`; removed by the rule ⇔ ``m_j > 0``): the further past ``τ``, the earlier the removal.

:class:`RemovalPolicy` is a plain stateful object (no I/O): feed it each analyzed frame's FOAs, in order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.perceptibility.classify import Classification
from pgv.perceptibility.params import POLICIES, RemovalParams

__all__ = ["POLICIES", "PolicyDecision", "RemovalPolicy", "frames_to_border", "rule_margins"]


def rule_margins(cls: Classification, n: int) -> NDArray[np.float64]:
    """The rule's signed relative margin of each of ``n`` FOAs past its threshold ``τ``; NaN off the hull.

    ``ω₋ⱼ/τ − 1`` for ``paper``, ``1 − ω₋ⱼ/τ`` for ``contribution``, ``ωⱼ/τ − 1`` for ``individual`` (``ωⱼ`` the
    vertex's own perceptibility): positive exactly where the rule flags the vertex (up to
    :data:`pgv.perceptibility.classify.EQUAL_RTOL`). Zero for every vertex of a tied frame.
    """
    margin = np.full(n, np.nan)
    if not cls.classified or len(cls.vertices) == 0:
        return margin
    compared = cls.individual[cls.vertices] if cls.rule == "individual" else cls.perceptibility_without
    m = compared / cls.threshold - 1.0 if cls.threshold > 0 else np.zeros(len(compared))
    margin[cls.vertices] = -m if cls.rule == "contribution" else m
    if cls.status != "ok":
        margin[cls.vertices] = 0.0
    return margin


def frames_to_border(xy: ArrayLike, velocity: ArrayLike, width: int, height: int) -> NDArray[np.float64]:
    """Frames until each point reaches the image border moving straight on (module docstring, ``d_j``).

    Parameters
    ----------
    xy : (n, 2) array_like, pixels (x, y)
    velocity : (n, 2) array_like, pixels per frame
    width, height : int
        The image; its border is ``[-0.5, W - 0.5] x [-0.5, H - 0.5]`` (pixel centres at integers).

    Returns
    -------
    (n,) ndarray, float, frames
        ``inf`` for a point at rest, ``0`` on or past the border.
    """
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    v = np.asarray(velocity, dtype=float).reshape(-1, 2)
    low = np.array([-0.5, -0.5])
    high = np.array([width - 0.5, height - 0.5])
    border = np.where(v > 0, high, low)
    with np.errstate(divide="ignore", invalid="ignore"):
        per_axis = np.where(v != 0, (border - p) / np.where(v != 0, v, 1.0), np.inf)
    out = np.maximum(per_axis.min(axis=1), 0.0) if len(p) else np.zeros(0)
    outside = (p < low).any(axis=1) | (p > high).any(axis=1)
    out[outside] = 0.0
    return out


@dataclass(frozen=True)
class PolicyDecision:
    """What a policy decided on one frame; arrays are parallel over the frame's FOAs.

    Attributes
    ----------
    removed : (n,) ndarray, bool
        The FOAs to remove (always hull vertices; flagged ones for ``every`` and ``persist``).
    flagged : (n,) ndarray, bool
        The vertices the rule flagged at this frame.
    streak : (n,) ndarray, int
        Consecutive analyzed frames (this one included) each FOA has been flagged.
    frames_to_exit : (n,) ndarray, float, analyzed frames
        Predicted frames-to-exit ``T_j`` (module docstring); ``inf`` at rest.
    velocity : (n, 2) ndarray, float, pixels per analyzed frame
    """

    removed: NDArray[np.bool_]
    flagged: NDArray[np.bool_]
    streak: NDArray[np.int64]
    frames_to_exit: NDArray[np.float64]
    velocity: NDArray[np.float64]


class RemovalPolicy:
    """Decide, frame by frame, which flagged vertices to remove (module docstring).

    Parameters
    ----------
    params : RemovalParams
    width, height : int
        Image size, pixels.
    """

    def __init__(self, params: RemovalParams, width: int, height: int) -> None:
        self.params = params
        self.width = int(width)
        self.height = int(height)
        self._history: dict[int, list[NDArray[np.float64]]] = {}
        self._streak: dict[int, int] = {}

    def decide(self, ids: ArrayLike, xy: ArrayLike, flagged: ArrayLike, margin: ArrayLike) -> PolicyDecision:
        """The decision for one analyzed frame.

        Parameters
        ----------
        ids : (n,) array_like, int
            FOA ids (as the tracker reports them).
        xy : (n, 2) array_like, float, pixels
        flagged : (n,) array_like, bool
            The rule's removal flags at this frame (:attr:`Classification.is_removed`).
        margin : (n,) array_like, float
            The rule's margins (:func:`rule_margins`); NaN off the hull.

        Returns
        -------
        PolicyDecision
        """
        p = self.params
        ids_l = np.asarray(ids, dtype=np.int64).reshape(-1).tolist()
        pos = np.asarray(xy, dtype=float).reshape(-1, 2)
        flags = np.asarray(flagged, dtype=bool).reshape(-1)
        m = np.asarray(margin, dtype=float).reshape(-1)
        n = len(ids_l)
        if not (pos.shape[0] == flags.size == m.size == n):
            raise ValueError(f"ids, xy, flagged and margin must describe the same FOAs, got {n}, {pos.shape[0]}, "
                             f"{flags.size} and {m.size}")
        # On the ~10 FOAs of a frame, plain Python floats: the same IEEE operations as the elementwise numpy ones
        # (frames_to_border, column_median), without the cost of a dozen numpy calls on tiny arrays.
        points, flag_list = pos.tolist(), flags.tolist()
        # Histories and streaks of the FOAs still present; the others are gone for good (ids are never reused).
        before, window = self._history, p.velocity_window
        history = {i: [*before.get(i, [])[-window:], points[k]] for k, i in enumerate(ids_l)}
        streak = [self._streak.get(i, 0) + 1 if flag_list[k] else 0 for k, i in enumerate(ids_l)]
        self._history = history
        self._streak = dict(zip(ids_l, streak, strict=True))

        velocity: list[list[float] | None] = []
        for i in ids_l:
            h = history[i]
            steps = len(h) - 1
            v = [(h[-1][0] - h[0][0]) / steps, (h[-1][1] - h[0][1]) / steps] if steps else None
            velocity.append(v if v is not None and math.isfinite(v[0]) and math.isfinite(v[1]) else None)
        known = [v for v in velocity if v is not None]
        fallback = column_median(np.array(known)).tolist() if known else [0.0, 0.0]
        velocity = [fallback if v is None else v for v in velocity]
        high = (self.width - 0.5, self.height - 0.5)
        to_exit = []
        for (x, y), (vx, vy), mk in zip(points, velocity, m.tolist(), strict=True):
            push = 1.0 + p.margin_gain * (max(mk, 0.0) if math.isfinite(mk) else 0.0)
            to_exit.append(_to_border(x, y, vx, vy, high) / push)
        exit_in = np.array(to_exit, dtype=float).reshape(n)
        streaks = np.array(streak, np.int64).reshape(n)

        if p.policy == "every":
            removed = flags.copy()
        elif p.policy == "persist":
            removed = flags & (streaks >= p.persist_frames)
        else:
            vertex = np.isfinite(m)  # the rule's margins exist on the hull vertices only
            removed = vertex & (exit_in <= p.horizon_frames)
            if p.policy == "hybrid":
                removed |= flags & (streaks >= p.refresh_frames)
        return PolicyDecision(removed, flags, streaks, exit_in, np.array(velocity, dtype=float).reshape(n, 2))


def _to_border(x: float, y: float, vx: float, vy: float, high: tuple[float, float]) -> float:
    """:func:`frames_to_border` of one point ``(x, y)`` moving at ``(vx, vy)`` (pixels, pixels per frame), in the
    same float64 operations; ``high`` is ``(W − 0.5, H − 0.5)``."""
    if x < -0.5 or y < -0.5 or x > high[0] or y > high[1]:
        return 0.0
    tx = ((high[0] if vx > 0 else -0.5) - x) / vx if vx != 0 else math.inf
    ty = ((high[1] if vy > 0 else -0.5) - y) / vy if vy != 0 else math.inf
    return max(min(tx, ty), 0.0)


def column_median(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.median(values, axis=0)`` of a non-empty ``(n, k)`` (or ``(n,)``) array without NaN, bit for bit, ~20x
    cheaper on the few rows of a frame (a sort instead of numpy's general partition-and-mean machinery, which also
    imports ``numpy.ma`` on first use)."""
    ordered = np.sort(values, axis=0)
    half = ordered.shape[0] // 2
    return ordered[half] if ordered.shape[0] % 2 else (ordered[half - 1] + ordered[half]) / 2.0
