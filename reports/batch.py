"""Dive archives (SPEC §11, ``pgv batch``): find the videos, skip the complete runs, analyze the rest in parallel.

Layout. Each video gets a run folder under the batch's output folder ``DIR`` that mirrors its path relative to the
archive, without the extension: ``archive/2024/reefA/dive1.mp4`` -> ``DIR/2024/reefA/dive1/``. The entries of a list
file are relative to the list's folder, which plays the archive's part; an entry outside that folder keeps its whole
path (``/mnt/cam/dive1.mp4`` -> ``DIR/mnt/cam/dive1/``). With several sources (archive folders and a list), each
source's paths start with its folder's name (``DIR/archive/2024/reefA/dive1/``), so resume a batch with the same
sources. Hidden files and folders, and the output folder itself, are never searched.

Resuming. A video is skipped when its run folder is complete and was made from the same file (size and SHA-256 in the
manifest) with the same parameters (and has the overlay, if one is asked for). Anything else (no run, a failed,
interrupted or killed run, another file, other parameters) is analyzed again from scratch.

Isolation. :func:`run_video` is the job for one video: a top-level function of plain, picklable arguments that
catches every failure and returns it as a record, so one corrupt file never stops the others. Locally, each worker is
a spawned process fed over its own pipe, with one OpenCV and one BLAS thread; a worker that dies (a crash in a
decoder, out of memory) fails only the video it was analyzing and is replaced. With a Dask scheduler the same jobs go
to the cluster, whose workers must see the archive and ``DIR`` at the same paths (a shared file system).

Interruption. SIGINT or SIGTERM stops the batch: nothing new starts, the local workers get SIGTERM and mark the run
they are analyzing ``interrupted`` (never ``complete``), and :func:`run_batch` returns with the unfinished videos
recorded as interrupted.
"""

from __future__ import annotations

import contextlib
import csv
import fnmatch
import multiprocessing
import os
import signal
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from multiprocessing.connection import Connection, wait
from pathlib import Path
from types import FrameType
from typing import Any

import cv2

from perceptibility.params import AnalysisParams
from pgv.errors import InputError, Interrupted, PgvError, UsageError
from reports.atomic import atomic_write
from reports.figures import plot_run
from reports.manifest import STATUS_COMPLETE, STATUS_FAILED, STATUS_INTERRUPTED, file_sha256, read_manifest
from reports.run import RunResult, analyze_video
from reports.tables import BATCH_SUMMARY, format_value

__all__ = [
    "DASK_RETRIES",
    "DEFAULT_PATTERNS",
    "SCHEDULER_LOCAL",
    "STATUS_SKIPPED",
    "BatchPlan",
    "BatchResult",
    "BatchVideo",
    "completed_run",
    "find_videos",
    "plan_batch",
    "run_batch",
    "run_video",
    "write_summary",
]

#: File-name patterns of the videos searched for when none are given (matched case-insensitively).
DEFAULT_PATTERNS = ("*.mp4", "*.mov", "*.avi", "*.mkv", "*.m4v")
#: ``scheduler`` value that starts a Dask cluster on this machine.
SCHEDULER_LOCAL = "local"
#: Batch status of a video whose run folder was already complete.
STATUS_SKIPPED = "skipped"
#: Times Dask re-runs a job that raised (``run_video`` returns its failures; this covers the cluster's own errors).
DASK_RETRIES = 2
#: Thread-pool sizes read by OpenMP and the BLAS libraries when they load: one per worker process.
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
#: Seconds between two frame-progress messages from a worker.
_PROGRESS_PERIOD_S = 0.2
#: Seconds a stopped worker gets to mark its run interrupted and exit before it is killed.
_STOP_TIMEOUT_S = 10.0
_CONNECT_TIMEOUT = "10s"

#: Positional arguments of :func:`run_video`: video, run folder, parameters, overlay, plot.
Job = tuple[str, str, AnalysisParams, bool, bool]
OnResult = Callable[[int, RunResult], None]
OnFrames = Callable[[int, int, int], None]


@dataclass(frozen=True)
class BatchVideo:
    """One video of a batch: ``name`` (its path in the archive, POSIX), ``path`` and ``run_dir`` (both absolute)."""

    name: str
    path: Path
    run_dir: Path


def _absolute(path: Path) -> Path:
    """Absolute and normalized, without resolving symbolic links (the names the user sees are kept)."""
    return Path(os.path.abspath(path))


def _read_list(list_file: Path) -> list[Path]:
    """Absolute paths of a list file's entries: one per line, blank lines and ``#`` lines ignored."""
    try:
        lines = list_file.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(f"video list {list_file} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"video list {list_file} cannot be read: {exc}") from None
    entries = (line.strip() for line in lines)
    return [_absolute(list_file.parent / e) for e in entries if e and not e.startswith("#")]


def _search(archive: Path, patterns: Sequence[str], out: Path) -> list[Path]:
    """Videos under ``archive`` whose name matches a pattern, sorted by path, skipping hidden entries and ``out``."""
    if not archive.exists():
        raise InputError(f"archive {archive} does not exist")
    if not archive.is_dir():
        raise UsageError(f"{archive} is not a folder; give the videos of a list file with --list")
    lowered = [p.lower() for p in patterns]
    out_real = os.path.realpath(out)
    found = []
    for folder, dirs, files in os.walk(archive):
        dirs[:] = [d for d in dirs if not d.startswith(".") and os.path.realpath(os.path.join(folder, d)) != out_real]
        found += [
            Path(folder) / name
            for name in files
            if not name.startswith(".") and any(fnmatch.fnmatchcase(name.lower(), p) for p in lowered)
        ]
    return sorted(found)


def _relative(path: Path, root: Path) -> Path:
    return path.relative_to(root) if path.is_relative_to(root) else path.relative_to(path.anchor)


def find_videos(
    archives: Sequence[Path],
    out: Path,
    *,
    list_file: Path | None = None,
    patterns: Sequence[str] = DEFAULT_PATTERNS,
) -> list[BatchVideo]:
    """The videos of the archive folders (searched recursively) and of a list file, each with its run folder.

    Parameters
    ----------
    archives : sequence of Path
        Folders searched recursively for files whose name matches one of ``patterns`` (case-insensitive).
    out : Path
        The batch's output folder; run folders go under it, mirroring the archive (see the module docstring).
    list_file : Path, optional
        Text file of videos, one path per line (``#`` lines are comments), relative to the file's folder. Listed
        files are taken whatever their name; a missing one fails when analyzed, like any unreadable video.
    patterns : sequence of str
        Shell-style patterns of video file names.

    Returns
    -------
    list of BatchVideo
        Archives in the order given (each sorted by path), then the list in its order. A file reached twice is
        listed once.

    Raises
    ------
    InputError
        If an archive or the list file does not exist, or no video is found.
    UsageError
        If an archive is not a folder, or two videos would share a run folder (``dive1.mp4`` and ``dive1.mov``).
    """
    out = _absolute(out)
    sources = [(_absolute(a), _search(_absolute(a), patterns, out)) for a in archives]
    if list_file is not None:
        sources.append((_absolute(list_file).parent, _read_list(list_file)))
    videos: dict[str, BatchVideo] = {}
    owners: dict[Path, str] = {}
    for root, paths in sources:
        prefix = Path(root.name) if len(sources) > 1 else Path()
        for path in paths:
            rel = _relative(path, root)
            video = BatchVideo((prefix / rel).as_posix(), path, out / prefix / rel.with_suffix(""))
            key = os.path.realpath(path)
            if key in videos:
                continue
            if video.run_dir in owners:
                raise UsageError(
                    f"{owners[video.run_dir]} and {video.name} would share the run folder {video.run_dir}; "
                    "rename one, or run them in separate batches"
                )
            owners[video.run_dir] = video.name
            videos[key] = video
    if not videos:
        searched = [str(a) for a in archives] + ([str(list_file)] if list_file is not None else [])
        raise InputError(f"no videos found in {', '.join(searched)} (patterns {' '.join(patterns)})")
    return list(videos.values())


def completed_run(video: BatchVideo, params: AnalysisParams, *, overlay: bool = False) -> RunResult | None:
    """The ``skipped`` record of a video whose run folder is already complete for this file and these parameters.

    Returns ``None`` when the video needs analyzing: no readable manifest, a status other than ``complete``,
    another input, other parameters, or no overlay when ``overlay`` is asked for. The input is the same when its
    size is the recorded one and so is its modification time (as ``make`` and ``rsync`` judge); a file whose time
    differs (a copy, a ``touch``) is hashed and compared with the recorded SHA-256. So a rerun over an archive
    reads no video it has analyzed, instead of hashing terabytes.
    """
    try:
        manifest = read_manifest(video.run_dir)
    except InputError:
        return None
    recorded = manifest.get("input", {})
    if (
        manifest["status"] != STATUS_COMPLETE
        or manifest.get("parameters") != params.to_dict()
        or (overlay and not manifest.get("outputs", {}).get("overlay"))
    ):
        return None
    try:
        stat = video.path.stat()
        if recorded.get("size_bytes") != stat.st_size:
            return None
        if recorded.get("mtime_ns") != stat.st_mtime_ns and recorded.get("sha256") != file_sha256(video.path):
            return None
    except OSError:
        return None
    frames = manifest.get("counts", {}).get("frames_analyzed", 0)
    return RunResult(str(video.path), str(video.run_dir), STATUS_SKIPPED, frames, warnings=manifest.get("warnings", []))


def _failed(video: str, run_dir: str, error: str, seconds: float = 0.0) -> RunResult:
    return RunResult(video, run_dir, STATUS_FAILED, seconds=seconds, error=error)


def _describe(exc: Exception) -> str:
    """A pgv error's own sentence; anything else with its type, since its message alone may say little."""
    return str(exc) if isinstance(exc, PgvError) else f"{type(exc).__name__}: {exc}"


def run_video(
    video: str,
    run_dir: str,
    params: AnalysisParams,
    overlay: bool = False,
    plot: bool = False,
    on_progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Analyze one video into its run folder (redoing whatever is there): the job of a batch worker.

    Sets OpenCV to one thread and decodes in turn with the analysis (``prefetch="none"``: no decoding thread or
    process), since the batch runs one video per core: the workers (``--jobs``, one per CPU by default) are what
    use the cores, and with every core busy a decoding thread or process would only add overhead. Every failure
    (an unreadable or corrupt video, no frame, an unwritable folder, an unexpected error) is returned as a
    ``failed`` record, never raised.

    Parameters
    ----------
    video, run_dir : str
        The video file and its run folder, as seen by the process that runs the job.
    params : AnalysisParams
        The analysis parameters.
    overlay : bool
        Also write ``RUN/overlay.mp4``.
    plot : bool
        Also draw the run's figures into ``RUN/figures/``. A failure there fails the video, but its run stays
        complete (and is skipped by the next batch; ``pgv plot RUN`` draws the figures again).
    on_progress : callable, optional
        Called as ``on_progress(frames_done, frames_expected)``.

    Returns
    -------
    dict
        :meth:`RunResult.to_dict` of the outcome, status ``complete`` or ``failed`` (with ``error``).

    Raises
    ------
    Interrupted, KeyboardInterrupt
        When the process is interrupted (an analysis in progress then marks its run ``interrupted``).
    """
    cv2.setNumThreads(1)
    start = time.perf_counter()
    try:
        result = analyze_video(
            Path(video), Path(run_dir), params, force=True, overlay=overlay, on_progress=on_progress, prefetch="none"
        )
    except Interrupted:
        raise
    except Exception as exc:  # anything: one video never stops the batch
        return _failed(video, run_dir, _describe(exc), time.perf_counter() - start).to_dict()
    if plot:
        try:
            plot_run(run_dir)
        except Exception as exc:
            result = replace(result, status=STATUS_FAILED, error=f"figures: {_describe(exc)}")
    return result.to_dict()


@dataclass(frozen=True)
class BatchPlan:
    """What a batch will do: its videos, how to analyze them, and which ones are skipped as already complete."""

    out: Path
    videos: tuple[BatchVideo, ...]
    params: AnalysisParams
    overlay: bool = False
    plot: bool = False
    #: index into ``videos`` -> the ``skipped`` record of a run already complete
    skipped: Mapping[int, RunResult] = field(default_factory=dict)

    @property
    def todo(self) -> list[int]:
        """Indices of the videos to analyze."""
        return [i for i in range(len(self.videos)) if i not in self.skipped]

    def job(self, index: int) -> Job:
        """The positional arguments of :func:`run_video` for video ``index``."""
        video = self.videos[index]
        return str(video.path), str(video.run_dir), self.params, self.overlay, self.plot


def plan_batch(
    archives: Sequence[Path],
    out: Path,
    params: AnalysisParams,
    *,
    list_file: Path | None = None,
    patterns: Sequence[str] = DEFAULT_PATTERNS,
    force: bool = False,
    overlay: bool = False,
    plot: bool = False,
) -> BatchPlan:
    """Find the videos (:func:`find_videos`) and the complete runs to skip (:func:`completed_run`, none if ``force``).

    Reads every candidate run's manifest and hashes its video; nothing is written.
    """
    videos = tuple(find_videos(archives, out, list_file=list_file, patterns=patterns))
    skipped = {} if force else {i: r for i, v in enumerate(videos) if (r := completed_run(v, params, overlay=overlay))}
    return BatchPlan(_absolute(out), videos, params, overlay, plot, skipped)


@dataclass(frozen=True)
class BatchResult:
    """The outcome of a batch: one :class:`RunResult` per video of the plan, in the plan's order."""

    plan: BatchPlan
    results: tuple[RunResult, ...]
    seconds: float
    interrupted: bool

    @property
    def counts(self) -> dict[str, int]:
        """Number of videos per status: complete, skipped, failed, interrupted."""
        tally = Counter(r.status for r in self.results)
        return {s: tally[s] for s in (STATUS_COMPLETE, STATUS_SKIPPED, STATUS_FAILED, STATUS_INTERRUPTED)}

    def rows(self) -> list[dict[str, Any]]:
        """One row per video with the columns of :data:`reports.tables.BATCH_SUMMARY`."""
        return [
            {
                "video": video.name,
                "status": r.status,
                "frames": r.frames,
                "seconds": r.seconds,
                "error": r.error,
                "run_dir": video.run_dir.relative_to(self.plan.out).as_posix(),
            }
            for video, r in zip(self.plan.videos, self.results, strict=True)
        ]

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for ``--json``: the summary rows with each video's path and warnings, and the counts."""
        videos = [
            {**row, "seconds": round(row["seconds"], 3), "path": r.video, "warnings": r.warnings}
            for row, r in zip(self.rows(), self.results, strict=True)
        ]
        return {"out": str(self.plan.out), "seconds": round(self.seconds, 3), "interrupted": self.interrupted,
                "counts": self.counts, "videos": videos}


def write_summary(result: BatchResult) -> Path:
    """Write ``DIR/batch_summary.csv`` atomically (RFC-4180, schema :data:`reports.tables.BATCH_SUMMARY`)."""
    path = result.plan.out / BATCH_SUMMARY.file_name
    try:
        with atomic_write(path, "w", encoding="utf-8", newline="") as fh:
            writer = csv.writer(fh, lineterminator="\r\n")
            writer.writerow(BATCH_SUMMARY.header)
            for row in result.rows():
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
        Called as ``on_result(index, result)`` when video ``index`` of the plan is done.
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

    def finish(index: int, result: RunResult) -> None:
        results[index] = result
        if on_result is not None:
            on_result(index, result)

    start = time.perf_counter()
    if scheduler is None:
        interrupted = _run_local(plan, jobs, finish, on_frames)
    else:
        interrupted = _run_dask(plan, scheduler, jobs, finish)
    unfinished = "not finished when the batch was interrupted"
    return BatchResult(
        plan,
        tuple(
            results.get(i) or RunResult(str(v.path), str(v.run_dir), STATUS_INTERRUPTED, error=unfinished)
            for i, v in enumerate(plan.videos)
        ),
        time.perf_counter() - start,
        interrupted,
    )


@contextlib.contextmanager
def _one_thread_per_process() -> Iterator[None]:
    """Processes started within the block get one OpenMP/BLAS thread (read at import, so set in their environment)."""
    saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(_THREAD_VARIABLES, "1"))
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


@contextlib.contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Processes started within the block ignore SIGINT from birth: an ignored signal stays ignored across exec,
    and Python then installs no KeyboardInterrupt handler. (Main thread only; elsewhere a no-op.)

    Ctrl-C reaches every process of the terminal's group; the parent alone decides, and stops workers with SIGTERM.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _stop_worker(signum: int, frame: FrameType | None) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one interruption: let the run's manifest be written
    raise KeyboardInterrupt(f"signal {signum}")


def _worker_main(conn: Connection) -> None:
    """Body of a local worker process: analyze the jobs the parent sends until it sends ``None``, or SIGTERM."""
    signal.signal(signal.SIGTERM, _stop_worker)
    last = 0.0

    def report(done: int, total: int) -> None:
        nonlocal last
        now = time.monotonic()
        if now - last >= _PROGRESS_PERIOD_S or done == total:
            last = now
            conn.send(("frames", (done, total)))

    with contextlib.suppress(KeyboardInterrupt, Interrupted, EOFError, BrokenPipeError):
        while (job := conn.recv()) is not None:
            conn.send(("done", run_video(*job, on_progress=report)))


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        return f"killed by signal {-code}: {signal.strsignal(-code)}"
    return f"exit code {code}"


class _Worker:
    """A spawned worker process, the parent's end of its pipe, and the video it is analyzing (``index``, ``job``)."""

    def __init__(self, context: multiprocessing.context.SpawnContext, index: int, job: Job) -> None:
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child,), name="pgv-batch-worker", daemon=True)
        with _children_ignore_sigint():
            self.process.start()
        child.close()  # the parent keeps no copy, so the pipe reads EOF when the worker dies
        self.start(index, job)

    def start(self, index: int, job: Job) -> None:
        """Send video ``index`` (a worker that died meanwhile shows up as EOF in :meth:`receive`)."""
        self.index, self.job = index, job
        with contextlib.suppress(BrokenPipeError):
            self.conn.send(job)

    def receive(self, finish: OnResult, on_frames: OnFrames | None) -> bool:
        """Handle the messages that arrived; True when the video is done, or the worker died (its video failed)."""
        try:
            while self.conn.poll():
                kind, payload = self.conn.recv()
                if kind == "done":
                    finish(self.index, RunResult(**payload))
                    return True
                if on_frames is not None:
                    on_frames(self.index, *payload)
            return False
        except (EOFError, OSError):
            self.process.join()
            finish(self.index, _failed(*self.job[:2], f"the worker process died ({_exit_text(self.process.exitcode)})"))
            return True

    def close(self) -> None:
        """Ask the worker to exit and wait for it (killing it after a grace period)."""
        with contextlib.suppress(OSError):
            self.conn.send(None)
        self.process.join(_STOP_TIMEOUT_S)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def _run_local(plan: BatchPlan, jobs: int, finish: OnResult, on_frames: OnFrames | None) -> bool:
    """Run the plan's jobs on up to ``jobs`` spawned worker processes; True when interrupted."""
    queue = deque(plan.todo)
    context = multiprocessing.get_context("spawn")
    workers: dict[Connection, _Worker] = {}
    try:
        with _one_thread_per_process():
            while queue or workers:
                while queue and len(workers) < jobs:
                    index = queue.popleft()
                    worker = _Worker(context, index, plan.job(index))
                    workers[worker.conn] = worker
                for conn in wait(list(workers)):
                    worker = workers[conn]
                    if not worker.receive(finish, on_frames):
                        continue
                    if queue and worker.process.is_alive():
                        index = queue.popleft()
                        worker.start(index, plan.job(index))
                    else:
                        del workers[conn]
                        worker.close()
    except KeyboardInterrupt:
        return True
    finally:
        for worker in workers.values():
            worker.process.terminate()  # SIGTERM: a running analysis marks its run interrupted
        for worker in workers.values():
            worker.close()
    return False


def _run_dask(plan: BatchPlan, scheduler: str, jobs: int, finish: OnResult) -> bool:
    """Submit the plan's jobs to a Dask cluster (started here when ``scheduler`` is ``"local"``); True when interrupted.

    Closing the client on interruption releases its futures, so the scheduler drops the jobs not yet started.
    """
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UsageError("a Dask scheduler needs the distributed extra: pip install 'pgv[distributed]'") from None
    try:
        with contextlib.ExitStack() as stack:
            if scheduler == SCHEDULER_LOCAL:
                with _one_thread_per_process():
                    cluster = stack.enter_context(
                        LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
                    )
                client = stack.enter_context(Client(cluster, set_as_default=False))
            else:
                try:
                    client = stack.enter_context(Client(scheduler, timeout=_CONNECT_TIMEOUT, set_as_default=False))
                except (OSError, ValueError) as exc:
                    raise InputError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
            futures = {
                client.submit(run_video, *plan.job(i), retries=DASK_RETRIES, pure=False): i for i in plan.todo
            }
            for future in as_completed(futures, loop=client.loop):
                index = futures[future]
                try:
                    result = RunResult(**future.result())
                except Exception as exc:  # the cluster's failure (a worker that died for good, ...)
                    result = _failed(*plan.job(index)[:2], f"dask: {_describe(exc)}")
                finish(index, result)
    except KeyboardInterrupt:
        return True
    return False
