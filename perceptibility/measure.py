"""Motion perceptibility ω of point features, leave-one-out and greedy selection (paper Section III, Eq. 4, Eq. 5).

For a stacked Jacobian ``J`` with ``k`` rows (2 per point) and ``m`` columns (the task space, see
:data:`pgv.perceptibility.jacobian.TASKS`), Sharma & Hutchinson's motion perceptibility is (design §3)::

    k > m:  ω = sqrt(det(JᵀJ))        k < m:  ω = sqrt(det(JJᵀ))        k = m:  ω = |det J|

All three are the product of the ``min(k, m)`` singular values of ``J``, which is how ω is computed here: an SVD
of ``J`` itself never squares its condition number, unlike ``det(JᵀJ)``.

* **Rank rule**: ``J`` is rank-deficient, and ω = 0, when ``σ_min <= RANK_RTOL · σ_max`` (a relative tolerance, so
  the rule does not depend on the units of the columns). An empty ``J`` (no points) also has ω = 0: nothing is
  perceived, although the empty product of singular values would be 1.
* **Monotonicity**: removing a point never increases ω while the remaining set still has ``k - 2 >= m`` rows
  (``det(A - JⱼᵀJⱼ) = det(A)·det(I₂ - Jⱼ A⁻¹ Jⱼᵀ)`` with the last factor in [0, 1]). Across the ``k < m`` regime
  ω counts a different number of singular values, with different units, so no such order holds there.

Fast paths (``method="fast"``) use the determinant lemma instead of recomputing every determinant; the naive
path (``method="naive"``) recomputes from scratch and is the reference the tests compare against. Both give the
same values to about 1e-12 relative, and the same greedy selections:

* Leave-one-out with ``k - 2 >= m`` rows left: from one thin SVD ``J = U Σ Vᵀ``,
  ``ω₋ⱼ = ω · sqrt(det(I₂ - Uⱼ Uⱼᵀ))`` with ``Uⱼ`` point j's two rows of ``U``; this is
  ``det(A - JⱼᵀJⱼ) = det(A)·det(I₂ - Jⱼ A⁻¹ Jⱼᵀ)`` with ``A = JᵀJ``, without ever forming ``A``.
* Leave-one-out with ``k - 2 < m`` (and ``k <= m``): with the Gram matrix ``G = JJᵀ = U Σ² Uᵀ``, the
  principal-submatrix identity ``det(G without point j) = det(G)·det((G⁻¹)ⱼⱼ)`` gives
  ``ω₋ⱼ = ω · sqrt(det(Pⱼ Pⱼᵀ))`` with ``Pⱼ`` point j's two rows of ``U Σ⁻¹``.
* Greedy step with ``s >= m`` rows selected (SVD ``J_S = U Σ Vᵀ``): ``det(A + JcᵀJc) = det(A)·det(I₂ + Jc A⁻¹ Jcᵀ)``,
  i.e. ``ω(S ∪ c) = ω(S) · sqrt(det(I₂ + Wc Wcᵀ))`` with ``Wc = Jc V Σ⁻¹``.
* Greedy step with ``s + 2 <= m``: the Schur complement of the Gram matrix,
  ``ω(S ∪ c) = ω(S) · ω(Jc (I - V Vᵀ))``, ``V Vᵀ`` the projector on the row space of ``J_S``.

Where the update would be inaccurate the fast path falls back to the naive one, entry by entry: when the base
set is ill-conditioned (``σ_min / σ_max < FAST_RCOND``), when a factor suffers cancellation (below
``FAST_MIN_FACTOR``), and in the transitions no identity covers (the empty set; ``s < m < s + 2``, only for odd
``m``).

Cost
----
The paper's cost model for the greedy selection of Eq. 4 is ``FPO ≈ n[p(4k + 3) + p(p!)]`` (Eq. 5; ``n``
candidates, ``k`` selected, ``p = m`` columns), its ``p!`` term being a determinant by cofactor expansion. Here a
determinant costs ``O(m³)``, and with ``K`` points selected from ``n``:

* naive leave-one-out: ``O(n² m²)`` (n SVDs of ``(2n - 2) x m``); fast: ``O(n m²)`` (one SVD, a 2 x 2 determinant
  per point), vectorized over all points at once;
* naive greedy: ``O(K² n m²)`` (each step an SVD per candidate of the stacked ``(s + 2) x m`` matrix); fast:
  ``O(K (n + K) m²)`` (per step one SVD of the selected rows and a 2 x 2 determinant per candidate).

References
----------
R. Sharma and S. Hutchinson, "Motion perceptibility and its application to active vision-based servo control",
IEEE Trans. Robotics and Automation 13(4), 1997. Paper Section III (ω), Section IV (Eq. 4, Eq. 5).
"""

from __future__ import annotations

import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.perceptibility.camera import Camera
from pgv.perceptibility.jacobian import interaction_matrix

__all__ = [
    "FAST_MIN_FACTOR",
    "FAST_RCOND",
    "METHODS",
    "RANK_RTOL",
    "TIE_RTOL",
    "greedy_select",
    "individual_from_jacobian",
    "individual_perceptibility",
    "leave_one_out",
    "leave_one_out_from_jacobian",
    "overall_from_jacobian",
    "overall_perceptibility",
    "perceptibility",
]

#: ``J`` is rank-deficient (ω = 0) when ``σ_min <= RANK_RTOL · σ_max``. Well above the rounding of an exactly
#: rank-deficient stack (about ``sqrt(k) · 1e-16``), far below any conditioning met with real image points.
RANK_RTOL = 1e-12

#: The fast updates need the base set's ``σ_min / σ_max`` above this; otherwise the naive path is used.
#: Together with ``FAST_MIN_FACTOR`` it keeps every fast result nonzero exactly where the naive one is.
FAST_RCOND = 1e-8

#: A leave-one-out factor ``ω₋ⱼ² / ω²`` (or a greedy Schur factor relative to the candidate's own ω²) below this
#: has lost digits to cancellation; that entry is recomputed naively.
FAST_MIN_FACTOR = 1e-4

#: Greedy candidates within this relative distance of the best ω are tied; the lowest index wins (Eq. 4).
TIE_RTOL = 1e-9

#: Ways to compute leave-one-out and greedy selection.
METHODS = ("fast", "naive")


def perceptibility(J: ArrayLike) -> float:
    """Motion perceptibility ω of a stacked Jacobian (paper Section III).

    Parameters
    ----------
    J : (k, m) array_like
        Stacked interaction matrix, e.g. from :func:`pgv.perceptibility.jacobian.interaction_matrix`.

    Returns
    -------
    float
        ``sqrt(det(JᵀJ))`` for k > m, ``sqrt(det(JJᵀ))`` for k < m, ``|det J|`` for k = m: the product of the
        singular values. 0 for an empty or rank-deficient ``J`` (``σ_min <= RANK_RTOL · σ_max``).
        Units: those of ``min(k, m)`` singular values, e.g. px²/rad² for ``rot2`` with two or more points.

    Raises
    ------
    ValueError
        If ``J`` is not 2-D or not finite.
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2:
        raise ValueError(f"J must be a 2-D (k, m) array, got shape {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ValueError("J must be finite, got NaN or infinite entries")
    return float(_omega(J))


def individual_perceptibility(
    points_px: ArrayLike, camera: Camera, task: str = "rot2", depths: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Individual perceptibility of each point: ω of its own 2 x m block (design §3).

    Under ``rot2`` this is ``f² + u² + v²`` (``fx·fy·(1 + x² + y²)`` in normalized coordinates; Eq. 3).

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y)
    camera : Camera
    task : {"rot2", "yaw", "full6"}
    depths : (n,) array_like, metres, optional; required by ``full6``.

    Returns
    -------
    (n,) ndarray, float
    """
    return individual_from_jacobian(interaction_matrix(points_px, camera, task, depths))


def overall_perceptibility(
    points_px: ArrayLike, camera: Camera, task: str = "rot2", depths: ArrayLike | None = None
) -> float:
    """Overall perceptibility: ω of all points stacked (design §3); parameters as :func:`individual_perceptibility`."""
    return overall_from_jacobian(interaction_matrix(points_px, camera, task, depths))


def leave_one_out(
    points_px: ArrayLike,
    camera: Camera,
    indices: ArrayLike | None = None,
    task: str = "rot2",
    depths: ArrayLike | None = None,
    method: str = "fast",
) -> NDArray[np.float64]:
    """Perceptibility of the set without each listed point, ``ω₋ⱼ`` (Section IV-A steps 1-2).

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y)
    camera : Camera
    indices : (p,) array_like of int, optional
        Points to leave out, one at a time (e.g. the hull vertices); default all ``n``.
    task : {"rot2", "yaw", "full6"}
    depths : (n,) array_like, metres, optional; required by ``full6``.
    method : {"fast", "naive"}
        ``fast``: determinant-lemma updates in ``O(n m²)`` (module docstring); ``naive``: recompute each ω.

    Returns
    -------
    (p,) ndarray, float
        ``ω₋ⱼ`` for each ``j`` in ``indices``, in that order. 0 when a single point is left out of a set of one.

    Raises
    ------
    ValueError
        For an index outside ``[0, n)``, an unknown method, or the errors of ``interaction_matrix``.
    """
    _check_method(method)
    return leave_one_out_from_jacobian(interaction_matrix(points_px, camera, task, depths), indices, method)


# --- the same measures from a stacked Jacobian already built (one interaction matrix for all three) ---------------


def individual_from_jacobian(J: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`individual_perceptibility` from the points' stacked interaction matrix.

    Parameters
    ----------
    J : (2n, m) ndarray, float
        From :func:`pgv.perceptibility.jacobian.interaction_matrix` (rows interleaved point by point); not validated
        again.

    Returns
    -------
    (n,) ndarray, float
        ω of each point's 2 x m block, the same numbers as :func:`individual_perceptibility`.
    """
    return _omega(_point_blocks(J))


def overall_from_jacobian(J: NDArray[np.float64]) -> float:
    """:func:`overall_perceptibility` from the stacked interaction matrix ``J`` ``(2n, m)`` (not validated again)."""
    return float(_omega(J))


def leave_one_out_from_jacobian(
    J: NDArray[np.float64], indices: ArrayLike | None = None, method: str = "fast"
) -> NDArray[np.float64]:
    """:func:`leave_one_out` from the stacked interaction matrix.

    Parameters
    ----------
    J : (2n, m) ndarray, float
        From :func:`pgv.perceptibility.jacobian.interaction_matrix`; not validated again.
    indices : (p,) array_like of int, optional
        Points to leave out, one at a time; default all ``n``.
    method : {"fast", "naive"}
        As :func:`leave_one_out`.

    Returns
    -------
    (p,) ndarray, float
        ``ω₋ⱼ`` for each ``j`` in ``indices``, the same numbers as :func:`leave_one_out`.

    Raises
    ------
    ValueError
        For an index outside ``[0, n)`` or an unknown method.
    """
    _check_method(method)
    idx = _as_indices(indices, len(J) // 2)
    if method == "naive":
        return _loo_naive(J, idx)
    return _loo_fast(J, idx)


def greedy_select(
    points_px: ArrayLike,
    camera: Camera,
    k: int,
    task: str = "rot2",
    depths: ArrayLike | None = None,
    method: str = "fast",
) -> NDArray[np.intp]:
    """Greedy selection of ``k`` points maximizing ω of the stacked set at every step (Eq. 4).

    Starting from the empty set, each step adds the candidate ``j`` maximizing ``ω(S ∪ {j})`` (the cases
    ``k + 1 > m``, ``< m``, ``= m`` of Eq. 4 are those of :func:`perceptibility`). Candidates within ``TIE_RTOL``
    of the best are tied and the lowest index wins, so ``fast`` and ``naive`` select the same points.

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y)
        The candidates.
    camera : Camera
    k : int
        Number of points to select, ``0 <= k <= n``.
    task : {"rot2", "yaw", "full6"}
    depths : (n,) array_like, metres, optional; required by ``full6``.
    method : {"fast", "naive"}
        ``fast``: rank-2 determinant updates, ``O(k (n + k) m²)``; ``naive``: ``O(k² n m²)`` (Eq. 5 discusses
        the cost the paper assumed).

    Returns
    -------
    (k,) ndarray, int
        Indices into ``points_px`` in selection order.

    Raises
    ------
    ValueError
        If ``k`` is not an integer in ``[0, n]``, for an unknown method, or the errors of ``interaction_matrix``.
    """
    _check_method(method)
    blocks = _point_blocks(interaction_matrix(points_px, camera, task, depths))
    n = len(blocks)
    if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not 0 <= k <= n:
        raise ValueError(f"k must be an integer in [0, {n}] (the number of points to select), got {k!r}")
    values_of = _greedy_values_naive if method == "naive" else _greedy_values_fast
    selected: list[int] = []
    available = np.ones(n, dtype=bool)
    for _ in range(k):
        candidates = np.flatnonzero(available)
        values = values_of(blocks[selected].reshape(-1, blocks.shape[2]), blocks[candidates])
        best = int(candidates[_first_best(values)])
        selected.append(best)
        available[best] = False
    return np.array(selected, dtype=np.intp)


def _omega(J: NDArray[np.float64]) -> NDArray[np.float64]:
    """Product of singular values with the rank rule, over a stack ``(..., k, m)`` -> ``(...)``."""
    k, m = J.shape[-2:]
    if k == 0 or m == 0:
        return np.zeros(J.shape[:-2])
    s = np.linalg.svd(J, compute_uv=False)
    return np.where(s[..., -1] > RANK_RTOL * s[..., 0], s.prod(axis=-1), 0.0)


def _point_blocks(J: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(2n, m)`` stacked Jacobian -> ``(n, 2, m)``, one block per point."""
    return J.reshape(-1, 2, J.shape[1])


def _thin_svd(J: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None:
    """Thin SVD ``J = U diag(s) Vt`` of a base set, or None when it is too ill-conditioned for the fast updates."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    return (U, s, Vt) if s[-1] > FAST_RCOND * s[0] else None


def _pair_gram_det(X: NDArray[np.float64], shift: float = 0.0) -> NDArray[np.float64]:
    """``det(shift·I₂ + Xⱼ Xⱼᵀ)`` for each pair of rows ``Xⱼ = X[2j : 2j + 2]`` of ``X`` ``(2p, r)`` -> ``(p,)``."""
    # Three row dot products: much faster than a stack of tiny matrix products.
    first, second = X[0::2], X[1::2]
    a = shift + np.einsum("ij,ij->i", first, first)
    d = shift + np.einsum("ij,ij->i", second, second)
    b = np.einsum("ij,ij->i", first, second)
    return a * d - b * b


def _first_best(values: NDArray[np.float64]) -> int:
    """Position of the first value within ``TIE_RTOL`` of the maximum (ties -> lowest index)."""
    top = values.max()
    return int(np.flatnonzero(values >= top - TIE_RTOL * abs(top))[0])


def _loo_naive(J: NDArray[np.float64], idx: NDArray[np.intp]) -> NDArray[np.float64]:
    return np.array([_omega(np.delete(J, (2 * j, 2 * j + 1), axis=0)) for j in idx], dtype=float)


def _loo_fast(J: NDArray[np.float64], idx: NDArray[np.intp]) -> NDArray[np.float64]:
    k, m = J.shape
    # One point (nothing left, ω = 0) or an odd m with k - 2 < m < k: no identity applies.
    svd = _thin_svd(J) if k - 2 >= m or 2 < k <= m else None
    if svd is None:
        return _loo_naive(J, idx)
    U, s, _ = svd
    if k - 2 >= m:
        # ω₋ⱼ² / ω² = det(I₂ - Jⱼ A⁻¹ Jⱼᵀ) = det(I₂ - Uⱼ Uⱼᵀ), A = JᵀJ = V diag(s²) Vᵀ.
        # For 2 x 2 matrices det(I₂ - UⱼUⱼᵀ) = det(UⱼUⱼᵀ - I₂).
        factor = _pair_gram_det(U, shift=-1.0)[idx]
        safe = factor >= FAST_MIN_FACTOR
    else:
        # G = JJᵀ = U diag(s²) Uᵀ: ω₋ⱼ² / ω² = det((G⁻¹)ⱼⱼ) = det(Pⱼ Pⱼᵀ), P = U diag(1/s). Removing rows keeps a
        # full-row-rank J full row rank, its σ_min / σ_max no smaller: no cancellation guard needed.
        factor = _pair_gram_det(U / s)[idx]
        safe = np.ones(len(idx), dtype=bool)
    result = s.prod() * np.sqrt(np.maximum(factor, 0.0))
    if not safe.all():
        result[~safe] = _loo_naive(J, idx[~safe])
    return result


def _greedy_values_naive(J_selected: NDArray[np.float64], candidates: NDArray[np.float64]) -> NDArray[np.float64]:
    """ω of the selected rows ``(s, m)`` stacked with each candidate block ``(c, 2, m)``, each from scratch."""
    return np.array([_omega(np.vstack([J_selected, Jc])) for Jc in candidates], dtype=float)


def _greedy_values_fast(J_selected: NDArray[np.float64], candidates: NDArray[np.float64]) -> NDArray[np.float64]:
    """As :func:`_greedy_values_naive`, by rank-2 updates of the selected set (module docstring)."""
    s_rows, m = J_selected.shape
    if s_rows == 0:
        return _omega(candidates)
    # s < m < s + 2 (odd m): neither identity applies, and s < m keeps the naive stacks small.
    svd = _thin_svd(J_selected) if s_rows >= m or s_rows + 2 <= m else None
    if svd is None:
        return _greedy_values_naive(J_selected, candidates)
    _, s, Vt = svd
    rows = candidates.reshape(-1, m)
    if s_rows >= m:
        # det(A + JcᵀJc) = det(A)·det(I₂ + Wc Wcᵀ), Wc = Jc A^(-1/2) = Jc V diag(1/s).
        return np.prod(s) * np.sqrt(_pair_gram_det((rows @ Vt.T) / s, shift=1.0))
    # Gram / Schur form: ω(S ∪ c) = ω(S) · ω(Jc (I - Π_S)), Π_S = V Vᵀ the projector on J_S's row space.
    residual = rows - (rows @ Vt.T) @ Vt
    schur = _pair_gram_det(residual)
    values = np.prod(s) * np.sqrt(np.maximum(schur, 0.0))
    # A candidate (nearly) inside the span of the selected rows: its residual has lost its digits.
    unsafe = ~(schur > FAST_MIN_FACTOR * _pair_gram_det(rows))
    if unsafe.any():
        values[unsafe] = _greedy_values_naive(J_selected, candidates[unsafe])
    return values


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")


def _as_indices(indices: ArrayLike | None, n: int) -> NDArray[np.intp]:
    if indices is None:
        return np.arange(n)
    idx = np.asarray(indices)
    if idx.size == 0:
        return np.zeros(0, dtype=np.intp)
    if idx.ndim != 1 or idx.dtype.kind not in "iu":  # np.integer: signed or unsigned
        raise ValueError(f"indices must be a 1-D array of integers, got dtype {idx.dtype} and shape {idx.shape}")
    if idx.min() < 0 or idx.max() >= n:
        bad = (idx < 0) | (idx >= n)
        raise ValueError(f"indices must lie in [0, {n}), got {idx[bad][0]}")
    return idx.astype(np.intp, copy=False)
