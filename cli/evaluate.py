"""``pgv evaluate RUN [TRUTH]``: a run's FOAs, rules, removals and servo, with or without its dive's truth (design §10).

Without a truth file (a real dive) the exit labels come from the video's future frames
(:mod:`pgv.evaluation.lookahead`); with one, both, and their agreement when the video is found. Prints a table
(or the JSON with ``--json``) on stdout and writes the JSON to ``RUN/evaluation.json`` (or ``--out``). Writing into
the run folder holds the folder's lock, as ``pgv analyze`` does: a run being written is not evaluated.
The metrics are defined in :mod:`pgv.evaluation.labels`, their aggregation in :mod:`pgv.evaluation.report`.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Literal

import typer

from pgv.cli import output
from pgv.evaluation.defaults import DEFAULT_HORIZON_FRAMES, DEFAULT_SWITCH_TOLERANCE_PX, DEFAULT_VELOCITY_WINDOW
from pgv.lock import hold_folder
from pgv.perceptibility.params import TASKS
from pgv.reports.layout import EVALUATION_NAME

__all__ = ["evaluate"]


def evaluate(
    run: Annotated[Path, typer.Argument(metavar="RUN", help="Run folder written by pgv analyze.", show_default=False)],
    truth: Annotated[
        Path | None,
        typer.Argument(metavar="TRUTH", help="The dive's truth file (DIVE.truth.json), for a synthetic dive.",
                       show_default=False),
    ] = None,
    horizon: Annotated[
        int, typer.Option("--horizon", metavar="FRAMES",
                          help="Horizon K of 'leaves the field of view within K frames'.")
    ] = DEFAULT_HORIZON_FRAMES,
    k: Annotated[int | None, typer.Option("--k", hidden=True, help="The old name of --horizon.")] = None,
    task: Annotated[
        Literal[TASKS] | None,  # type: ignore[valid-type]
        typer.Option("--task", help="Task space for recomputing the rules. [default: the run's]"),
    ] = None,
    switch_px: Annotated[
        float,
        typer.Option("--switch-px", help="Jump between two reports of a FOA that is an identity switch, pixels."),
    ] = DEFAULT_SWITCH_TOLERANCE_PX,
    window: Annotated[
        int, typer.Option("--window", help="Reports over which the velocity predictor takes the FOA's motion.")
    ] = DEFAULT_VELOCITY_WINDOW,
    video: Annotated[
        Path | None,
        typer.Option("--video", help="The analyzed video, for the look-ahead labels. [default: the run's record]"),
    ] = None,
    no_lookahead: Annotated[
        bool, typer.Option("--no-lookahead", help="With a truth: skip the look-ahead labels (no video needed).")
    ] = False,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help=f"Where to write the JSON. [default: RUN/{EVALUATION_NAME}]")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON on stdout instead of the table.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing on stderr but errors.")] = False,
) -> int:
    """Measure a run: FOA tracks, the rules' and the removals' exit prediction (look-ahead labels); with a truth, also
    tracking, attention and the servo against it."""
    from pgv.evaluation.report import evaluate_run, evaluation_json, format_report, write_evaluation

    if k is not None:  # --k, kept working as a hidden alias of --horizon
        horizon = k
    # Into the run folder: hold its lock (pgv.lock), so that the run is not being redone (pgv analyze --force)
    # while it is read and its evaluation written. Elsewhere (--out), the run folder is only read.
    held = hold_folder(run, "run folder") if out is None and run.is_dir() else contextlib.nullcontext()
    with held:
        report = evaluate_run(run, truth, horizon=horizon, task=task, switch_tolerance_px=switch_px,
                              velocity_window=window, video=video, lookahead=not no_lookahead)
        written = write_evaluation(report, out if out is not None else run / EVALUATION_NAME)
    if as_json:
        output.print_json_text(evaluation_json(report))
    else:
        typer.echo(format_report(report), nl=False)
    if not quiet:
        typer.echo(f"pgv: evaluation written to {written}", err=True)
    return 0
