"""``pgv analyze VIDEO...``: run the method on each video and write one run folder per video (design §8, §11)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from pgv.cli import options as o
from pgv.cli import output
from pgv.cli.config import load_config, resolve
from pgv.cli.progress import Progress
from pgv.errors import Interrupted, PgvError, UsageError
from pgv.signals import terminate_as_interrupt

if TYPE_CHECKING:
    from pgv.run import RunResult

__all__ = ["analyze"]


def _run_dirs(videos: list[Path], out: Path | None) -> list[Path]:
    from pgv.run import default_run_dir

    if len(videos) == 1:
        return [out if out is not None else default_run_dir(videos[0])]
    stems = [v.stem for v in videos]
    dupes = sorted({s for s in stems if stems.count(s) > 1})
    if dupes:
        raise UsageError(f"several videos share the name {dupes[0]!r}; analyze them separately or use pgv batch")
    root = out if out is not None else default_run_dir(videos[0]).parent
    return [root / s for s in stems]


@o.analysis_options
def analyze(
    videos: Annotated[
        list[Path], typer.Argument(metavar="VIDEO...", help="Video file(s) to analyze.", show_default=False)
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Run folder; with several videos, the folder that gets one run folder "
                     "per video. [default: pgv-runs/<video stem>/]"),
    ] = None,
    force: o.Force = False,
    as_json: o.Json = False,
    quiet: o.Quiet = False,
    analysis: dict[str, Any] | None = None,
) -> int:
    """Analyze dive videos: attention, FOA tracking, hull classification, servo; one run folder per video."""
    from pgv.run import RunResult, analyze_video

    config = analysis.pop("config")
    options = resolve(analysis, load_config(config, "analyze"), set(o.ANALYSIS_OPTIONS | {"overlay"}), str(config))
    params = o.build_params(options)
    run_dirs = _run_dirs(videos, out)
    results: list[RunResult] = []
    with terminate_as_interrupt():
        for video, run_dir in zip(videos, run_dirs, strict=True):
            progress = Progress(f"analyze {video.name}", 0, enabled=not quiet)

            def report(done: int, total: int, p: Progress = progress) -> None:
                p.total = total
                p.update(done)

            try:
                result = analyze_video(video, run_dir, params, force=force, overlay=bool(options.get("overlay")),
                                       on_progress=report)
            except Interrupted:
                raise
            except PgvError as exc:
                if len(videos) == 1 and not as_json:
                    raise
                typer.echo(f"pgv: error: {exc}", err=True)
                results.append(RunResult(str(video), str(run_dir), "failed", error=str(exc)))
                continue
            finally:
                progress.close()
            results.append(result)
            if not quiet:
                typer.echo(f"{video.name}: {result.frames} frames in {result.seconds:.1f} s "
                           f"({result.fps:.1f} frames/s) -> {run_dir}", err=True)
                for w in result.warnings:
                    typer.echo(f"{video.name}: warning: {w}", err=True)
    if as_json:
        output.print_json({"runs": [r.to_dict() for r in results]})
    return 1 if any(r.status != "complete" for r in results) else 0
