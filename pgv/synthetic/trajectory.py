"""Camera poses over a simulated dive: an approach to the reef target with smooth random sway.

The camera moves along the reef-plane normal through the target centre (plane origin), from
``start_distance_m`` to ``end_distance_m`` over ``duration_s``, while yaw, pitch, roll and heave (vertical
offset) wander smoothly. Each wandering signal is a sum of a few sinusoids with random frequencies and phases,
scaled so that it never exceeds its bound: a pure function of time, so any instant can be evaluated on its own
(:meth:`Trajectory.pose_at`), and an external yaw offset (a closed-loop servo's integrated command) adds to the
sway without changing it. Frame conventions: :mod:`.geometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from pgv.synthetic.geometry import CameraPose

__all__ = ["SmoothWander", "Trajectory", "TrajectoryParams"]


@dataclass(frozen=True)
class TrajectoryParams:
    """Shape of the approach. Defaults follow the paper's field trial (start 8 m from the target).

    Parameters
    ----------
    duration_s : float
        Time to go from the start to the end distance, seconds; the pose holds still afterwards.
    start_distance_m, end_distance_m : float
        Distance from the camera to the reef plane along its normal at the start and the end, metres.
    easing : {"linear", "smooth"}
        Distance over time: constant speed, or smoothstep (slow start and arrival).
    sway_deg : float
        Bound on the yaw sway, degrees (``|yaw| <= sway_deg``; typical excursions are about half of it).
    pitch_deg, roll_deg : float
        Bounds on the pitch and roll wander, degrees.
    heave_m : float
        Bound on the vertical offset of the camera, metres.
    sway_band_hz : (float, float)
        Frequency band of the yaw sway, Hz.
    motion_band_hz : (float, float)
        Frequency band of pitch, roll and heave, Hz.
    components : int
        Sinusoids per wandering signal.
    """

    duration_s: float = 12.0
    start_distance_m: float = 8.0
    end_distance_m: float = 1.0
    easing: Literal["linear", "smooth"] = "linear"
    sway_deg: float = 4.0
    pitch_deg: float = 1.0
    roll_deg: float = 0.5
    heave_m: float = 0.05
    sway_band_hz: tuple[float, float] = (0.04, 0.25)
    motion_band_hz: tuple[float, float] = (0.08, 0.4)
    components: int = 4

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s must be a positive number of seconds, got {self.duration_s!r}")
        if not (math.isfinite(self.end_distance_m) and self.end_distance_m > 0):
            raise ValueError(f"end_distance_m must be positive, got {self.end_distance_m!r}")
        if not (math.isfinite(self.start_distance_m) and self.start_distance_m >= self.end_distance_m):
            raise ValueError(
                f"start_distance_m must be at least end_distance_m ({self.end_distance_m}), "
                f"got {self.start_distance_m!r}"
            )
        if self.easing not in ("linear", "smooth"):
            raise ValueError(f"easing must be 'linear' or 'smooth', got {self.easing!r}")
        for name in ("sway_deg", "pitch_deg", "roll_deg", "heave_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value!r}")
        for name in ("sway_band_hz", "motion_band_hz"):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi and math.isfinite(hi)):
                raise ValueError(f"{name} must be a band (low, high) with 0 < low <= high, got {(lo, hi)!r}")
        if int(self.components) != self.components or self.components < 1:
            raise ValueError(f"components must be a positive integer, got {self.components!r}")


class SmoothWander:
    """A smooth random signal bounded by ±1: a normalized sum of sinusoids.

    ``s(t) = Σ aᵢ sin(2π fᵢ t + φᵢ) / Σ aᵢ`` with ``fᵢ`` uniform in the band, ``aᵢ`` uniform in [0.5, 1] and
    ``φᵢ`` uniform in [0, 2π).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the frequencies, amplitudes and phases.
    band_hz : (float, float)
        Frequency band, Hz.
    components : int
        Number of sinusoids.
    """

    def __init__(self, rng: np.random.Generator, band_hz: tuple[float, float], components: int) -> None:
        self._freq = rng.uniform(band_hz[0], band_hz[1], components)
        amp = rng.uniform(0.5, 1.0, components)
        self._amp = amp / amp.sum()
        self._phase = rng.uniform(0.0, 2.0 * math.pi, components)

    def __call__(self, time_s: float) -> float:
        """Value at ``time_s`` seconds, in [-1, 1]."""
        return float(np.dot(self._amp, np.sin(2.0 * math.pi * self._freq * time_s + self._phase)))


class Trajectory:
    """Camera poses of one open-loop approach (module docstring).

    Parameters
    ----------
    params : TrajectoryParams
        Shape of the approach.
    rng : numpy.random.Generator
        Source of the sway and wander signals.
    """

    def __init__(self, params: TrajectoryParams, rng: np.random.Generator) -> None:
        self.params = params
        n = int(params.components)
        self._yaw = SmoothWander(rng, params.sway_band_hz, n)
        self._pitch = SmoothWander(rng, params.motion_band_hz, n)
        self._roll = SmoothWander(rng, params.motion_band_hz, n)
        self._heave = SmoothWander(rng, params.motion_band_hz, n)

    def distance_at(self, time_s: float) -> float:
        """Distance from the camera to the reef plane along its normal at ``time_s``, metres."""
        p = self.params
        s = min(max(time_s / p.duration_s, 0.0), 1.0)
        if p.easing == "smooth":
            s = s * s * (3.0 - 2.0 * s)
        return p.start_distance_m + (p.end_distance_m - p.start_distance_m) * s

    def pose_at(self, time_s: float, *, yaw_offset_deg: float = 0.0) -> CameraPose:
        """Camera pose at ``time_s`` seconds.

        Parameters
        ----------
        time_s : float
            Time since the start of the dive, seconds.
        yaw_offset_deg : float
            Yaw added to the sway, degrees: the hook for a closed-loop servo (the integral of its yaw-rate
            command). The approach path itself does not change.
        """
        p = self.params
        return CameraPose(
            position_m=(0.0, p.heave_m * self._heave(time_s), -self.distance_at(time_s)),
            yaw_deg=p.sway_deg * self._yaw(time_s) + yaw_offset_deg,
            pitch_deg=p.pitch_deg * self._pitch(time_s),
            roll_deg=p.roll_deg * self._roll(time_s),
        )
