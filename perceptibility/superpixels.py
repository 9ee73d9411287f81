"""Superpixels on the mask sub-image and the candidate points they give (design §4).

The mask sub-image is processed at the attention resolution (:mod:`pgv.perceptibility.attention`): saliency map,
then SLIC superpixels (Achanta et al. 2012) on the same stretched lαβ image, then one descriptor per superpixel
(mean colour, centroid, mean saliency, area; Maldonado-Ramírez & Torres-Méndez 2016). Candidate points are the
centroids ranked by mean saliency; the most relevant point is the first (design §4, last item).

SLIC here is pgv's own implementation, because ``skimage.segmentation.slic`` costs ~0.9 ms per iteration on a
160 × 90 image, a large share of the per-frame budget (design §12), and this one ~0.1 ms vectorized in numpy
(:func:`_kmeans_numpy`), ~0.04 ms compiled (:mod:`pgv.perceptibility.kernels`).
scikit-image's is the reference it is tested against (``tests/test_superpixels.py``: on the bundled sample's 128 × 72
mask images, pgv's 2 iterations find ~95% of the boundaries of scikit-image's 10, within 1 px, with a label overlap of
~0.78, where the seeding grid alone gives ~0.82 and ~0.69). It is the same local k-means in (colour, compactness ·
position / step) space, seeded on a regular grid of step S; the processing size is rounded to a multiple of S so the
grid tiles the image. SLIC compares a centre only with the pixels of the 2S × 2S window around it; seen from a pixel,
the seeds whose windows cover it are the 2 × 2 nearest, so each pixel chooses among those 4 centres (pixels are
grouped into blocks that share them).
No connectivity post-processing: a superpixel smaller than ``min_area_fraction`` of a cell is a fragment and
gives no candidate.

:func:`find_candidates` is three steps: :func:`mask_image` (the only one that reads the full-resolution frame: the
mask sub-image downsampled once), :func:`mask_attention` (colour and saliency) and :func:`candidates_from`
(superpixels and descriptors); :class:`pgv.perceptibility.pipeline.Analyzer` runs the first ahead and times the others.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility import kernels
from pgv.perceptibility.attention import _scratch, downsample, lab_for_attention, processing_size, saliency_from_lab
from pgv.perceptibility.colour import check_bgr_image
from pgv.perceptibility.params import AttentionParams, SuperpixelParams
from pgv.perceptibility.planes import YuvFrame, yuv_to_bgr

__all__ = [
    "Candidates",
    "MaskAttention",
    "MaskImage",
    "candidates_from",
    "find_candidates",
    "mask_attention",
    "mask_image",
    "slic_labels",
]

Roi = tuple[int, int, int, int]


@dataclass(frozen=True, eq=False)
class Candidates:
    """Candidate points of one frame: superpixel descriptors, sorted by decreasing saliency (design §4).

    Attributes
    ----------
    xy : (n, 2) ndarray, float64, pixels (x, y), origin top-left, of the full frame
        Superpixel centroids.
    colour : (n, 3) ndarray, float32
        Mean stretched lαβ (:func:`pgv.perceptibility.colour.stretch_lab`) of each superpixel.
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


@dataclass(frozen=True, eq=False)
class MaskImage:
    """The mask sub-image of one frame at processing resolution: all the full-resolution work attention needs.

    Attributes
    ----------
    bgr : (h, w, 3) ndarray, uint8
        ``frame[y0:y1, x0:x1]`` area-downsampled (:func:`pgv.perceptibility.attention.downsample`) so that its longer
        side is about ``long_side`` and both sides are multiples of ``step``.
    roi : (x0, y0, x1, y1) tuple of int
        The mask sub-image in full-frame pixels.
    step : int
        Superpixel grid step, processing pixels.
    """

    bgr: NDArray[np.uint8]
    roi: Roi
    step: int


@dataclass(frozen=True, eq=False)
class MaskAttention:
    """The mask sub-image after attention, as the superpixels take it.

    Attributes
    ----------
    lab : (h, w, 3) ndarray, float32
        Stretched lαβ (:func:`pgv.perceptibility.attention.lab_for_attention`); ``h`` and ``w`` multiples of ``step``.
    saliency : (h, w) ndarray, float32, in [0, 1]
        Saliency map (:func:`pgv.perceptibility.attention.saliency_from_lab`).
    roi : (x0, y0, x1, y1) tuple of int
        The mask sub-image in full-frame pixels.
    step : int
        Superpixel grid step, processing pixels.
    """

    lab: NDArray[np.float32]
    saliency: NDArray[np.float32]
    roi: Roi
    step: int


def mask_image(
    image: NDArray[np.uint8] | YuvFrame,
    roi: Roi | None = None,
    *,
    attention_params: AttentionParams | None = None,
    superpixel_params: SuperpixelParams | None = None,
) -> MaskImage:
    """The mask sub-image of one frame, downsampled once to the processing size (first step of :func:`find_candidates`).

    The processing size is a multiple of the superpixel grid step, and its one image feeds colour, saliency and the
    superpixels. ``image`` is the frame as a BGR image or as the decoder's YUV 4:2:0 planes
    (:class:`pgv.perceptibility.planes.YuvFrame`): then each plane's crop is area-downsampled to the processing size
    and only that small image is converted to BGR (the chroma crop covers the same region at half resolution).
    Parameters and errors as :func:`find_candidates`.
    """
    attention_params = AttentionParams() if attention_params is None else attention_params
    superpixel_params = SuperpixelParams() if superpixel_params is None else superpixel_params
    if isinstance(image, YuvFrame):
        height, width = image.shape
    else:
        check_bgr_image(image)
        height, width = image.shape[:2]
    x0, y0, x1, y1 = _check_roi(roi, width, height)
    roi_w, roi_h = x1 - x0, y1 - y0
    nominal_w, nominal_h = processing_size(roi_w, roi_h, long_side=attention_params.long_side)
    step = max(1, round(math.sqrt(nominal_w * nominal_h / superpixel_params.n_segments)))
    size = processing_size(roi_w, roi_h, long_side=attention_params.long_side, multiple=step)
    if not isinstance(image, YuvFrame):
        return MaskImage(downsample(image[y0:y1, x0:x1], size), (x0, y0, x1, y1), step)
    cx0, cy0, cx1, cy1 = x0 // 2, y0 // 2, (x1 + 1) // 2, (y1 + 1) // 2
    planes = [downsample(image.y[y0:y1, x0:x1], size)]
    planes += [_chroma_to(c[cy0:cy1, cx0:cx1], size) for c in (image.u, image.v)]
    bgr = yuv_to_bgr(*planes, full_range=image.full_range)
    return MaskImage(bgr, (x0, y0, x1, y1), step)


def _chroma_to(plane: NDArray[np.uint8], size: tuple[int, int]) -> NDArray[np.uint8]:
    """A half-resolution chroma crop at the processing size ``(w, h)``: bilinear to twice the size, then 2 × 2
    area means (as :func:`pgv.perceptibility.attention.downsample` does beyond a factor 2). The chroma crop is
    usually between 1 and 2 times the processing size, where OpenCV's area resampling takes its slow
    non-integer path (~7× this)."""
    w, h = size
    return cv2.resize(cv2.resize(plane, (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR), (w, h),
                      interpolation=cv2.INTER_AREA)


def mask_attention(mask: MaskImage, *, attention_params: AttentionParams | None = None) -> MaskAttention:
    """Stretched lαβ and saliency of a :class:`MaskImage` (design §4; second step of :func:`find_candidates`)."""
    attention_params = AttentionParams() if attention_params is None else attention_params
    lab = lab_for_attention(mask.bgr, params=attention_params)
    return MaskAttention(lab, saliency_from_lab(lab, params=attention_params), mask.roi, mask.step)


def candidates_from(attention: MaskAttention, *, superpixel_params: SuperpixelParams | None = None) -> Candidates:
    """Superpixels, descriptors and candidate points of an attended mask (last step of :func:`find_candidates`).

    Parameters
    ----------
    attention : MaskAttention
        From :func:`mask_attention`.
    superpixel_params : SuperpixelParams, optional
        Defaults to ``SuperpixelParams()``; ``n_segments`` was already used by :func:`mask_image`.

    Returns
    -------
    Candidates
        As :func:`find_candidates`.
    """
    superpixel_params = SuperpixelParams() if superpixel_params is None else superpixel_params
    lab, saliency, step = attention.lab, attention.saliency, attention.step
    x0, y0, x1, y1 = attention.roi
    sums, _ = _local_kmeans(
        lab, saliency, step=step, compactness=superpixel_params.compactness, n_iter=superpixel_params.n_iter
    )
    count = sums[:, _COUNT]
    keep = np.flatnonzero(count >= max(1.0, superpixel_params.min_area_fraction * step * step))
    means = sums[keep] / count[keep, None]
    order = np.argsort(-means[:, _SALIENCY], kind="stable")
    keep, means = keep[order], means[order]
    # Processing pixel centres -> full frame: the resize maps the ROI's extent onto the processing image's.
    scale_x, scale_y = (x1 - x0) / lab.shape[1], (y1 - y0) / lab.shape[0]
    # x0 − 0.5 + (x + 0.5) · scale_x, and the same for y, both columns at once.
    xy = (means[:, _X : _Y + 1] + 0.5) * np.array([scale_x, scale_y]) + np.array([x0 - 0.5, y0 - 0.5])
    candidates = Candidates(
        xy=xy,
        colour=means[:, _LAB].astype(np.float32),
        saliency=np.clip(means[:, _SALIENCY], 0.0, 1.0).astype(np.float32),
        area=count[keep] * (scale_x * scale_y),
        roi=attention.roi,
        saliency_map=saliency,
        step_px=float(step * math.sqrt(scale_x * scale_y)),
    )
    for array in (candidates.xy, candidates.colour, candidates.saliency, candidates.area, saliency):
        array.setflags(write=False)
    return candidates


def find_candidates(
    image_bgr: NDArray[np.uint8],
    roi: Roi | None = None,
    *,
    attention_params: AttentionParams | None = None,
    superpixel_params: SuperpixelParams | None = None,
) -> Candidates:
    """Saliency map, superpixels and candidate points of the mask sub-image of one frame (design §4).

    :func:`mask_image`, :func:`mask_attention` and :func:`candidates_from` in turn.

    Parameters
    ----------
    image_bgr : (H, W, 3) ndarray, uint8
        The full frame, OpenCV BGR.
    roi : (x0, y0, x1, y1) tuple of int, optional
        Pixel box of the mask sub-image, ``image_bgr[y0:y1, x0:x1]`` (design §6); default the whole frame.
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
    mask = mask_image(image_bgr, roi, attention_params=attention_params, superpixel_params=superpixel_params)
    return candidates_from(mask_attention(mask, attention_params=attention_params), superpixel_params=superpixel_params)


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
    return labels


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


# Rows of the per-pixel value stack of the k-means (x, y, 1, l, α, β, saliency), columns of its per-superpixel sums:
# the distance reads rows x … β and the colour and saliency rows are filled together, both contiguous.
_X, _Y, _COUNT, _SALIENCY = 0, 1, 2, 6
_LAB = slice(3, 6)
_N_VALUES = 7
# Distance offset of a centre that does not exist: larger than any real distance, far below float32 overflow.
_FAR = 1e30
# The 4 candidate cells of a block, as (row, column) offsets from the block.
_CANDIDATES = ((-1, -1), (-1, 0), (0, -1), (0, 0))


@dataclass(frozen=True, eq=False)
class _Blocks:
    """An image's pixels grouped by the 2 × 2 grid seeds nearest to them (cached per size by :func:`_blocks`).

    For ``cells = (gy, gx)`` grid cells of side ``step`` = S, block ``(r, c)`` covers image rows
    ``r·S − o … (r + 1)·S − o − 1`` and the same columns, ``o = S // 2``: the pixels nearer the seeds (cell centres)
    of cells ``r − 1, r`` × ``c − 1, c`` than any other's. The image is padded to ``(gy + 1) x (gx + 1)`` whole
    blocks; a padding pixel has every value 0, so it adds nothing to any sum. Arrays are read-only:

    * ``xy1`` (B, 3, S·S), float32: x, y and 1 of each block pixel (0 for padding);
    * ``centres`` (B, 4), int: the candidate cells of each block in ``_CANDIDATES`` order, ``K`` = gy · gx (a row of
      sums that stays empty) where the cell would be outside the grid;
    * ``scatter`` (B · 7 · 4,): flat index ``cell · 7 + value`` of each entry of the per-block sums (B, 7, 4);
    * ``own`` (B, 4, S·S), float32: 1 at the candidate that is the pixel's own cell, the seeding grid.
    """

    cells: tuple[int, int]
    step: int
    xy1: NDArray[np.float32]
    centres: NDArray[np.intp]
    scatter: NDArray[np.intp]
    own: NDArray[np.float32]

    def fill_values(self, values: NDArray[np.float32]) -> None:
        """Set up a new ``(B, 7, S·S)`` value stack: rows x, y, 1 from :attr:`xy1` (the other rows are per frame)."""
        values[:, : _COUNT + 1] = self.xy1


def _zero(array: NDArray) -> None:
    """Fill a new work array with zeros (``init`` of :func:`pgv.perceptibility.attention._scratch`)."""
    array.fill(0)


@lru_cache(maxsize=16)
def _distance_weights(compactness: float, step: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Weights ``w`` of the rows (x, y, 1, l, α, β) in SLIC's squared distance and ``−2 w``, ``(6,)`` float32 each.

    Read-only; cached per setting, being the same every frame.
    """
    ratio2 = (compactness / step) ** 2
    weight = np.array([ratio2, ratio2, 0.0, 1.0, 1.0, 1.0], np.float32)
    minus_twice = -2.0 * weight
    for array in (weight, minus_twice):
        array.setflags(write=False)
    return weight, minus_twice


def _to_blocks(
    image: NDArray[np.float32], cells: tuple[int, int], step: int, out: NDArray[np.float32] | None = None
) -> NDArray[np.float32]:
    """``(h, w, c)`` float32 image -> ``(B, c, S·S)`` block layout of :class:`_Blocks` (into ``out``), padding 0."""
    (gy, gx), s = cells, step
    o = s // 2
    c = image.shape[2]
    out = np.empty(((gy + 1) * (gx + 1), c, s * s), np.float32) if out is None else out
    padded = cv2.copyMakeBorder(image, o, s - o, o, s - o, cv2.BORDER_CONSTANT, value=0)
    return _padded_to_blocks(padded, cells, step, out)


def _padded_to_blocks(
    padded: NDArray[np.float32], cells: tuple[int, int], step: int, out: NDArray[np.float32]
) -> NDArray[np.float32]:
    """``((gy + 1)·S, (gx + 1)·S, c)`` image, already padded by ``S // 2`` before -> ``out`` ``(B, c, S·S)``."""
    (gy, gx), s = cells, step
    c = padded.shape[2]
    np.copyto(out.reshape(gy + 1, gx + 1, c, s, s), padded.reshape(gy + 1, s, gx + 1, s, c).transpose(0, 2, 4, 1, 3))
    return out


def _from_blocks(values: NDArray[np.intp], cells: tuple[int, int], step: int) -> NDArray[np.intp]:
    """``(B, S·S)`` block layout -> ``(h, w)`` image, the padding dropped (the inverse of :func:`_to_blocks`)."""
    (gy, gx), s = cells, step
    o = s // 2
    padded = values.reshape(gy + 1, gx + 1, s, s).transpose(0, 2, 1, 3).reshape((gy + 1) * s, (gx + 1) * s)
    return padded[o : o + gy * s, o : o + gx * s]


@lru_cache(maxsize=16)
def _blocks(h: int, w: int, step: int) -> _Blocks:
    """The :class:`_Blocks` of an ``h x w`` image (sides multiples of ``step``)."""
    cells = gy, gx = h // step, w // step
    ys, xs = np.mgrid[:h, :w].astype(np.float32)
    xy1 = _to_blocks(cv2.merge([xs, ys, np.ones((h, w), np.float32)]), cells, step)
    inside = xy1[:, _COUNT] > 0
    cell_y, cell_x = xy1[:, _Y] // step, xy1[:, _X] // step
    r, c = np.divmod(np.arange((gy + 1) * (gx + 1)), gx + 1)
    centres = np.empty((r.size, 4), np.intp)
    own = np.empty((r.size, 4, step * step), np.float32)
    for j, (dr, dc) in enumerate(_CANDIDATES):
        ny, nx = r + dr, c + dc
        centres[:, j] = np.where((ny >= 0) & (ny < gy) & (nx >= 0) & (nx < gx), ny * gx + nx, gy * gx)
        own[:, j] = inside & (cell_y == ny[:, None]) & (cell_x == nx[:, None])
    scatter = (centres[:, None, :] * _N_VALUES + np.arange(_N_VALUES)[None, :, None]).ravel()
    for array in (xy1, centres, scatter, own):
        array.setflags(write=False)
    return _Blocks(cells, step, xy1, centres, scatter, own)


def _sums(values: NDArray[np.float32], member: NDArray[np.float32], blocks: _Blocks) -> NDArray[np.float64]:
    """Per-superpixel sums ``(K + 1, 7)`` of the values of their member pixels (the last row stays empty)."""
    per_block = np.matmul(values, member.transpose(0, 2, 1))  # (B, 7, 4)
    rows = blocks.cells[0] * blocks.cells[1] + 1
    return np.bincount(blocks.scatter, weights=per_block.ravel(), minlength=rows * _N_VALUES).reshape(rows, _N_VALUES)


def _local_kmeans(
    lab: NDArray[np.float32],
    saliency: NDArray[np.float32],
    *,
    step: int,
    compactness: float,
    n_iter: int,
    want_labels: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.intp] | None]:
    """SLIC's local k-means (module docstring): compiled where it was built, else in numpy (:func:`_kmeans_numpy`).

    :mod:`pgv.perceptibility.kernels` says which runs. The compiled loop has the numpy version's arithmetic
    (float32 distances and block sums, float64 totals) in another order of additions, so a pixel within round-off
    of two seeds may choose otherwise.

    Returns
    -------
    sums : (K, 7) ndarray, float64
        Per superpixel: sums of x, y (processing pixels), the pixel count, l, α, β and saliency (columns ``_X`` …
        ``_SALIENCY``). A pixel exactly equidistant from two centres counts in both.
    labels : (h, w) ndarray or None
        With ``want_labels``, each pixel's superpixel (ties to the first candidate).

    Raises
    ------
    ValueError
        If the sides are not positive multiples of ``step``, ``compactness <= 0`` or ``n_iter < 0``.
    """
    h, w = lab.shape[:2]
    if step < 1 or h % step or w % step:
        raise ValueError(f"image sides {w}x{h} must be positive multiples of step={step}")
    if not compactness > 0 or n_iter < 0:
        raise ValueError(f"need compactness > 0 and n_iter >= 0, got {compactness!r}, {n_iter!r}")
    native = kernels.compiled
    if native is None or h == 0 or w == 0:  # (an empty image has no superpixel: the numpy version returns none)
        return _kmeans_numpy(lab, saliency, step, compactness, n_iter, want_labels)
    sums = np.empty(((h // step) * (w // step), _N_VALUES), np.float64)
    labels = np.empty((h, w), np.int64) if want_labels else None
    work = _scratch("superpixels.compiled", (11, h, w))  # the loop's work array, kept from frame to frame
    native.local_kmeans(
        np.ascontiguousarray(lab, np.float32), np.ascontiguousarray(saliency, np.float32),
        h, w, step, float(compactness), int(n_iter), sums, labels, work,
    )
    return sums, None if labels is None else labels.astype(np.intp, copy=False)


def _kmeans_numpy(
    lab: NDArray[np.float32], saliency: NDArray[np.float32], step: int, compactness: float, n_iter: int,
    want_labels: bool,
) -> tuple[NDArray[np.float64], NDArray[np.intp] | None]:
    """:func:`_local_kmeans` vectorized over pixel blocks (module docstring, :class:`_Blocks`), arguments checked:
    the reference of the compiled loop.

    Distances ``|Δcolour|² + (compactness / step)² |Δxy|²`` from each pixel to the 4 seeds around it are one
    batched matrix product; memberships and per-superpixel sums are another. Arrays are kept channel-planar,
    (blocks, values, pixels), because numpy is slow on small trailing axes. The large intermediates (~0.2–0.3 MB
    each at 128 × 72) are work arrays of the calling thread, kept from frame to frame; what is returned is new.

    Returns as :func:`_local_kmeans`.
    """
    h, w = lab.shape[:2]
    blocks = _blocks(h, w, step)
    (gy, gx), o = blocks.cells, step // 2
    n_blocks, n_pixels = blocks.own.shape[0], step * step
    # Work arrays of this thread, reused frame after frame (pgv.perceptibility.attention._scratch): the rows x, y, 1 of
    # the value stack and the zero border of the padded image are written once, when the array is made, so these
    # two are kept per image size and step (the same shapes can come from other sizes, with other borders).
    # Every operation is the one it replaces, into an existing array: the same bits.
    size = (h, w, step)
    values = _scratch(("superpixels.values", size), (n_blocks, _N_VALUES, n_pixels), init=blocks.fill_values)
    padded = _scratch(("superpixels.padded", size), ((gy + 1) * step, (gx + 1) * step, 4), init=_zero)
    # The image and its saliency into the padded image's interior (cv2.merge and cv2.copyMakeBorder in one, with
    # no new array), then to blocks.
    interior = padded[o : o + h, o : o + w]
    merged = cv2.merge([lab, saliency], dst=interior)
    if merged is not interior:  # cv2 made an array of its own (float64 input): cast it in, as the blocks would
        np.copyto(interior, merged)
    _padded_to_blocks(padded, blocks.cells, step, values[:, _LAB.start :])
    member = blocks.own
    sums = _sums(values, member, blocks)
    weight, minus_twice = _distance_weights(compactness, step)  # of the rows x, y, 1, l, α, β
    distance = _scratch("superpixels.distance", (n_blocks, 4, n_pixels))
    # The memberships overwrite the distances (one work array fewer to bring into cache), unless the labels need
    # the last distances.
    nearest = _scratch("superpixels.nearest", (n_blocks, 4, n_pixels)) if want_labels else distance
    closest = _scratch("superpixels.closest", (n_blocks, n_pixels))
    gathered = _scratch("superpixels.gathered", (n_blocks, 4, _LAB.stop))
    for _ in range(n_iter):
        count = sums[:, _COUNT]
        centres = (sums[:, : _LAB.stop] / np.maximum(count, 1.0)[:, None]).astype(np.float32)
        # Weighted squared distance minus the pixel's own |p|² (it does not change the nearest centre), as one
        # product with the rows (x, y, 1, l, α, β): (−2 w c, Σ w c²) · (p, 1). Missing or empty centres get a huge
        # finite offset: an inf would meet the zero padding of the BLAS kernels and make NaNs.
        coefficients = centres * minus_twice
        coefficients[:, _COUNT] = np.where(count > 0, (centres * centres) @ weight, _FAR)
        np.take(coefficients, blocks.centres, axis=0, out=gathered)  # coefficients[blocks.centres], (B, 4, 6)
        np.matmul(gathered, values[:, : _LAB.stop], out=distance)  # (B, 4, S·S)
        # The minimum over the 4 candidates, pairwise (exact, as distance.min(axis=1), and cheaper on this layout).
        np.minimum(np.minimum(distance[:, 0], distance[:, 1], out=closest), distance[:, 2], out=closest)
        np.minimum(closest, distance[:, 3], out=closest)
        member = np.equal(distance, closest[:, None, :], out=nearest)
        sums = _sums(values, member, blocks)
    labels = None
    if want_labels:
        choice = (distance if n_iter else -blocks.own).argmin(axis=1)
        labels = _from_blocks(np.take_along_axis(blocks.centres, choice, axis=1), blocks.cells, step)
    return sums[:-1], labels
