"""Closed-loop dives: pgv's own pipeline steers the simulated vehicle's yaw while the dive is rendered (design §10).

For each frame ``k`` at ``t_k = k / fps``:

1. the vehicle's pose is the open-loop approach with its yaw sway, plus the yaw the vehicle has turned so far
   (:meth:`.trajectory.Trajectory.pose_at` ``(t_k, yaw_offset_deg=ψ_k)``): the sway and the vehicle's yaw drift
   (:class:`VehicleParams`, :func:`yaw_disturbance`) are disturbances the servo must reject, the approach path
   itself is unchanged;
2. the frame is rendered from that pose (:meth:`.render.DiveRenderer.render`) and its truth is the truth of the
   flown pose;
3. the pipeline analyzes the frame (:meth:`pgv.perceptibility.pipeline.Analyzer.process`) and commands a yaw rate;
4. the vehicle follows the command until the next frame (:class:`YawVehicle`), so a command acts one frame after
   the image it was computed from, while the drift turns it as well.

The open-loop comparison (:func:`open_loop_truths`) is the same vehicle with the servo off: the same initial
heading error and the same drift (the same seed), so its heading error accumulates as a real vehicle's does without
visual feedback.

Sign convention: a positive yaw-rate command turns the camera right (:mod:`pgv.perceptibility.servo`) and a positive
yaw turns the optical axis right (:mod:`.geometry`), so the turned yaw ``ψ`` is the integral of the yaw rate.

The plant, for tuning the servo: a yaw rate ``ω`` moves an image point near the centre by ``u̇ ≈ -f·ω`` (design §2,
``-(f² + u²)/f · ωy``), so the proportional law ``ω = kp·e`` closes ``ė = -f·kp·e``: a time constant
``1 / (f·kp)`` seconds, before the vehicle's lag and the one-frame latency.

The pipeline sees the rendered frames before video compression (a vehicle's own camera feed); ``pgv analyze`` on
the written video sees them after.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility.mask import MaskSchedule
from pgv.perceptibility.params import AnalysisParams
from pgv.perceptibility.pipeline import Analyzer, FrameResult
from pgv.synthetic.render import DiveSimulator, FrameTruth, SimulatedFrame

__all__ = [
    "CLOSED_LOOP_AIM",
    "CLOSED_LOOP_MASK_CENTRE",
    "ClosedLoopFrame",
    "VehicleParams",
    "YawVehicle",
    "fly_closed_loop",
    "open_loop_truths",
    "open_loop_yaw",
    "yaw_disturbance",
]

#: Where the flying pipeline centres its attention mask by default: on the hull it steers towards
#: (:class:`pgv.perceptibility.params.MaskParams`), so a target that drifts off centre keeps its FOAs.
CLOSED_LOOP_MASK_CENTRE = "hull"
#: What the flying pipeline's servo aims at by default: the centroid of the frame's salient superpixels
#: (:func:`pgv.perceptibility.servo.salient_centre`), not the FOAs' hull centre, which stays on the physical points the
#: FOAs started on and, as the camera closes in, ends up 60-110 px off the target's centre (README, "Closed loop").
CLOSED_LOOP_AIM = "salient"

#: Random stream of the yaw drift: ``default_rng([seed, 7])``, after the streams 1–6 of :mod:`.render`.
_DISTURBANCE = 7


@dataclass(frozen=True)
class VehicleParams:
    """Yaw response of the simulated vehicle to a yaw-rate command, and the yaw disturbance acting on it.

    The thrusters' yaw rate ``r`` follows the saturated command ``c`` as a first-order lag, ``ṙ = (c − r) / τ``.
    An AUV's heading loop typically settles in a few tenths of a second.

    Without visual feedback a vehicle's heading is not held: a cross-current on the hull and the asymmetry of its
    thrusters turn it, so the heading error accumulates. The vehicle's yaw is therefore the integral of
    ``r + d(t)``, with the disturbance rate ``d(t) = drift + n(t)``: a constant drift plus an Ornstein–Uhlenbeck
    process ``n`` (zero mean, standard deviation ``drift_noise_deg_s``, correlation time ``drift_tau_s``), the
    slowly changing part of the current. With the servo off the heading error is a random walk with a bias. The
    defaults are of the order of a small AUV in a weak current: 1°/s of drift is 12° over the 12 s sample dive,
    about 68 px at f = 320 px (640 px wide, 10% of the width is 64 px); the random part alone wanders by about
    ``σ·sqrt(2·T·τ_n)`` ≈ 4° over 12 s. The drift acts on the yaw rate after the thrusters' saturation (it is not
    part of the command) and is drawn from the dive's seed (:func:`yaw_disturbance`), so the closed loop and its
    open-loop comparison meet the same current. The scripted sway of the approach (:mod:`.trajectory`) comes on top.

    Parameters
    ----------
    yaw_time_constant_s : float
        ``τ``, seconds, >= 0 (0: the rate follows the command at once).
    max_yaw_rate_deg_s : float
        The command is clipped to ``±`` this, degrees per second, > 0.
    initial_yaw_deg : float
        Yaw the vehicle has already turned at the start, degrees (positive: right of the open-loop heading).
    drift_deg_s : float
        Constant part of the disturbance yaw rate, degrees per second; positive turns the vehicle right (the target
        drifts left in the image). A fixed sign, so that a dive's drift does not depend on its seed.
    drift_noise_deg_s : float
        Standard deviation of the slowly varying part of the disturbance yaw rate, degrees per second, >= 0.
    drift_tau_s : float
        Correlation time of the slowly varying part, seconds, > 0.
    """

    yaw_time_constant_s: float = 0.3
    max_yaw_rate_deg_s: float = 30.0
    initial_yaw_deg: float = 0.0
    drift_deg_s: float = 1.0
    drift_noise_deg_s: float = 0.5
    drift_tau_s: float = 3.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.yaw_time_constant_s) and self.yaw_time_constant_s >= 0):
            raise ValueError(f"yaw_time_constant_s must be >= 0 seconds, got {self.yaw_time_constant_s!r}")
        if not (math.isfinite(self.max_yaw_rate_deg_s) and self.max_yaw_rate_deg_s > 0):
            raise ValueError(f"max_yaw_rate_deg_s must be > 0 degrees per second, got {self.max_yaw_rate_deg_s!r}")
        if not math.isfinite(self.initial_yaw_deg):
            raise ValueError(f"initial_yaw_deg must be finite, got {self.initial_yaw_deg!r}")
        if not math.isfinite(self.drift_deg_s):
            raise ValueError(f"drift_deg_s must be finite, got {self.drift_deg_s!r}")
        if not (math.isfinite(self.drift_noise_deg_s) and self.drift_noise_deg_s >= 0):
            raise ValueError(f"drift_noise_deg_s must be >= 0 degrees per second, got {self.drift_noise_deg_s!r}")
        if not (math.isfinite(self.drift_tau_s) and self.drift_tau_s > 0):
            raise ValueError(f"drift_tau_s must be > 0 seconds, got {self.drift_tau_s!r}")

    @property
    def still(self) -> VehicleParams:
        """The same vehicle in still water: no drift (the behaviour before the disturbance was modelled)."""
        return dataclasses.replace(self, drift_deg_s=0.0, drift_noise_deg_s=0.0)


def yaw_disturbance(params: VehicleParams, seed: int, steps: int, dt: float) -> NDArray[np.float64]:
    """The disturbance yaw rate ``d`` held over each of ``steps`` steps of ``dt`` seconds, degrees per second.

    ``d_k = drift + n_k``, with ``n`` the Ornstein–Uhlenbeck process of :class:`VehicleParams` sampled exactly at
    ``t_k = k·dt``: ``n_0 ~ N(0, σ²)`` (stationary from the start) and ``n_{k+1} = a·n_k + σ·sqrt(1 − a²)·ξ_k``
    with ``a = exp(−dt / τ_n)``. The noise comes from ``numpy.random.default_rng([seed, 7])``, so a dive's seed
    fixes it; it is drawn even when ``σ = 0``, so changing ``σ`` scales the same path.

    Raises
    ------
    ValueError
        If ``steps`` is negative or ``dt`` is not a positive finite number.
    """
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
    xi = np.random.default_rng([int(seed), _DISTURBANCE]).standard_normal(steps)
    a = math.exp(-dt / params.drift_tau_s)
    b = math.sqrt(1.0 - a * a)
    noise = np.empty(steps)
    value = xi[0] if steps else 0.0
    for k in range(steps):
        noise[k] = value
        if k + 1 < steps:
            value = a * value + b * xi[k + 1]
    return params.drift_deg_s + params.drift_noise_deg_s * noise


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

    def step(self, command_rad_s: float, dt: float, disturbance_deg_s: float = 0.0) -> None:
        """Follow ``command_rad_s`` (rad/s, positive turns right) for ``dt`` seconds under a disturbance rate.

        The saturated command is held over the step and the lag is integrated exactly: with ``a = exp(−dt/τ)``,
        ``r ← c + (r − c)·a`` and the yaw grows by ``c·dt + (r − c)·τ·(1 − a)``, plus ``disturbance_deg_s·dt``
        (degrees per second, held over the step; :func:`yaw_disturbance`).

        Raises
        ------
        ValueError
            If ``dt`` is not a positive finite number or the command is not finite.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        if not math.isfinite(command_rad_s):
            raise ValueError(f"command_rad_s must be finite, got {command_rad_s!r}")
        if not math.isfinite(disturbance_deg_s):
            raise ValueError(f"disturbance_deg_s must be finite, got {disturbance_deg_s!r}")
        limit = math.radians(self.params.max_yaw_rate_deg_s)
        c = min(max(float(command_rad_s), -limit), limit)
        tau = self.params.yaw_time_constant_s
        if tau == 0:
            turned, self.rate_rad_s = c * dt, c
        else:
            a = math.exp(-dt / tau)
            turned = c * dt + (self.rate_rad_s - c) * tau * (1.0 - a)
            self.rate_rad_s = c + (self.rate_rad_s - c) * a
        self.yaw_deg += math.degrees(turned) + float(disturbance_deg_s) * dt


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
        The thrusters' yaw rate when the frame was taken, rad/s (without the disturbance).
    disturbance_deg_s : float
        The disturbance yaw rate over the step that follows the frame, degrees per second.
    """

    frame: SimulatedFrame
    result: FrameResult
    turned_yaw_deg: float
    yaw_rate_rad_s: float
    disturbance_deg_s: float = 0.0


def fly_closed_loop(
    simulator: DiveSimulator, params: AnalysisParams | None = None, vehicle: VehicleParams | None = None
) -> Iterator[ClosedLoopFrame]:
    """Render ``simulator``'s dive with pgv's servo steering the yaw (module docstring), frame by frame.

    Parameters
    ----------
    simulator : DiveSimulator
        The dive: scene, approach with its sway, renderer.
    params : AnalysisParams, optional
        The pipeline that flies (default: ``pgv analyze``'s defaults with the mask centred on the hull,
        :data:`CLOSED_LOOP_MASK_CENTRE`, and the servo aimed at the salient centroid, :data:`CLOSED_LOOP_AIM`); it
        analyzes every frame (``stride``, ``start`` and ``end`` are ignored)
        with the simulated camera's true intrinsics.
    vehicle : VehicleParams, optional
        The vehicle's yaw response and disturbance (default :class:`VehicleParams`, with its drift); the
        disturbance is drawn from ``simulator.params.seed``.

    Yields
    ------
    ClosedLoopFrame
        In frame order.
    """
    params = params or AnalysisParams.from_options(mask_centre=CLOSED_LOOP_MASK_CENTRE, aim=CLOSED_LOOP_AIM)
    fps = simulator.params.fps
    n = simulator.frame_count
    analyzer = Analyzer(simulator.camera, params, MaskSchedule(n, fps, params.mask))
    vehicle = vehicle or VehicleParams()
    yaw = YawVehicle(vehicle)
    disturbance = yaw_disturbance(vehicle, simulator.params.seed, n, 1.0 / fps)
    for k in range(n):
        time_s = k / fps
        turned, rate = yaw.yaw_deg, yaw.rate_rad_s
        pose = simulator.trajectory.pose_at(time_s, yaw_offset_deg=turned)
        image = simulator.renderer.render(pose, time_s)
        result = analyzer.process(image, k, time_s)
        yield ClosedLoopFrame(
            SimulatedFrame(image, simulator.truth(k, pose)), result, turned, rate, float(disturbance[k])
        )
        yaw.step(result.yaw_rate, 1.0 / fps, float(disturbance[k]))


def open_loop_yaw(simulator: DiveSimulator, vehicle: VehicleParams) -> NDArray[np.float64]:
    """Yaw turned at every frame by ``vehicle`` with its servo off, degrees: its initial heading plus the drift.

    The same :class:`YawVehicle` and disturbance as :func:`fly_closed_loop` with a zero command.
    """
    fps = simulator.params.fps
    n = simulator.frame_count
    disturbance = yaw_disturbance(vehicle, simulator.params.seed, n, 1.0 / fps)
    yaw = YawVehicle(vehicle)
    turned = np.empty(n)
    for k in range(n):
        turned[k] = yaw.yaw_deg
        yaw.step(0.0, 1.0 / fps, float(disturbance[k]))
    return turned


def open_loop_truths(simulator: DiveSimulator, vehicle: VehicleParams | None = None) -> list[FrameTruth]:
    """The truth of every frame of the open-loop dive, without rendering it (for comparison with a closed loop).

    Parameters
    ----------
    simulator : DiveSimulator
    vehicle : VehicleParams, optional
        The closed loop's vehicle with its servo off: its initial heading error and its drift (the same seed as
        :func:`fly_closed_loop`) turn it away from the scripted approach (:func:`open_loop_yaw`). Without it, the
        scripted approach itself: the truths of :meth:`DiveSimulator.frames`.
    """
    fps = simulator.params.fps
    n = simulator.frame_count
    turned = np.zeros(n) if vehicle is None else open_loop_yaw(simulator, vehicle)
    return [
        simulator.truth(k, simulator.trajectory.pose_at(k / fps, yaw_offset_deg=float(turned[k]))) for k in range(n)
    ]
