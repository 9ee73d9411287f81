"""``pgv simulate``: render a synthetic reef approach with its ground truth (SPEC §10).

Parses and validates the options into :class:`perceptibility.synthetic.SimulationParams`, then hands them to
:func:`reports.truth.record_dive`, which writes ``DIVE.mp4`` and ``DIVE.truth.json``.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path
from typing import Annotated

import typer

from perceptibility.camera import DEFAULT_HFOV_DEG
from perceptibility.synthetic import DiveSimulator, SimulationParams, TrajectoryParams, WaterParams
from pgv.errors import UsageError
from reports.truth import record_dive, truth_path_for

_SIZE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")
_DEFAULTS = SimulationParams()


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


def simulate(
    out: Annotated[
        Path,
        typer.Option("--out", help="Video file to write (.mp4). The truth goes beside it as <name>.truth.json."),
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
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary on stderr.")] = False,
) -> None:
    """Render a synthetic dive: a camera approaching a reef target, with ground truth per frame."""
    if out.suffix.lower() != ".mp4":
        raise UsageError(f"--out must name an .mp4 file, got {str(out)!r}")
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
    n = params.frame_count
    simulator = DiveSimulator(params)

    def progress(done: int) -> None:
        if done == n or done % 10 == 0:
            typer.echo(f"\rpgv simulate: frame {done}/{n}", err=True, nl=done == n)

    show_progress = not quiet and sys.stderr.isatty()
    record_dive(simulator, out, progress=progress if show_progress else None)
    if not quiet:
        typer.echo(
            f"pgv simulate: wrote {out} ({n} frames, {params.width}x{params.height} at {params.fps:g} fps) "
            f"and {truth_path_for(out)}",
            err=True,
        )
