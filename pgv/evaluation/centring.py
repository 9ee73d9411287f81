"""How well a dive kept the target centred: the closed loop's figure of merit (design §10, ``pgv simulate``).

The target centre is the area centroid of the visible target outline in the truth
(:func:`pgv.evaluation.labels.target_offsets`); a frame with the target out of view counts as not centred.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pgv.evaluation.labels import target_offsets
from pgv.perceptibility.camera import Camera

__all__ = ["CENTRED_FRACTION", "CentringSummary", "centring_summary"]


#: Default bound of "the target is centred": a fraction of the image width.
CENTRED_FRACTION = 0.1


@dataclass(frozen=True)
class CentringSummary:
    """How well the target centre stayed at the image centre over a dive (:func:`centring_summary`).

    The target centre is the area centroid of the visible target outline (``target_polygon_px`` of the truth);
    a frame with the target out of view counts as not centred.

    Attributes
    ----------
    frames : int
        Frames of the dive.
    tolerance_px : float
        The bound, pixels (``fraction · image width``).
    in_view : float
        Fraction of frames with the target (partly) in view.
    within_horizontal : float
        Fraction of frames with ``|dx| <= tolerance_px`` (the offset yaw controls).
    within_distance : float
        Fraction of frames with ``sqrt(dx² + dy²) <= tolerance_px``.
    median_abs_dx_px, p90_abs_dx_px : float
        Median and 90th percentile of ``|dx|`` over the frames with the target in view, pixels.
    median_distance_px : float
        Median of ``sqrt(dx² + dy²)`` over the frames with the target in view, pixels.
    """

    frames: int
    tolerance_px: float
    in_view: float
    within_horizontal: float
    within_distance: float
    median_abs_dx_px: float
    p90_abs_dx_px: float
    median_distance_px: float


def centring_summary(
    polygons: list[NDArray[np.float64]], camera: Camera, *, fraction: float = CENTRED_FRACTION
) -> CentringSummary:
    """Fractions of frames with the target centre within ``fraction`` of the image width of the principal point.

    Parameters
    ----------
    polygons : list of (M, 2) ndarray, pixels (x, y)
        Visible target outline of every frame (``(0, 2)`` when out of view), e.g. ``DiveTruth.target_polygon_px``.
    camera : Camera
        The truth's intrinsics.
    fraction : float
        Bound as a fraction of the image width, > 0.

    Returns
    -------
    CentringSummary
        Percentiles are NaN when the target is never in view.

    Raises
    ------
    ValueError
        If there is no frame or ``fraction`` is not a positive number.
    """
    if not polygons:
        raise ValueError("centring_summary needs at least one frame")
    if not (math.isfinite(fraction) and fraction > 0):
        raise ValueError(f"fraction must be a positive number, got {fraction!r}")
    offsets = target_offsets(polygons, camera)
    tolerance = fraction * camera.width
    seen = np.isfinite(offsets).all(axis=1)
    dx = np.abs(offsets[seen, 0])
    distance = np.linalg.norm(offsets[seen], axis=1)
    n = len(polygons)

    def stat(values: NDArray[np.float64], q: float) -> float:
        return float(np.percentile(values, q)) if values.size else math.nan

    return CentringSummary(
        frames=n,
        tolerance_px=float(tolerance),
        in_view=float(seen.sum() / n),
        within_horizontal=float(np.sum(dx <= tolerance) / n),
        within_distance=float(np.sum(distance <= tolerance) / n),
        median_abs_dx_px=stat(dx, 50),
        p90_abs_dx_px=stat(dx, 90),
        median_distance_px=stat(distance, 50),
    )
