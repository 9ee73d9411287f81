"""The procedural reef: rock, sand, algae and coral on a plane, a salient target cluster and distractors.

Layout (plane coordinates in metres, :mod:`.geometry`; everything drawn from one seeded generator):

* **Substrate** from fractal fields (:mod:`.noise`): reef pavement (grey-brown rock with olive algal turf),
  mottled at every scale by dark crusts and pale patches, and, beyond ``reef_clear_radius_m`` from the target,
  patches of sand speckled with grains.
* **Background objects**: rocks and rubble (power-law sizes), dull brown and olive massive corals and algae
  tufts, drawn as polygons with crisp anti-aliased edges, cast shadows and dome shading, so that the reef has
  edges and blobs at every scale.
* **Target** at the origin: an irregular region about ``2 · target_radius_m`` across, floored with warm
  encrusting sponge and coralline algae and crowded with saturated coral heads (orange, red, yellow, magenta,
  pink; grooved like brain coral or spotted with polyps) and clusters of tube sponges. Its outline is
  :attr:`ReefScene.target_polygon_m`.
* **Distractors** well away from the target: a few small yellow sponges and bright sand patches.

The albedo (linear reflectance) is stored per clipmap level (:class:`.texture.ClipmapTexture`) as BGR uint8
encoded with gamma 2 (``code = 255 · sqrt(albedo)``, finer steps in the dark); :data:`ALBEDO_LUT` decodes it.
Each level is composed at its own resolution, so edges stay crisp close up, and fades into the upsampled coarser
level along its border, so the levels join without seams.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from statistics import NormalDist

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.synthetic.noise import fractal_levels, missing_octave_amplitude, octave_variance
from pgv.synthetic.texture import ClipmapTexture

__all__ = ["ALBEDO_LUT", "ReefScene", "SceneParams", "level_size_for", "target_outline"]

RGB = tuple[float, float, float]

#: Albedo storage: ``code = 255 · albedo ** (1 / ALBEDO_GAMMA)``.
ALBEDO_GAMMA = 2.0
#: Stored code -> linear albedo, shape (1, 256), for ``cv2.LUT``.
ALBEDO_LUT = ((np.arange(256, dtype=np.float32) / 255.0) ** ALBEDO_GAMMA).reshape(1, 256)
#: Sub-pixel bits of the polygon coordinates given to OpenCV's drawing functions.
_SHIFT = 4
#: Surface detail of an object's body: none, dark crusts (rock), meandering grooves (brain coral), light spots.
_PLAIN, _CRUST, _GROOVE, _SPOTS = 0.0, 1.0, 2.0, 3.0
#: Angles tabulated for the target outline radius.
_ANGLES = 4096


@dataclass(frozen=True)
class _Look:
    """Drawing constants of one kind of object."""

    vertices: int  # of the outline polygon
    wobble: float  # relative amplitude of the outline's low harmonics
    colour_spread: float  # relative brightness spread between objects
    spikes: float = 0.0  # alternate outline vertices pulled in by this fraction (algae tufts)


_LOOKS = {
    "patch": _Look(24, 0.3, 0.0),
    "coral": _Look(24, 0.25, 0.15),
    "rock": _Look(12, 0.35, 0.0),  # rocks take SceneParams.rock_rgb_spread
    "tuft": _Look(16, 0.2, 0.2, spikes=0.45),
    "sponge": _Look(20, 0.3, 0.1),
    "head": _Look(32, 0.2, 0.12),
    "tube": _Look(16, 0.1, 0.1),
}
#: Elongation (minor / major axis) range of object outlines.
_ASPECT = (0.7, 1.0)
#: Target objects stay this fraction of the outline radius inside it; background objects that far outside.
_TARGET_MARGIN = 0.03
#: Fraction of target coral heads that are grooved (brain corals); the others are polyp-spotted.
_GROOVED_FRACTION = 0.5
#: Tubes per sponge cluster (low, high exclusive) and their scatter about the cluster centre, metres.
_TUBES_PER_CLUSTER, _TUBE_SCATTER_M = (3, 7), 0.04
#: Radius of a sponge's osculum (its dark opening) relative to the sponge, and its relative albedo.
_OSCULUM_SCALE, _OSCULUM_ALBEDO = 0.4, 0.12
#: Mottling of the target's encrusting floor (crusts darker, patches lighter by this fraction).
_ENCRUSTING_MOTTLE = 0.3
#: The grain field is clipped to this many of its units before shading the substrate.
_GRAIN_CLIP = 2.0
#: Texels along a level's border that show only the coarser level (the rest of the fade band blends).
_FADE_MARGIN_TEXELS = 4
#: Smallest relief factor (keeps deep grooves and dome rims from going black).
_MIN_RELIEF = 0.05


@dataclass(frozen=True)
class SceneParams:
    """Everything that shapes the reef. Colours are linear RGB albedo in [0, 1]; sizes are in metres.

    Parameters
    ----------
    level_size_px : int or None
        Side of every clipmap level, texels (memory: ``n_levels · level_size_px² · 3`` bytes). None lets the
        simulation choose it for the frame width (:func:`level_size_for`).
    finest_texel_m : float
        Texel of the finest level: 1.25 mm is finer than a 1280-pixel, 90° camera's pixel at 1 m (1.6 mm).
    n_levels : int
        Clipmap levels; the coarsest covers ``level_size_px · finest_texel_m · 2**(n_levels - 1)`` metres.
    lod_bias : float
        Level-of-detail bias of the texture (:class:`.texture.ClipmapTexture`).
    fade_fraction : float
        Width of the band along a level's border where it fades into the coarser level, fraction of its side.
    object_half_extent_m : float
        Background objects fill the square ``|X|, |Y| <= object_half_extent_m``.
    min_object_texels : float
        Objects smaller than this many texels of a level are left out of it (they average into the substrate).
    field_sigma, field_hurst, field_wavelength_m : 4-tuples
        Amplitude of the largest octave, Hurst exponent and largest wavelength of the four substrate fields:
        layout (sand vs reef), cover (algal turf, colour mix), mottle (crusts and patches at every scale) and
        grain (fine detail, coral grooves and polyps).
    edge_sharpness : float
        Edge width of thresholded fields in units of the amplitude of the octave a level lacks (smaller: crisper).
    sand_level, sand_edge : float
        Layout-field threshold above which the floor is sand, and the extra softness of that boundary.
    reef_clear_radius_m, reef_clear_bias : float
        The layout field is lowered by ``reef_clear_bias · exp(-r² / reef_clear_radius_m²)`` around the target,
        so that the target and its surroundings are reef, not bright sand.
    turf_level, turf_edge : float
        Cover-field threshold above which rock carries algal turf, and the extra softness of that boundary.
    crust_level, patch_level : float
        Mottle-field thresholds for dark crusts (above ``crust_level``) and pale patches (below ``-patch_level``).
    crust_darkening, patch_lightening : float
        Relative albedo change of crusts and patches.
    grain_contrast : float
        Relative albedo change of the substrate with the grain field.
    groove_width, groove_darkening : float
        Grooves of brain corals: where ``|grain| < groove_width / 2`` (grain in units of its standard deviation
        at the finest level), darker by ``groove_darkening``.
    spot_level, spot_lightening : float
        Polyp spots: where ``grain > spot_level`` (same units), lighter by ``spot_lightening``. Levels too coarse
        to hold the grain's octaves show the grooves' and spots' mean effect instead.
    sand_rgb, rock_rgb, turf_rgb : RGB
        Substrate colours.
    rock_density_per_m2, rock_diameter_m, rock_rgb_spread :
        Rocks and rubble: count per square metre, diameter range, relative brightness spread.
    size_exponent : float
        Diameters of background objects follow ``n(d) ∝ d^-(1 + size_exponent)``; 2 gives equal covered area per
        octave of size.
    coral_density_per_m2, coral_diameter_m, coral_palette_rgb :
        Dull background corals (massive domes) on the reef.
    tuft_density_per_m2, tuft_diameter_m, tuft_palette_rgb :
        Algae tufts on the reef.
    target_radius_m : float
        Mean radius of the target region.
    target_aspect : float
        Width over height of the target region (wider than tall, like the frame, so that it fills the view at the
        end of the approach).
    target_wobble : float
        Relative amplitude of the harmonics of the target outline.
    target_outline_vertices : int
        Vertices of :attr:`ReefScene.target_polygon_m`.
    target_heads, target_head_diameter_m, target_palette_rgb :
        Coral heads and sponges of the target: count, diameter range, saturated warm colours.
    target_centre_bias : float
        Heads and sponges crowd towards the middle of the target: one at relative radius ρ is kept with
        probability ``1 - target_centre_bias · ρ²`` (0: uniform), so the target is most salient inside, not at its rim.
    target_sponge_clusters, tube_diameter_m :
        Tube-sponge clusters in the target (3 to 6 tubes each) and the tube diameter range.
    target_cover : float
        Fraction of the target's floor under warm encrusting sponge and coralline algae.
    target_edge_fraction : float
        The encrusting floor thins out over this outer fraction of the target radius (no hard rim).
    encrusting_palette_rgb : (RGB, RGB)
        The two colours of the target's encrusting floor.
    distractor_sponges, distractor_diameter_m, distractor_rgb :
        Small yellow sponges away from the target.
    bright_patches, bright_patch_diameter_m, bright_patch_rgb :
        Bright sand patches away from the target.
    distractor_distance_m : (float, float)
        Distance range of the distractors from the target centre.
    shadow_offset, shadow_darkening : float
        Raised objects cast a shadow shifted down (+Y) by ``shadow_offset`` diameters, darker by
        ``shadow_darkening``.
    light_elevation_deg : float
        Angle of the light above the viewing direction, towards −Y (the surface), for dome shading.
    dome_ambient, dome_diffuse : float
        Dome shading ``ambient + diffuse · max(0, n · l)`` of raised objects.
    """

    level_size_px: int | None = None
    finest_texel_m: float = 0.00125
    n_levels: int = 6
    lod_bias: float = -0.25
    fade_fraction: float = 1.0 / 16.0
    object_half_extent_m: float = 20.0
    min_object_texels: float = 1.5
    field_sigma: tuple[float, float, float, float] = (1.0, 1.0, 0.5, 0.3)
    field_hurst: tuple[float, float, float, float] = (0.8, 0.5, 0.1, 0.0)
    field_wavelength_m: tuple[float, float, float, float] = (16.0, 8.0, 2.0, 0.05)
    edge_sharpness: float = 1.0
    sand_level: float = 0.5
    sand_edge: float = 0.08
    reef_clear_radius_m: float = 4.5
    reef_clear_bias: float = 3.0
    turf_level: float = 0.2
    turf_edge: float = 0.25
    crust_level: float = 0.55
    patch_level: float = 0.8
    crust_darkening: float = 0.45
    patch_lightening: float = 0.55
    grain_contrast: float = 0.18
    groove_width: float = 0.5
    groove_darkening: float = 0.6
    spot_level: float = 0.6
    spot_lightening: float = 0.6
    sand_rgb: RGB = (0.50, 0.46, 0.37)
    rock_rgb: RGB = (0.15, 0.14, 0.12)
    turf_rgb: RGB = (0.09, 0.11, 0.045)
    rock_density_per_m2: float = 5.0
    rock_diameter_m: tuple[float, float] = (0.04, 0.6)
    rock_rgb_spread: float = 0.25
    size_exponent: float = 2.0
    coral_density_per_m2: float = 0.5
    coral_diameter_m: tuple[float, float] = (0.2, 2.0)
    coral_palette_rgb: tuple[RGB, ...] = ((0.20, 0.16, 0.09), (0.13, 0.15, 0.10), (0.24, 0.20, 0.14))
    tuft_density_per_m2: float = 6.0
    tuft_diameter_m: tuple[float, float] = (0.03, 0.10)
    tuft_palette_rgb: tuple[RGB, ...] = ((0.12, 0.15, 0.05), (0.16, 0.13, 0.06))
    target_radius_m: float = 1.2
    target_aspect: float = 1.4
    target_wobble: float = 0.08
    target_outline_vertices: int = 96
    target_heads: int = 50
    target_centre_bias: float = 0.8
    target_head_diameter_m: tuple[float, float] = (0.14, 0.45)
    target_palette_rgb: tuple[RGB, ...] = (
        (0.85, 0.36, 0.06),
        (0.72, 0.10, 0.08),
        (0.86, 0.68, 0.08),
        (0.66, 0.10, 0.45),
        (0.80, 0.30, 0.45),
    )
    target_sponge_clusters: int = 33
    tube_diameter_m: tuple[float, float] = (0.03, 0.07)
    target_cover: float = 0.8
    target_edge_fraction: float = 0.3
    encrusting_palette_rgb: tuple[RGB, RGB] = ((0.72, 0.28, 0.10), (0.62, 0.20, 0.32))
    distractor_sponges: int = 2
    distractor_diameter_m: tuple[float, float] = (0.2, 0.35)
    distractor_rgb: RGB = (0.80, 0.66, 0.12)
    bright_patches: int = 3
    bright_patch_diameter_m: tuple[float, float] = (0.6, 1.3)
    bright_patch_rgb: RGB = (0.78, 0.75, 0.66)
    distractor_distance_m: tuple[float, float] = (4.5, 7.5)
    shadow_offset: float = 0.08
    shadow_darkening: float = 0.5
    light_elevation_deg: float = 35.0
    dome_ambient: float = 0.45
    dome_diffuse: float = 0.7

    def __post_init__(self) -> None:
        size = self.level_size_px
        if size is not None and (int(size) != size or size % 8 or size < 64):
            raise ValueError(f"level_size_px must be None or a multiple of 8 and at least 64, got {size!r}")
        if int(self.n_levels) != self.n_levels or not 1 <= self.n_levels <= 12:
            raise ValueError(f"n_levels must be an integer in [1, 12], got {self.n_levels!r}")
        for name in ("finest_texel_m", "target_radius_m", "object_half_extent_m", "reef_clear_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not 0.25 <= self.target_aspect <= 4:
            raise ValueError(f"target_aspect must be in [0.25, 4], got {self.target_aspect!r}")
        if not 0 <= self.target_wobble < 0.5:
            raise ValueError(f"target_wobble must be in [0, 0.5), got {self.target_wobble!r}")
        if not 0 < self.fade_fraction < 0.25:
            raise ValueError(f"fade_fraction must be in (0, 0.25), got {self.fade_fraction!r}")
        if not 0 <= self.target_centre_bias < 1:
            raise ValueError(f"target_centre_bias must be in [0, 1), got {self.target_centre_bias!r}")
        if not 0 < self.target_cover < 1:
            raise ValueError(f"target_cover must be in (0, 1), got {self.target_cover!r}")
        for name in ("target_heads", "target_sponge_clusters", "distractor_sponges", "bright_patches"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {getattr(self, name)!r}")
        if self.target_outline_vertices < 8:
            raise ValueError(f"target_outline_vertices must be at least 8, got {self.target_outline_vertices!r}")
        lo, hi = self.target_head_diameter_m
        if not 0 < lo <= hi < self.target_radius_m:
            raise ValueError(
                f"target_head_diameter_m must be a range (low, high) within (0, target_radius_m), got {(lo, hi)!r}"
            )


def level_size_for(width_px: int) -> int:
    """Clipmap level size for frames ``width_px`` wide: ``2.4 · width`` rounded up to 256, in [512, 2048].

    The finest level a view uses has texels between half and the whole of the pixel footprint at the image
    centre; 2.4 widths of them cover a 90° view with its sway, so the periphery needs no coarser level.
    """
    return int(min(2048, max(512, 256 * math.ceil(2.4 * width_px / 256))))


def target_outline(
    rng: np.random.Generator, radius_m: float, aspect: float, wobble: float, vertices: int
) -> tuple[NDArray[np.float64], Callable[[NDArray, NDArray], NDArray]]:
    """Star-shaped target outline: a wobbly circle stretched to an aspect ratio.

    The circle ``r(θ) = radius · (1 + Σₕ aₕ cos(hθ + φₕ))``, harmonics h = 2..6 with ``aₕ`` uniform in
    ``[0.3, 1] · wobble / sqrt(h - 1)`` and ``φₕ`` uniform, is stretched by ``sqrt(aspect)`` along X and
    ``1 / sqrt(aspect)`` along Y (same area).

    Returns
    -------
    polygon_m : (vertices, 2) ndarray, metres (X, Y)
        The outline, by increasing angle from the +X axis (clockwise on screen, y down).
    relative_radius : callable
        ``relative_radius(X, Y)`` -> how far plane points lie out towards the outline along their ray from the
        centre (0 at the centre, 1 on the outline), for arrays of any shape.
    """
    harmonics = np.arange(2, 7)
    amplitudes = rng.uniform(0.3, 1.0, harmonics.size) * wobble / np.sqrt(harmonics - 1)
    phases = rng.uniform(0, 2 * math.pi, harmonics.size)
    stretch = math.sqrt(aspect)

    def circle(theta: NDArray) -> NDArray:
        return radius_m * (1.0 + np.cos(np.multiply.outer(theta, harmonics) + phases) @ amplitudes)

    table = circle(np.linspace(0, 2 * math.pi, _ANGLES + 1)).astype(np.float32)

    def relative_radius(x: NDArray, y: NDArray) -> NDArray:
        u = np.asarray(x, dtype=np.float32) * np.float32(1 / stretch)
        v = np.asarray(y, dtype=np.float32) * np.float32(stretch)
        theta = np.arctan2(v, u) % np.float32(2 * math.pi)
        return np.hypot(u, v) / np.take(table, (theta * np.float32(_ANGLES / (2 * math.pi))).astype(np.int32))

    theta = np.linspace(0, 2 * math.pi, vertices, endpoint=False)
    r = circle(theta)
    return np.column_stack([r * np.cos(theta) * stretch, r * np.sin(theta) / stretch]), relative_radius


@dataclass(frozen=True)
class _Objects:
    """Polygonal objects of one kind: outlines ``centre + diameter / 2 · shape``."""

    centre: NDArray[np.float64]  # (n, 2) metres
    diameter: NDArray[np.float64]  # (n,) metres
    shape: NDArray[np.float64]  # (n, K, 2) unit outline
    rgb: NDArray[np.float64]  # (n, 3) linear albedo
    detail: float = _PLAIN  # surface detail code
    raised: bool = True  # casts a shadow and is dome-shaded
    oscula: bool = False  # dark opening in the middle (sponges)

    def __len__(self) -> int:
        return len(self.diameter)

    def subset(self, keep: NDArray[np.bool_]) -> _Objects:
        return replace(
            self, centre=self.centre[keep], diameter=self.diameter[keep], shape=self.shape[keep], rgb=self.rgb[keep]
        )


def _blob_shapes(rng: np.random.Generator, n: int, look: _Look) -> NDArray:
    """Random star-shaped unit outlines, shape ``(n, look.vertices, 2)``: low harmonics, elongation, rotation."""
    theta = np.linspace(0, 2 * math.pi, look.vertices, endpoint=False)
    h = np.arange(1, 4)
    amp = rng.uniform(0, look.wobble, (n, h.size)) / h
    phase = rng.uniform(0, 2 * math.pi, (n, h.size))
    r = 1.0 + np.einsum("nh,nkh->nk", amp, np.cos(theta[None, :, None] * h + phase[:, None, :]))
    r *= 1.0 - look.spikes * (np.arange(look.vertices) % 2)[None, :]
    aspect = rng.uniform(*_ASPECT, n)
    rot = rng.uniform(0, math.pi, n)
    x, y = r * np.cos(theta), r * np.sin(theta) * aspect[:, None]
    c, s = np.cos(rot)[:, None], np.sin(rot)[:, None]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def _power_law(rng: np.random.Generator, n: int, lo: float, hi: float, exponent: float) -> NDArray:
    """Sizes in [lo, hi] with density ``∝ d^-(1 + exponent)`` (inverse-CDF sampling)."""
    a, b = lo**-exponent, hi**-exponent
    return (a + rng.uniform(0, 1, n) * (b - a)) ** (-1.0 / exponent)


def _colours(rng: np.random.Generator, palette: tuple[RGB, ...], n: int, spread: float) -> NDArray:
    base = np.asarray(palette, dtype=float)[rng.integers(0, len(palette), n)]
    return np.clip(base * rng.uniform(1 - spread, 1 + spread, (n, 1)), 0.0, 1.0)


def _ramp(f: NDArray[np.float32], edge: float, width: float) -> NDArray[np.float32]:
    """0 below ``edge - width / 2``, 1 above ``edge + width / 2``, linear between."""
    out = f - np.float32(edge)
    out *= np.float32(1.0 / max(width, 1e-6))
    out += np.float32(0.5)
    np.clip(out, 0.0, 1.0, out=out)
    return out


def _encode(albedo: NDArray[np.float32]) -> NDArray[np.uint8]:
    np.clip(albedo, 0.0, 1.0, out=albedo)
    return cv2.convertScaleAbs(cv2.sqrt(albedo), alpha=255.0)


def _bgr_code(rgb: NDArray) -> list[tuple[int, ...]]:
    code = np.round(255.0 * np.sqrt(np.clip(rgb[:, ::-1], 0, 1))).astype(int)
    return [tuple(c) for c in code.tolist()]


@dataclass(frozen=True)
class ReefScene:
    """A generated reef: its clipmap texture and the target outline. Build with :meth:`generate`.

    Attributes
    ----------
    texture : ClipmapTexture
        Albedo levels, BGR uint8, gamma-2 encoded (decode with :attr:`albedo_lut`).
    target_polygon_m : (M, 2) ndarray, float, metres (X, Y)
        Outline of the target region, centred on the plane origin.
    params : SceneParams
    """

    texture: ClipmapTexture
    target_polygon_m: NDArray[np.float64]
    params: SceneParams

    @property
    def albedo_lut(self) -> NDArray[np.float32]:
        """Lookup table (1, 256) float32 from stored codes to linear albedo, for ``cv2.LUT``."""
        return ALBEDO_LUT

    @classmethod
    def generate(cls, params: SceneParams, rng: np.random.Generator) -> ReefScene:
        """Generate the reef: a few seconds and ``n_levels · level_size_px² · 3`` bytes (75 MB at 2048).

        Raises
        ------
        ValueError
            If ``params.level_size_px`` is None (choose one, e.g. with :func:`level_size_for`).
        """
        if params.level_size_px is None:
            raise ValueError("params.level_size_px is None; choose a level size (level_size_for(width))")
        return _Composer(params, rng).build()


class _Composer:
    """Builds the clipmap levels coarse to fine (module docstring)."""

    def __init__(self, params: SceneParams, rng: np.random.Generator) -> None:
        self.p = params
        self.rng = rng
        self.polygon, self._relative_radius = target_outline(
            rng, params.target_radius_m, params.target_aspect, params.target_wobble, params.target_outline_vertices
        )
        # An object of diameter d reaches at most d / 2 · _reach further out in the outline's unstretched frame.
        self._reach = max(math.sqrt(params.target_aspect), 1 / math.sqrt(params.target_aspect))

    # ---- level geometry ---------------------------------------------------------------------------------------
    def _texel(self, k: int) -> float:
        return self.p.finest_texel_m * 2.0**k

    def _to_texels(self, k: int, xy: NDArray) -> NDArray[np.float64]:
        return xy / self._texel(k) + (self.p.level_size_px / 2 - 0.5)

    def _fixed(self, k: int, xy: NDArray) -> NDArray[np.int32]:
        """Plane points -> fixed-point texel coordinates for OpenCV drawing."""
        return np.round(self._to_texels(k, xy) * (1 << _SHIFT)).astype(np.int32)

    @property
    def _fields(self) -> tuple[tuple[float, ...], ...]:
        return self.p.field_sigma, self.p.field_hurst, self.p.field_wavelength_m

    def _edge_widths(self, k: int) -> NDArray[np.float32]:
        return self.p.edge_sharpness * missing_octave_amplitude(self._texel(k), *self._fields)

    # ---- objects ----------------------------------------------------------------------------------------------
    def _extent(self, centre: NDArray, diameter: NDArray) -> tuple[NDArray, NDArray]:
        """Relative radius of object centres and the relative half-size of the objects there."""
        rho = self._relative_radius(centre[:, 0], centre[:, 1]).astype(float)
        scale = rho / np.maximum(np.hypot(centre[:, 0], centre[:, 1]), 1e-9)  # relative radius per metre
        scale = np.where(rho > 0, scale, 1.0 / self.p.target_radius_m)
        return rho, diameter / 2 * self._reach * scale

    def _outside_target(self, centre: NDArray, diameter: NDArray) -> NDArray[np.bool_]:
        rho, half = self._extent(centre, diameter)
        return rho - half > 1 + _TARGET_MARGIN

    def _inside_target(self, centre: NDArray, diameter: NDArray) -> NDArray[np.bool_]:
        rho, half = self._extent(centre, diameter)
        return rho + half <= 1 - _TARGET_MARGIN

    def _scatter(self, density: float, size: tuple[float, float], on_reef: Callable | None) -> tuple[NDArray, ...]:
        """Background objects: uniform positions outside the target (on reef only if ``on_reef``), power-law sizes."""
        p, e = self.p, self.p.object_half_extent_m
        n = round(density * (2 * e) ** 2)
        centre = self.rng.uniform(-e, e, (n, 2))
        diameter = _power_law(self.rng, n, *size, p.size_exponent)
        keep = self._outside_target(centre, diameter)
        if on_reef is not None:
            keep &= on_reef(centre)
        return centre[keep], diameter[keep]

    def _far_points(self, n: int) -> NDArray:
        d = self.rng.uniform(*self.p.distractor_distance_m, n)
        a = self.rng.uniform(0, 2 * math.pi, n)
        return np.column_stack([d * np.cos(a), d * np.sin(a)])

    def _objects(
        self,
        kind: str,
        centre: NDArray,
        diameter: NDArray,
        palette: tuple[RGB, ...],
        spread: float | None = None,
        **style: object,
    ) -> _Objects:
        look = _LOOKS[kind]
        n = len(diameter)
        colour = _colours(self.rng, palette, n, look.colour_spread if spread is None else spread)
        return _Objects(centre, diameter, _blob_shapes(self.rng, n, look), colour, **style)

    def _make_objects(self, on_reef: Callable[[NDArray], NDArray[np.bool_]]) -> list[_Objects]:
        """All objects, in drawing order (floor patches, background, distractors, target)."""
        p, rng = self.p, self.rng
        n = p.bright_patches
        patches = self._objects(
            "patch",
            self._far_points(n),
            rng.uniform(*p.bright_patch_diameter_m, n),
            (p.bright_patch_rgb,),
            raised=False,
        )
        corals = self._objects(
            "coral",
            *self._scatter(p.coral_density_per_m2, p.coral_diameter_m, on_reef),
            p.coral_palette_rgb,
            detail=_SPOTS,
        )
        rocks = self._objects(
            "rock",
            *self._scatter(p.rock_density_per_m2, p.rock_diameter_m, None),
            (p.rock_rgb,),
            p.rock_rgb_spread,
            detail=_CRUST,
        )
        tufts = self._objects(
            "tuft",
            *self._scatter(p.tuft_density_per_m2, p.tuft_diameter_m, on_reef),
            p.tuft_palette_rgb,
            detail=_CRUST,
            raised=False,
        )
        n = p.distractor_sponges
        sponges = self._objects(
            "sponge",
            self._far_points(n),
            rng.uniform(*p.distractor_diameter_m, n),
            (p.distractor_rgb,),
            detail=_SPOTS,
            oscula=True,
        )
        return [patches, corals, rocks, tufts, sponges, *self._target_objects()]

    def _inside_points(self, n: int, diameter: Callable[[int], NDArray]) -> tuple[NDArray, NDArray]:
        """``n`` objects inside the target outline, crowding towards its middle; sizes from ``diameter(count)``."""
        r_box = float(np.abs(self.polygon).max())
        centres, diameters = np.empty((0, 2)), np.empty(0)
        while len(diameters) < n:
            c = self.rng.uniform(-r_box, r_box, (4 * n, 2))
            d = diameter(len(c))
            rho2 = self._relative_radius(c[:, 0], c[:, 1]).astype(float) ** 2
            ok = self._inside_target(c, d) & (self.rng.uniform(0, 1, len(c)) < 1 - self.p.target_centre_bias * rho2)
            centres, diameters = np.vstack([centres, c[ok]]), np.concatenate([diameters, d[ok]])
        return centres[:n], diameters[:n]

    def _target_objects(self) -> list[_Objects]:
        p, rng = self.p, self.rng
        centre, diameter = self._inside_points(
            p.target_heads, lambda m: _power_law(rng, m, *p.target_head_diameter_m, 1.0)
        )
        order = np.argsort(-diameter)  # big heads first, small ones on top
        heads = self._objects("head", centre[order], diameter[order], p.target_palette_rgb)
        grooved = rng.uniform(0, 1, len(heads)) < _GROOVED_FRACTION

        cluster_size = 2 * _TUBE_SCATTER_M + p.tube_diameter_m[1]
        clusters, _ = self._inside_points(p.target_sponge_clusters, lambda m: np.full(m, cluster_size))
        per_cluster = rng.integers(*_TUBES_PER_CLUSTER, len(clusters))
        tube_centre = np.repeat(clusters, per_cluster, axis=0) + rng.normal(0, _TUBE_SCATTER_M, (per_cluster.sum(), 2))
        look = _LOOKS["tube"]
        cluster_rgb = _colours(rng, p.target_palette_rgb, len(clusters), look.colour_spread)  # one colour a cluster
        tubes = _Objects(
            tube_centre,
            rng.uniform(*p.tube_diameter_m, len(tube_centre)),
            _blob_shapes(rng, len(tube_centre), look),
            np.repeat(cluster_rgb, per_cluster, axis=0),
            detail=_SPOTS,
            oscula=True,
        )
        return [replace(heads.subset(grooved), detail=_GROOVE), replace(heads.subset(~grooved), detail=_SPOTS), tubes]

    def _reef_test(self, k: int, f: NDArray[np.float32]) -> Callable[[NDArray], NDArray[np.bool_]]:
        """Which plane points lie on reef (not sand), judged on the coarsest level's layout field."""
        p = self.p
        layout = f[..., 0].copy()
        n = p.level_size_px

        def on_reef(xy: NDArray) -> NDArray[np.bool_]:
            ji = np.clip(np.round(self._to_texels(k, xy)).astype(int), 0, n - 1)
            clear = p.reef_clear_bias * np.exp(-(xy**2).sum(axis=1) / p.reef_clear_radius_m**2)
            return layout[ji[:, 1], ji[:, 0]] - clear < p.sand_level

        return on_reef

    # ---- composition ------------------------------------------------------------------------------------------
    def _substrate(self, k: int, f: NDArray[np.float32]) -> NDArray[np.uint8]:
        """Encoded BGR albedo (N, N, 3) of the floor at level ``k`` from the fields ``f`` (N, N, 4)."""
        p = self.p
        w = self._edge_widths(k)
        n = p.level_size_px
        axis = ((np.arange(n) + 0.5 - n / 2) * self._texel(k)).astype(np.float32)
        clear = cv2.exp((axis[None, :] ** 2 + axis[:, None] ** 2) * np.float32(-1.0 / p.reef_clear_radius_m**2))
        clear *= np.float32(p.reef_clear_bias)
        sand = _ramp(f[..., 0] - clear, p.sand_level, p.sand_edge + w[0])
        turf = _ramp(f[..., 1], p.turf_level, p.turf_edge + w[1])
        turf *= 1 - sand
        mottle, grain = f[..., 2], f[..., 3]
        crust = _ramp(mottle, p.crust_level, w[2])
        patch = _ramp(-mottle, p.patch_level, w[2])
        shade = 1 + np.float32(p.grain_contrast) * np.clip(grain, -_GRAIN_CLIP, _GRAIN_CLIP)
        rock_tone = (1 - np.float32(p.crust_darkening) * crust + np.float32(p.patch_lightening) * patch) * shade
        bare = (1 - sand - turf) * rock_tone
        turf *= rock_tone
        sand *= shade
        planes = [p.rock_rgb[c] * bare + p.turf_rgb[c] * turf + p.sand_rgb[c] * sand for c in (2, 1, 0)]

        inside = np.zeros(sand.shape, np.uint8)
        cv2.fillPoly(inside, [self._fixed(k, self.polygon)], 255, cv2.LINE_AA, _SHIFT)
        if inside.any():  # warm encrusting floor of the target, thinning out towards the outline
            mix = _ramp(f[..., 1], 0.0, 2 * w[1])
            tone = (1 - _ENCRUSTING_MOTTLE * crust + _ENCRUSTING_MOTTLE * patch) * shade
            sigma = float(np.std(mottle))
            x, y = np.meshgrid(axis, axis)
            rim = self._relative_radius(x, y)
            rim -= np.float32(1 - p.target_edge_fraction)
            rim *= np.float32(3 * sigma / p.target_edge_fraction)
            np.maximum(rim, 0, out=rim)
            cover = _ramp(-mottle - rim, -NormalDist(0.0, sigma).inv_cdf(p.target_cover), w[2])
            cover *= inside.astype(np.float32) * np.float32(1 / 255)
            first, second = p.encrusting_palette_rgb
            for plane, c in zip(planes, (2, 1, 0), strict=True):
                colour = (first[c] + (second[c] - first[c]) * mix) * tone
                plane += (colour - plane) * cover
        return cv2.merge([_encode(plane) for plane in planes])

    def _draw(self, k: int, image: NDArray[np.uint8], aux: NDArray[np.float32], kinds: list[_Objects]) -> None:
        """Draw the objects into ``image`` (colour) and ``aux`` (per texel: object centre x, y and radius in
        texels for dome shading, and the surface-detail code)."""
        p = self.p
        t = self._texel(k)
        half = 0.5 * p.level_size_px * t
        for obj in kinds:
            keep = (obj.diameter >= p.min_object_texels * t) & np.all(
                np.abs(obj.centre) - obj.diameter[:, None] < half, axis=1
            )
            if not keep.any():
                continue
            o = obj.subset(keep)
            outline = o.centre[:, None, :] + (o.diameter / 2)[:, None, None] * o.shape
            body = self._fixed(k, outline)
            colour = _bgr_code(o.rgb)
            centre_px = self._to_texels(k, o.centre)
            radius_px = o.diameter / (2 * t) if o.raised else np.zeros(len(o))
            aux_value = [(x, y, r, o.detail) for (x, y), r in zip(centre_px.tolist(), radius_px.tolist(), strict=True)]
            if o.raised:
                shadow = self._fixed(k, outline + np.array([0.0, p.shadow_offset]) * o.diameter[:, None, None])
                dark = _bgr_code(o.rgb * (1 - p.shadow_darkening))
            if o.oscula:
                hole = self._fixed(k, o.centre[:, None, :] + (_OSCULUM_SCALE / 2 * o.diameter)[:, None, None] * o.shape)
                hole_colour = _bgr_code(o.rgb * _OSCULUM_ALBEDO)
            for i in range(len(o)):
                if o.raised:
                    cv2.fillPoly(image, [shadow[i]], dark[i], cv2.LINE_AA, _SHIFT)
                cv2.fillPoly(image, [body[i]], colour[i], cv2.LINE_AA, _SHIFT)
                cv2.fillPoly(aux, [body[i]], aux_value[i], cv2.LINE_8, _SHIFT)
                if o.oscula:
                    cv2.fillPoly(image, [hole[i]], hole_colour[i], cv2.LINE_AA, _SHIFT)

    def _relief(self, k: int, f: NDArray[np.float32], aux: NDArray[np.float32]) -> NDArray[np.uint8]:
        """Dome shading and surface detail of the objects, as a factor on the stored codes:
        ``128 · sqrt(factor)`` in uint8, shape (N, N, 3)."""
        p = self.p
        w = self._edge_widths(k)
        n = p.level_size_px
        cx, cy, radius, code = (aux[..., i] for i in range(4))
        mottle, grain = f[..., 2], f[..., 3]
        raised = radius > 0
        inv_r = np.where(raised, 1.0 / np.maximum(radius, 1e-3), 0.0).astype(np.float32)
        dx = (np.arange(n, dtype=np.float32)[None, :] - cx) * inv_r
        dy = (np.arange(n, dtype=np.float32)[:, None] - cy) * inv_r
        nz = 1 - np.minimum(dx * dx + dy * dy, np.float32(1.0))
        cv2.sqrt(nz, nz)
        elevation = math.radians(p.light_elevation_deg)
        lit = np.maximum(nz * np.float32(math.cos(elevation)) - dy * np.float32(math.sin(elevation)), np.float32(0))
        factor = np.where(raised, np.float32(p.dome_ambient) + np.float32(p.dome_diffuse) * lit, np.float32(1.0))
        factor -= np.float32(p.crust_darkening) * _ramp(mottle, p.crust_level, w[2]) * (code == _CRUST)
        # Grooves and spots in units of the grain's full deviation, blended with their mean effect by the share of
        # the grain's variance that this level holds.
        full = math.sqrt(octave_variance(p.finest_texel_m, *self._fields)[3])
        held = float(octave_variance(self._texel(k), *self._fields)[3]) / full**2
        grain = grain * np.float32(1.0 / full)
        width = float(w[3]) / full
        unit = NormalDist()
        groove = _ramp(-np.abs(grain), -p.groove_width / 2, width) * np.float32(held)
        groove += np.float32((1 - held) * (2 * unit.cdf(p.groove_width / 2) - 1))
        factor -= np.float32(p.groove_darkening) * groove * (code == _GROOVE)
        spots = _ramp(grain, p.spot_level, width) * np.float32(held)
        spots += np.float32((1 - held) * (1 - unit.cdf(p.spot_level)))
        factor += np.float32(p.spot_lightening) * spots * (code == _SPOTS)
        np.maximum(factor, np.float32(_MIN_RELIEF), out=factor)
        scaled = cv2.convertScaleAbs(cv2.sqrt(factor), alpha=128.0)
        return cv2.merge([scaled, scaled, scaled])

    def _fade(self) -> NDArray[np.float32]:
        """Weight (N, N) of a level against the upsampled coarser level: 0 at the border, 1 inside."""
        n = self.p.level_size_px
        i = np.arange(n, dtype=np.float32)
        ramp = np.clip((np.minimum(i, n - 1 - i) - _FADE_MARGIN_TEXELS) / max(2.0, self.p.fade_fraction * n), 0, 1)
        return np.minimum(ramp[None, :], ramp[:, None])

    def build(self) -> ReefScene:
        p = self.p
        levels: list[NDArray[np.uint8]] = [np.empty(0, np.uint8)] * p.n_levels
        kinds: list[_Objects] = []
        fade = self._fade()
        coarser: NDArray[np.uint8] | None = None
        for k, f in fractal_levels(
            self.rng,
            size=p.level_size_px,
            texel_m=p.finest_texel_m,
            n_levels=p.n_levels,
            sigma=p.field_sigma,
            hurst=p.field_hurst,
            largest_wavelength_m=p.field_wavelength_m,
        ):
            if coarser is None:
                kinds = self._make_objects(self._reef_test(k, f))
            image = self._substrate(k, f)
            aux = np.zeros((*image.shape[:2], 4), np.float32)
            self._draw(k, image, aux, kinds)
            image = cv2.multiply(image, self._relief(k, f, aux), scale=1.0 / 128.0)
            if coarser is not None:
                image = cv2.blendLinear(image, _zoom(coarser), fade, 1 - fade)
            levels[k] = coarser = image
        return ReefScene(ClipmapTexture(tuple(levels), p.finest_texel_m, p.lod_bias), self.polygon, p)


def _zoom(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The central half of a coarser level upsampled 2× onto this level's texels."""
    n, margin = image.shape[0], 2
    crop = image[n // 4 - margin : 3 * n // 4 + margin, n // 4 - margin : 3 * n // 4 + margin]
    up = cv2.resize(crop, (crop.shape[1] * 2, crop.shape[0] * 2), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(up[2 * margin : 2 * margin + n, 2 * margin : 2 * margin + n])
