"""Classification of the hull vertices by leave-one-out perceptibility (paper Section IV-A, Section V; design §3).

Section IV-A, on the current FOAs:

1. the convex hull of the FOA positions and its vertices (:func:`pgv.perceptibility.hull.hull_vertices`);
2. for each vertex j, ``ω₋ⱼ`` = overall perceptibility of all FOAs but j (fast leave-one-out);
3. the threshold ``τ`` = the mean of the ``ω₋ⱼ``;
4. / 5. a rule picks the vertices to remove (:data:`RULES`):

   * ``paper``: ``ω₋ⱼ > τ``, the paper's literal steps 4-5 ("most likely to leave the field of view");
   * ``contribution``: ``ω₋ⱼ < τ``, the vertices whose loss costs the most perceptibility;
   * ``individual``: Section V's wording, the vertices whose own perceptibility is above the mean of the
     vertices' own (then ``τ`` is that mean).

A vertex within ``EQUAL_RTOL · |τ|`` of the threshold is neither above nor below it; when all compared values are equal
within that tolerance nothing is removed (status ``tied``). Degenerate input never raises (design §3): fewer than 3 FOAs
or a degenerate hull classifies nothing and says why in ``status``; the centre is then the mean of the points.

Under the default task ``rot2``, steps 1 and 2 and the perceptibilities are one compiled pass where pgv's compiled
loops were built (:func:`_measures`, :mod:`pgv.perceptibility.kernels`): the same hull, and the same values to
round-off, as the numpy SVDs of :mod:`pgv.perceptibility.measure`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.perceptibility import kernels, params
from pgv.perceptibility.camera import Camera
from pgv.perceptibility.hull import hull_vertices_and_centre
from pgv.perceptibility.jacobian import as_depths, as_points, interaction_matrix
from pgv.perceptibility.measure import (
    RANK_RTOL,
    individual_from_jacobian,
    leave_one_out_from_jacobian,
    overall_from_jacobian,
)

__all__ = [
    "EQUAL_RTOL",
    "RULES",
    "STATUSES",
    "STATUS_DEGENERATE_HULL",
    "STATUS_OK",
    "STATUS_TIED",
    "STATUS_TOO_FEW_FOAS",
    "Classification",
    "classify_vertices",
]

#: Classification rules, defined in :data:`pgv.perceptibility.params.RULES` (the default is ``DEFAULT_RULE`` there).
RULES = params.RULES

#: Classified: the rule was applied (``removed`` may still be empty when no vertex is strictly past ``τ``).
STATUS_OK = "ok"
#: Fewer than 3 FOAs: no hull, nothing classified.
STATUS_TOO_FEW_FOAS = "too_few_foas"
#: At least 3 FOAs but fewer than 3 distinct ones, or all collinear: no hull, nothing classified.
STATUS_DEGENERATE_HULL = "degenerate_hull"
#: The compared values of all vertices are equal within ``EQUAL_RTOL``: nothing is removed.
STATUS_TIED = "tied"
#: Every value ``Classification.status`` can take (the ``status`` column of ``overall.csv``).
STATUSES = (STATUS_OK, STATUS_TOO_FEW_FOAS, STATUS_DEGENERATE_HULL, STATUS_TIED)

#: Relative tolerance for "equal to the threshold" and "all equal".
EQUAL_RTOL = 1e-9

#: The compiled rot2 pass (:func:`_measures`) takes points whose normalized coordinates are all within this bound
#: (10⁴ focal lengths, far outside any image): there its sums of squares stay far from overflow and the rank rule
#: never applies; beyond it, the numpy SVDs.
COMPILED_MAX_NORMALIZED = 1e4
#: ... and at most this many points: its Cauchy–Binet sum costs O(n²) (pairs of rows), the SVDs O(n); measured, the
#: compiled pass is the faster up to ~1000 points (5 against 10 ms at 800; 74 against 461 µs at pgv's 10).
COMPILED_MAX_POINTS = 1024


@dataclass(frozen=True)
class Classification:
    """Outcome of classifying one frame's FOAs (Section IV-A). All arrays are read-only.

    Attributes
    ----------
    rule : str
        The rule applied, one of :data:`RULES`.
    status : str
        One of :data:`STATUSES`.
    vertices : (V,) ndarray, int
        Hull vertices, indices into the points, in hull order (step 1). Empty unless the hull is proper.
    perceptibility_without : (V,) ndarray, float
        ``ω₋ⱼ`` for each vertex, aligned with ``vertices`` (step 2).
    threshold : float
        The value the rule compares with: the mean of ``perceptibility_without`` (step 3), or of the vertices' own
        perceptibility for rule ``individual``; NaN when nothing was classified.
    removed : (R,) ndarray, int
        Removed vertices, indices into the points, in hull order (steps 4-5).
    individual : (n,) ndarray, float
        Each point's own perceptibility.
    overall : float
        Perceptibility of all points.
    centre : (2,) ndarray, float, pixels (x, y)
        Hull centre (:func:`pgv.perceptibility.hull.hull_centre`), the servo target.
    """

    rule: str
    status: str
    vertices: NDArray[np.intp]
    perceptibility_without: NDArray[np.float64]
    threshold: float
    removed: NDArray[np.intp]
    individual: NDArray[np.float64]
    overall: float
    centre: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("vertices", "perceptibility_without", "removed", "individual", "centre"):
            frozen = np.array(getattr(self, name))
            frozen.setflags(write=False)
            object.__setattr__(self, name, frozen)

    @property
    def classified(self) -> bool:
        """Whether the rule was applied (``ok`` or ``tied``), as opposed to a frame without a proper hull."""
        return self.status in (STATUS_OK, STATUS_TIED)

    @property
    def is_vertex(self) -> NDArray[np.bool_]:
        """``(n,)`` mask of the hull vertices."""
        return _mask(self.vertices, len(self.individual))

    @property
    def is_removed(self) -> NDArray[np.bool_]:
        """``(n,)`` mask of the removed vertices."""
        return _mask(self.removed, len(self.individual))


def classify_vertices(
    points_px: ArrayLike,
    camera: Camera,
    rule: str = params.DEFAULT_RULE,
    task: str = "rot2",
    depths: ArrayLike | None = None,
) -> Classification:
    """Classify the hull vertices of the FOAs by leave-one-out perceptibility (Section IV-A steps 1-5).

    Parameters
    ----------
    points_px : (n, 2) array_like, pixels (x, y)
        FOA positions.
    camera : Camera
    rule : {"paper", "contribution", "individual"}
        Which vertices to remove (module docstring, :data:`RULES`).
    task : {"rot2", "yaw", "full6"}
        Task space of the interaction matrix (``rot2``: the paper's Eq. 3).
    depths : (n,) array_like, metres, optional; required by ``full6``.

    Returns
    -------
    Classification

    Raises
    ------
    ValueError
        For an unknown rule or task, badly shaped or non-finite points, or bad depths. Degenerate point sets
        (fewer than 3, duplicates, collinear) do not raise.
    """
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    points = as_points(points_px)
    individual, overall, vertices, centre, without = _measures(points, camera, task, depths)
    if len(vertices) == 0:
        status = STATUS_TOO_FEW_FOAS if len(points) < 3 else STATUS_DEGENERATE_HULL
        none = np.zeros(0, dtype=np.intp)
        return Classification(rule, status, none, np.zeros(0), np.nan, none, individual, overall, centre)
    # Step 3 (threshold: the mean, np.mean's sum and division).
    compared = individual[vertices] if rule == "individual" else without
    threshold = float(compared.sum()) / len(compared)
    tolerance = EQUAL_RTOL * abs(threshold)
    if compared.max() - compared.min() <= tolerance:  # np.ptp
        status, chosen = STATUS_TIED, np.zeros(len(vertices), dtype=bool)
    elif rule == "contribution":
        status, chosen = STATUS_OK, compared < threshold - tolerance
    else:
        # Steps 4-5 ("paper"), and Section V's "higher than a given threshold" ("individual").
        status, chosen = STATUS_OK, compared > threshold + tolerance
    return Classification(rule, status, vertices, without, threshold, vertices[chosen], individual, overall, centre)


def _measures(
    points: NDArray[np.float64], camera: Camera, task: str, depths: ArrayLike | None
) -> tuple[NDArray[np.float64], float, NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
    """Steps 1 and 2, and the perceptibilities written beside them: one pass over validated ``(n, 2)`` points.

    Returns
    -------
    individual : (n,) ndarray, float
        Each point's own perceptibility.
    overall : float
        Perceptibility of all points.
    vertices : (V,) ndarray, int
        The hull's vertices (:func:`pgv.perceptibility.hull.hull_vertices`; empty for a degenerate hull).
    centre : (2,) ndarray, float, pixels (x, y)
        The hull centre (:func:`pgv.perceptibility.hull.hull_centre`).
    without : (V,) ndarray, float
        ``ω₋ⱼ`` for each vertex (step 2).

    The hull is :func:`pgv.perceptibility.hull.hull_vertices_and_centre`'s. Under ``rot2`` and with the compiled
    loops (:mod:`pgv.perceptibility.kernels`), one compiled pass computes the perceptibilities from the closed forms
    of the 2 × 2 blocks (``|det J_rot| = fx·fy·(1 + x² + y²)``, Eq. 3) and Cauchy–Binet's ``det(JᵀJ)`` = the sum of
    the squared 2 × 2 minors of ``J``. Otherwise one interaction matrix serves the individual, overall
    and leave-one-out perceptibilities (the same numbers as ``individual_perceptibility``, ``overall_perceptibility``
    and ``leave_one_out``, which would each build it again), by the SVDs of :mod:`pgv.perceptibility.measure`. The
    two agree to round-off (``tests/test_kernels.py``).
    """
    vertices, centre = hull_vertices_and_centre(points)
    native = kernels.compiled
    if native is not None and task == "rot2" and 0 < len(points) <= COMPILED_MAX_POINTS:
        if depths is not None:  # not used by rot2, but validated, as interaction_matrix does
            as_depths(depths, len(points))
        normalized = np.ascontiguousarray(camera.to_normalized(points))
        if float(np.abs(normalized).max()) <= COMPILED_MAX_NORMALIZED:
            individual, without = np.empty(len(points)), np.empty(len(vertices))
            overall = native.classify_rot2(normalized, len(points), float(camera.fx), float(camera.fy), RANK_RTOL,
                                           vertices.astype(np.int64), len(vertices), individual, without)
            return individual, float(overall), vertices, centre, without
    J = interaction_matrix(points, camera, task, depths)
    without = leave_one_out_from_jacobian(J, vertices) if len(vertices) else np.zeros(0)
    return individual_from_jacobian(J), overall_from_jacobian(J), vertices, centre, without


def _mask(indices: NDArray[np.intp], n: int) -> NDArray[np.bool_]:
    mask = np.zeros(n, dtype=bool)
    mask[indices] = True
    return mask
