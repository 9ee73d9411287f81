"""Minimum-cost one-to-one assignment and pairwise distances for the tracker's matching (design §5).

The tracker matches about ten FOAs to a few dozen candidates every frame. ``scipy.optimize.linear_sum_assignment``
solves that in microseconds, but importing ``scipy.optimize`` costs ~0.75 s of every ``pgv analyze`` and of every
batch worker, several times the analysis of a short clip. This module solves the same problem with numpy alone.

:func:`linear_sum_assignment` is the shortest augmenting path algorithm for the rectangular assignment problem
(Crouse 2016, pp. 1685–1686), one row at a time, each Dijkstra step vectorized over the columns not yet reached. It
makes the same choices as SciPy's implementation of that algorithm (the same column order, the same tie rule, the same
dual updates, in the same floating-point operations), so it returns the same pairs, ties included;
``tests/test_assignment.py`` checks that against SciPy on random and tied matrices. Where pgv's C extension was
built, the same algorithm runs compiled (:mod:`pgv.perceptibility.kernels`), a port of SciPy's loop, held to SciPy by
the same tests. :func:`euclidean_distances` is
``scipy.spatial.distance.cdist(a, b)`` (Euclidean), summing the squared differences in the same order.

References
----------
Crouse, "On implementing 2D rectangular assignment algorithms", IEEE Transactions on Aerospace and Electronic
Systems 52(4), 2016, pp. 1679–1696.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.perceptibility import kernels

__all__ = ["euclidean_distances", "linear_sum_assignment"]


def euclidean_distances(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Euclidean distance of every row of ``a`` to every row of ``b``.

    Parameters
    ----------
    a : (n, d) array_like
    b : (m, d) array_like

    Returns
    -------
    (n, m) ndarray, float64
        ``sqrt(Σ_k (a_ik − b_jk)²)``, the squares added in order of ``k`` in float64 (as ``cdist`` does).
    """
    # Column by column: numpy is slow on a short trailing axis, and this adds the squares in cdist's order.
    a_columns = np.asarray(a, dtype=np.float64).T[:, :, None]
    b_columns = np.asarray(b, dtype=np.float64).T[:, None, :]
    total = a_columns[0] - b_columns[0]
    total *= total
    for k in range(1, a_columns.shape[0]):
        difference = a_columns[k] - b_columns[k]
        difference *= difference
        total += difference
    return np.sqrt(total, out=total)


def linear_sum_assignment(cost: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Rows and columns of the one-to-one assignment of least total cost (module docstring).

    Parameters
    ----------
    cost : (n, m) array_like, float
        Cost of assigning row ``i`` to column ``j``; finite or ``+inf`` (a forbidden pair).

    Returns
    -------
    rows, cols : (min(n, m),) ndarray, intp
        Row ``rows[k]`` is assigned to column ``cols[k]``; ``rows`` increasing.

    Raises
    ------
    ValueError
        If ``cost`` is not 2-D, holds NaN or −inf, or allows no complete assignment.
    """
    matrix = np.asarray(cost, dtype=np.float64)
    if matrix.ndim != 2:
        raise ValueError(f"cost must be a 2-D matrix, got shape {matrix.shape}")
    n_rows, n_cols = matrix.shape
    if n_rows == 0 or n_cols == 0:
        return np.empty(0, np.intp), np.empty(0, np.intp)
    transpose = n_cols < n_rows  # the algorithm assigns every row: it needs at least as many columns
    work = np.array(matrix.T if transpose else matrix, dtype=np.float64, order="C")
    smallest = work.min()  # NaN if any is
    if np.isnan(smallest) or smallest == -np.inf:
        raise ValueError("cost must not contain NaN or -inf")
    native = kernels.compiled
    if native is not None:  # the same algorithm compiled (pgv.perceptibility.kernels)
        found = np.empty(work.shape[0], np.int64)
        native.assignment(work, work.shape[0], work.shape[1], found)
        col4row = found.astype(np.intp, copy=False)
    else:
        with np.errstate(invalid="ignore"):  # inf − inf in the reduced costs of forbidden pairs: NaN, never chosen
            col4row = _solve(work)
    if not transpose:
        return np.arange(work.shape[0], dtype=np.intp), col4row
    order = np.argsort(col4row, kind="stable")
    return col4row[order], order.astype(np.intp)


def _solve(cost: NDArray[np.float64]) -> NDArray[np.intp]:
    """Column of each row of a wide (rows <= columns) cost matrix, by shortest augmenting paths.

    While no dual variable of a column has moved, a row whose cheapest column is still free takes it in the first
    step of its search (the search scans the columns from the last, and among equally cheap columns takes the last
    free one it meets: the free one of lowest index), and its duals become ``u = that cost``, ``v`` unchanged (0).
    Those rows are settled here in plain Python, the same choices and the same values; from the first row whose
    cheapest columns are all taken on, every row runs the whole search.
    """
    n_rows, n_cols = cost.shape
    u = np.zeros(n_rows)
    v = np.zeros(n_cols)
    path = np.full(n_cols, -1, np.intp)
    col4row = np.full(n_rows, -1, np.intp)
    row4col = np.full(n_cols, -1, np.intp)
    lowest = cost.min(axis=1)
    cheapest = cost.argmin(axis=1).tolist()  # each row's first cheapest column, the one it prefers when free
    finite = np.isfinite(lowest).tolist()
    taken: set[int] = set()
    first = n_rows
    for row in range(n_rows):
        j = cheapest[row] if finite[row] else -1  # (a row of forbidden pairs only: the search says it is infeasible)
        if j in taken:  # its other cheapest columns, in increasing order
            j = next((c for c in np.flatnonzero(cost[row] == lowest[row]).tolist() if c not in taken), -1)
        if j < 0:
            first = row
            break
        taken.add(j)
        col4row[row] = j
        row4col[j] = row
    u[:first] = 0.0 + lowest[:first]  # as 0 + cost in the search (a −0 cost gives +0)
    for current in range(first, n_rows):
        _augment(cost, current, u, v, path, col4row, row4col)
    return col4row


def _augment(
    cost: NDArray[np.float64],
    current: int,
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    path: NDArray[np.intp],
    col4row: NDArray[np.intp],
    row4col: NDArray[np.intp],
) -> None:
    """Assign row ``current``: Dijkstra over the reduced costs to a free column, then the duals and the path.

    The search scans the columns not reached yet in an order of its own (from the last column; a reached column
    swaps places with the last one of the order and leaves it), which decides ties: it moves to the first column at
    the lowest distance in that order, or to the last such column that is still free (a new sink). Here every step
    works on whole rows, the reached columns masked, and ``rank`` keeps each column's place in that order.
    """
    n_rows, n_cols = cost.shape
    shortest = np.full(n_cols, np.inf)
    rows_seen = np.zeros(n_rows, bool)
    cols_seen = np.zeros(n_cols, bool)
    order = list(range(n_cols - 1, -1, -1))  # the scan order of the columns not reached yet
    rank = list(order)  # rank[j]: place of column j in ``order`` (at first n − 1 − j, as order[j] is)
    free_cols = row4col == -1
    i, min_value, sink = current, 0.0, -1
    while sink < 0:
        rows_seen[i] = True
        reduced = min_value + cost[i] - u[i] - v
        better = reduced < shortest
        better &= ~cols_seen
        np.copyto(path, i, where=better)
        np.copyto(shortest, reduced, where=better)
        values = np.where(cols_seen, np.inf, shortest)
        lowest = values.min()
        if lowest == np.inf:
            raise ValueError("cost matrix is infeasible: no complete assignment of finite cost")
        at_lowest = values == lowest
        at_lowest &= ~cols_seen
        tied = np.flatnonzero(at_lowest).tolist()
        if len(tied) == 1:
            j = tied[0]
        else:
            free = [c for c in tied if free_cols[c]]
            j = max(free, key=rank.__getitem__) if free else min(tied, key=rank.__getitem__)
        min_value = float(lowest)
        if row4col[j] == -1:
            sink = j
        else:
            i = int(row4col[j])
        cols_seen[j] = True
        place, last = rank[j], order[-1]  # j leaves the order; the last column takes its place
        order[place], rank[last] = last, place
        order.pop()
    u[current] += min_value
    others = rows_seen.copy()
    others[current] = False
    u[others] += min_value - shortest[col4row[others]]
    v[cols_seen] -= min_value - shortest[cols_seen]
    j = sink
    while True:  # augment along the path back to the current row
        i = int(path[j])
        row4col[j] = i
        col4row[i], j = j, int(col4row[i])
        if i == current:
            break
