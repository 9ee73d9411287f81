"""``pgv batch ARCHIVE... --out DIR``: analyze a dive archive in parallel, resumably, one failure at a time (§11).

Validates the options (command line > the ``[batch]`` table of ``--config`` > defaults), hands one plan
(:func:`pgv.batch.run.plan_batch`) to :func:`pgv.batch.run.run_batch`, and reports: a progress line over the videos
(and the frames of those being analyzed) on stderr, the summary table on stderr and in ``DIR/batch_summary.csv``,
and with ``--json`` the summary on stdout. Exit 0 when every video is complete or skipped, 1 when one failed, 130 when
interrupted (finished runs stay complete; the same command again resumes).
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from pgv.atomic import write_text_atomic
from pgv.batch import DEFAULT_PATTERNS, SCHEDULER_LOCAL
from pgv.cli import options as o
from pgv.cli import output
from pgv.cli.config import load_config, resolve
from pgv.cli.progress import Progress
from pgv.errors import InputError, Interrupted, UsageError, printable
from pgv.lock import hold_folder
from pgv.reports.manifest import STATUS_FAILED, STATUS_INTERRUPTED
from pgv.signals import terminate_as_interrupt

if TYPE_CHECKING:
    from pgv.batch.plan import BatchPlan
    from pgv.batch.run import BatchResult
    from pgv.run import RunResult

__all__ = ["batch"]

#: Options of ``pgv batch`` besides the analysis options (also accepted in a config file's ``[batch]`` table).
BATCH_OPTIONS = frozenset({"jobs", "pattern", "scheduler", "plot"})
#: Cache of the on-target fractions in the batch's output folder (hidden: never searched for videos).
_ON_TARGET_CACHE = ".pgv-on-target.json"
#: Columns of the summary table on stderr (the CSV has these and ``run_dir``).
_TABLE = ("video", "status", "frames", "seconds", "error")


def _jobs(value: Any) -> int:
    if value is None:
        return os.cpu_count() or 1
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise UsageError(f"--jobs must be a positive integer, got {value!r}")
    return value


def _patterns(value: Any) -> tuple[str, ...]:
    if value is None:
        return DEFAULT_PATTERNS
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not items or not all(isinstance(p, str) and p.strip() for p in items):
        raise UsageError(f"--pattern must be a file-name pattern such as '*.mp4', got {value!r}")
    return tuple(items)


def _scheduler(value: Any) -> str | None:
    if value is None or value == SCHEDULER_LOCAL or (isinstance(value, str) and "://" in value):
        return value
    raise UsageError(f"--scheduler must be 'local' or a Dask scheduler address such as tcp://HOST:8786, got {value!r}")


class _Display:
    """The progress line of a batch: videos done, and the frames done of each video being analyzed."""

    def __init__(self, plan: BatchPlan, *, enabled: bool) -> None:
        self.names = [Path(v.name).name for v in plan.videos]
        self.progress = Progress("batch", len(plan.todo), "videos", enabled=enabled and bool(plan.todo))
        self.running: dict[int, tuple[int, int]] = {}

    def on_frames(self, index: int, done: int, total: int) -> None:
        self.running[index] = (done, total)
        self._draw(self.progress.done)

    def on_result(self, index: int, result: RunResult, figures: Any = None) -> None:
        self.running.pop(index, None)
        self._draw(self.progress.done + 1)

    def _draw(self, videos_done: int) -> None:
        frames = ", ".join(f"{self.names[i]} {done}/{total}" for i, (done, total) in self.running.items())
        self.progress.label = f"batch [{frames}]" if frames else "batch"
        self.progress.update(videos_done)


def _on_target(result: BatchResult, *, quiet: bool) -> dict[int, dict[str, Any]]:
    """The on-target fraction of each finished video that has a truth file beside it (by its index in the plan).

    Kept in ``DIR/.pgv-on-target.json`` (:func:`pgv.evaluation.ontarget.cached_on_target`), so that a rerun over
    complete runs reads no table; the caller holds the output folder.
    """
    from pgv.evaluation.ontarget import cached_on_target, remember_on_target

    cache_path = result.plan.out / _ON_TARGET_CACHE
    try:
        cache = json.loads(cache_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        cache = {}
    cache = cache if isinstance(cache, dict) else {}
    extra: dict[int, dict[str, Any]] = {}
    for i, (video, r) in enumerate(zip(result.plan.videos, result.results, strict=True)):
        if r.status in (STATUS_FAILED, STATUS_INTERRUPTED):
            continue
        computed = result.figures.get(i, {})
        error = computed.get("on_target_error")  # the worker found a truth file that does not fit the run
        fraction = None
        if error is None and "on_target_fraction" in computed:  # computed by the worker right after the run
            fraction = computed["on_target_fraction"]
            remember_on_target(cache, video.run_dir, video.path, fraction)
        elif error is None:  # a run this batch skipped as complete: from the cache, or computed once
            try:
                fraction = cached_on_target(cache, video.run_dir, video.path)
            except InputError as exc:
                error = str(exc)
        if error is not None:  # a truth file that does not fit: the column stays empty, and the batch says why
            if not quiet:
                typer.echo(f"pgv batch: warning: {video.name}: no on-target fraction ({error})", err=True)
            continue
        if fraction is not None:
            extra[i] = {"on_target_fraction": fraction}
    with contextlib.suppress(OSError):  # a cache that cannot be written is computed again next time
        write_text_atomic(cache_path, json.dumps(cache, sort_keys=True) + "\n")
    return extra
def _one_line(text: str) -> str:
    """A cell of the table on stderr: printable (names that are not UTF-8 escaped), line breaks shown as ``\\n``."""
    return printable(text).replace("\r", "\\r").replace("\n", "\\n")


def _report(result: BatchResult, summary: Path) -> str:
    """The summary table, aligned, and a line of totals."""
    cells = [_TABLE] + [
        (_one_line(row["video"]), row["status"], str(row["frames"]), f"{row['seconds']:.1f}",
         _one_line(row["error"] or ""))
        for row in result.rows()
    ]
    widths = [max(len(row[k]) for row in cells) for k in range(len(_TABLE) - 1)]
    align = ("<", "<", ">", ">")
    lines = [
        "  ".join([*(f"{c:{a}{w}}" for c, a, w in zip(row, align, widths, strict=False)), row[-1]]).rstrip()
        for row in cells
    ]
    counts = ", ".join(f"{n} {status}" for status, n in result.counts.items() if n)
    lines.append(f"{len(result.results)} videos in {result.seconds:.1f} s: {counts}; summary in {summary}")
    return "\n".join(lines)


@o.analysis_options
def batch(
    out: Annotated[
        Path,
        typer.Option("--out", "-o", help="Output folder: one run folder per video, mirroring the archive, and "
                     "batch_summary.csv.", show_default=False),
    ],
    archives: Annotated[
        list[Path] | None,
        typer.Argument(metavar="ARCHIVE", help="Folder(s) searched recursively for videos.", show_default=False),
    ] = None,
    list_file: Annotated[
        Path | None,
        typer.Option("--list", metavar="FILE", help="Text file of videos, one path per line ('#' comments), relative "
                     "to the file's folder."),
    ] = None,
    pattern: Annotated[
        list[str] | None,
        typer.Option("--pattern", metavar="GLOB", help="File-name pattern of the videos in an ARCHIVE, "
                     f"case-insensitive; repeatable. [default: {' '.join(DEFAULT_PATTERNS)}]"),
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option("--jobs", "-j", metavar="N", help="Videos analyzed at once: worker processes, or the workers "
                     "of --scheduler local; ignored with a scheduler address. [default: the number of CPUs]"),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", metavar="tcp://HOST:PORT|local", help="Send the videos to a Dask scheduler "
                     "(pgv-reef[distributed]; its workers must see the archive and --out at the same paths), or "
                     "'local' to start a Dask cluster here."),
    ] = None,
    plot: Annotated[
        bool | None, typer.Option("--plot/--no-plot", help="Draw the figures of each analyzed run (as pgv plot).")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Redo every video, complete runs too.")] = False,
    as_json: o.Json = False,
    quiet: o.Quiet = False,
    analysis: dict[str, Any] | None = None,
) -> int:
    """Analyze a dive archive in parallel: a run folder per video, complete runs skipped, failures kept apart."""
    from pgv.batch.plan import plan_batch
    from pgv.batch.run import run_batch, write_summary

    known = o.ANALYSIS_OPTIONS | BATCH_OPTIONS | {"overlay"}
    config = analysis.pop("config")
    given = {**analysis, "jobs": jobs, "pattern": pattern, "scheduler": scheduler, "plot": plot}
    if not archives and list_file is None:
        raise UsageError("give at least one ARCHIVE folder, or a list of videos with --list FILE")
    options = resolve(given, load_config(config, "batch"), set(known), str(config))
    params = o.build_params(options)
    workers = _jobs(options.get("jobs"))
    scheduler = _scheduler(options.get("scheduler"))
    patterns = _patterns(options.get("pattern"))
    with hold_folder(out), terminate_as_interrupt():  # one batch per output folder, locked before it is read
        plan = plan_batch(archives or [], out, params, list_file=list_file, patterns=patterns, force=force,
                          overlay=bool(options.get("overlay")), plot=bool(options.get("plot")))
        if not quiet:
            typer.echo(f"pgv batch: {len(plan.videos)} videos, {len(plan.skipped)} already complete, "
                       f"{len(plan.todo)} to analyze -> {plan.out}", err=True)
        display = _Display(plan, enabled=not quiet)
        try:
            result = run_batch(plan, jobs=workers, scheduler=scheduler, on_result=display.on_result,
                               on_frames=display.on_frames)
        finally:
            display.progress.close()
        extra = _on_target(result, quiet=quiet)
        summary = write_summary(result, extra)
        index = None
        if options.get("plot"):
            from pgv.reports.html import write_batch_index

            index, _ = write_batch_index(plan.out)
    if not quiet:
        typer.echo(_report(result, summary), err=True)
        if index is not None:
            typer.echo(f"pgv batch: reports in {index}", err=True)
    if as_json:
        output.print_json({**result.to_dict(extra), "summary": str(summary),
                           **({"index": str(index)} if index else {})})
    if result.interrupted:
        raise Interrupted(f"batch interrupted with {result.counts[STATUS_INTERRUPTED]} of {len(result.results)} "
                          "videos unfinished; run the same command again to resume")
    return 1 if result.counts[STATUS_FAILED] else 0
