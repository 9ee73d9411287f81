"""Frames as decoders give them: 8-bit YUV 4:2:0 planes, and the two small images the analysis makes from them.

Video decoders output YUV 4:2:0: a full-resolution luma plane ``Y`` and two chroma planes ``U`` (Cb), ``V`` (Cr) at
half resolution in each direction. Converting a whole HD frame to BGR costs about as much as decoding it, yet the
analysis needs colour only in the mask sub-image at the attention resolution (~128 px) and grey levels only at the
tracker's resolution (design §12). :class:`YuvFrame` carries the planes untouched;
:func:`pgv.perceptibility.superpixels.mask_image` crops and area-downsamples each plane to the processing size and
converts only that small image (:func:`yuv_to_bgr`), and the tracker halves the luma plane and maps it to grey
levels (:func:`luma_to_gray`).

Conversion (ITU-R BT.601, the matrix FFmpeg's scaler and OpenCV use for standard-definition and unflagged video):
with ``y' = (Y − 16)·255/219``, ``u' = (U − 128)·255/224``, ``v' = (V − 128)·255/224`` in limited ("TV") range,
or ``y' = Y``, ``u' = U − 128``, ``v' = V − 128`` in full ("PC", JPEG) range,

    R = y' + 1.402 v',   G = y' − 0.344136 u' − 0.714136 v',   B = y' + 1.772 u'

rounded and clipped to 0–255. The grey level of OpenCV's ``BGR2GRAY`` (``0.299 R + 0.587 G + 0.114 B``) of that
colour is ``y'`` itself, because the BT.601 luma weights are those same three numbers; so the tracker's grey image
is the luma plane mapped by one lookup table. Averaging (area downsampling) and this affine conversion commute
except for rounding and the clip at 0 and 255, so the small images differ from those made by converting the full
frame first by about one grey level.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility.colour import check_bgr_image

__all__ = ["YuvFrame", "luma_to_gray", "yuv_from_bgr", "yuv_to_bgr"]

# BT.601: R, G, B from (y', u', v') with u' = Cb, v' = Cr centred; rows in BGR order for OpenCV images.
_YUV_TO_BGR = np.array([[1.0, 1.772, 0.0], [1.0, -0.344136, -0.714136], [1.0, 0.0, 1.402]])
# BT.601 luma weights (R, G, B), as in OpenCV's BGR2GRAY.
_LUMA = np.array([0.299, 0.587, 0.114])


@dataclass(frozen=True, eq=False)
class YuvFrame:
    """One frame as 8-bit YUV 4:2:0 planes (module docstring).

    Attributes
    ----------
    y : (H, W) ndarray, uint8
        Luma.
    u, v : (ceil(H/2), ceil(W/2)) ndarray, uint8
        Chroma Cb and Cr, one sample per 2 × 2 block of luma samples.
    full_range : bool
        Whether the values span 0–255 (JPEG range); False for the usual limited range (Y 16–235, U/V 16–240).

    The planes may be views into a decoder's buffers (rows longer than the image): they are only read.
    """

    y: NDArray[np.uint8]
    u: NDArray[np.uint8]
    v: NDArray[np.uint8]
    full_range: bool = False

    def __post_init__(self) -> None:
        h, w = self.y.shape if self.y.ndim == 2 else (0, 0)
        chroma = ((h + 1) // 2, (w + 1) // 2)
        if not (self.y.ndim == 2 and self.y.size and self.y.dtype == np.uint8
                and self.u.shape == chroma and self.v.shape == chroma
                and self.u.dtype == np.uint8 and self.v.dtype == np.uint8):
            raise ValueError(
                f"a YUV 4:2:0 frame needs a non-empty (H, W) uint8 luma plane and two (ceil(H/2), ceil(W/2)) uint8 "
                f"chroma planes, got {self.y.shape} {self.y.dtype}, {self.u.shape} {self.u.dtype}, "
                f"{self.v.shape} {self.v.dtype}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``, pixels."""
        return int(self.y.shape[0]), int(self.y.shape[1])

    def to_bgr(self) -> NDArray[np.uint8]:
        """The whole frame as an ``(H, W, 3)`` uint8 BGR image (chroma upsampled bilinearly), e.g. to draw on."""
        h, w = self.shape
        if not self.full_range and h % 2 == 0 and w % 2 == 0:  # OpenCV's own I420 conversion (BT.601, limited)
            i420 = np.concatenate([self.y.reshape(-1), self.u.reshape(-1), self.v.reshape(-1)])
            return cv2.cvtColor(i420.reshape(h * 3 // 2, w), cv2.COLOR_YUV2BGR_I420)
        up = [cv2.resize(np.ascontiguousarray(c), (w, h), interpolation=cv2.INTER_LINEAR) for c in (self.u, self.v)]
        return yuv_to_bgr(np.ascontiguousarray(self.y), up[0], up[1], full_range=self.full_range)


def yuv_to_bgr(
    y: NDArray, u: NDArray, v: NDArray, *, full_range: bool = False
) -> NDArray[np.uint8]:
    """BGR of same-sized Y, U, V images (BT.601, module docstring).

    Parameters
    ----------
    y, u, v : (h, w) ndarray, uint8 or float
        Luma and chroma at the same resolution, 8-bit code values.
    full_range : bool
        Full (JPEG) range instead of limited range.

    Returns
    -------
    (h, w, 3) ndarray, uint8
        Rounded and clipped to 0–255.
    """
    planes = [np.asarray(c) for c in (y, u, v)]
    if all(c.dtype == np.uint8 for c in planes):  # one pass: OpenCV rounds and saturates to uint8 itself
        stacked = cv2.merge(planes)
        return cv2.transform(stacked, _affine(full_range)).reshape(stacked.shape)
    stacked = cv2.merge([c.astype(np.float32) for c in planes])
    return cv2.transform(stacked, _affine(full_range)).round().clip(0, 255).astype(np.uint8).reshape(stacked.shape)


def luma_to_gray(y: NDArray[np.uint8], *, full_range: bool = False) -> NDArray[np.uint8]:
    """Grey levels (OpenCV ``BGR2GRAY`` of the BT.601 colour) of a uint8 luma image, same shape."""
    return y if full_range else cv2.LUT(y, _limited_luma_table())


def yuv_from_bgr(image_bgr: NDArray[np.uint8]) -> YuvFrame:
    """The limited-range YUV 4:2:0 planes of a BGR image (the inverse of :func:`yuv_to_bgr`, chroma averaged over
    2 × 2 blocks), as an encoder makes them: the reference the tests hold the planes' path against.

    Parameters
    ----------
    image_bgr : (H, W, 3) ndarray, uint8

    Raises
    ------
    ValueError
        If the image is not a non-empty (H, W, 3) uint8 array.
    """
    check_bgr_image(image_bgr)
    h, w = image_bgr.shape[:2]
    rgb = image_bgr[..., ::-1].astype(np.float64)
    luma = rgb @ _LUMA
    cb = (rgb[..., 2] - luma) / 1.772
    cr = (rgb[..., 0] - luma) / 1.402
    y = np.round(luma * 219.0 / 255.0 + 16.0).clip(0, 255).astype(np.uint8)
    chroma = []
    for c in (cb, cr):
        padded = np.pad(c, ((0, h % 2), (0, w % 2)), mode="edge")
        blocks = padded.reshape(padded.shape[0] // 2, 2, padded.shape[1] // 2, 2).mean(axis=(1, 3))
        chroma.append(np.round(blocks * 224.0 / 255.0 + 128.0).clip(0, 255).astype(np.uint8))
    return YuvFrame(y, chroma[0], chroma[1], full_range=False)


@lru_cache(maxsize=2)
def _affine(full_range: bool) -> NDArray[np.float32]:
    """The 3 × 4 affine matrix from (Y, U, V) code values to (B, G, R)."""
    if full_range:
        scale, offset = np.diag([1.0, 1.0, 1.0]), np.array([0.0, -128.0, -128.0])
    else:
        scale, offset = np.diag([255 / 219, 255 / 224, 255 / 224]), np.array([-16.0, -128.0, -128.0])
    linear = _YUV_TO_BGR @ scale
    affine = np.hstack([linear, (linear @ offset)[:, None]]).astype(np.float32)
    affine.flags.writeable = False
    return affine


@lru_cache(maxsize=1)
def _limited_luma_table() -> NDArray[np.uint8]:
    """256-entry table: limited-range luma code value -> grey level, ``round((Y − 16)·255/219)`` clipped."""
    table = np.round((np.arange(256) - 16.0) * 255.0 / 219.0).clip(0, 255).astype(np.uint8)
    table.flags.writeable = False
    return table
