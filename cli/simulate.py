"""``pgv simulate``: render a synthetic reef approach with its ground truth (design §10).

Parses and validates the options into :class:`pgv.synthetic.SimulationParams`, then hands them to
:func:`pgv.synthetic.truth.record_dive`, which writes ``DIVE.mp4`` and ``DIVE.truth.json``. With ``--closed-loop`` the
frames come from :func:`pgv.synthetic.closed_loop.fly_closed_loop`: pgv's pipeline steers the yaw while
the dive is rendered, and the truth holds the flown poses. Either way the command reports how well the target centre
stayed at the image centre (:func:`pgv.evaluation.centring.centring_summary`); a closed loop is
compared with the same vehicle flying open loop (servo off, same seed, initial heading and yaw drift).
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from pgv.cli import options as o
from pgv.cli import output
from pgv.errors import UsageError
from pgv.evaluation.centring import CENTRED_FRACTION, CentringSummary, centring_summary
from pgv.perceptibility.camera import DEFAULT_HFOV_DEG
from pgv.perceptibility.params import AnalysisParams
from pgv.synthetic import DiveSimulator, SimulationParams, TrajectoryParams, WaterParams
from pgv.synthetic.closed_loop import (
    CLOSED_LOOP_AIM,
    CLOSED_LOOP_MASK_CENTRE,
    VehicleParams,
    fly_closed_loop,
    open_loop_truths,
)
from pgv.synthetic.truth import record_dive, truth_path_for

_SIZE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")
_DEFAULTS = SimulationParams()
_VEHICLE = VehicleParams()


def parse_size(text: str) -> tuple[int, int]:
    """``"640x360"`` -> ``(640, 360)``; raises :class:`UsageError` for anything else."""
    match = _SIZE.match(text)
    if not match:
        raise UsageError(f"--size must look like WIDTHxHEIGHT (e.g. 640x360), got {text!r}")
    return int(match.group(1)), int(match.group(2))


def build_params(
    *,
    seed: int,
    duration: float,
    fps: float,
    size: str,
    start_distance: float,
    end_distance: float,
    turbidity: float,
    sway: float,
    hfov: float,
) -> SimulationParams:
    """The simulation parameters of the command-line options; raises :class:`UsageError` for invalid ones."""
    width, height = parse_size(size)
    try:
        return SimulationParams(
            seed=seed,
            width=width,
            height=height,
            fps=fps,
            hfov_deg=hfov,
            trajectory=dataclasses.replace(
                _DEFAULTS.trajectory,
                duration_s=duration,
                start_distance_m=start_distance,
                end_distance_m=end_distance,
                sway_deg=sway,
            ),
            water=dataclasses.replace(_DEFAULTS.water, turbidity=turbidity),
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from exc


def build_closed_loop(
    *,
    kp: float | None,
    kd: float | None,
    vehicle_tau: float | None,
    max_yaw_rate: float | None,
    initial_yaw: float | None,
    drift: float | None = None,
    drift_noise: float | None = None,
    drift_tau: float | None = None,
    mask_centre: str | None = None,
    aim: str | None = None,
) -> tuple[AnalysisParams, VehicleParams]:
    """The flying pipeline's parameters and the vehicle of the ``--closed-loop`` options (``None``: default).

    Raises
    ------
    UsageError
        If a value is invalid.
    """
    given = {
        "yaw_time_constant_s": vehicle_tau,
        "max_yaw_rate_deg_s": max_yaw_rate,
        "initial_yaw_deg": initial_yaw,
        "drift_deg_s": drift,
        "drift_noise_deg_s": drift_noise,
        "drift_tau_s": drift_tau,
    }
    try:
        analysis = AnalysisParams.from_options(kp=kp, kd=kd, mask_centre=mask_centre or CLOSED_LOOP_MASK_CENTRE,
                                               aim=aim or CLOSED_LOOP_AIM)
        vehicle = dataclasses.replace(_VEHICLE, **{k: v for k, v in given.items() if v is not None})
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    return analysis, vehicle


def _json_numbers(values: dict[str, Any]) -> dict[str, Any]:
    """NaN (undefined) becomes ``None``: JSON has no NaN."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in values.items()}


def _centring_line(label: str, summary: CentringSummary) -> str:
    return (
        f"{label} {100 * summary.within_horizontal:.1f}% of frames horizontally "
        f"({100 * summary.within_distance:.1f}% in distance), median |dx| {summary.median_abs_dx_px:.1f} px"
    )


def simulate(
    out: Annotated[
        Path,
        typer.Option("--out", "-o", metavar="VIDEO", help="Video file to write (.mp4). The truth goes beside it as "
                     "<name>.truth.json.", show_default=False),
    ],
    seed: Annotated[int, typer.Option(help="Random seed: the same seed and options give the same files.")] = 0,
    duration: Annotated[float, typer.Option(help="Length of the dive, seconds.")] = TrajectoryParams.duration_s,
    fps: Annotated[float, typer.Option(help="Frame rate, frames per second.")] = SimulationParams.fps,
    size: Annotated[
        str, typer.Option(help="Frame size WIDTHxHEIGHT in pixels, even numbers.")
    ] = f"{SimulationParams.width}x{SimulationParams.height}",
    start_distance: Annotated[
        float, typer.Option(help="Distance to the reef at the start, metres.")
    ] = TrajectoryParams.start_distance_m,
    end_distance: Annotated[
        float, typer.Option(help="Distance to the reef at the end, metres.")
    ] = TrajectoryParams.end_distance_m,
    turbidity: Annotated[
        float, typer.Option(help="Particle load of the water: 0 clear, 1 typical reef, 3 murky.")
    ] = WaterParams.turbidity,
    sway: Annotated[float, typer.Option(help="Bound on the yaw sway, degrees.")] = TrajectoryParams.sway_deg,
    hfov: Annotated[float, typer.Option(help="Horizontal field of view, degrees.")] = DEFAULT_HFOV_DEG,
    closed_loop: Annotated[
        bool,
        typer.Option(
            "--closed-loop", help="pgv's pipeline analyzes each frame as it is rendered and its yaw-rate command "
            "steers the vehicle; the sway and the yaw drift are disturbances. The truth holds the flown poses."
        ),
    ] = False,
    kp: o.Kp = None,
    mask_centre: Annotated[
        str | None,
        typer.Option("--mask-centre", help="Where the flying pipeline centres its attention mask: image or hull "
                     f"(--closed-loop). [default: {CLOSED_LOOP_MASK_CENTRE}]"),
    ] = None,
    kd: o.Kd = None,
    aim: Annotated[
        str | None,
        typer.Option("--aim", help="What the flying pipeline's servo centres: hull (the FOAs' hull centre, the paper) "
                     f"or salient (the salient superpixels' centroid) (--closed-loop). [default: {CLOSED_LOOP_AIM}]"),
    ] = None,
    vehicle_tau: Annotated[
        float | None,
        typer.Option(
            "--vehicle-tau",
            help=f"Time constant of the vehicle's yaw rate following the command, seconds (--closed-loop). "
            f"[default: {_VEHICLE.yaw_time_constant_s:g}]",
        ),
    ] = None,
    max_yaw_rate: Annotated[
        float | None,
        typer.Option(
            "--max-yaw-rate",
            help=f"Largest yaw rate the vehicle turns at, degrees/s (--closed-loop). "
            f"[default: {_VEHICLE.max_yaw_rate_deg_s:g}]",
        ),
    ] = None,
    initial_yaw: Annotated[
        float | None,
        typer.Option(
            "--initial-yaw",
            help="Heading error at the start, degrees, positive to the right of the target (--closed-loop; the "
            "open-loop comparison keeps it). [default: 0]",
        ),
    ] = None,
    drift: Annotated[
        float | None,
        typer.Option(
            "--drift",
            metavar="DEG_PER_S",
            help=f"Constant yaw drift of the vehicle (current, thruster asymmetry), degrees/s, positive turns it "
            f"right (--closed-loop; the open-loop comparison drifts too). [default: {_VEHICLE.drift_deg_s:g}]",
        ),
    ] = None,
    drift_noise: Annotated[
        float | None,
        typer.Option(
            "--drift-noise",
            metavar="DEG_PER_S",
            help=f"Standard deviation of the slowly varying part of the yaw drift, degrees/s, drawn from --seed "
            f"(--closed-loop). [default: {_VEHICLE.drift_noise_deg_s:g}]",
        ),
    ] = None,
    drift_tau: Annotated[
        float | None,
        typer.Option(
            "--drift-tau",
            metavar="S",
            help=f"Correlation time of the slowly varying part of the yaw drift, seconds (--closed-loop). "
            f"[default: {_VEHICLE.drift_tau_s:g}]",
        ),
    ] = None,
    as_json: o.Json = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary on stderr.")] = False,
) -> None:
    """Render a synthetic dive: a camera approaching a reef target, with ground truth per frame."""
    if out.suffix.lower() != ".mp4":
        raise UsageError(f"--out must name an .mp4 file, got {str(out)!r}")
    loop_options = {"--kp": kp, "--kd": kd, "--mask-centre": mask_centre, "--aim": aim, "--vehicle-tau": vehicle_tau,
                    "--max-yaw-rate": max_yaw_rate,
                    "--initial-yaw": initial_yaw, "--drift": drift, "--drift-noise": drift_noise,
                    "--drift-tau": drift_tau}
    stray = [name for name, value in loop_options.items() if value is not None]
    if stray and not closed_loop:
        raise UsageError(f"{', '.join(stray)} only apply with --closed-loop")
    params = build_params(
        seed=seed,
        duration=duration,
        fps=fps,
        size=size,
        start_distance=start_distance,
        end_distance=end_distance,
        turbidity=turbidity,
        sway=sway,
        hfov=hfov,
    )
    analysis, vehicle = build_closed_loop(
        kp=kp, kd=kd, vehicle_tau=vehicle_tau, max_yaw_rate=max_yaw_rate, initial_yaw=initial_yaw,
        drift=drift, drift_noise=drift_noise, drift_tau=drift_tau, mask_centre=mask_centre,
        aim=aim,
    )
    n = params.frame_count
    simulator = DiveSimulator(params)

    def progress(done: int) -> None:
        if done == n or done % 10 == 0:
            typer.echo(f"\rpgv simulate: frame {done}/{n}", err=True, nl=done == n)

    show_progress = not quiet and sys.stderr.isatty()
    if closed_loop:
        flight = (f.frame for f in fly_closed_loop(simulator, analysis, vehicle))
        parameters: dict[str, Any] = {
            **params.to_dict(),
            "closed_loop": {"vehicle": dataclasses.asdict(vehicle), "analysis": analysis.to_dict()},
        }
        truth = record_dive(simulator, out, frames=flight, parameters=parameters,
                            progress=progress if show_progress else None)
    else:
        truth = record_dive(simulator, out, progress=progress if show_progress else None)
    centring = {("closed_loop" if closed_loop else "open_loop"): centring_summary(
        list(truth.target_polygon_px), truth.camera
    )}
    if closed_loop:
        open_loop = open_loop_truths(simulator, vehicle)
        centring["open_loop"] = centring_summary([t.target_polygon_px for t in open_loop], truth.camera)
    if as_json:
        summary = {
            "video": str(out),
            "truth": str(truth_path_for(out)),
            "frames": n,
            "closed_loop": closed_loop,
            "centring": {k: _json_numbers(dataclasses.asdict(v)) for k, v in centring.items()},
        }
        output.print_json(summary)
    if not quiet:
        typer.echo(
            f"pgv simulate: wrote {out} ({n} frames, {params.width}x{params.height} at {params.fps:g} fps) "
            f"and {truth_path_for(out)}",
            err=True,
        )
        first = next(iter(centring.values()))
        typer.echo(
            f"pgv simulate: target centre within {first.tolerance_px:g} px ({100 * CENTRED_FRACTION:g}% of the "
            f"width) of the image centre: "
            + "; ".join(_centring_line(k.replace("_", " "), v) for k, v in centring.items()),
            err=True,
        )
