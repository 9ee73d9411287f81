"""Command-line options shared by ``pgv analyze`` and ``pgv batch``, declared once.

Every analysis option defaults to ``None`` ("not given") so that a config file can fill it in
(:mod:`pgv.cli.config`); the real defaults live in :mod:`pgv.perceptibility.params` and are shown in the help.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal

import typer

from pgv.errors import UsageError
from pgv.perceptibility.params import (
    ANALYSIS_OPTIONS,
    MASK_CENTRES,
    MASK_GROWTHS,
    POLICIES,
    RULES,
    TASKS,
    AnalysisParams,
)

__all__ = ["ANALYSIS_OPTIONS", "analysis_options", "build_params"]

_D = AnalysisParams()

Config = Annotated[Path | None, typer.Option("--config", help="TOML file of options ([command] table or top level).")]
Foas = Annotated[int | None, typer.Option("--foas", help=f"Number of FOAs kept. [default: {_D.tracking.n_foas}]")]
# Choices from the one home of their values (params): help lists them, completion completes them, and any other value
# is a usage error naming the option.
Rule = Annotated[
    Literal[RULES] | None,  # type: ignore[valid-type]
    typer.Option("--rule", help=f"Vertex rule (Section IV-A). [default: {_D.rule}]"),
]
Task = Annotated[
    Literal[TASKS] | None,  # type: ignore[valid-type]
    typer.Option("--task", help=f"Task space: the camera velocities the Jacobian keeps. [default: {_D.task}]"),
]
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
    Literal[MASK_GROWTHS] | None,  # type: ignore[valid-type]
    typer.Option("--growth", help=f"Mask growth between segments. [default: {_D.mask.growth}]"),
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
Policy = Annotated[
    Literal[POLICIES] | None,  # type: ignore[valid-type]
    typer.Option("--policy", help="Removal policy on top of the rule: every frame (the paper), after --persist "
                 "flagged frames, when an exit is predicted within --horizon frames (anticipate), or anticipate with "
                 "a --refresh. [default: anticipate; every with --rule paper]"),
]
Persist = Annotated[
    int | None, typer.Option("--persist", metavar="FRAMES", help="persist: flagged frames before a vertex is "
                             f"removed. [default: {_D.removal.persist_frames}]"),
]
Horizon = Annotated[
    float | None, typer.Option("--horizon", metavar="FRAMES", help="anticipate: remove a hull vertex whose predicted "
                               f"frames-to-exit is at most this. [default: {_D.removal.horizon_frames:g}]"),
]
Refresh = Annotated[
    int | None, typer.Option("--refresh", metavar="FRAMES", help="hybrid: flagged frames after which a vertex is "
                             f"removed with no exit predicted. [default: {_D.removal.refresh_frames}]"),
]
MaskCentre = Annotated[
    Literal[MASK_CENTRES] | None,  # type: ignore[valid-type]
    typer.Option("--mask-centre", help="Centre of the attention mask: the image's, or the tracked hull's. "
                 f"[default: {_D.mask.centre}]"),
]
Overlay = Annotated[bool | None, typer.Option("--overlay/--no-overlay", help="Also write RUN/overlay.mp4.")]
Force = Annotated[bool, typer.Option("--force", help="Redo run folders that already hold a run.")]
Json = Annotated[bool, typer.Option("--json", help="Print a JSON summary on stdout.")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary on stderr.")]

#: The options shared by ``pgv analyze`` and ``pgv batch``, in their help's order: the config file, then every option
#: that shapes the analysis (their values default to None, "not given", so that the config file can fill them in).
_SHARED: tuple[tuple[str, Any], ...] = (
    ("config", Config), ("foas", Foas), ("rule", Rule), ("task", Task), ("depth", Depth), ("hfov", Hfov),
    ("focal", Focal), ("segments", Segments), ("scales", Scales), ("growth", Growth), ("stride", Stride),
    ("start", Start), ("end", End), ("kp", Kp), ("kd", Kd), ("policy", Policy), ("persist", Persist),
    ("horizon", Horizon), ("refresh", Refresh), ("mask_centre", MaskCentre), ("overlay", Overlay),
)


def analysis_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """Give a command the shared analysis options, declared once here.

    The decorated command declares a parameter ``analysis`` instead of these options; typer sees the command with
    them (the signature gains one keyword parameter per option, after the command's own), and the command receives
    their values as one dict ``analysis`` (option name -> value, ``None`` when not given, ``"config"`` the file).
    """
    signature = inspect.signature(command, eval_str=True)  # the command's own annotations, evaluated
    own = [p for name, p in signature.parameters.items() if name != "analysis"]
    shared = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None, annotation=annotation)
              for name, annotation in _SHARED]

    @functools.wraps(command)
    def with_options(**kwargs: Any) -> Any:
        analysis = {name: kwargs.pop(name) for name, _ in _SHARED}
        return command(analysis=analysis, **kwargs)

    with_options.__signature__ = signature.replace(parameters=[*own, *shared])  # type: ignore[attr-defined]
    with_options.__annotations__ = {p.name: p.annotation for p in [*own, *shared]}
    return with_options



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
