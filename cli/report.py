"""``pgv report RUN|BATCH...``: the HTML page of a run (``RUN/report.html``) or of a batch (``BATCH/index.html``).

A folder holding ``batch_summary.csv`` is a batch: its index is written, with the report of every complete run it
lists. Any other folder must be a complete run. Figures are drawn first where the run has none yet (as
``pgv plot``), with a progress line on stderr. Results (the pages written, or ``--json``) go to stdout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from pgv.cli import output
from pgv.cli.progress import Progress
from pgv.errors import InputError
from pgv.reports.layout import FIGURES_DIR
from pgv.reports.tables import BATCH_SUMMARY

__all__ = ["report", "run_report_with_figures"]


def run_report_with_figures(run: Path, *, quiet: bool, draw: bool = True) -> tuple[Path, list[Path]]:
    """Draw the figures of ``run`` if it has none (``draw``), then write its report; returns (report, figures)."""
    from pgv.reports.figures import plot_run
    from pgv.reports.html import write_run_report

    figures: list[Path] = []
    folder = run / FIGURES_DIR
    if draw and not (folder.is_dir() and any(folder.iterdir())):
        progress = Progress(f"plot {run.name}", 0, "figures", enabled=not quiet)

        def step(done: int, total: int) -> None:
            progress.total = total
            progress.update(done)

        try:
            figures = plot_run(run, on_progress=step)
        finally:
            progress.close()
    return write_run_report(run), figures


def report(
    folders: Annotated[
        list[Path],
        typer.Argument(metavar="RUN|BATCH...", help="Run folder(s) of pgv analyze, or output folder(s) of pgv batch.",
                       show_default=False),
    ],
    figures: Annotated[
        bool, typer.Option("--figures/--no-figures", help="Draw the figures of runs that have none yet.")
    ] = True,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON summary on stdout.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress on stderr.")] = False,
) -> int:
    """Write the HTML report of runs (RUN/report.html) or of batches (BATCH/index.html and each run's report)."""
    from pgv.reports.html import read_batch_summary, write_batch_index

    summary: list[dict[str, Any]] = []
    for folder in folders:
        try:
            if (folder / BATCH_SUMMARY.file_name).is_file():
                runs = [folder / row["run_dir"] for row in read_batch_summary(folder)
                        if row["status"] in ("complete", "skipped")]
                for run in runs:
                    try:
                        run_report_with_figures(run, quiet=quiet, draw=figures)
                    except InputError as exc:  # the index still lists the run, without its report
                        typer.echo(f"pgv: warning: {exc}", err=True)
                page, _ = write_batch_index(folder, run_reports=False)
                entry = {"folder": str(folder), "status": "ok", "kind": "batch", "page": str(page), "runs": len(runs)}
            else:
                page, _ = run_report_with_figures(folder, quiet=quiet, draw=figures)
                entry = {"folder": str(folder), "status": "ok", "kind": "run", "page": str(page)}
        except InputError as exc:
            if len(folders) == 1 and not as_json:
                raise
            typer.echo(f"pgv: error: {exc}", err=True)
            summary.append({"folder": str(folder), "status": "failed", "error": str(exc)})
            continue
        summary.append(entry)
        if not as_json:
            typer.echo(entry["page"])
    if as_json:
        output.print_json({"pages": summary})
    return 1 if any(s["status"] != "ok" for s in summary) else 0
