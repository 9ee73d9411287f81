"""Command-line options shared by ``pgv analyze`` and ``pgv batch``, declared once.

Every analysis option defaults to ``None`` ("not given") so that a config file can fill it in
(:mod:`pgv.cli.config`); the real defaults live in :mod:`pgv.perceptibility.params` and are shown in the help.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from pgv.errors import UsageError
from pgv.perceptibility.params import ANALYSIS_OPTIONS, AnalysisParams

__all__ = ["ANALYSIS_OPTIONS", "build_params"]

_D = AnalysisParams()

Config = Annotated[Path | None, typer.Option("--config", help="TOML file of options ([command] table or top level).")]
Foas = Annotated[int | None, typer.Option("--foas", help=f"Number of FOAs kept. [default: {_D.tracking.n_foas}]")]
Rule = Annotated[
    str | None, typer.Option("--rule", help=f"Vertex rule: paper, contribution or individual. [default: {_D.rule}]")
]
Task = Annotated[str | None, typer.Option("--task", help=f"Task space: rot2, yaw or full6. [default: {_D.task}]")]
Depth = Annotated[float | None, typer.Option("--depth", help="Depth of the FOAs in metres (needed by --task full6).")]
Hfov = Annotated[
    float | None, typer.Option("--hfov", help=f"Horizontal field of view, degrees. [default: {_D.hfov_deg:g}]")
]
Focal = Annotated[float | None, typer.Option("--focal", help="Focal length in pixels (overrides --hfov).")]
Segments = Annotated[
    str | None,
    typer.Option("--segments", help="Segment starts in frames ('0,80,160') or seconds ('0s,4s,8s'). [default: thirds]"),
]
Scales = Annotated[
    str | None, typer.Option("--scales", help="Mask scale per segment, e.g. '1/3,1/2,1'. [default: 1/3,1/2,1]")
]
Growth = Annotated[
    str | None, typer.Option("--growth", help=f"Mask growth: step or linear. [default: {_D.mask.growth}]")
]
Stride = Annotated[int | None, typer.Option("--stride", help="Analyze every N-th frame. [default: 1]")]
Start = Annotated[int | None, typer.Option("--start", help="First frame to analyze (0-based). [default: 0]")]
End = Annotated[int | None, typer.Option("--end", help="Stop before this frame. [default: the end]")]
Kp = Annotated[
    float | None, typer.Option("--kp", help=f"Yaw proportional gain, rad/s per px. [default: {_D.servo.yaw_kp:g}]")
]
Kd = Annotated[
    float | None, typer.Option("--kd", help=f"Yaw derivative gain, rad per px. [default: {_D.servo.yaw_kd:g}]")
]
Overlay = Annotated[bool | None, typer.Option("--overlay/--no-overlay", help="Also write RUN/overlay.mp4.")]
Force = Annotated[bool, typer.Option("--force", help="Redo run folders that already hold a run.")]
Json = Annotated[bool, typer.Option("--json", help="Print a JSON summary on stdout.")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary on stderr.")]



def build_params(options: dict[str, Any]) -> AnalysisParams:
    """Turn resolved option values (command line > config > unset) into :class:`AnalysisParams`.

    Raises
    ------
    UsageError
        If a value is invalid (the message names the option).
    """
    try:
        return AnalysisParams.from_options(**{k: v for k, v in options.items() if k in ANALYSIS_OPTIONS})
    except (ValueError, TypeError) as exc:
        raise UsageError(str(exc)) from None
