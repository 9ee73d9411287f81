"""``pgv plot RUN...``: draw the figures of design §9 for each run folder into ``RUN/figures/``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from pgv.errors import InputError, UsageError
from pgv.reports.layout import FIGURE_FORMATS, FIGURES_DIR

__all__ = ["parse_segments", "plot"]


def parse_segments(text: str) -> list[int]:
    """``"1,3"`` -> ``[1, 3]``: distinct 1-based segment numbers, in the order given.

    Raises
    ------
    UsageError
        If an item is not a positive integer or appears twice.
    """
    items = [item.strip() for item in text.split(",")]
    if not all(item.isdigit() and int(item) >= 1 for item in items):
        raise UsageError(f"--segments must be comma-separated segment numbers from 1, e.g. 1,3; got {text!r}")
    numbers = [int(item) for item in items]
    if len(set(numbers)) != len(numbers):
        raise UsageError(f"--segments names a segment twice: {text!r}")
    return numbers


def plot(
    runs: Annotated[
        list[Path], typer.Argument(metavar="RUN", help="Run folder(s) written by pgv analyze.", show_default=False)
    ],
    fmt: Annotated[
        str, typer.Option("--format", metavar="png|svg", help="Figure format, png or svg (Fig. 5 is always PNG).")
    ] = "png",
    segments: Annotated[
        str | None,
        typer.Option(
            "--segments", metavar="K,K,...", help="Segments whose per-segment figures to draw, e.g. 1,3. [default: all]"
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a machine-readable summary on stdout.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")] = False,
) -> int:
    """Draw the paper's Fig. 5-9 per segment, the overall perceptibility and the servo into RUN/figures/."""
    from pgv.reports.figures import plot_run

    if fmt not in FIGURE_FORMATS:
        raise UsageError(f"--format must be one of {', '.join(FIGURE_FORMATS)}; got {fmt!r}")
    chosen = None if segments is None else parse_segments(segments)
    summary: list[dict[str, Any]] = []
    for run in runs:
        try:
            written = plot_run(run, fmt=fmt, segments=chosen)
        except InputError as exc:
            if len(runs) == 1 and not as_json:
                raise
            typer.echo(f"pgv: error: {exc}", err=True)
            summary.append({"run": str(run), "status": "failed", "error": str(exc), "figures": []})
            continue
        summary.append({"run": str(run), "status": "ok", "figures": [str(p) for p in written]})
        if not quiet and not as_json:
            typer.echo(f"{run}: {len(written)} figures in {run / FIGURES_DIR}")
    if as_json:
        typer.echo(json.dumps({"runs": summary}, indent=2))
    return 1 if any(s["status"] != "ok" for s in summary) else 0
