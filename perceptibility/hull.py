"""Convex hull of the FOA positions: its vertices and its centre (Section IV-A step 1; SPEC §3, §7).

Andrew's monotone chain on the distinct points. Points on an edge (collinear with their neighbours, up to a
relative tolerance ``COLLINEAR_RTOL`` on the sine of the turn angle) are not vertices; of duplicated points only the
lowest index can be one. Fewer than 3 distinct points, or all of them collinear, have no hull: no vertices, and the
hull centre falls back to the mean of the points (SPEC §3, degenerate cases).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from perceptibility.jacobian import as_points

__all__ = ["COLLINEAR_RTOL", "hull_centre", "hull_vertices", "polygon_centre"]

#: Three points are collinear when ``|(a - o) x (b - o)| <= COLLINEAR_RTOL · |a - o| · |b - o|``: points computed on a
#: line in floating point stay collinear, while any turn visible in pixels is kept.
COLLINEAR_RTOL = 1e-9


def hull_vertices(points_px: ArrayLike) -> NDArray[np.intp]:
    """Indices of the convex-hull vertices (Section IV-A step 1).

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y), origin top-left, y down

    Returns
    -------
    (V,) ndarray, int
        Indices into ``points_px``, counter-clockwise as seen on the image (x right, y down; that is a negative
        shoelace area in raw ``(x, y)``), starting from the leftmost vertex (the topmost of those). Empty when
        there are fewer than 3 distinct points or all are collinear; never raises for such input.

    Raises
    ------
    ValueError
        If ``points_px`` is not ``(n, 2)`` or not finite.
    """
    points = as_points(points_px)
    # Sorted by x then y; lexsort is stable, so of duplicates the lowest index comes first and is kept.
    order = np.lexsort((points[:, 1], points[:, 0]))
    ordered = points[order]
    distinct = np.ones(len(order), dtype=bool)
    distinct[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    order = order[distinct]
    if len(order) < 3:
        return np.zeros(0, dtype=np.intp)
    lower = _chain(points, order)
    upper = _chain(points, order[::-1])
    ring = lower[:-1] + upper[:-1]
    if len(ring) < 3:
        return np.zeros(0, dtype=np.intp)
    # The chain turns left in raw (x, y), which is clockwise on screen: reverse it, keeping the start.
    return np.array([ring[0], *ring[:0:-1]], dtype=np.intp)


def hull_centre(points_px: ArrayLike) -> NDArray[np.float64]:
    """Centre of the convex hull: the area-weighted centroid of the hull polygon (SPEC §7's servo target).

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y)

    Returns
    -------
    (2,) ndarray, float, pixels (x, y)
        The polygon centroid; the mean of the points when the hull is degenerate (fewer than 3 distinct points, or
        collinear); ``(NaN, NaN)`` for no points at all.
    """
    points = as_points(points_px)
    return polygon_centre(points, hull_vertices(points))


def polygon_centre(points: NDArray[np.float64], vertices: NDArray[np.intp]) -> NDArray[np.float64]:
    """:func:`hull_centre` for hull ``vertices`` already found by :func:`hull_vertices` (spares a second hull).

    Parameters
    ----------
    points : (n, 2) ndarray, float, pixels (x, y)
    vertices : (V,) ndarray, int
        Indices of the hull vertices in polygon order; empty for a degenerate hull.
    """
    if len(points) == 0:
        return np.full(2, np.nan)
    if len(vertices) == 0:
        return points.mean(axis=0)
    # Shoelace centroid relative to one vertex, which keeps the cross products small.
    origin = points[vertices[0]]
    x, y = (points[vertices] - origin).T
    x_next, y_next = np.roll(x, -1), np.roll(y, -1)
    cross = x * y_next - x_next * y
    centroid = np.array([np.sum((x + x_next) * cross), np.sum((y + y_next) * cross)]) / (3.0 * np.sum(cross))
    return origin + centroid


def _chain(points: NDArray[np.float64], order: NDArray[np.intp]) -> list[int]:
    """One monotone chain over ``order``: keep only strict left turns (raw ``(x, y)``)."""
    chain: list[int] = []
    for i in order:
        while len(chain) >= 2 and not _turns_left(points[chain[-2]], points[chain[-1]], points[i]):
            chain.pop()
        chain.append(int(i))
    return chain


def _turns_left(o: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    oa, ob = a - o, b - o
    cross = oa[0] * ob[1] - oa[1] * ob[0]
    return bool(cross > COLLINEAR_RTOL * np.hypot(*oa) * np.hypot(*ob))
