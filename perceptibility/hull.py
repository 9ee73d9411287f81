"""Convex hull of the FOA positions: its vertices and its centre (Section IV-A step 1; design §3, §7).

Andrew's monotone chain on the distinct points. Points on an edge (collinear with their neighbours, up to a
relative tolerance ``COLLINEAR_RTOL`` on the sine of the turn angle) are not vertices; of duplicated points only the
lowest index can be one. Fewer than 3 distinct points, or all of them collinear, have no hull: no vertices, and the
hull centre falls back to the mean of the points (design §3, degenerate cases).

The chain runs on plain Python floats (it is called on every frame, on about ten points). Its turn test is the
float64 arithmetic of ``(a - o) x (b - o) > COLLINEAR_RTOL · |a - o| · |b - o|``, with the lengths from numpy's
``hypot`` (an elementwise libm call, the same for an array as for one pair of floats). ``math.hypot`` would be
faster but is a different algorithm that differs from it in the last bit now and then, which could flip a
near-collinear decision. Where pgv's compiled loops were built (:mod:`pgv.perceptibility.kernels`), the same
algorithm and float64 operations run compiled (``perceptibility/csrc/hull.c``), with the same vertices and centre to
the bit; the Python chain is the reference the tests hold it to.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.perceptibility import kernels
from pgv.perceptibility.jacobian import as_points

__all__ = ["COLLINEAR_RTOL", "hull_centre", "hull_vertices", "hull_vertices_and_centre", "polygon_centre"]

#: Three points are collinear when ``|(a - o) x (b - o)| <= COLLINEAR_RTOL · |a - o| · |b - o|``: points computed on a
#: line in floating point stay collinear, while any turn visible in pixels is kept.
COLLINEAR_RTOL = 1e-9

#: Up to this many points the lengths ``|a - o|`` of all pairs are computed at once (an ``n x n`` matrix); beyond,
#: each length is computed when the chain needs it.
_PAIRWISE_MAX = 256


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
    return _vertices(points) if kernels.compiled is None or len(points) == 0 else _compiled(points)[0]


def hull_centre(points_px: ArrayLike) -> NDArray[np.float64]:
    """Centre of the convex hull: the area-weighted centroid of the hull polygon (design §7's servo target).

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y)

    Returns
    -------
    (2,) ndarray, float, pixels (x, y)
        The polygon centroid; the mean of the points when the hull is degenerate (fewer than 3 distinct points, or
        collinear); ``(NaN, NaN)`` for no points at all.

    Raises
    ------
    ValueError
        As :func:`hull_vertices`.
    """
    return hull_vertices_and_centre(points_px)[1]


def hull_vertices_and_centre(points_px: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """:func:`hull_vertices` and :func:`hull_centre` together, from one hull.

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y)

    Returns
    -------
    vertices : (V,) ndarray, int
        As :func:`hull_vertices`.
    centre : (2,) ndarray, float, pixels (x, y)
        As :func:`hull_centre`.

    Raises
    ------
    ValueError
        As :func:`hull_vertices`.
    """
    points = as_points(points_px)
    if kernels.compiled is None or len(points) == 0:
        vertices = _vertices(points)
        return vertices, polygon_centre(points, vertices)
    return _compiled(points)


def polygon_centre(points: NDArray[np.float64], vertices: NDArray[np.intp]) -> NDArray[np.float64]:
    """:func:`hull_centre` for hull ``vertices`` already found by :func:`hull_vertices` (spares a second hull).

    Parameters
    ----------
    points : (n, 2) ndarray, float, pixels (x, y)
    vertices : (V,) ndarray, int
        Indices of the hull vertices in polygon order; empty for a degenerate hull.

    Returns
    -------
    (2,) ndarray, float, pixels (x, y)
        As :func:`hull_centre`.
    """
    if len(points) == 0:
        return np.full(2, np.nan)
    if len(vertices) == 0:
        return points.mean(axis=0)
    # Shoelace centroid relative to one vertex, which keeps the cross products small. Elementwise float arithmetic
    # on Python floats (the same IEEE operations as on float64 arrays), the three sums by numpy's pairwise sum.
    polygon = points[vertices].tolist()
    ox, oy = polygon[0]
    x = [px - ox for px, _ in polygon]
    y = [py - oy for _, py in polygon]
    x_next, y_next = x[1:] + x[:1], y[1:] + y[:1]
    cross = [xi * yn - xn * yi for xi, yi, xn, yn in zip(x, y, x_next, y_next, strict=True)]
    sum_x = np.array([(xi + xn) * c for xi, xn, c in zip(x, x_next, cross, strict=True)]).sum()
    sum_y = np.array([(yi + yn) * c for yi, yn, c in zip(y, y_next, cross, strict=True)]).sum()
    area3 = 3.0 * np.array(cross).sum()  # 3 x (twice the signed area)
    return np.array([ox + sum_x / area3, oy + sum_y / area3])


def _compiled(points: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """:func:`hull_vertices_and_centre` of validated, non-empty ``(n, 2)`` points by the compiled loops
    (``csrc/hull.c``: this module's algorithm and float64 operations, the same vertices and centre to the bit)."""
    points = np.ascontiguousarray(points)
    found, centre = np.empty(len(points), np.int64), np.empty(2)
    n_vertices = kernels.compiled.hull(points, len(points), COLLINEAR_RTOL, found, centre)  # type: ignore[union-attr]
    if n_vertices == 0:
        return np.zeros(0, dtype=np.intp), points.mean(axis=0)
    return found[:n_vertices].astype(np.intp), centre


def _vertices(points: NDArray[np.float64]) -> NDArray[np.intp]:
    """:func:`hull_vertices` of already validated ``(n, 2)`` float points."""
    x, y = points[:, 0].tolist(), points[:, 1].tolist()
    # Sorted by x then y, ties by index (a stable sort, as np.lexsort): of duplicates the lowest index comes first
    # and is kept. Equal floats (0.0 and -0.0 included) are duplicates, as for numpy's comparisons.
    order = [i for _, _, i in sorted(zip(x, y, range(len(x)), strict=True))]
    distinct: list[int] = order[:1]
    for i in order[1:]:
        last = distinct[-1]
        if x[i] != x[last] or y[i] != y[last]:
            distinct.append(i)
    if len(distinct) < 3:
        return np.zeros(0, dtype=np.intp)
    norms = _pair_norms(points) if len(points) <= _PAIRWISE_MAX else _LazyNorms(x, y)
    lower = _chain(x, y, distinct, norms)
    upper = _chain(x, y, distinct[::-1], norms)
    ring = lower[:-1] + upper[:-1]
    if len(ring) < 3:
        return np.zeros(0, dtype=np.intp)
    # The chain turns left in raw (x, y), which is clockwise on screen: reverse it, keeping the start.
    return np.array([ring[0], *ring[:0:-1]], dtype=np.intp)


def _pair_norms(points: NDArray[np.float64]) -> list[list[float]]:
    """``norms[o][a] = |a - o|`` (pixels) for all pairs of ``points`` ``(n, 2)``, by numpy's hypot."""
    x, y = points[:, 0], points[:, 1]
    # Entry [o, a] is (x[a] - x[o], y[a] - y[o]): the same float64 subtractions as the chain's a - o.
    return np.hypot(x - x[:, None], y - y[:, None]).tolist()


class _LazyNorms:
    """``norms[o][a] = |a - o|`` as :func:`_pair_norms`, each length computed when asked (no ``n x n`` matrix)."""

    __slots__ = ("_x", "_y")

    def __init__(self, x: list[float], y: list[float]) -> None:
        self._x, self._y = x, y

    def __getitem__(self, o: int) -> _LazyRow:
        return _LazyRow(self._x, self._y, o)


class _LazyRow:
    """``row[a] = |a - o|`` for one origin ``o``, by numpy's hypot of the two float differences."""

    __slots__ = ("_o", "_x", "_y")

    def __init__(self, x: list[float], y: list[float], o: int) -> None:
        self._x, self._y, self._o = x, y, o

    def __getitem__(self, a: int) -> float:
        x, y, o = self._x, self._y, self._o
        return float(np.hypot(x[a] - x[o], y[a] - y[o]))


def _chain(
    x: list[float], y: list[float], order: Sequence[int], norms: Sequence[Sequence[float]] | _LazyNorms
) -> list[int]:
    """One monotone chain over ``order``: keep only strict left turns (raw ``(x, y)``).

    Parameters
    ----------
    x, y : list of float, pixels
        The points.
    order : sequence of int
        Indices of the distinct points, sorted (or reverse sorted) by ``(x, y)``.
    norms : ``norms[o][a]`` = ``|a - o|``, pixels (:func:`_pair_norms` or :class:`_LazyNorms`).

    Returns
    -------
    list of int
        Indices of the chain, in order.
    """
    chain: list[int] = []
    for b in order:
        xb, yb = x[b], y[b]
        while len(chain) >= 2:
            o, a = chain[-2], chain[-1]
            xo, yo = x[o], y[o]
            # Turns left: (a - o) x (b - o) > COLLINEAR_RTOL · |a - o| · |b - o|.
            cross = (x[a] - xo) * (yb - yo) - (y[a] - yo) * (xb - xo)
            row = norms[o]
            if cross > COLLINEAR_RTOL * row[a] * row[b]:
                break
            chain.pop()
        chain.append(b)
    return chain
