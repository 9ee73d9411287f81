"""Analyze one video into a run folder (design §1, §8): the controller between the video, the core and the files.

The run folder is claimed first (refusing an existing run unless ``force``), the manifest is written with
status ``running``, frames stream through :class:`pgv.perceptibility.pipeline.Analyzer`, rows stream into each
segment's temporary tables, and only when every table is renamed into place does the manifest say
``complete``. Any failure or interruption removes the temporary tables and marks the manifest ``failed``
or ``interrupted``; the exception is re-raised for the command line to report.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2

from pgv import __version__
from pgv.errors import InputError, Interrupted, PgvError
from pgv.perceptibility.camera import Camera
from pgv.perceptibility.mask import MaskSchedule
from pgv.perceptibility.params import AnalysisParams
from pgv.perceptibility.pipeline import Analyzer, PreparedFrame
from pgv.reports.layout import OVERLAY_NAME
from pgv.reports.manifest import (
    MANIFEST_NAME,
    STATUS_COMPLETE,
    STATUS_FAILED,
    STATUS_INTERRUPTED,
    STATUS_RUNNING,
    file_sha256,
    read_manifest,
    write_manifest,
)
from pgv.reports.overlay import OverlayWriter, result_annotation
from pgv.reports.records import frame_rows
from pgv.reports.tables import FOAS, OVERALL, REMOVED, SCHEMAS, SegmentTables, segment_dir_name
from pgv.video.forked import DecodingProcessLost, ForkPrefetcher, fork_available
from pgv.video.prefetch import Prefetcher
from pgv.video.source import VideoSource

__all__ = ["RunResult", "analyze_video", "camera_for", "default_run_dir"]

#: Folder that ``pgv analyze`` writes into when ``--out`` is not given: ``pgv-runs/<video stem>/``.
DEFAULT_RUNS_ROOT = Path("pgv-runs")


@dataclass
class RunResult:
    """What :func:`analyze_video` did: for the command's summary and ``--json``."""

    video: str
    run_dir: str
    status: str
    frames: int = 0
    seconds: float = 0.0
    fps: float = 0.0
    warnings: list[str] = field(default_factory=list)
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON output."""
        return asdict(self)


def default_run_dir(video: Path) -> Path:
    """``pgv-runs/<video stem>/``."""
    return DEFAULT_RUNS_ROOT / video.stem


def camera_for(width: int, height: int, params: AnalysisParams) -> Camera:
    """Intrinsics from ``--focal`` (pixels) when given, otherwise from ``--hfov`` (design §2)."""
    if params.focal_px is not None:
        return Camera(width, height, params.focal_px)
    return Camera.from_hfov(width, height, params.hfov_deg)


def _claim_run_dir(run_dir: Path, force: bool) -> None:
    """Create ``run_dir``, refusing an existing run unless ``force`` (then its old outputs are removed)."""
    if run_dir.exists() and not run_dir.is_dir():
        raise InputError(f"output {run_dir} exists and is not a folder")
    manifest = run_dir / MANIFEST_NAME
    if manifest.exists() and not force:
        status = "unreadable"
        with contextlib.suppress(PgvError):
            status = read_manifest(run_dir)["status"]
        raise InputError(f"{run_dir} already holds a run (status {status}); use --force to redo it")
    try:
        if manifest.exists():  # the manifest goes first: a clean-up cut short never leaves a "complete" run behind
            manifest.unlink()
            for old in (*run_dir.glob("segment_*"), run_dir / "figures"):
                if old.is_dir():
                    shutil.rmtree(old)
            (run_dir / OVERLAY_NAME).unlink(missing_ok=True)
        run_dir.mkdir(parents=True, exist_ok=True)
        probe = run_dir / ".pgv-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"cannot write to output folder {run_dir}: {exc.strerror or exc}") from None


def _input_record(video: Path, source: VideoSource) -> dict[str, Any]:
    stat = video.stat()  # before hashing: a file changed meanwhile gets a newer time than the one recorded
    return {
        "path": str(video.resolve()),
        "name": video.name,
        "size_bytes": stat.st_size,
        "mtime_ns": stat.st_mtime_ns,
        "sha256": file_sha256(video),
        "frames": source.frame_count,
        "fps": source.fps,
        "width": source.width,
        "height": source.height,
    }


def _segments_record(
    schedule: MaskSchedule, times: dict[int, tuple[float, float, int]], params: AnalysisParams
) -> list[dict[str, Any]]:
    """Segments with video frame numbers (the schedule counts positions among the analyzed frames)."""
    out = []
    for seg in schedule.segments:
        first_t, last_t, n = times.get(seg.index, (float("nan"), float("nan"), 0))
        out.append(
            {
                "index": seg.index,
                "first_frame": params.start + seg.first_frame * params.stride,
                "last_frame": params.start + seg.last_frame * params.stride,
                "first_time_s": None if n == 0 else round(first_t, 6),
                "last_time_s": None if n == 0 else round(last_t, 6),
                "mask_scale_start": seg.scale_start,
                "mask_scale_end": seg.scale_end,
                "frames": n,
            }
        )
    return out


@contextlib.contextmanager
def _segment_tables(run_dir: Path, schedule: MaskSchedule) -> Iterator[dict[int, SegmentTables]]:
    tables = {s.index: SegmentTables(run_dir / segment_dir_name(s.index)) for s in schedule.segments}
    try:
        yield tables
    except BaseException:
        for t in tables.values():
            t.abort()
        raise


class _RunRecord:
    """The manifest of a run in progress, and the tallies that go into it."""

    def __init__(self, run_dir: Path, manifest: dict[str, Any], schedule: MaskSchedule, params: AnalysisParams):
        self.run_dir = run_dir
        self.manifest = manifest
        self.schedule = schedule
        self.params = params
        self.t_start = time.perf_counter()
        self.times: dict[int, tuple[float, float, int]] = {}
        self.counts = {"frames_analyzed": 0, "frames_classified": 0, "foa_rows": 0, "removed_rows": 0}
        self.warnings: list[str] = []

    def add(self, segment: int, time_s: float, classified: bool, foa_rows: int, removed_rows: int) -> None:
        first_t, _, n = self.times.get(segment, (time_s, time_s, 0))
        self.times[segment] = (first_t, time_s, n + 1)
        self.counts["frames_analyzed"] += 1
        self.counts["frames_classified"] += classified
        self.counts["foa_rows"] += foa_rows
        self.counts["removed_rows"] += removed_rows

    def finish(self, status: str, *, error: str | None = None, timings: dict[str, float] | None = None) -> float:
        """Write the manifest with its final ``status``; returns the run's wall time in seconds."""
        seconds = time.perf_counter() - self.t_start
        self.manifest.update(
            status=status,
            segments=_segments_record(self.schedule, self.times, self.params),
            counts=self.counts,
            warnings=self.warnings,
            timings={**(timings or {}), "total_s": round(seconds, 4)},
        )
        if error is not None:
            self.manifest["error"] = error
        try:
            write_manifest(self.run_dir, self.manifest)
        except OSError as exc:
            # A failure is reported anyway, and the manifest left "running" does not claim the run complete.
            if status == STATUS_COMPLETE:
                raise InputError(f"cannot write {self.run_dir / MANIFEST_NAME}: {exc.strerror or exc}") from None
        return seconds


def analyze_video(
    video: Path,
    run_dir: Path,
    params: AnalysisParams,
    *,
    force: bool = False,
    overlay: bool = False,
    on_progress: Callable[[int, int], None] | None = None,
    prefetch: str = "auto",
) -> RunResult:
    """Run the whole method on ``video`` and write ``run_dir`` (design §8).

    If the decoding process is lost (it died, or stalled: :class:`pgv.video.forked.DecodingProcessLost`), the run is
    redone from the start with decoding in a thread, and the manifest's warnings say so.

    Parameters
    ----------
    video : Path
        Input video file.
    run_dir : Path
        Output run folder.
    params : AnalysisParams
        Every parameter of the analysis; recorded in the manifest.
    force : bool
        Redo an existing run folder.
    overlay : bool
        Also write ``RUN/overlay.mp4`` (every analyzed frame annotated like Fig. 5).
    on_progress : callable, optional
        Called as ``on_progress(frames_done, frames_expected)``.
    prefetch : {"auto", "process", "thread", "none"}
        Where decoding and each frame's full-resolution work (:meth:`Analyzer.prepare`) run, a few frames ahead of
        the analysis: ``"process"`` a forked child, which also takes on the frames' attention while the analysis
        lags behind it (:mod:`pgv.video.forked`), ``"thread"`` a background thread
        (:mod:`pgv.video.prefetch`), ``"none"`` in turn with the analysis, on one core; ``"auto"`` the process where
        ``fork`` is available and this process runs no other thread. The overlay needs the full
        frames in this process, so it always uses the thread. The results are the same either way.

    Raises
    ------
    InputError
        The video cannot be read, or the run folder cannot be written.
    Interrupted
        SIGINT/SIGTERM during the run (the manifest then says ``interrupted``).
    """
    if prefetch not in _PREFETCH:
        raise ValueError(f"prefetch must be one of {', '.join(_PREFETCH)}, got {prefetch!r}")
    try:
        return _analyze(video, run_dir, params, force=force, overlay=overlay, on_progress=on_progress,
                        prefetch=prefetch, notes=[])
    except DecodingProcessLost as exc:
        note = f"{exc}; the run was redone with decoding in a thread"
        return _analyze(video, run_dir, params, force=True, overlay=overlay, on_progress=on_progress,
                        prefetch="thread", notes=[note])


def _analyze(
    video: Path,
    run_dir: Path,
    params: AnalysisParams,
    *,
    force: bool,
    overlay: bool,
    on_progress: Callable[[int, int], None] | None,
    prefetch: str,
    notes: list[str],
) -> RunResult:
    """:func:`analyze_video` with one way of decoding ahead; ``notes`` go first in the manifest's warnings."""
    try:
        source = VideoSource(video, start=params.start, end=params.end, stride=params.stride)
    except ValueError as exc:
        raise InputError(f"{video}: {exc}") from None
    expected = source.expected_frames or sum(1 for _ in source)  # a container without a frame count
    if expected == 0:
        raise InputError(f"{video}: no frame in the analyzed range (the video has {source.frame_count} frames)")
    _claim_run_dir(run_dir, force)
    camera = camera_for(source.width, source.height, params)
    try:
        schedule = MaskSchedule(expected, source.fps or 1.0, params.mask, start=params.start, stride=params.stride)
    except ValueError as exc:
        raise InputError(f"{video}: {exc}") from None
    record = _RunRecord(run_dir, {
        "status": STATUS_RUNNING,
        "pgv_version": __version__,
        "input": _input_record(video, source),
        "camera": camera.to_dict(),
        "parameters": params.to_dict(),
        "segments": _segments_record(schedule, {}, params),
        "outputs": {"tables": [s.file_name for s in SCHEMAS], "overlay": overlay},
    }, schedule, params)
    write_manifest(run_dir, record.manifest)
    analyzer = Analyzer(camera, params, schedule)
    if overlay and prefetch in ("auto", "process"):  # the overlay needs the full frames in this process
        prefetch = "thread"
    if not analyzer.prepares_ahead:  # the mask follows the hull: each frame's box needs the previous frame's analysis
        prefetch = "none"
    frames = _frames_ahead(source, analyzer, prefetch=prefetch)
    unit = {"rot2": "px^2", "yaw": "px"}.get(params.task, "px^m")
    write_s = 0.0
    held = _HeldSignals()
    try:
        try:
            with (
                _segment_tables(run_dir, schedule) as tables,
                _maybe_overlay(run_dir, source, overlay) as ovl,
                _opencv_threads(1 if isinstance(frames, ForkPrefetcher) else None),
            ):
                for frame_index, time_s, frame, prepared in frames:
                    result = analyzer.process(
                        frame, prepared.position, time_s, source_frame=frame_index, prepared=prepared
                    )
                    t0 = time.perf_counter()
                    foa_rows, overall_row, removed_rows = frame_rows(result)
                    seg = tables[result.segment]
                    seg.write(FOAS, foa_rows)
                    seg.write(OVERALL, [overall_row])
                    seg.write(REMOVED, removed_rows)
                    if ovl is not None:
                        ovl.write(frame, **result_annotation(result, (camera.cx, camera.cy), unit=unit))
                    write_s += time.perf_counter() - t0
                    record.add(result.segment, time_s, result.classified, len(foa_rows), len(removed_rows))
                    if on_progress is not None:
                        on_progress(record.counts["frames_analyzed"], expected)
                if record.counts["frames_analyzed"] == 0:
                    raise InputError(f"{video}: no frame could be decoded")
                held.hold()  # from the first rename on, the run completes (or fails) before a signal is acted on
                for t in tables.values():
                    t.commit()
        except (KeyboardInterrupt, Interrupted) as exc:
            record.finish(STATUS_INTERRUPTED, error="interrupted")
            raise Interrupted(f"{video}: interrupted; {run_dir} is marked interrupted") from exc
        except PgvError as exc:
            record.finish(STATUS_FAILED, error=str(exc))
            raise
        except DecodingProcessLost as exc:  # analyze_video redoes the run in a thread
            record.finish(STATUS_FAILED, error=str(exc))
            raise
        except OSError as exc:  # the only files written here are the run folder's (a full disk, a lost mount)
            record.finish(STATUS_FAILED, error=str(exc))
            raise InputError(f"cannot write to output folder {run_dir}: {exc.strerror or exc}") from None
        except Exception as exc:
            record.finish(STATUS_FAILED, error=repr(exc))
            raise
        record.manifest["prefetch"] = _take_prefetch_summary(frames, source, analyzer)
        record.warnings.extend(notes)
        record.warnings.extend(source.warnings())
        record.warnings.extend(analyzer.warnings())
        record.warnings.extend(
            f"segment {seg.index} has no analyzed frame" for seg in schedule.segments if seg.index not in record.times
        )
        timings = {f"{k}_s": round(v, 4) for k, v in analyzer.timings.items()}
        timings.update(decode_s=round(source.decode_s, 4), write_s=round(write_s, 4))
        if isinstance(frames, (Prefetcher, ForkPrefetcher)):  # decoding ran ahead: what of it the analysis waited for
            timings["decode_wait_s"] = round(frames.wait_s, 4)
        record.manifest["input"].update(decode_failures=source.decode_failures, frames_decoded=source.frames_decoded)
        seconds = record.finish(STATUS_COMPLETE, timings=timings)
    finally:
        held.release()
    if held.received is not None:  # Ctrl-C or SIGTERM while the files were being put in place
        raise Interrupted(f"{video}: interrupted as the run completed; {run_dir} is complete")
    n = record.counts["frames_analyzed"]
    return RunResult(str(video), str(run_dir), STATUS_COMPLETE, n, seconds, n / seconds if seconds > 0 else 0.0,
                     list(record.warnings))


_PREFETCH = ("auto", "process", "thread", "none")
#: Prepared frames waiting for the analysis from which the decoding process also computes the candidates.
ATTEND_AHEAD_LEAD = 2


class _HeldSignals:
    """SIGINT and SIGTERM held back while a run puts its files in place (main thread only; elsewhere a no-op).

    An interrupt between renaming the tables and writing the ``complete`` manifest would otherwise leave final
    tables under a ``running`` manifest. Held, it is recorded in :attr:`received` and acted on once the run is
    complete (or has failed).
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def hold(self) -> None:
        """Record the signals instead of acting on them, until :meth:`release`."""
        if threading.current_thread() is not threading.main_thread() or self._previous:
            return
        for signum in (signal.SIGINT, signal.SIGTERM):
            self._previous[signum] = signal.signal(signum, self._record)

    def release(self) -> None:
        """Restore the handlers that :meth:`hold` replaced."""
        for signum, handler in self._previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        self._previous.clear()

    def _record(self, signum: int, frame: object) -> None:
        self.received = signum


#: Frames as the run loop takes them: ``(frame index, time_s, full frame or None, prepared frame)``.
_Ahead = tuple[int, float, Any, PreparedFrame]


def decoder_threads() -> int:
    """FFmpeg threads of the decoding process: all the CPUs this process may use but one, left to the analysis.

    On 2 CPUs that is 1: a second decoding thread would only take the analysis's CPU, and FFmpeg's frame threads
    cost ~30% more CPU per frame than decoding in one (720p MPEG-4: 2.2 against 1.7 ms).
    """
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return max(1, cpus - 1)


def _frames_ahead(source: VideoSource, analyzer: Analyzer, *, prefetch: str) -> Iterable[_Ahead]:
    """Decode and prepare the frames ahead of the analysis (see :func:`analyze_video`'s ``prefetch``).

    In a child process only the prepared frame crosses the pipe (the full frame stays None), and the work is
    balanced between the two processes: when at least ``ATTEND_AHEAD_LEAD`` prepared frames are already waiting for
    the analysis, the child also computes the next frame's candidates (:meth:`Analyzer.attend`), which the analysis
    would otherwise compute itself. The CSVs are the same either way, since attention depends only on the frame.
    The child's decode counters, stage times and number of frames attended come back as the prefetcher's
    ``summary``.
    """
    # A fork while other threads run (a threaded Dask worker, an embedding application) could copy a lock one of
    # them holds into the child, so "auto" forks only a single-threaded process.
    alone = threading.active_count() == 1
    in_turn = ((f.index, f.time_s, f.image, analyzer.prepare(f.image, position)) for position, f in enumerate(source))
    if prefetch == "none":  # decode and prepare in the loop itself
        return in_turn
    if prefetch == "thread" or not fork_available() or (prefetch == "auto" and not alone):
        return Prefetcher(in_turn)
    attended = 0

    def produce() -> Iterator[_Ahead]:
        nonlocal attended
        source.decoder_threads = decoder_threads()
        for position, f in enumerate(source):
            prepared = analyzer.prepare(f.image, position)
            if frames.lead() >= ATTEND_AHEAD_LEAD:  # the analysis is the slower side: take its attention on
                prepared = analyzer.attend(prepared)
                attended += 1
            yield f.index, f.time_s, None, prepared

    def finish() -> tuple[dict[str, Any], dict[str, float], int]:
        return source.counters(), dict(analyzer.timings), attended

    frames: ForkPrefetcher[_Ahead] = ForkPrefetcher(produce, finish=finish)
    return frames


def _take_prefetch_summary(frames: Iterable[_Ahead], source: VideoSource, analyzer: Analyzer) -> dict[str, Any]:
    """run.json's ``prefetch`` record; a decoding process's counters and stage times become the run's."""
    if not isinstance(frames, ForkPrefetcher):
        return {"mode": "thread" if isinstance(frames, Prefetcher) else "none", "frames_attended_ahead": 0}
    counters, child_timings, attended = frames.summary
    source.restore_counters(counters)
    analyzer.timings["prepare"] = child_timings["prepare"]
    for stage in ("attention", "superpixels"):  # the frames the child attended, with those attended here
        analyzer.timings[stage] += child_timings[stage]
    return {
        "mode": "process",
        "frames_attended_ahead": attended,
        **{f"{stage}_ahead_s": round(child_timings[stage], 4) for stage in ("attention", "superpixels")},
    }


@contextlib.contextmanager
def _opencv_threads(n: int | None) -> Iterator[None]:
    """OpenCV's thread count set to ``n`` within the block (None: unchanged).

    While a decoding process keeps the other CPU busy, OpenCV's parallel loops in the analysis only add overhead.
    """
    if n is None:
        yield
        return
    previous = cv2.getNumThreads()
    cv2.setNumThreads(n)
    try:
        yield
    finally:
        cv2.setNumThreads(previous)


@contextlib.contextmanager
def _maybe_overlay(run_dir: Path, source: VideoSource, enabled: bool) -> Iterator[Any]:
    if not enabled:
        yield None
        return
    with OverlayWriter(run_dir / OVERLAY_NAME, source.fps / source.stride, source.width, source.height) as w:
        yield w
