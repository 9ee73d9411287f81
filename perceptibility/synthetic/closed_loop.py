"""Closed-loop dives: pgv's own pipeline steers the simulated vehicle's yaw while the dive is rendered (SPEC §10).

For each frame ``k`` at ``t_k = k / fps``:

1. the vehicle's pose is the open-loop approach with its yaw sway, plus the yaw the vehicle has turned so far
   (:meth:`.trajectory.Trajectory.pose_at` ``(t_k, yaw_offset_deg=ψ_k)``): the sway is a disturbance the servo
   must reject, the approach path itself is unchanged;
2. the frame is rendered from that pose (:meth:`.render.DiveRenderer.render`) and its truth is the truth of the
   flown pose;
3. the pipeline analyzes the frame (:meth:`perceptibility.pipeline.Analyzer.process`) and commands a yaw rate;
4. the vehicle follows the command until the next frame (:class:`YawVehicle`), so a command acts one frame after
   the image it was computed from.

Sign convention: a positive yaw-rate command turns the camera right (:mod:`perceptibility.servo`) and a positive
yaw turns the optical axis right (:mod:`.geometry`), so the turned yaw ``ψ`` is the integral of the yaw rate.

The plant, for tuning the servo: a yaw rate ``ω`` moves an image point near the centre by ``u̇ ≈ -f·ω`` (SPEC §2,
``-(f² + u²)/f · ωy``), so the proportional law ``ω = kp·e`` closes ``ė = -f·kp·e``: a time constant
``1 / (f·kp)`` seconds, before the vehicle's lag and the one-frame latency.

The pipeline sees the rendered frames before video compression (a vehicle's own camera feed); ``pgv analyze`` on
the written video sees them after.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from perceptibility.camera import Camera
from perceptibility.evaluation import target_offsets
from perceptibility.mask import MaskSchedule
from perceptibility.params import AnalysisParams
from perceptibility.pipeline import Analyzer, FrameResult
from perceptibility.synthetic.render import DiveSimulator, FrameTruth, SimulatedFrame

__all__ = [
    "CENTRED_FRACTION",
    "CentringSummary",
    "ClosedLoopFrame",
    "VehicleParams",
    "YawVehicle",
    "centring_summary",
    "fly_closed_loop",
    "open_loop_truths",
]


@dataclass(frozen=True)
class VehicleParams:
    """Yaw response of the simulated vehicle to a yaw-rate command.

    The actual yaw rate ``r`` follows the saturated command ``c`` as a first-order lag, ``ṙ = (c − r) / τ``; the
    vehicle's yaw is the integral of ``r``. An AUV's heading loop typically settles in a few tenths of a second.

    Parameters
    ----------
    yaw_time_constant_s : float
        ``τ``, seconds, >= 0 (0: the rate follows the command at once).
    max_yaw_rate_deg_s : float
        The command is clipped to ``±`` this, degrees per second, > 0.
    initial_yaw_deg : float
        Yaw the vehicle has already turned at the start, degrees (positive: right of the open-loop heading).
    """

    yaw_time_constant_s: float = 0.3
    max_yaw_rate_deg_s: float = 30.0
    initial_yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.yaw_time_constant_s) and self.yaw_time_constant_s >= 0):
            raise ValueError(f"yaw_time_constant_s must be >= 0 seconds, got {self.yaw_time_constant_s!r}")
        if not (math.isfinite(self.max_yaw_rate_deg_s) and self.max_yaw_rate_deg_s > 0):
            raise ValueError(f"max_yaw_rate_deg_s must be > 0 degrees per second, got {self.max_yaw_rate_deg_s!r}")
        if not math.isfinite(self.initial_yaw_deg):
            raise ValueError(f"initial_yaw_deg must be finite, got {self.initial_yaw_deg!r}")


class YawVehicle:
    """The vehicle's yaw state under :class:`VehicleParams`: turned yaw and actual yaw rate.

    Parameters
    ----------
    params : VehicleParams
    """

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        #: Yaw turned so far, degrees (added to the trajectory's sway).
        self.yaw_deg = float(params.initial_yaw_deg)
        #: Actual yaw rate, rad/s.
        self.rate_rad_s = 0.0

    def step(self, command_rad_s: float, dt: float) -> None:
        """Follow ``command_rad_s`` (rad/s, positive turns right) for ``dt`` seconds.

        The saturated command is held over the step and the lag is integrated exactly: with ``a = exp(−dt/τ)``,
        ``r ← c + (r − c)·a`` and the yaw grows by ``c·dt + (r − c)·τ·(1 − a)``.

        Raises
        ------
        ValueError
            If ``dt`` is not a positive finite number or the command is not finite.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        if not math.isfinite(command_rad_s):
            raise ValueError(f"command_rad_s must be finite, got {command_rad_s!r}")
        limit = math.radians(self.params.max_yaw_rate_deg_s)
        c = min(max(float(command_rad_s), -limit), limit)
        tau = self.params.yaw_time_constant_s
        if tau == 0:
            turned, self.rate_rad_s = c * dt, c
        else:
            a = math.exp(-dt / tau)
            turned = c * dt + (self.rate_rad_s - c) * tau * (1.0 - a)
            self.rate_rad_s = c + (self.rate_rad_s - c) * a
        self.yaw_deg += math.degrees(turned)


@dataclass(frozen=True)
class ClosedLoopFrame:
    """One frame of a closed-loop dive.

    Attributes
    ----------
    frame : SimulatedFrame
        The rendered image and the truth of the flown pose.
    result : FrameResult
        What the pipeline made of the image; ``result.yaw_rate`` is the command sent to the vehicle.
    turned_yaw_deg : float
        Yaw the vehicle had turned when the frame was taken, degrees (the flown yaw minus the sway).
    yaw_rate_rad_s : float
        The vehicle's actual yaw rate when the frame was taken, rad/s.
    """

    frame: SimulatedFrame
    result: FrameResult
    turned_yaw_deg: float
    yaw_rate_rad_s: float


def fly_closed_loop(
    simulator: DiveSimulator, params: AnalysisParams | None = None, vehicle: VehicleParams | None = None
) -> Iterator[ClosedLoopFrame]:
    """Render ``simulator``'s dive with pgv's servo steering the yaw (module docstring), frame by frame.

    Parameters
    ----------
    simulator : DiveSimulator
        The dive: scene, approach with its sway, renderer.
    params : AnalysisParams, optional
        The pipeline that flies (default: ``pgv analyze``'s defaults); it analyzes every frame (``stride``,
        ``start`` and ``end`` are ignored) with the simulated camera's true intrinsics.
    vehicle : VehicleParams, optional
        The vehicle's yaw response (default :class:`VehicleParams`).

    Yields
    ------
    ClosedLoopFrame
        In frame order.
    """
    params = params or AnalysisParams()
    fps = simulator.params.fps
    n = simulator.frame_count
    analyzer = Analyzer(simulator.camera, params, MaskSchedule(n, fps, params.mask))
    yaw = YawVehicle(vehicle or VehicleParams())
    for k in range(n):
        time_s = k / fps
        turned, rate = yaw.yaw_deg, yaw.rate_rad_s
        pose = simulator.trajectory.pose_at(time_s, yaw_offset_deg=turned)
        image = simulator.renderer.render(pose, time_s)
        result = analyzer.process(image, k, time_s)
        yield ClosedLoopFrame(SimulatedFrame(image, simulator.truth(k, pose)), result, turned, rate)
        yaw.step(result.yaw_rate, 1.0 / fps)


def open_loop_truths(simulator: DiveSimulator, *, yaw_offset_deg: float = 0.0) -> list[FrameTruth]:
    """The truth of every frame of the open-loop dive, without rendering it (for comparison with a closed loop).

    Parameters
    ----------
    simulator : DiveSimulator
    yaw_offset_deg : float
        A constant heading error added to the sway, degrees: the closed loop's vehicle with its servo off
        (``VehicleParams.initial_yaw_deg``). With 0 these are the truths of :meth:`DiveSimulator.frames`.
    """
    fps = simulator.params.fps
    return [
        simulator.truth(k, simulator.trajectory.pose_at(k / fps, yaw_offset_deg=yaw_offset_deg))
        for k in range(simulator.frame_count)
    ]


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
