"""Drawing one frame's analysis on a BGR image, as the paper's Fig. 5: shared by ``pgv plot`` and the overlay video.

Marker conventions (also the legend of Fig. 5):

* attention mask: yellow rectangle;
* FOAs: small dots in the colour of their id (:func:`foa_colour`, the same colours as every figure);
* convex hull: blue polygon through the vertices; vertices: blue circles (paper, Section V);
* removed vertices: magenta crosses;
* hull centre: red circle (paper, Section V); image centre: white crosshair;
* servo error vector (design §7): orange arrow from the image centre to the hull centre.

Coordinates are full-image pixels ``(x, y)``, origin top-left, x right, y down (``pgv.perceptibility.camera``).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CENTRE_BGR",
    "ERROR_BGR",
    "FOA_PALETTE_SIZE",
    "IMAGE_CENTRE_BGR",
    "MASK_BGR",
    "REMOVED_BGR",
    "VERTEX_BGR",
    "draw_analysis",
    "foa_colour",
    "foa_colour_bgr",
]

# Matplotlib's tab20, dark shades first so that consecutive ids differ in hue; its two greys are left out
# because grey means "context" (all FOAs, kept vertices) in the figures.
_FOA_PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
    "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5",
)  # fmt: skip

#: Number of distinct FOA colours; id i and id i + FOA_PALETTE_SIZE share one.
FOA_PALETTE_SIZE = len(_FOA_PALETTE)

MASK_BGR = (0, 230, 255)
VERTEX_BGR = (255, 0, 0)
REMOVED_BGR = (255, 0, 255)
CENTRE_BGR = (0, 0, 255)
IMAGE_CENTRE_BGR = (255, 255, 255)
ERROR_BGR = (0, 140, 255)

_SHIFT = 4  # sub-pixel drawing: OpenCV takes coordinates multiplied by 2**_SHIFT
_OUTLINE_BGR = (0, 0, 0)


def foa_colour(foa_id: int) -> tuple[float, float, float]:
    """RGB colour in [0, 1] of an FOA id, cycling through an 18-colour qualitative palette.

    The one place that maps ids to colours: figures and annotated frames agree on every id.
    """
    hexcode = _FOA_PALETTE[int(foa_id) % FOA_PALETTE_SIZE]
    return tuple(int(hexcode[i : i + 2], 16) / 255.0 for i in (1, 3, 5))  # type: ignore[return-value]


def foa_colour_bgr(foa_id: int) -> tuple[int, int, int]:
    """The colour of :func:`foa_colour` as an OpenCV BGR triple of 0-255 ints."""
    r, g, b = foa_colour(foa_id)
    return round(b * 255), round(g * 255), round(r * 255)


def _fixed(xy: ArrayLike) -> tuple[int, int]:
    """A pixel point as OpenCV's fixed-point integers for ``shift=_SHIFT``."""
    x, y = np.asarray(xy, dtype=float)
    return round(x * (1 << _SHIFT)), round(y * (1 << _SHIFT))


def _is_point(xy: ArrayLike | None) -> bool:
    return xy is not None and bool(np.all(np.isfinite(np.asarray(xy, dtype=float))))


def draw_analysis(
    frame_bgr: NDArray[np.uint8],
    *,
    mask_box: Sequence[float] | None,
    foa_xy: ArrayLike,
    foa_ids: ArrayLike,
    is_vertex: ArrayLike,
    removed: ArrayLike,
    hull_centre: ArrayLike | None,
    image_centre: ArrayLike,
    error_vector: bool = True,
    text_lines: Sequence[str] = (),
) -> NDArray[np.uint8]:
    """Draw the mask, FOAs, convex hull, vertices, removed vertices, hull centre and servo error on a frame.

    Parameters
    ----------
    frame_bgr : (H, W, 3) ndarray, uint8, BGR
        The video frame; not modified.
    mask_box : (x0, y0, x1, y1) floats, pixels, or None
        The attention mask (x1, y1 exclusive); None draws no mask.
    foa_xy : (N, 2) array_like, float, pixels (x, y)
        FOA positions.
    foa_ids : (N,) array_like, int
        FOA ids, for their colours.
    is_vertex, removed : (N,) array_like, bool
        Whether each FOA is a convex-hull vertex / was removed by the classification (Section IV-A).
    hull_centre : (2,) array_like, pixels (x, y), or None
        Centre of the convex hull; None or NaN draws neither centre nor error vector.
    image_centre : (2,) array_like, pixels (x, y)
        Principal point (cx, cy).
    error_vector : bool
        Draw the servo error, image centre -> hull centre (design §7).
    text_lines : sequence of str
        Lines written top-left (e.g. frame, time, overall perceptibility); ASCII only (OpenCV's Hershey fonts).

    Returns
    -------
    (H, W, 3) ndarray, uint8, BGR
        An annotated copy of ``frame_bgr``.
    """
    out = np.ascontiguousarray(frame_bgr, dtype=np.uint8).copy()
    if out.ndim != 3 or out.shape[2] != 3:
        raise ValueError(f"frame_bgr must be an (H, W, 3) BGR image, got shape {out.shape}")
    xy = np.asarray(foa_xy, dtype=float).reshape(-1, 2)
    ids = np.asarray(foa_ids, dtype=int).reshape(-1)
    vertex = np.asarray(is_vertex, dtype=bool).reshape(-1)
    gone = np.asarray(removed, dtype=bool).reshape(-1)
    if not (len(ids) == len(vertex) == len(gone) == len(xy)):
        raise ValueError(
            f"foa_xy, foa_ids, is_vertex and removed must have one entry per FOA, got "
            f"{len(xy)}, {len(ids)}, {len(vertex)}, {len(gone)}"
        )
    # Line widths and marker sizes follow the image size so that 320x240 and 4K frames read alike.
    unit = max(1.0, min(out.shape[:2]) / 360.0)
    thick = max(1, round(unit))
    aa = cv2.LINE_AA

    if mask_box is not None and np.all(np.isfinite(mask_box)):
        x0, y0, x1, y1 = (float(v) for v in mask_box)
        cv2.rectangle(out, _fixed((x0, y0)), _fixed((x1 - 1, y1 - 1)), MASK_BGR, thick, aa, _SHIFT)

    if vertex.sum() >= 3:
        hull = cv2.convexHull(xy[vertex].astype(np.float32)).reshape(-1, 2)  # orders the vertices around the hull
        poly = np.array([_fixed(p) for p in hull], dtype=np.int32)
        cv2.polylines(out, [poly], True, VERTEX_BGR, thick, aa, _SHIFT)

    dot = round(2.5 * unit * (1 << _SHIFT))
    ring = round(5.5 * unit * (1 << _SHIFT))
    for p, foa_id, v in zip(xy, ids, vertex, strict=True):
        cv2.circle(out, _fixed(p), dot + (1 << _SHIFT), _OUTLINE_BGR, -1, aa, _SHIFT)
        cv2.circle(out, _fixed(p), dot, foa_colour_bgr(int(foa_id)), -1, aa, _SHIFT)
        if v:
            cv2.circle(out, _fixed(p), ring, VERTEX_BGR, thick + 1, aa, _SHIFT)

    arm = 7.0 * unit  # past the vertex ring; thin, so that the id colour of the dot still shows
    for x, y in xy[gone]:
        for dx, dy in ((arm, arm), (arm, -arm)):
            cv2.line(out, _fixed((x - dx, y - dy)), _fixed((x + dx, y + dy)), REMOVED_BGR, thick, aa, _SHIFT)

    cx, cy = np.asarray(image_centre, dtype=float)
    for dx, dy in ((8.0 * unit, 0.0), (0.0, 8.0 * unit)):
        cv2.line(out, _fixed((cx - dx, cy - dy)), _fixed((cx + dx, cy + dy)), IMAGE_CENTRE_BGR, thick, aa, _SHIFT)
    if _is_point(hull_centre):
        centre = np.asarray(hull_centre, dtype=float)
        if error_vector and np.hypot(*(centre - (cx, cy))) > 1.0:
            cv2.arrowedLine(out, _fixed((cx, cy)), _fixed(centre), ERROR_BGR, thick, aa, _SHIFT, 0.15)
        cv2.circle(out, _fixed(centre), ring, CENTRE_BGR, thick + 1, aa, _SHIFT)

    scale = 0.45 * unit
    line_height = round(18 * unit)
    for i, text in enumerate(text_lines):
        org = (round(6 * unit), round(6 * unit) + line_height * (i + 1))
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, _OUTLINE_BGR, thick + 2, aa)
        cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thick, aa)
    return out
