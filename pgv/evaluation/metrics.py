"""Accuracy of a run against a synthetic dive's truth: tracking drift and FOAs on the target (design §10).

Pure functions over arrays. The truth gives, per frame ``t``, the homography ``H_t`` from reef-plane
coordinates (metres) to image pixels and the target region's outline in pixels.

**k-frame drift** (the analyzer's acceptance measure): for each FOA row at frame ``t`` whose id was also
reported at ``t − k``, back-project the position at ``t − k`` to the reef plane with ``H_{t−k}``, reproject it
with ``H_t``, and compare with the position reported at ``t``. A tracker that follows physical points has
zero drift whatever the camera does.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["apply_homography", "lagged_drift", "points_in_polygon", "track_error"]


def apply_homography(H: NDArray[np.float64], points: ArrayLike) -> NDArray[np.float64]:
    """Apply ``H`` to points, batched.

    Parameters
    ----------
    H : (3, 3) or (N, 3, 3) ndarray
        One homography, or one per point.
    points : (N, 2) array_like
        Points to map (units of H's domain).

    Returns
    -------
    (N, 2) ndarray, float
        Mapped points; NaN where the point maps to infinity.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    ph = np.concatenate([p, np.ones((p.shape[0], 1))], axis=1)
    Hs = np.broadcast_to(np.asarray(H, dtype=float), (p.shape[0], 3, 3))
    q = np.einsum("nij,nj->ni", Hs, ph)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = q[:, :2] / q[:, 2:3]
    out[~np.isfinite(out).all(axis=1)] = np.nan
    return out


def lagged_drift(
    frames: ArrayLike, ids: ArrayLike, xy: ArrayLike, homographies: NDArray[np.float64], lag: int = 10
) -> NDArray[np.float64]:
    """k-frame drift of every FOA row that has a partner ``lag`` frames earlier (see module docstring).

    Parameters
    ----------
    frames : (N,) array_like of int
        Frame index of each FOA row.
    ids : (N,) array_like of int
        FOA id of each row.
    xy : (N, 2) array_like, float, pixels (x, y)
        Reported positions.
    homographies : (F, 3, 3) ndarray
        Plane (metres) -> image (pixels) homography of every frame of the video, indexed by frame.
    lag : int
        ``k`` in frames.

    Returns
    -------
    (M,) ndarray, float, pixels
        Euclidean drift of each row that had a partner; empty if none did.
    """
    frames = np.asarray(frames, dtype=np.int64)
    ids = np.asarray(ids, dtype=np.int64)
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if frames.size == 0:
        return np.empty(0)
    key = frames * (ids.max() + 1) + ids
    order = np.argsort(key)
    earlier_key = (frames - lag) * (ids.max() + 1) + ids
    pos = np.searchsorted(key[order], earlier_key)
    pos = np.clip(pos, 0, key.size - 1)
    has = (key[order][pos] == earlier_key) & (frames - lag >= 0)
    now = np.flatnonzero(has)
    then = order[pos[has]]
    plane = apply_homography(np.linalg.inv(homographies[frames[then]]), xy[then])
    predicted = apply_homography(homographies[frames[now]], plane)
    return np.linalg.norm(predicted - xy[now], axis=1)


def track_error(
    frames: ArrayLike, ids: ArrayLike, xy: ArrayLike, homographies: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Whole-track error: each row against the first position of its id, carried by the truth to its frame.

    Same inputs as :func:`lagged_drift`; returns one error (pixels) per row (0 for each id's first row).
    """
    frames = np.asarray(frames, dtype=np.int64)
    ids = np.asarray(ids, dtype=np.int64)
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if frames.size == 0:
        return np.empty(0)
    order = np.lexsort((frames, ids))
    first = np.empty(frames.size, dtype=np.int64)
    sorted_ids = ids[order]
    starts = np.r_[0, np.flatnonzero(np.diff(sorted_ids)) + 1]
    counts = np.diff(np.r_[starts, sorted_ids.size])
    first[order] = np.repeat(order[starts], counts)
    plane = apply_homography(np.linalg.inv(homographies[frames[first]]), xy[first])
    predicted = apply_homography(homographies[frames], plane)
    return np.linalg.norm(predicted - xy, axis=1)


def points_in_polygon(points: ArrayLike, polygon: ArrayLike) -> NDArray[np.bool_]:
    """Whether each point lies inside (or on) a simple polygon, by the even–odd rule.

    Parameters
    ----------
    points : (N, 2) array_like, pixels (x, y)
    polygon : (V, 2) array_like, pixels (x, y); fewer than 3 vertices contain nothing.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    poly = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if poly.shape[0] < 3:
        return np.zeros(p.shape[0], dtype=bool)
    x, y = p[:, 0:1], p[:, 1:2]
    x1, y1 = poly[:, 0], poly[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    crosses = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    inside = np.count_nonzero(crosses & (x < x_at), axis=1) % 2 == 1
    # Points on an edge count as inside (the polygon is clipped to the image, so edges matter).
    d = _distance_to_edges(p, poly)
    return inside | (d <= 1e-9)


def _distance_to_edges(p: NDArray[np.float64], poly: NDArray[np.float64]) -> NDArray[np.float64]:
    a = poly[None, :, :]
    b = np.roll(poly, -1, axis=0)[None, :, :]
    ab = b - a
    ap = p[:, None, :] - a
    denom = np.maximum(np.einsum("...k,...k->...", ab, ab), 1e-300)
    t = np.clip(np.einsum("...k,...k->...", ap, ab) / denom, 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.min(np.linalg.norm(p[:, None, :] - closest, axis=2), axis=1)
