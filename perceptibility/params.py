"""Every tunable constant of pgv, with its default: the one place that owns defaults.

Each group is a frozen dataclass validated on construction (a ``ValueError`` names the bad field and value).
The attention recipe follows design §4 (after Itti, Koch & Niebur 1998 and Maldonado-Ramírez & Torres-Méndez 2016),
the tracking settings design §5. Lengths are in pixels of the full frame unless the name says otherwise
(``*_steps``: superpixel grid steps; ``*_levels``: Gaussian-pyramid levels).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from types import MappingProxyType
from typing import Any

__all__ = [
    "ANALYSIS_OPTIONS",
    "DEFAULT_POLICY",
    "DEFAULT_RULE",
    "MASK_CENTRES",
    "MASK_GROWTHS",
    "PERCEPTIBILITY_UNITS",
    "POLICIES",
    "RULES",
    "SERVO_AIMS",
    "SERVO_DERIVATIVES",
    "TASKS",
    "TASK_COMPONENTS",
    "AnalysisParams",
    "AttentionParams",
    "MaskParams",
    "RemovalParams",
    "ServoParams",
    "SuperpixelParams",
    "TrackingParams",
    "parse_boundaries",
    "parse_scales",
]


def _check(ok: bool, name: str, value: object, requirement: str) -> None:
    if not ok:
        raise ValueError(f"{name} must be {requirement}, got {value!r}")


def _finite(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_numbers(params: object) -> None:
    """Every float field must be a finite real number, every int field an int (bools are refused)."""
    for f in fields(params):  # type: ignore[arg-type]
        value = getattr(params, f.name)
        if f.type == "int":
            _check(_is_int(value), f.name, value, "an integer")
        elif f.type == "float":
            _check(_finite(value), f.name, value, "a finite number")


@dataclass(frozen=True)
class AttentionParams:
    """Underwater visual attention: colour, Itti–Koch–Niebur centre–surround and weights (design §4).

    Pyramid levels are counted as in Itti et al. (1998), whose level 0 is a ~512–640 px image: the processing
    image (longer side ``long_side``, 128 px) plays the role of Itti's level ``base_level`` = 2, so the
    published centres c ∈ {2, 3, 4} and surrounds s = c + δ, δ ∈ {3, 4} keep their meaning (the coarsest
    surround, level 8, is a few pixels wide, as in the original).
    """

    #: Longer side, in pixels, of the processing copy of the mask sub-image (never enlarged). Sets the speed:
    #: attention and superpixels cost about 25 % less at 128 than at 160 px, with the same FOAs on target and
    #: drift on the synthetic dives (README, "Speed and memory").
    long_side: int = 128
    #: Itti pyramid level represented by the processing image (level 0 would be 2**base_level times larger).
    base_level: int = 2
    #: Centre levels c of the centre–surround differences (Itti 1998: 2, 3, 4).
    centre_levels: tuple[int, ...] = (2, 3, 4)
    #: Surround offsets δ, surround level s = c + δ (Itti 1998: 3, 4).
    surround_deltas: tuple[int, ...] = (3, 4)
    #: Level at which feature maps are area-averaged, normalized by N(·) and summed (Itti 1998: 4).
    sum_level: int = 4
    #: Weight of the intensity (l) conspicuity map.
    weight_intensity: float = 1.0
    #: Weight of the yellow–blue (α) map: above intensity, yellow is rare at depth.
    weight_yellow_blue: float = 1.5
    #: Weight of the red–cyan (β) map: highest, red is absorbed first by water and so is the rarest cue.
    weight_red_cyan: float = 2.0
    #: Gain on chromatic deviations towards the water tint (bluer, greener/cyan than the frame median), in [0, 1].
    tint_damping: float = 0.5
    #: Local maxima below this fraction of a map's maximum are ignored by the normalization operator N(·).
    peak_threshold: float = 0.1
    #: Percentile (0–100) at the bottom of each channel's band (the band excludes targets of a few % of the image).
    stretch_low_percentile: float = 5.0
    #: Percentile (0–100) at the top of each channel's band.
    stretch_high_percentile: float = 95.0
    #: Smallest band (lαβ log10 units) a channel is stretched over: ~7× the chroma noise of 8-bit video.
    stretch_min_range: float = 0.01

    def __post_init__(self) -> None:
        _check_numbers(self)
        _check(self.long_side >= 8, "long_side", self.long_side, "at least 8 pixels")
        _check(self.base_level >= 0, "base_level", self.base_level, ">= 0")
        for name in ("centre_levels", "surround_deltas"):
            value = getattr(self, name)
            _check(
                isinstance(value, tuple) and len(value) > 0 and all(_is_int(v) and v >= 1 for v in value),
                name,
                value,
                "a non-empty tuple of integers >= 1",
            )
        _check(min(self.centre_levels) >= self.base_level, "centre_levels", self.centre_levels, ">= base_level")
        _check(self.sum_level >= self.base_level, "sum_level", self.sum_level, ">= base_level")
        for name in ("weight_intensity", "weight_yellow_blue", "weight_red_cyan"):
            _check(getattr(self, name) >= 0, name, getattr(self, name), ">= 0")
        weights = (self.weight_intensity, self.weight_yellow_blue, self.weight_red_cyan)
        _check(sum(weights) > 0, "weight_intensity", weights, "weights with a positive sum")
        _check(0 <= self.tint_damping <= 1, "tint_damping", self.tint_damping, "in [0, 1]")
        _check(0 <= self.peak_threshold < 1, "peak_threshold", self.peak_threshold, "in [0, 1)")
        lo, hi = self.stretch_low_percentile, self.stretch_high_percentile
        _check(0 <= lo < hi, "stretch_low_percentile", lo, "in [0, stretch_high_percentile)")
        _check(hi <= 100, "stretch_high_percentile", hi, "<= 100")
        _check(self.stretch_min_range > 0, "stretch_min_range", self.stretch_min_range, "> 0")

    @property
    def n_levels(self) -> int:
        """Number of processing-pyramid levels needed (level 0 = the processing image)."""
        return max(self.centre_levels) + max(self.surround_deltas) - self.base_level + 1


@dataclass(frozen=True)
class SuperpixelParams:
    """SLIC superpixels on the processing image and their descriptors (design §4; Achanta et al. 2012)."""

    #: Approximate number of superpixels in the mask sub-image (a square grid of this many cells seeds them).
    n_segments: int = 150
    #: SLIC compactness m in stretched-colour units: a spatial offset of one grid step weighs like this colour gap.
    compactness: float = 0.4
    #: Assignment/update iterations of the local k-means (SLIC uses 10; from a grid start, 2 give the same FOAs on
    #: target and drift as 3 on the synthetic dives, at 0.1 ms less per frame).
    n_iter: int = 2
    #: Superpixels smaller than this fraction of a grid cell are fragments and give no candidate.
    min_area_fraction: float = 0.25

    def __post_init__(self) -> None:
        _check_numbers(self)
        _check(self.n_segments >= 1, "n_segments", self.n_segments, ">= 1")
        _check(self.compactness > 0, "compactness", self.compactness, "> 0")
        _check(self.n_iter >= 0, "n_iter", self.n_iter, ">= 0")
        _check(0 <= self.min_area_fraction < 1, "min_area_fraction", self.min_area_fraction, "in [0, 1)")


@dataclass(frozen=True)
class TrackingParams:
    """FOA selection, matching and positional refinement (design §5)."""

    #: Number N of focus-of-attention points kept (paper: 10, of which it classifies 5 in its example).
    n_foas: int = 10
    #: Minimum distance between FOAs (inhibition of return), pixels of the full frame.
    min_spacing_px: float = 16.0
    #: Only candidates with at least this fraction of the top saliency may become new FOAs.
    min_saliency_fraction: float = 0.35
    #: A matched FOA whose superpixel's saliency falls below this fraction of the top saliency is lost (0: never).
    keep_saliency_fraction: float = 0.3
    #: Weight of the normalized colour distance in the matching cost.
    colour_weight: float = 0.5
    #: Weight of the normalized position distance in the matching cost.
    position_weight: float = 0.5
    #: Colour distance (Euclidean, stretched lαβ) that counts as 1 in the cost.
    colour_scale: float = 0.25
    #: Position distance, in superpixel grid steps, that counts as 1 in the cost.
    position_scale_steps: float = 1.0
    #: Largest matching cost of a valid pair; pairs above it are no match and the FOA is lost.
    gate: float = 1.0
    #: Rate of the exponential update of a matched FOA's colour descriptor towards its candidate's (0: frozen).
    colour_smoothing: float = 0.3
    #: Lucas–Kanade window side, pixels of the (possibly halved) grayscale image.
    lk_window: int = 15
    #: Lucas–Kanade pyramid levels above the base.
    lk_levels: int = 2
    #: The grayscale image is halved until its longer side is at most this (speed; sub-pixel LK keeps accuracy).
    lk_max_side: int = 320
    #: Largest forward–backward LK error, full-frame pixels, for a point to count as tracked.
    lk_fb_max_px: float = 1.0
    #: When LK fails for a matched FOA: True moves it to its candidate's centroid, False loses it.
    lk_fallback_to_candidate: bool = True

    def __post_init__(self) -> None:
        _check_numbers(self)
        _check(self.n_foas >= 1, "n_foas", self.n_foas, ">= 1")
        _check(self.min_spacing_px >= 0, "min_spacing_px", self.min_spacing_px, ">= 0")
        _check(0 <= self.min_saliency_fraction <= 1, "min_saliency_fraction", self.min_saliency_fraction, "in [0, 1]")
        _check(
            0 <= self.keep_saliency_fraction <= 1, "keep_saliency_fraction", self.keep_saliency_fraction, "in [0, 1]"
        )
        for name in ("colour_weight", "position_weight"):
            _check(getattr(self, name) >= 0, name, getattr(self, name), ">= 0")
        _check(self.colour_weight + self.position_weight > 0, "colour_weight", self.colour_weight, "weights > 0 in sum")
        for name in ("colour_scale", "position_scale_steps", "gate", "lk_fb_max_px"):
            _check(getattr(self, name) > 0, name, getattr(self, name), "> 0")
        _check(0 <= self.colour_smoothing <= 1, "colour_smoothing", self.colour_smoothing, "in [0, 1]")
        _check(self.lk_window >= 3 and self.lk_window % 2 == 1, "lk_window", self.lk_window, "an odd integer >= 3")
        _check(self.lk_levels >= 0, "lk_levels", self.lk_levels, ">= 0")
        _check(self.lk_max_side >= 16, "lk_max_side", self.lk_max_side, ">= 16")
        _check(
            isinstance(self.lk_fallback_to_candidate, bool),
            "lk_fallback_to_candidate",
            self.lk_fallback_to_candidate,
            "a bool",
        )


# --- mask schedule, servo and the whole analysis (design §6, §7, §11) ---------------------------------------

MASK_GROWTHS = ("step", "linear")
#: Where the attention mask is centred (:mod:`pgv.perceptibility.mask`): on the image centre (the paper) or on the
#: hull centre of the previous frame's kept FOAs.
MASK_CENTRES = ("image", "hull")


@dataclass(frozen=True)
class MaskParams:
    """Mask schedule (design §6; paper Section V, Fig. 4).

    Attributes
    ----------
    scales : tuple of float
        Mask side as a fraction of the image side, one per segment, in (0, 1]. Paper: 1/3 (far),
        1/2 (medium), 1 (close).
    growth : {"step", "linear"}
        ``step``: constant within a segment; ``linear``: from ``scales[0]`` to ``scales[-1]`` over the dive.
    boundaries : tuple of float, optional
        First frame (or second) of each segment; ``None`` splits the analyzed frames into equal parts.
    boundaries_in_seconds : bool
        Whether ``boundaries`` are seconds (converted with the video's frame rate) rather than frames.
    centre : {"image", "hull"}
        ``image``: the mask is centred on the image centre (the paper's "same coordinate center"; the default of
        ``pgv analyze``); ``hull``: on the servo's hull centre of the previous analyzed frame (the image centre until
        there is one), shifted to stay inside the image, so the mask follows the tracked target; the scales are the
        same. ``hull`` is the closed loop's default (:data:`pgv.synthetic.closed_loop.CLOSED_LOOP_MASK_CENTRE`),
        where the vehicle turns towards the hull and so keeps the mask near the image centre; on a recorded video
        nothing turns the camera, and a mask that follows the hull follows the replacements towards the most
        salient point and wanders off (README, "Does it work?").
    """

    scales: tuple[float, ...] = (1 / 3, 1 / 2, 1.0)
    growth: str = "step"
    boundaries: tuple[float, ...] | None = None
    boundaries_in_seconds: bool = False
    centre: str = "image"

    def __post_init__(self) -> None:
        if not self.scales:
            raise ValueError("mask scales must not be empty")
        for s in self.scales:
            if not (0.0 < s <= 1.0):
                raise ValueError(f"mask scale must be in (0, 1], got {s!r}")
        if self.growth not in MASK_GROWTHS:
            raise ValueError(f"growth must be one of {MASK_GROWTHS}, got {self.growth!r}")
        if self.centre not in MASK_CENTRES:
            raise ValueError(f"mask centre must be one of {', '.join(MASK_CENTRES)}, got {self.centre!r}")
        if self.boundaries is not None:
            if len(self.boundaries) != len(self.scales):
                raise ValueError(f"{len(self.boundaries)} segment boundaries given for {len(self.scales)} mask scales")
            if any(not math.isfinite(b) or b < 0 for b in self.boundaries):
                raise ValueError(f"segment boundaries must be >= 0, got {list(self.boundaries)}")
            if any(b >= a for a, b in zip(self.boundaries[1:], self.boundaries[:-1], strict=True)):
                raise ValueError(f"segment boundaries must increase, got {list(self.boundaries)}")


#: Sources of the servo's error rate (the same as :data:`pgv.perceptibility.servo.DERIVATIVES`).
SERVO_DERIVATIVES: tuple[str, ...] = ("hull", "foas")
#: Aim points of the servo (the same as :data:`pgv.perceptibility.servo.AIMS`).
SERVO_AIMS: tuple[str, ...] = ("hull", "salient")


@dataclass(frozen=True)
class ServoParams:
    """PD visual-servo gains (design §7): ``r = kp·e + kd·de/dt`` with the error ``e`` in pixels.

    The yaw defaults are tuned on closed-loop synthetic dives (``pgv simulate --closed-loop``, 640 × 360,
    f = 320 px; :mod:`pgv.synthetic.closed_loop`; ``scripts/closed_loop_table.py``). The plant is ``ė ≈ -f·r``,
    so ``kp`` sets a loop time constant ``1 / (f·kp)``: 1.0 s at f = 320 px. When FOAs were replaced every frame the
    hull centre jumped whenever FOAs were replaced and a derivative term turned each jump into a yaw-rate spike, so
    ``kd`` was 0; with the default removal policy (:mod:`pgv.perceptibility.policy`) FOAs live for tens of frames
    and the hull centre moves smoothly (median 0.6 px per frame on the sample), so the loop is PD. With the servo
    aimed at the hull centre, every gain tried (kd 0.0003-0.0016 at kp 0.003, and kp 0.002 or 0.004) but kd 0.0012
    left one to three of the README's 15 closed-loop dives (``scripts/closed_loop_table.py``, seeds 7, 11, 12) below
    90% of frames centred, a different dive for each gain, and kd 0.0012 failed 10 of 25 dives at seeds 1-5: the
    failures were of the aim (the FOAs sat on one side of the target), not of the control. Aimed at the salient
    centroid (``aim = "salient"``, the closed loop's default), ``kp = 0.003``, ``kd = 0.0003`` centre all 15 in
    >= 90% of frames (worst 95.8%) and 24 of 25 dives at seeds 1-5 (README, "Closed loop").
    The gains are per pixel: for frames of another width, scale them by ``640 / width`` to keep the time constant.

    Attributes
    ----------
    yaw_kp : float
        Proportional yaw gain, rad/s per pixel of horizontal error.
    yaw_kd : float
        Derivative yaw gain, rad per pixel (rad/s per px/s); 0 makes the yaw law proportional only.
    pitch_kp, pitch_kd : float
        The same for pitch on the vertical error; 0 disables the pitch command (the paper steers yaw only).
    aim : {"hull", "salient"}
        What the error is measured on: ``hull``, the centre of the kept FOAs' hull (the paper; ``pgv analyze``'s
        default); ``salient``, the centroid of the frame's salient superpixels
        (:func:`pgv.perceptibility.servo.salient_centre`; the hull centre when none is salient), which does not depend
        on which physical points the FOAs started on (the closed loop's default,
        :data:`pgv.synthetic.closed_loop.CLOSED_LOOP_AIM`).
    aim_saliency : float
        ``salient``: a superpixel counts when its saliency is at least this fraction of the frame's highest; in [0, 1].
    derivative : {"hull", "foas"}
        Source of the error rate of the derivative term: ``hull`` differences the hull-centre error from frame to
        frame; ``foas`` is the mean image velocity of the FOAs present in both frames
        (:func:`pgv.perceptibility.servo.matched_motion_rate`), which does not jump when FOAs are added or removed.
    """

    yaw_kp: float = 0.003
    yaw_kd: float = 0.0003
    pitch_kp: float = 0.0
    pitch_kd: float = 0.0
    derivative: str = "hull"
    aim: str = "hull"
    aim_saliency: float = 0.5

    def __post_init__(self) -> None:
        for name in ("yaw_kp", "yaw_kd", "pitch_kp", "pitch_kd"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"servo gain {name} must be finite, got {getattr(self, name)!r}")
        if self.derivative not in SERVO_DERIVATIVES:
            raise ValueError(f"servo derivative must be one of {', '.join(SERVO_DERIVATIVES)}, got {self.derivative!r}")
        if self.aim not in SERVO_AIMS:
            raise ValueError(f"servo aim must be one of {', '.join(SERVO_AIMS)}, got {self.aim!r}")
        if not (math.isfinite(self.aim_saliency) and 0.0 <= self.aim_saliency <= 1.0):
            raise ValueError(f"servo aim_saliency must be in [0, 1], got {self.aim_saliency!r}")


#: Removal policies (:mod:`pgv.perceptibility.policy`): which flagged vertices are removed, and when.
POLICIES: tuple[str, ...] = ("every", "persist", "anticipate", "hybrid")
#: The default policy of every rule but ``paper`` (whose default is the paper's ``every``); README, "Does it work?".
DEFAULT_POLICY = "anticipate"


@dataclass(frozen=True)
class RemovalParams:
    """Removal policy on top of the rule (:mod:`pgv.perceptibility.policy`; design §3).

    Attributes
    ----------
    policy : {"every", "persist", "anticipate", "hybrid"}, optional
        ``None`` picks the rule's default: ``every`` for ``paper`` (the paper, literally), :data:`DEFAULT_POLICY`
        for the others (:class:`AnalysisParams` resolves it).
    persist_frames : int
        ``persist``: consecutive analyzed frames a vertex must be flagged before it is removed.
    horizon_frames : float
        ``anticipate``: a hull vertex is removed when its predicted frames-to-exit (analyzed frames) is at most
        this.
    refresh_frames : int
        ``hybrid``: consecutive analyzed frames a vertex must be flagged before it is removed even though no exit is
        predicted (1 s at 20 frames/s).
    velocity_window : int
        Analyzed frames over which a FOA's image velocity is differentiated.
    margin_gain : float
        How much the rule's margin shortens the predicted frames-to-exit (``T = d / (1 + gain · margin)``); 0
        ignores the margin.
    """

    policy: str | None = None
    persist_frames: int = 5
    horizon_frames: float = 10.0
    refresh_frames: int = 20
    velocity_window: int = 3
    margin_gain: float = 1.0

    def __post_init__(self) -> None:
        _check_numbers(self)
        if self.policy is not None and self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {', '.join(POLICIES)}; got {self.policy!r}")
        _check(self.persist_frames >= 1, "persist_frames", self.persist_frames, ">= 1")
        _check(self.horizon_frames >= 0, "horizon_frames", self.horizon_frames, ">= 0")
        _check(self.refresh_frames >= 1, "refresh_frames", self.refresh_frames, ">= 1")
        _check(self.velocity_window >= 1, "velocity_window", self.velocity_window, ">= 1")
        _check(self.margin_gain >= 0, "margin_gain", self.margin_gain, ">= 0")


#: Vertex classification rules (Section IV-A; :mod:`pgv.perceptibility.classify` applies them).
RULES: tuple[str, ...] = ("paper", "contribution", "individual")
#: The default rule: why it is not the paper's literal rule is in :class:`AnalysisParams` and docs/design.md.
DEFAULT_RULE = "contribution"
#: Task spaces (docs/design.md, "Camera and interaction matrices"): task -> the camera velocity components it keeps,
#: i.e. the columns of its Jacobian. ``rot2`` is the paper's field setting (Eq. 3, no depth needed); ``full6``
#: (Eq. 2) needs a depth per point.
TASK_COMPONENTS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {"rot2": ("wx", "wy"), "yaw": ("wy",), "full6": ("vx", "vy", "vz", "wx", "wy", "wz")}
)
#: Task names, in the order help texts list them.
TASKS: tuple[str, ...] = tuple(TASK_COMPONENTS)
#: Unit of the perceptibility ω per task: the product of m singular values of J, so px^m (docs/design.md).
PERCEPTIBILITY_UNITS: Mapping[str, str] = MappingProxyType(
    {"rot2": "px^2", "yaw": "px", "full6": "mixed (columns in px/m and px)"}
)
#: Names of the options that shape an analysis, as ``pgv analyze`` / ``pgv batch`` and config files spell them.
ANALYSIS_OPTIONS = frozenset(
    {"foas", "rule", "task", "depth", "hfov", "focal", "segments", "scales", "growth", "stride", "start", "end",
     "kp", "kd", "pitch_kp", "pitch_kd", "policy", "persist", "horizon", "refresh", "mask_centre",
     "derivative", "aim"}
)
# Options whose AnalysisParams field has another name.
_FIELD_OF_OPTION = {"depth": "depth_m", "hfov": "hfov_deg", "focal": "focal_px"}


@dataclass(frozen=True)
class AnalysisParams:
    """Every parameter of ``pgv analyze``; recorded in full in the run manifest.

    Attributes
    ----------
    attention, superpixels, tracking, mask, servo
        The stages' parameters.
    rule : str
        Vertex classification rule (Section IV-A; see :mod:`pgv.perceptibility.classify`). The default is
        ``contribution``, not the paper's literal ``paper`` rule: on synthetic dives with ground truth the
        literal rule removes the vertices *least* likely to leave the field of view (ROC AUC 0.13 against
        0.87 over 10 dives; see the README's evaluation) and lets the outer FOAs drift off the target. ``paper`` stays
        available.
    task : str
        Task space of the interaction matrix: ``rot2`` (Eq. 3 corrected; the paper's field setting),
        ``yaw`` or ``full6`` (Eq. 2; needs ``depth_m``).
    depth_m : float, optional
        Depth of every FOA in metres, for ``full6``.
    hfov_deg : float
        Horizontal field of view assumed when ``focal_px`` is not given.
    focal_px : float, optional
        Focal length in pixels (overrides ``hfov_deg``).
    stride : int
        Analyze every ``stride``-th frame.
    start : int
        First frame analyzed (0-based).
    end : int, optional
        Frame before which analysis stops (exclusive); ``None`` for the end of the video.
    """

    attention: AttentionParams = field(default_factory=AttentionParams)
    superpixels: SuperpixelParams = field(default_factory=SuperpixelParams)
    tracking: TrackingParams = field(default_factory=TrackingParams)
    mask: MaskParams = field(default_factory=MaskParams)
    servo: ServoParams = field(default_factory=ServoParams)
    removal: RemovalParams = field(default_factory=RemovalParams)
    rule: str = DEFAULT_RULE
    task: str = "rot2"
    depth_m: float | None = None
    hfov_deg: float = 90.0
    focal_px: float | None = None
    stride: int = 1
    start: int = 0
    end: int | None = None

    def __post_init__(self) -> None:
        if self.rule not in RULES:
            raise ValueError(f"rule must be one of {', '.join(RULES)}; got {self.rule!r}")
        if self.task not in TASKS:
            raise ValueError(f"task must be one of {', '.join(TASKS)}; got {self.task!r}")
        if self.removal.policy is None:  # the rule's default policy, recorded as such in the manifest
            policy = "every" if self.rule == "paper" else DEFAULT_POLICY
            object.__setattr__(self, "removal", replace(self.removal, policy=policy))
        if self.task == "full6" and (self.depth_m is None or not self.depth_m > 0):
            raise ValueError("task full6 needs a positive --depth in metres")
        if self.depth_m is not None and not (math.isfinite(self.depth_m) and self.depth_m > 0):
            raise ValueError(f"depth must be a positive number of metres, got {self.depth_m!r}")
        if not (0.0 < self.hfov_deg < 180.0):
            raise ValueError(f"hfov must be in (0, 180) degrees, got {self.hfov_deg!r}")
        if self.focal_px is not None and not (math.isfinite(self.focal_px) and self.focal_px > 0):
            raise ValueError(f"focal must be a positive number of pixels, got {self.focal_px!r}")
        if self.stride < 1:
            raise ValueError(f"stride must be >= 1, got {self.stride}")
        if self.start < 0:
            raise ValueError(f"start must be >= 0, got {self.start}")
        if self.end is not None and self.end <= self.start:
            raise ValueError(f"end ({self.end}) must be greater than start ({self.start})")
        self._check_segments()

    def _check_segments(self) -> None:
        """What the mask schedule can tell before the video is opened: every analyzed frame in one segment, and none
        empty. (:class:`pgv.perceptibility.mask.MaskSchedule` checks the rest against the video's length.)"""
        bounds, k = self.mask.boundaries, len(self.mask.scales)
        first = self.start / 1.0 if not self.mask.boundaries_in_seconds else (0.0 if self.start == 0 else math.inf)
        if bounds is not None and bounds[0] > first:
            unit = "s" if self.mask.boundaries_in_seconds else ""
            raise ValueError(f"the first segment boundary ({bounds[0]:g}{unit}) must be the first analyzed frame "
                             f"({self.start}): the frames before it would be in no segment")
        if self.end is not None:
            analyzed = -(-(self.end - self.start) // self.stride)
            if analyzed < k:
                raise ValueError(f"frames {self.start}-{self.end - 1} with stride {self.stride} give {analyzed} "
                                 f"analyzed frame(s), fewer than the {k} segments")
            if bounds is not None and not self.mask.boundaries_in_seconds and bounds[-1] >= self.end:
                raise ValueError(f"segment boundary {bounds[-1]:g} is past the end of the analyzed range "
                                 f"(--end {self.end})")

    @classmethod
    def from_options(cls, **options: Any) -> AnalysisParams:
        """Build from the analysis options of ``pgv analyze`` / ``pgv batch`` (:data:`ANALYSIS_OPTIONS`).

        The keywords are the options' names (``foas``, ``rule``, ``task``, ``depth``, ``hfov``, ``focal``,
        ``segments``, ``scales``, ``growth``, ``stride``, ``start``, ``end``, ``kp``, ``kd``, ``pitch_kp``,
        ``pitch_kd``); ``None`` keeps the default. ``segments`` and ``scales`` may be given as the command line's
        text (:func:`parse_boundaries`, :func:`parse_scales`) or as sequences of numbers (``segments`` as frames).

        Raises
        ------
        ValueError
            If a keyword is unknown or a value is invalid (the message names it).
        """
        unknown = sorted(set(options) - ANALYSIS_OPTIONS - {"overlay"})
        if unknown:
            raise ValueError(f"unknown analysis option {unknown[0]!r}")
        given = {k: v for k, v in options.items() if v is not None and k != "overlay"}
        base = cls()
        tracking = base.tracking
        if "foas" in given:
            n_foas = given.pop("foas")
            _check(_is_int(n_foas), "foas", n_foas, "an integer")
            tracking = replace(tracking, n_foas=n_foas)
        mask_kw: dict[str, Any] = {}
        if "segments" in given:
            segments = given.pop("segments")
            values, in_seconds = parse_boundaries(segments) if isinstance(segments, str) else (segments, False)
            mask_kw.update(boundaries=tuple(float(v) for v in values), boundaries_in_seconds=in_seconds)
        if "scales" in given:
            scales = given.pop("scales")
            mask_kw["scales"] = parse_scales(scales) if isinstance(scales, str) else tuple(float(s) for s in scales)
        if "growth" in given:
            mask_kw["growth"] = given.pop("growth")
        if "mask_centre" in given:
            mask_kw["centre"] = given.pop("mask_centre")
        removal_kw = {name: given.pop(key) for key, name in
                      (("policy", "policy"), ("persist", "persist_frames"), ("horizon", "horizon_frames"),
                       ("refresh", "refresh_frames"))
                      if key in given}
        if "horizon_frames" in removal_kw:
            removal_kw["horizon_frames"] = float(removal_kw["horizon_frames"])
        if "boundaries" in mask_kw and "scales" not in mask_kw and len(mask_kw["boundaries"]) != len(base.mask.scales):
            raise ValueError(f"{len(mask_kw['boundaries'])} segment boundaries need as many --scales")
        servo_kw = {f"yaw_{k}": float(given.pop(k)) for k in ("kp", "kd") if k in given}
        servo_kw.update({k: float(given.pop(k)) for k in ("pitch_kp", "pitch_kd") if k in given})
        for key in ("derivative", "aim"):
            if key in given:
                servo_kw[key] = given.pop(key)
        renamed = {_FIELD_OF_OPTION.get(k, k): v for k, v in given.items()}
        return cls(
            tracking=tracking,
            mask=replace(base.mask, **mask_kw),
            servo=replace(base.servo, **servo_kw),
            removal=RemovalParams(**removal_kw),
            **renamed,
        )

    def to_dict(self) -> dict[str, Any]:
        """Every parameter as plain JSON types (tuples become lists)."""
        return json.loads(json.dumps(asdict(self)))


def parse_scales(text: str) -> tuple[float, ...]:
    """Parse ``"1/3,1/2,1"`` or ``"0.33,0.5,1"`` into mask scales."""
    out = []
    for part in (p.strip() for p in str(text).split(",")):
        try:
            if "/" in part:
                num, den = part.split("/", 1)
                out.append(float(num) / float(den))
            else:
                out.append(float(part))
        except (ValueError, ZeroDivisionError):
            raise ValueError(f"cannot read mask scale {part!r} (use e.g. '1/3,1/2,1')") from None
    return tuple(out)


def parse_boundaries(text: str) -> tuple[tuple[float, ...], bool]:
    """Parse segment starts ``"0,80,160"`` (frames) or ``"0s,4s,8s"`` (seconds) -> (values, in_seconds)."""
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    in_seconds = all(p.endswith("s") for p in parts)
    if not in_seconds and any(p.endswith("s") for p in parts):
        raise ValueError(f"segment boundaries mix frames and seconds: {text!r}")
    try:
        values = tuple(float(p[:-1] if in_seconds else p) for p in parts)
    except ValueError:
        raise ValueError(f"cannot read segment boundaries {text!r} (use e.g. '0,80,160' or '0s,4s,8s')") from None
    if not in_seconds and any(v != int(v) for v in values):
        raise ValueError(f"segment boundaries in frames must be integers: {text!r}")
    return values, in_seconds
