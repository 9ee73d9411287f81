"""A clipmap texture of the reef plane and its rendering into a camera view.

The reef must hold up from 8 m (a few centimetres of reef per pixel) to 1 m (a millimetre or two per pixel),
which no single texture of reasonable size can do over the whole plane. A clipmap stores nested square levels
of the same size in texels, all centred on the plane origin (the target centre, where the camera looks):
level ``k`` covers a square of side ``texel_m · 2**k · size`` at a texel of ``texel_m · 2**k``. So the fine
levels cover only the middle of the reef, which is all a close camera sees, and memory stays
``levels · size² · 3`` bytes.

A view is rendered like trilinear mip-mapping: the level of detail ``lod = log2(footprint / texel_m)`` follows
from the pixel footprint of the homography at the image centre; the two levels around it are warped with
``cv2.warpPerspective`` (linear interpolation) and blended by the fractional part of ``lod``. Where a fine
level does not reach (the periphery of the view), the next coarser level shows through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pgv.synthetic.geometry import backproject_pixels, pixel_footprint

__all__ = ["ClipmapTexture"]


@dataclass(frozen=True)
class ClipmapTexture:
    """Nested square texture levels of the reef plane (module docstring).

    Parameters
    ----------
    levels : sequence of (size, size, 3) ndarray, uint8
        Level 0 (finest) first. Texel ``(i, j)`` of level ``k`` has its centre at plane coordinates
        ``X = (j + 0.5 - size / 2) · t_k``, ``Y = (i + 0.5 - size / 2) · t_k`` with ``t_k = texel_m · 2**k``.
        Channels are whatever the caller stores (the reef scene stores encoded BGR albedo).
    texel_m : float
        Texel size of level 0, metres.
    lod_bias : float
        Added to the level of detail; negative values render sharper (and alias more).
    """

    levels: tuple[NDArray[np.uint8], ...]
    texel_m: float
    lod_bias: float = 0.0

    def __post_init__(self) -> None:
        levels = tuple(np.ascontiguousarray(level) for level in self.levels)
        if not levels:
            raise ValueError("a clipmap needs at least one level")
        size = levels[0].shape[0]
        for k, level in enumerate(levels):
            if level.dtype != np.uint8 or level.ndim != 3 or level.shape[:2] != (size, size):
                raise ValueError(
                    f"level {k} must be a ({size}, {size}, C) uint8 array, got {level.shape} {level.dtype}"
                )
        if not (math.isfinite(self.texel_m) and self.texel_m > 0):
            raise ValueError(f"texel_m must be a positive number of metres, got {self.texel_m!r}")
        if not math.isfinite(self.lod_bias):
            raise ValueError(f"lod_bias must be finite, got {self.lod_bias!r}")
        object.__setattr__(self, "levels", levels)

    @property
    def size(self) -> int:
        """Side of every level, texels."""
        return self.levels[0].shape[0]

    def level_texel_m(self, k: int) -> float:
        """Texel size of level ``k``, metres."""
        return self.texel_m * 2.0**k

    def level_half_extent_m(self, k: int) -> float:
        """Half the side of the square that level ``k`` covers, metres."""
        return 0.5 * self.size * self.level_texel_m(k)

    def plane_to_texel(self, k: int) -> NDArray[np.float64]:
        """Affine map (3 × 3) from plane coordinates (metres) to texel coordinates ``(j, i)`` of level ``k``."""
        t = self.level_texel_m(k)
        offset = 0.5 * self.size - 0.5
        return np.array([[1.0 / t, 0.0, offset], [0.0, 1.0 / t, offset], [0.0, 0.0, 1.0]])

    def sample(self, k: int, xy_m: ArrayLike) -> NDArray[np.float64]:
        """Bilinear samples of level ``k`` at plane points, shape ``(N, C)``; the reference for tests.

        Parameters
        ----------
        k : int
            Level index.
        xy_m : (N, 2) array_like, float, metres (X, Y)
            Points inside the level.
        """
        xy = np.asarray(xy_m, dtype=float)
        ji = xy @ self.plane_to_texel(k)[:2, :2].T + self.plane_to_texel(k)[:2, 2]
        level = self.levels[k]
        j0 = np.clip(np.floor(ji[:, 0]).astype(int), 0, self.size - 2)
        i0 = np.clip(np.floor(ji[:, 1]).astype(int), 0, self.size - 2)
        fj = (ji[:, 0] - j0)[:, None]
        fi = (ji[:, 1] - i0)[:, None]
        top = level[i0, j0] * (1 - fj) + level[i0, j0 + 1] * fj
        bottom = level[i0 + 1, j0] * (1 - fj) + level[i0 + 1, j0 + 1] * fj
        return top * (1 - fi) + bottom * fi

    def level_of_detail(self, H: ArrayLike, width: int, height: int) -> float:
        """Level of detail of a view: ``log2(footprint / texel_m) + lod_bias`` at the image centre."""
        centre = np.array([[(width - 1) / 2.0, (height - 1) / 2.0]])
        footprint = float(pixel_footprint(H, centre)[0])
        if not (math.isfinite(footprint) and footprint > 0):
            return float(len(self.levels) - 1)
        return math.log2(footprint / self.texel_m) + self.lod_bias

    def covers(self, k: int, H: ArrayLike, width: int, height: int) -> bool:
        """Whether level ``k`` contains the whole view (its four corners back-projected onto the plane)."""
        corners = np.array([[-0.5, -0.5], [width - 0.5, -0.5], [width - 0.5, height - 0.5], [-0.5, height - 0.5]])
        xy = backproject_pixels(H, corners)
        limit = self.level_half_extent_m(k) - 2.0 * self.level_texel_m(k)
        return bool(np.all(np.isfinite(xy)) and np.all(np.abs(xy) <= limit))

    def _warp(self, k: int, H_inv: NDArray[np.float64], width: int, height: int, dst: NDArray | None) -> NDArray:
        m = self.plane_to_texel(k) @ H_inv
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        if dst is None:
            return cv2.warpPerspective(self.levels[k], m, (width, height), flags=flags, borderMode=cv2.BORDER_REFLECT)
        return cv2.warpPerspective(
            self.levels[k], m, (width, height), dst=dst, flags=flags, borderMode=cv2.BORDER_TRANSPARENT
        )

    def render(self, H: ArrayLike, width: int, height: int) -> NDArray[np.uint8]:
        """The texture as the camera with homography ``H`` sees it.

        Parameters
        ----------
        H : (3, 3) array_like
            Plane-to-image homography (:func:`.geometry.plane_to_image_homography`).
        width, height : int
            Image size in pixels.

        Returns
        -------
        (height, width, C) ndarray, uint8
        """
        h = np.asarray(H, dtype=float)
        h_inv = np.linalg.inv(h)
        last = len(self.levels) - 1
        lod = min(max(self.level_of_detail(h, width, height), 0.0), float(last))
        fine = min(math.floor(lod), max(last - 1, 0))
        blend = lod - fine  # weight of the coarser level
        base = next((k for k in range(fine + 1, last) if self.covers(k, h, width, height)), last)
        image = self._warp(base, h_inv, width, height, None)
        for k in range(base - 1, fine, -1):
            self._warp(k, h_inv, width, height, image)
        if base == fine:
            return image
        detailed = self._warp(fine, h_inv, width, height, image.copy())
        return cv2.addWeighted(detailed, 1.0 - blend, image, blend, 0.0)
