"""A batch over a dive archive: run the plan on the local pool or on Dask, collect every outcome, write the summary.

The layout of the output folder, resuming, isolation and interruption are described in :mod:`pgv.batch`.
"""

from __future__ import annotations

import contextlib
import csv
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from pgv.atomic import atomic_write, remove_debris
from pgv.batch import STATUS_SKIPPED
from pgv.batch.local import OnFrames, OnResult, run_local
from pgv.batch.plan import BatchPlan, BatchVideo
from pgv.errors import InputError
from pgv.reports.manifest import STATUS_COMPLETE, STATUS_FAILED, STATUS_INTERRUPTED, read_manifest
from pgv.reports.tables import BATCH_SUMMARY, format_value
from pgv.result import RunResult

__all__ = ["DIVE_RESULTS", "BatchResult", "dive_results", "run_batch", "write_summary"]

#: The per-dive result columns of the batch summary: key figures of the run folder, and (given by the command line,
#: which reads truth files) the on-target fraction.
DIVE_RESULTS = ("frames_classified", "median_track_length", "removed_rows", "median_abs_servo_error_px",
                "on_target_fraction")


@dataclass(frozen=True)
class BatchResult:
    """The outcome of a batch: one :class:`RunResult` per video of the plan, in the plan's order."""

    plan: BatchPlan
    results: tuple[RunResult, ...]
    seconds: float
    interrupted: bool
    #: What each video's job computed beside its run (by index in the plan; :func:`pgv.batch.job.run_video`).
    figures: Mapping[int, Mapping[str, Any]] = field(default_factory=dict)

    @property
    def counts(self) -> dict[str, int]:
        """Number of videos per status: complete, skipped, failed, interrupted."""
        tally = Counter(r.status for r in self.results)
        return {s: tally[s] for s in (STATUS_COMPLETE, STATUS_SKIPPED, STATUS_FAILED, STATUS_INTERRUPTED)}

    @cached_property
    def _dive_results(self) -> tuple[dict[str, Any], ...]:
        """Each video's results read from its run folder (:func:`dive_results`); empty for runs not complete."""
        return tuple(dive_results(video.run_dir) if r.status in (STATUS_COMPLETE, STATUS_SKIPPED) else {}
                     for video, r in zip(self.plan.videos, self.results, strict=True))

    def rows(self, extra: Mapping[int, Mapping[str, Any]] | None = None) -> list[dict[str, Any]]:
        """One row per video with the columns of :data:`pgv.reports.tables.BATCH_SUMMARY`.

        ``extra`` maps a video's index in the plan to more values of its row (``on_target_fraction``, which needs
        the evaluation's truth reader); a result column without a value is ``None`` (an empty field).
        """
        extra = extra or {}
        return [
            {
                "video": video.name,
                "status": r.status,
                "frames": r.frames,
                "seconds": r.seconds,
                "error": r.error,
                "run_dir": video.run_dir.relative_to(self.plan.out).as_posix(),
                **dict.fromkeys(DIVE_RESULTS),
                **results,
                **extra.get(i, {}),
            }
            for i, (video, r, results) in enumerate(zip(self.plan.videos, self.results, self._dive_results,
                                                        strict=True))
        ]

    def to_dict(self, extra: Mapping[int, Mapping[str, Any]] | None = None) -> dict[str, Any]:
        """Plain dict for ``--json``: the summary rows with each video's path and warnings, and the counts."""
        videos = [
            {**row, "seconds": round(row["seconds"], 3), "path": r.video, "warnings": r.warnings}
            for row, r in zip(self.rows(extra), self.results, strict=True)
        ]
        return {"out": str(self.plan.out), "seconds": round(self.seconds, 3), "interrupted": self.interrupted,
                "counts": self.counts, "videos": videos}


def dive_results(run_dir: Path) -> dict[str, Any]:
    """The per-dive results of a complete run folder for the batch summary: the key figures its manifest records
    (``results``, :mod:`pgv.reports.tally`), so that a summary reads no table.

    ``{}`` when the manifest cannot be read or records none (removed or damaged since it was analyzed).
    """
    try:
        values = read_manifest(run_dir).get("results")
    except InputError:
        return {}
    if not isinstance(values, dict):
        return {}
    return {name: values[name] for name in DIVE_RESULTS if name in values}


def _unfinished(video: BatchVideo) -> RunResult:
    """The record of a video whose outcome did not arrive before an interruption: what its run folder says.

    A worker stopped just after its run completed (the ``complete`` manifest written, the message not yet sent)
    leaves a complete run, recorded as such; anything else is interrupted. (A run folder redone by this batch lost
    its old manifest when the worker claimed it, so a complete one is this batch's.)
    """
    with contextlib.suppress(InputError):
        manifest = read_manifest(video.run_dir)
        if manifest["status"] == STATUS_COMPLETE:
            frames = manifest.get("counts", {}).get("frames_analyzed", 0)
            return RunResult(str(video.path), str(video.run_dir), STATUS_COMPLETE, frames,
                             warnings=manifest.get("warnings", []))
    return RunResult(str(video.path), str(video.run_dir), STATUS_INTERRUPTED,
                     error="not finished when the batch was interrupted")


def write_summary(result: BatchResult, extra: Mapping[int, Mapping[str, Any]] | None = None) -> Path:
    """Write ``DIR/batch_summary.csv`` atomically (RFC-4180, schema :data:`pgv.reports.tables.BATCH_SUMMARY`).

    ``extra``: more values of some rows, as for :meth:`BatchResult.rows`. The caller holds the output folder
    (:func:`pgv.lock.hold_folder`): the temporary summaries of a batch killed outright are removed first.
    """
    path = result.plan.out / BATCH_SUMMARY.file_name
    remove_debris(result.plan.out)
    try:
        with atomic_write(path, "w", encoding="utf-8", newline="") as fh:
            writer = csv.writer(fh, lineterminator="\r\n")
            writer.writerow(BATCH_SUMMARY.header)
            for row in result.rows(extra):
                writer.writerow([format_value(row[c.name], c.fmt) for c in BATCH_SUMMARY.columns])
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path


def run_batch(
    plan: BatchPlan,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    on_result: OnResult | None = None,
    on_frames: OnFrames | None = None,
) -> BatchResult:
    """Analyze the plan's videos that are not skipped, ``jobs`` at a time, and collect every outcome.

    Parameters
    ----------
    plan : BatchPlan
        From :func:`plan_batch`.
    jobs : int
        Local worker processes, or the workers of a local Dask cluster; ignored with a scheduler address.
    scheduler : str, optional
        ``None`` for local worker processes, ``"local"`` for a local Dask cluster, or the address of a Dask
        scheduler (``tcp://HOST:PORT``) whose workers see the archive and the output folder at the same paths.
    on_result : callable, optional
        Called as ``on_result(index, result, figures)`` when video ``index`` of the plan is done (``figures``: what
        its job computed beside the run, e.g. the on-target fraction of a synthetic dive).
    on_frames : callable, optional
        Called as ``on_frames(index, frames_done, frames_expected)`` while a local worker analyzes video ``index``.

    Returns
    -------
    BatchResult
        ``interrupted`` is True after SIGINT (or SIGTERM turned into :class:`KeyboardInterrupt`); the videos
        not finished then are recorded ``interrupted``.

    Raises
    ------
    ValueError
        If ``jobs`` is less than 1.
    InputError
        If the output folder cannot be created, or the Dask scheduler cannot be reached.
    UsageError
        If a scheduler is given but Dask is not installed.
    """
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, got {jobs}")
    try:
        plan.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder {plan.out}: {exc.strerror or exc}") from None
    results: dict[int, RunResult] = dict(plan.skipped)
    figures: dict[int, dict[str, Any]] = {}

    def finish(index: int, result: RunResult, computed: dict[str, Any]) -> None:
        results[index] = result
        if computed:
            figures[index] = computed
        if on_result is not None:
            on_result(index, result, computed)

    start = time.perf_counter()
    if scheduler is None:
        interrupted = run_local(plan, jobs, finish, on_frames)
    else:
        from pgv.batch.dask import run_dask  # imports Dask

        interrupted = run_dask(plan, scheduler, jobs, finish)
    return BatchResult(
        plan,
        tuple(results.get(i) or _unfinished(v) for i, v in enumerate(plan.videos)),
        time.perf_counter() - start,
        interrupted,
        figures,
    )
