"""Superpixels on the mask sub-image and the candidate points they give (SPEC §4).

The mask sub-image is processed at the attention resolution (:mod:`perceptibility.attention`): saliency map,
then SLIC superpixels (Achanta et al. 2012) on the same stretched lαβ image, then one descriptor per superpixel
(mean colour, centroid, mean saliency, area; Maldonado-Ramírez & Torres-Méndez 2016). Candidate points are the
centroids ranked by mean saliency; the most relevant point is the first (SPEC §4, last item).

SLIC here is pgv's own vectorized implementation, because ``skimage.segmentation.slic`` costs ~0.9 ms per
iteration on a 160 × 90 image, a large share of the per-frame budget (SPEC §12), and this one ~0.3 ms. It is the same
local k-means in (colour, compactness · position / step) space, seeded on a regular grid of step S; the
processing size is rounded to a multiple of S so the grid tiles the image, and each pixel chooses among the
centres seeded in its own and the 8 surrounding cells — SLIC's 2S × 2S search window seen from the pixel side.
No connectivity post-processing: a superpixel smaller than ``min_area_fraction`` of a cell is a fragment and
gives no candidate.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from perceptibility.attention import downsample, lab_for_attention, processing_size, saliency_from_lab
from perceptibility.colour import check_bgr_image
from perceptibility.params import AttentionParams, SuperpixelParams

__all__ = ["Candidates", "find_candidates", "slic_labels"]

Roi = tuple[int, int, int, int]


@dataclass(frozen=True, eq=False)
class Candidates:
    """Candidate points of one frame: superpixel descriptors, sorted by decreasing saliency (SPEC §4).

    Attributes
    ----------
    xy : (n, 2) ndarray, float64, pixels (x, y), origin top-left, of the full frame
        Superpixel centroids.
    colour : (n, 3) ndarray, float32
        Mean stretched lαβ (:func:`perceptibility.colour.stretch_lab`) of each superpixel.
    saliency : (n,) ndarray, float32, in [0, 1]
        Mean saliency of each superpixel, decreasing.
    area : (n,) ndarray, float64, square pixels of the full frame
    roi : (x0, y0, x1, y1) tuple of int
        The mask sub-image ``frame[y0:y1, x0:x1]`` the candidates come from.
    saliency_map : (h, w) ndarray, float32, in [0, 1]
        Saliency at processing resolution; resize it to ``(x1 − x0, y1 − y0)`` to draw it over the ROI.
    step_px : float
        Superpixel grid step in full-frame pixels (geometric mean of the x and y steps); the natural unit of
        centroid jitter, used to normalize position distances in tracking.
    """

    xy: NDArray[np.float64]
    colour: NDArray[np.float32]
    saliency: NDArray[np.float32]
    area: NDArray[np.float64]
    roi: Roi
    saliency_map: NDArray[np.float32]
    step_px: float

    def __len__(self) -> int:
        return int(self.saliency.shape[0])

    @property
    def most_relevant(self) -> NDArray[np.float64] | None:
        """The most relevant point (the candidate with the highest saliency), ``(2,)`` pixels; None if none."""
        return self.xy[0] if len(self) else None

    def contains(self, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether points ``(N, 2)`` (pixels of the full frame) lie inside the ROI, shape ``(N,)``."""
        x0, y0, x1, y1 = self.roi
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        return (p[:, 0] >= x0 - 0.5) & (p[:, 0] <= x1 - 0.5) & (p[:, 1] >= y0 - 0.5) & (p[:, 1] <= y1 - 0.5)


def find_candidates(
    image_bgr: NDArray[np.uint8],
    roi: Roi | None = None,
    *,
    attention_params: AttentionParams | None = None,
    superpixel_params: SuperpixelParams | None = None,
) -> Candidates:
    """Saliency map, superpixels and candidate points of the mask sub-image of one frame (SPEC §4).

    Parameters
    ----------
    image_bgr : (H, W, 3) ndarray, uint8
        The full frame, OpenCV BGR.
    roi : (x0, y0, x1, y1) tuple of int, optional
        Pixel box of the mask sub-image, ``image_bgr[y0:y1, x0:x1]`` (SPEC §6); default the whole frame.
    attention_params, superpixel_params : optional
        Defaults ``AttentionParams()``, ``SuperpixelParams()``.

    Returns
    -------
    Candidates
        Sorted by decreasing saliency, coordinates in the full frame. A uniform frame gives candidates of zero
        saliency, never an exception.

    Raises
    ------
    ValueError
        If the image is not a non-empty (H, W, 3) uint8 array or the ROI is empty or outside the frame.
    """
    attention_params = AttentionParams() if attention_params is None else attention_params
    superpixel_params = SuperpixelParams() if superpixel_params is None else superpixel_params
    check_bgr_image(image_bgr)
    x0, y0, x1, y1 = _check_roi(roi, image_bgr.shape[1], image_bgr.shape[0])
    roi_w, roi_h = x1 - x0, y1 - y0

    nominal_w, nominal_h = processing_size(roi_w, roi_h, long_side=attention_params.long_side)
    step = max(1, round(math.sqrt(nominal_w * nominal_h / superpixel_params.n_segments)))
    size = processing_size(roi_w, roi_h, long_side=attention_params.long_side, multiple=step)
    lab = lab_for_attention(downsample(image_bgr[y0:y1, x0:x1], size), params=attention_params)
    saliency = saliency_from_lab(lab, params=attention_params)
    sums, _ = _local_kmeans(
        lab, saliency, step=step, compactness=superpixel_params.compactness, n_iter=superpixel_params.n_iter
    )

    count = sums[:, _COUNT]
    keep = np.flatnonzero(count >= max(1.0, superpixel_params.min_area_fraction * step * step))
    means = sums[keep] / count[keep, None]
    order = np.argsort(-means[:, _SALIENCY], kind="stable")
    keep, means = keep[order], means[order]
    # Processing pixel centres -> full frame: the resize maps the ROI's extent onto the processing image's.
    scale_x, scale_y = roi_w / size[0], roi_h / size[1]
    xy = np.column_stack([x0 - 0.5 + (means[:, _X] + 0.5) * scale_x, y0 - 0.5 + (means[:, _Y] + 0.5) * scale_y])
    candidates = Candidates(
        xy=xy,
        colour=means[:, :3].astype(np.float32),
        saliency=np.clip(means[:, _SALIENCY], 0.0, 1.0).astype(np.float32),
        area=count[keep] * (scale_x * scale_y),
        roi=(x0, y0, x1, y1),
        saliency_map=saliency,
        step_px=float(step * math.sqrt(scale_x * scale_y)),
    )
    for array in (candidates.xy, candidates.colour, candidates.saliency, candidates.area, saliency):
        array.setflags(write=False)
    return candidates


def slic_labels(features: NDArray[np.float32], *, step: int, compactness: float, n_iter: int) -> NDArray[np.intp]:
    """SLIC superpixel label image of an image whose sides are multiples of ``step`` (module docstring).

    :func:`find_candidates` needs only the per-superpixel sums and skips building this image; it is here to
    inspect and draw the segmentation.

    Parameters
    ----------
    features : (h, w, 3) ndarray, float32
        Per-pixel colour (pgv: stretched lαβ); ``h`` and ``w`` multiples of ``step``.
    step : int
        Grid step S in pixels; the image gets ``(h / S) · (w / S)`` superpixels.
    compactness : float
        SLIC's m, in colour units: a spatial offset of S weighs like a colour difference of m.
    n_iter : int
        Assignment iterations (0: the grid itself).

    Returns
    -------
    (h, w) ndarray, int
        Superpixel label of each pixel, in ``[0, (h / S) · (w / S))``; some labels may be unused.

    Raises
    ------
    ValueError
        If the sides are not multiples of ``step`` or a parameter is out of range.

    References
    ----------
    Achanta, Shaji, Smith, Lucchi, Fua & Süsstrunk, "SLIC superpixels compared to state-of-the-art superpixel
    methods", IEEE TPAMI 34(11), 2012.
    """
    h, w = features.shape[:2]
    _, labels = _local_kmeans(
        features, np.zeros((h, w), np.float32), step=step, compactness=compactness, n_iter=n_iter, want_labels=True
    )
    index = _grid(h, w, step)[0]
    image = np.empty(h * w, np.intp)
    image[index.ravel()] = labels.ravel()
    return image.reshape(h, w)


def _check_roi(roi: Roi | None, width: int, height: int) -> Roi:
    if roi is None:
        return 0, 0, width, height
    try:
        x0, y0, x1, y1 = (operator.index(v) for v in roi)
    except (TypeError, ValueError):
        raise ValueError(f"roi must be four integers (x0, y0, x1, y1), got {roi!r}") from None
    if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height):
        raise ValueError(f"roi {roi!r} must be a non-empty box inside the {width}x{height} frame")
    return x0, y0, x1, y1


# Rows of the per-pixel value stack of the k-means (l, α, β, x, y, 1, saliency), columns of its per-superpixel sums.
_X, _Y, _COUNT, _SALIENCY = 3, 4, 5, 6
# Distance offset of a centre that does not exist: larger than any real distance, far below float32 overflow.
_FAR = 1e30


@lru_cache(maxsize=16)
def _grid(
    h: int, w: int, step: int
) -> tuple[NDArray[np.intp], NDArray[np.float32], NDArray[np.intp], NDArray[np.bool_]]:
    """Cached per image size: the grid cells and their 3 × 3 neighbourhoods (read-only arrays).

    Returns ``index`` (K, S·S): flat pixel index of each cell's pixels, cells in raster order; ``template``
    (K, 7, S·S): the k-means value stack with its x, y and 1 rows filled; ``neighbours`` (K, 9): the cells
    around each cell (a missing one repeats the cell itself); ``valid`` (K, 9): which neighbours exist.
    """
    gy, gx = h // step, w // step
    index = np.arange(h * w).reshape(gy, step, gx, step).swapaxes(1, 2).reshape(gy * gx, step * step)
    template = np.zeros((gy * gx, 7, step * step), np.float32)
    template[:, _Y], template[:, _X] = np.divmod(index, w)
    template[:, _COUNT] = 1.0
    cy, cx = np.divmod(np.arange(gy * gx), gx)
    neighbours = np.empty((gy * gx, 9), np.intp)
    valid = np.empty((gy * gx, 9), bool)
    for j, (dy, dx) in enumerate((dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1)):
        ny, nx = cy + dy, cx + dx
        valid[:, j] = (ny >= 0) & (ny < gy) & (nx >= 0) & (nx < gx)
        neighbours[:, j] = np.where(valid[:, j], ny * gx + nx, cy * gx + cx)
    for array in (index, template, neighbours, valid):
        array.setflags(write=False)
    return index, template, neighbours, valid


def _local_kmeans(
    lab: NDArray[np.float32],
    saliency: NDArray[np.float32],
    *,
    step: int,
    compactness: float,
    n_iter: int,
    want_labels: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.intp] | None]:
    """SLIC's local k-means, vectorized over grid cells (module docstring).

    Distances ``|Δcolour|² + (compactness / step)² |Δxy|²`` from each pixel to the 9 centres seeded around its
    cell are one batched matrix product; memberships and per-superpixel sums are another. Arrays are kept
    channel-planar, (cells, values, pixels), because numpy is slow on small trailing axes.

    Returns
    -------
    sums : (K, 7) ndarray, float64
        Per superpixel: sums of l, α, β, x, y (processing pixels), the pixel count and the sum of saliency.
        A pixel exactly equidistant from two centres counts in both.
    labels : (K, S·S) ndarray or None
        With ``want_labels``, each pixel's superpixel, pixels in ``_grid`` order (ties to the first centre).
    """
    h, w = lab.shape[:2]
    if step < 1 or h % step or w % step:
        raise ValueError(f"image sides {w}x{h} must be positive multiples of step={step}")
    if not compactness > 0 or n_iter < 0:
        raise ValueError(f"need compactness > 0 and n_iter >= 0, got {compactness!r}, {n_iter!r}")
    index, template, neighbours, valid = _grid(h, w, step)
    n_cells, n_pixels = index.shape
    values = template.copy()  # (K, 7, S·S)
    pixels = lab.reshape(-1, 3)
    for k in range(3):
        values[:, k] = pixels[:, k][index]
    values[:, _SALIENCY] = saliency.ravel()[index]
    sums = np.matmul(values, np.ones((n_pixels, 1), np.float32))[:, :, 0].astype(np.float64)
    labels = np.repeat(np.arange(n_cells)[:, None], n_pixels, axis=1) if want_labels else None
    ratio2 = (compactness / step) ** 2
    feature_weight = np.array([1.0, 1.0, 1.0, ratio2, ratio2], np.float32)
    neighbour_list = neighbours.ravel()
    # Work arrays reused across iterations: each fresh ~0.5 MB temporary would be an mmap that page-faults in.
    distance = np.empty((n_cells, 9, n_pixels), np.float32)
    is_nearest = np.empty((n_cells, 9, n_pixels), bool)
    for _ in range(n_iter):
        used = sums[:, _COUNT] > 0
        centres = np.zeros((n_cells, 5), np.float32)
        centres[used] = sums[used, :5] / sums[used, _COUNT, None]
        near = centres[neighbours]  # (K, 9, 5)
        # Weighted squared distance minus the pixel's own |p|² (it does not change the nearest centre), as one
        # product with the rows (l, α, β, x, y, 1): (−2 w c, Σ w c²) · (p, 1). Missing or empty centres get a huge
        # finite offset: an inf would meet the zero padding of the BLAS kernels and make NaNs.
        coefficients = np.concatenate(
            [
                near * (-2.0 * feature_weight),
                np.where(valid & used[neighbours], (near * near) @ feature_weight, _FAR)[:, :, None],
            ],
            axis=2,
            dtype=np.float32,
        )
        np.matmul(coefficients, values[:, : _COUNT + 1], out=distance)  # (K, 9, S·S)
        nearest = distance.min(axis=1)
        np.equal(distance, nearest[:, None, :], out=is_nearest)
        if want_labels:
            choice = np.zeros((n_cells, n_pixels), np.intp)
            for j in range(8, -1, -1):  # descending, so ties go to the first centre
                choice[is_nearest[:, j]] = j
            labels = neighbours[np.arange(n_cells)[:, None], choice]
        member = distance  # the distances are spent: reuse their memory for the 0/1 memberships
        np.copyto(member, is_nearest)
        per_neighbour = np.matmul(values, member.transpose(0, 2, 1))  # (K, 7, 9)
        sums = np.stack(
            [
                np.bincount(neighbour_list, weights=per_neighbour[:, v, :].ravel(), minlength=n_cells)
                for v in range(per_neighbour.shape[1])
            ],
            axis=1,
        )
    return sums, labels
