"""``pgv export RUN... --format viame|mot|parquet``: a run's FOA tracks and tables for other tools (design §9).

The formats and their definitions are in :mod:`pgv.reports.export`. Results (the files written, or ``--json``) go
to stdout; the progress line and messages to stderr.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from pgv.cli import output
from pgv.cli.progress import Progress
from pgv.errors import InputError, UsageError
from pgv.reports.layout import MOT_NAME, PARQUET_DIR, VIAME_NAME, ExportFormat

__all__ = ["export"]

_DEFAULTS = {"viame": VIAME_NAME, "mot": MOT_NAME, "parquet": f"{PARQUET_DIR}/"}


def _targets(runs: list[Path], fmt: str, out: Path | None) -> list[Path | None]:
    """Where each run's export goes: ``--out`` itself for one run, ``OUT/<run name>/<default name>`` for several."""
    if out is None:
        return [None] * len(runs)
    if len(runs) == 1:
        return [out]
    names = [r.resolve().name for r in runs]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise UsageError(f"several runs are named {dupes[0]!r}; export them to different --out folders")
    return [out / name / _DEFAULTS[fmt].rstrip("/") for name in names]


def export(
    runs: Annotated[
        list[Path], typer.Argument(metavar="RUN...", help="Run folder(s) written by pgv analyze.", show_default=False)
    ],
    fmt: Annotated[
        ExportFormat,
        typer.Option("--format", "-f", show_default=False,
                     help="viame: VIAME/DIVE track CSV; mot: MOTChallenge text file and a sidecar CSV; parquet: one "
                     "file per table."),
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", metavar="PATH", help="File (viame, mot) or folder (parquet) to write; with "
                     f"several runs, a folder that gets one per run. [default: RUN/{VIAME_NAME}, RUN/{MOT_NAME}, "
                     f"RUN/{PARQUET_DIR}/]"),
    ] = None,
    box: Annotated[
        float | None,
        typer.Option("--box", metavar="PX", help="Side of each FOA's box, pixels. [default: its superpixel's "
                     "nominal size, the SLIC grid step of the frame's mask]"),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON summary on stdout.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress on stderr.")] = False,
) -> int:
    """Export runs' FOA tracks and tables: VIAME CSV (DIVE), MOTChallenge (py-motmetrics, TrackEval), Parquet."""
    from pgv.reports.export import export_run

    if box is not None and not box > 0:
        raise UsageError(f"--box must be a positive number of pixels, got {box:g}")
    targets = _targets(runs, fmt, out)
    progress = Progress(f"export {fmt}", len(runs), "runs", enabled=not quiet and len(runs) > 1)
    summary: list[dict[str, Any]] = []
    for i, (run, target) in enumerate(zip(runs, targets, strict=True)):
        try:
            if target is not None and len(runs) > 1:
                target.parent.mkdir(parents=True, exist_ok=True)
            written = export_run(run, fmt, target, box_px=box)
        except (InputError, OSError) as exc:
            message = str(exc) if isinstance(exc, InputError) else f"cannot write {target}: {exc.strerror or exc}"
            if len(runs) == 1 and not as_json:
                raise InputError(message) from None
            typer.echo(f"pgv: error: {message}", err=True)
            summary.append({"run": str(run), "status": "failed", "error": message, "files": []})
        else:
            summary.append({"run": str(run), "status": "ok", "files": [str(p) for p in written]})
            if not as_json:
                for path in written:
                    typer.echo(str(path))
        progress.update(i + 1)
    progress.close()
    if as_json:
        output.print_json({"format": fmt, "runs": summary})
    return 1 if any(s["status"] != "ok" for s in summary) else 0
