"""Analyze one video into a run folder (design §1, §8): the controller between the video, the core and the files.

The video is opened and the parameters checked against it first (a usage error creates nothing). Then the run
folder is locked (:func:`pgv.lock.hold_folder`: one writer at a time, before the video is hashed) and claimed
(refusing an existing run unless ``force``), the manifest is written with status ``running``, frames stream through
:class:`pgv.perceptibility.pipeline.Analyzer`, and rows stream into each segment's temporary tables. At the end
every output is verified before the manifest says ``complete``: the tables are flushed, fsynced, closed and their
sizes checked, the overlay is decoded back (:func:`pgv.video.verify.verify_video`), the tables are renamed into
place, and the ``complete`` manifest is written. Any failure or interruption, the last manifest write included,
takes every table and the overlay back and marks the manifest ``failed`` or ``interrupted``; the exception is
re-raised for the command line to report.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import cv2

from pgv._version import __version__
from pgv.atomic import remove_debris, temporary_beside
from pgv.errors import InputError, Interrupted, PgvError, UsageError
from pgv.lock import hold_folder
from pgv.perceptibility import kernels
from pgv.perceptibility.camera import Camera
from pgv.perceptibility.mask import MaskSchedule
from pgv.perceptibility.params import AnalysisParams
from pgv.perceptibility.pipeline import Analyzer
from pgv.perceptibility.planes import YuvFrame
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
from pgv.reports.tables import FOAS, REMOVED, SCHEMAS, SegmentTables, segment_dir_name
from pgv.reports.tally import RunTally
from pgv.result import RunResult
from pgv.signals import HeldSignals
from pgv.video.ahead import Ahead, DecodeAhead
from pgv.video.forked import DecodingProcessLost, ForkPrefetcher, fork_available
from pgv.video.prefetch import Prefetcher
from pgv.video.source import VideoSource
from pgv.video.verify import verify_video

__all__ = ["RunResult", "analyze_video", "camera_for", "default_run_dir"]

#: Folder that ``pgv analyze`` writes into when ``--out`` is not given: ``pgv-runs/<video stem>/``.
DEFAULT_RUNS_ROOT = Path("pgv-runs")

# PGV_KERNELS=numpy: every analysis of this process (and of the processes it starts) runs the numpy implementations
# of the compiled loops (pgv.perceptibility.kernels); any other value, or none, the compiled ones where they were built.
if os.environ.get(kernels.KERNELS_VARIABLE, "").strip().lower() == "numpy":
    kernels.select("numpy")


def default_run_dir(video: Path) -> Path:
    """``pgv-runs/<video stem>/``."""
    return DEFAULT_RUNS_ROOT / video.stem


def camera_for(width: int, height: int, params: AnalysisParams) -> Camera:
    """Intrinsics from ``--focal`` (pixels) when given, otherwise from ``--hfov`` (design §2)."""
    if params.focal_px is not None:
        return Camera(width, height, params.focal_px)
    return Camera.from_hfov(width, height, params.hfov_deg)


def _claim_run_dir(run_dir: Path, force: bool) -> None:
    """Refuse an existing run in the (locked) ``run_dir`` unless ``force``, when its old outputs are removed."""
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
        for folder in (run_dir, run_dir / "figures"):  # what a writer killed outright left behind
            remove_debris(folder)
        fd, probe = temporary_beside(run_dir / ".pgv-write-test")
        try:  # from the first call on (pgv.atomic.temporary_beside)
            os.close(fd)
        finally:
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
        empty = seg.last_frame < seg.first_frame  # a video with fewer analyzed frames than segments
        out.append(
            {
                "index": seg.index,
                "first_frame": None if empty else params.start + seg.first_frame * params.stride,
                "last_frame": None if empty else params.start + seg.last_frame * params.stride,
                "first_time_s": None if n == 0 else round(first_t, 6),
                "last_time_s": None if n == 0 else round(last_t, 6),
                "mask_scale_start": seg.scale_start,
                "mask_scale_end": seg.scale_end,
                "frames": n,
            }
        )
    return out


class _Outputs:
    """The final outputs of a run in progress: its segments' tables and the overlay, and how to take them back.

    :meth:`abort` leaves no output under a final name, whichever step the run had reached: the tables still being
    written, closed and verified, or renamed into place, and the overlay once it is in place.
    """

    def __init__(self, run_dir: Path, schedule: MaskSchedule) -> None:
        self.tables: dict[int, SegmentTables] = {}
        self.overlay: Path | None = None
        try:
            for s in schedule.segments:
                self.tables[s.index] = SegmentTables(run_dir / segment_dir_name(s.index))
        except BaseException:
            self.abort()
            raise

    def close(self) -> None:
        """Flush, fsync, close and check every table (:meth:`SegmentTables.close`)."""
        for t in self.tables.values():
            t.close()

    def commit(self) -> None:
        """Rename every table onto its final name."""
        for t in self.tables.values():
            t.commit()

    def abort(self) -> None:
        """Remove every table, temporary or final, and the overlay."""
        for t in self.tables.values():
            t.abort()
        if self.overlay is not None:
            with contextlib.suppress(OSError):
                self.overlay.unlink()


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
        """Write the manifest with its final ``status``; returns the run's wall time in seconds.

        Raises
        ------
        OSError
            When the ``complete`` manifest cannot be written (the caller then takes the outputs back). A manifest
            of a failure that cannot be written is given up: the one in place says ``running``, never complete.
        """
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
        except OSError:
            if status == STATUS_COMPLETE:
                raise
        return seconds


def _failure(exc: BaseException, video: Path, run_dir: Path) -> tuple[str, str, BaseException]:
    """A run's exception -> (manifest status, manifest error, the exception to raise)."""
    if isinstance(exc, (KeyboardInterrupt, Interrupted)):
        return STATUS_INTERRUPTED, "interrupted", Interrupted(f"{video}: interrupted; {run_dir} is marked interrupted")
    if isinstance(exc, (PgvError, DecodingProcessLost)):  # analyze_video redoes a run whose decoding process was lost
        return STATUS_FAILED, str(exc), exc
    if isinstance(exc, OSError):  # the only files written here are the run folder's (a full disk, a lost mount)
        return STATUS_FAILED, str(exc), InputError(f"cannot write to output folder {run_dir}: {exc.strerror or exc}")
    return STATUS_FAILED, repr(exc), exc


def _refuse_own_output(video: Path, run_dir: Path) -> None:
    """pgv's own outputs are never inputs: the overlay of a run (which a redo of that run would also replace while
    reading it) is refused."""
    real = Path(os.path.realpath(video))
    if real == Path(os.path.realpath(run_dir / OVERLAY_NAME)):
        raise InputError(f"{video} is the overlay this run would write; choose another --out")
    if real.name == OVERLAY_NAME and (real.parent / MANIFEST_NAME).is_file():
        raise InputError(f"{video} is the overlay of the run {real.parent}: an output of pgv, not a dive video")


def _open_source(video: Path, run_dir: Path, params: AnalysisParams) -> tuple[VideoSource, int, MaskSchedule]:
    """Open the video and make the mask schedule of its analyzed range: every check that needs no output folder.

    Raises
    ------
    InputError
        The video cannot be read or has no frame in the analyzed range.
    UsageError
        The parameters do not fit this video (segments past its end, fewer analyzed frames than segments).
    """
    _refuse_own_output(video, run_dir)
    try:
        source = VideoSource(video, start=params.start, end=params.end, stride=params.stride)
    except ValueError as exc:
        raise InputError(f"{video}: {exc}") from None
    expected = source.expected_frames or sum(1 for _ in source)  # a container without a frame count
    if expected == 0:
        raise InputError(f"{video}: no frame in the analyzed range (the video has {source.frame_count} frames)")
    k = len(params.mask.scales)
    in_range = (source.frame_count if params.end is None else min(params.end, source.frame_count)) - params.start
    if expected < k <= in_range:  # the video has the frames, the stride skips them (a short video may have fewer)
        raise UsageError(f"{video}: --stride {params.stride} leaves {expected} analyzed frame(s) of the {in_range} "
                         f"in range, fewer than the {k} segments")
    try:
        schedule = MaskSchedule(expected, source.fps or 1.0, params.mask, start=params.start, stride=params.stride)
    except ValueError as exc:
        raise UsageError(f"{video}: {exc}") from None
    return source, expected, schedule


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

    The video is opened and the parameters checked against it before anything is written; then the run folder is
    locked (:func:`pgv.lock.hold_folder`: a second process writing it is refused) before the video is hashed. The
    manifest says ``complete`` only once every table is closed, checked and in place and the overlay decodes into
    as many frames as were written (:func:`pgv.video.verify.verify_video`); after any failure, no table or overlay
    is left under its final name.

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
        The video cannot be read, the run folder cannot be written or is being written by another process, or an
        output did not verify.
    UsageError
        The parameters do not fit the video (nothing is written then).
    Interrupted
        SIGINT/SIGTERM during the run (the manifest then says ``interrupted``).
    """
    if prefetch not in _PREFETCH:
        raise ValueError(f"prefetch must be one of {', '.join(_PREFETCH)}, got {prefetch!r}")
    source, expected, schedule = _open_source(video, run_dir, params)
    with hold_folder(run_dir):
        opened = (source, expected, schedule)
        try:
            return _analyze(video, run_dir, params, opened, force=force, overlay=overlay, on_progress=on_progress,
                            prefetch=prefetch, notes=[])
        except DecodingProcessLost as exc:
            note = f"{exc}; the run was redone with decoding in a thread"
            return _analyze(video, run_dir, params, opened, force=True, overlay=overlay, on_progress=on_progress,
                            prefetch="thread", notes=[note])


def _start_record(video: Path, run_dir: Path, source: VideoSource, camera: Camera, schedule: MaskSchedule,
                  params: AnalysisParams, *, force: bool, overlay: bool) -> _RunRecord:
    """Claim the (locked) run folder and write its manifest, ``running``: the record the run goes on with."""
    _claim_run_dir(run_dir, force)
    try:
        record = _RunRecord(run_dir, {
            "status": STATUS_RUNNING,
            "pgv_version": __version__,
            "input": _input_record(video, source),
            "camera": camera.to_dict(),
            "parameters": params.to_dict(),
            "segments": _segments_record(schedule, {}, params),
            "outputs": {"tables": [s.file_name for s in SCHEMAS], "overlay": overlay},
            "kernels": kernels.implementation(),
        }, schedule, params)
    except OSError as exc:
        raise InputError(f"cannot read video {video}: {exc.strerror or exc}") from None
    try:
        write_manifest(run_dir, record.manifest)
    except OSError as exc:
        raise InputError(f"cannot write to output folder {run_dir}: {exc.strerror or exc}") from None
    return record


def _analyze(
    video: Path,
    run_dir: Path,
    params: AnalysisParams,
    opened: tuple[VideoSource, int, MaskSchedule],
    *,
    force: bool,
    overlay: bool,
    on_progress: Callable[[int, int], None] | None,
    prefetch: str,
    notes: list[str],
) -> RunResult:
    """:func:`analyze_video` in its locked run folder with one way of decoding ahead; ``notes`` go first in the
    manifest's warnings."""
    source, expected, schedule = opened
    camera = camera_for(source.width, source.height, params)
    analyzer = Analyzer(camera, params, schedule)
    if overlay and prefetch in ("auto", "process"):  # the overlay needs the full frames in this process
        prefetch = "thread"
    if not analyzer.prepares_ahead:  # the mask follows the hull: each frame's box needs the previous frame's analysis
        prefetch = "none"
    frames = _frames_ahead(source, analyzer, prefetch=prefetch)
    if isinstance(frames, ForkPrefetcher):  # the first frames decode while the folder is claimed, the video hashed
        frames.start()
    try:
        record = _start_record(video, run_dir, source, camera, schedule, params, force=force, overlay=overlay)
    except BaseException:
        if isinstance(frames, ForkPrefetcher):
            frames.cancel()
        raise
    unit = {"rot2": "px^2", "yaw": "px"}.get(params.task, "px^m")
    write_s = 0.0
    tally = RunTally()  # the run's key figures, for run.json's results (what a batch summary reads)
    held = HeldSignals()
    outputs: _Outputs | None = None
    try:
        try:
            outputs = _Outputs(run_dir, schedule)
            tables = outputs.tables
            with (
                _maybe_overlay(run_dir, source, overlay) as ovl,
                _opencv_threads(1 if isinstance(frames, ForkPrefetcher) else None),
            ):
                for frame_index, time_s, frame, prepared in frames:
                    result = analyzer.process(
                        frame, prepared.position, time_s, source_frame=frame_index, prepared=prepared
                    )
                    t0 = time.perf_counter()
                    written = tables[result.segment].write_frame(result)
                    if ovl is not None:
                        image = frame.to_bgr() if isinstance(frame, YuvFrame) else frame
                        ovl.write(image, **result_annotation(result, (camera.cx, camera.cy), unit=unit))
                    write_s += time.perf_counter() - t0
                    record.add(result.segment, time_s, result.classified, len(written[FOAS.file_name]),
                               len(written[REMOVED.file_name]))
                    tally.add(written)
                    if on_progress is not None:
                        on_progress(record.counts["frames_analyzed"], expected)
                if record.counts["frames_analyzed"] == 0:
                    raise InputError(f"{video}: no frame could be decoded")
                outputs.close()  # every table flushed, synced, closed and its size checked
            if ovl is not None:  # in place now: taken back by abort if anything fails from here on
                outputs.overlay = run_dir / OVERLAY_NAME
                verify_video(outputs.overlay, ovl.frames_written, width=source.width, height=source.height)
            held.hold()  # from the first rename on, the run completes (or fails) before a signal is acted on
            outputs.commit()
            record.manifest["prefetch"] = _take_prefetch_summary(frames, source, analyzer)
            record.warnings.extend(notes)
            record.warnings.extend(source.warnings())
            record.warnings.extend(analyzer.warnings())
            if ovl is not None:  # the overlay's encoder: H.264, or the mp4v fallback and why
                record.manifest["outputs"]["overlay_codec"] = ovl.codec
                record.warnings.extend(ovl.warnings)
            record.warnings.extend(
                f"segment {seg.index} has no analyzed frame"
                for seg in schedule.segments
                if seg.index not in record.times
            )
            timings = {f"{k}_s": round(v, 4) for k, v in analyzer.timings.items()}
            timings.update(decode_s=round(source.decode_s, 4), write_s=round(write_s, 4))
            if isinstance(frames, (Prefetcher, ForkPrefetcher)):  # decoding ran ahead: what the analysis waited for
                timings["decode_wait_s"] = round(frames.wait_s, 4)
            record.manifest["input"].update(
                decode_failures=source.decode_failures, frames_decoded=source.frames_decoded
            )
            record.manifest["results"] = tally.figures()
            seconds = record.finish(STATUS_COMPLETE, timings=timings)
        except BaseException as exc:
            if outputs is not None:
                outputs.abort()  # a run that is not complete keeps no table or overlay under its final name
            status, error, raised = _failure(exc, video, run_dir)
            record.finish(status, error=error)
            if raised is exc:
                raise
            raise raised from None if isinstance(exc, OSError) else exc
    finally:
        held.release()
        if isinstance(frames, ForkPrefetcher):  # a failure before the first frame: its child is not wanted
            frames.cancel()
    if held.received is not None:  # Ctrl-C or SIGTERM while the files were being put in place
        raise Interrupted(f"{video}: interrupted as the run completed; {run_dir} is complete")
    n = record.counts["frames_analyzed"]
    return RunResult(str(video), str(run_dir), STATUS_COMPLETE, n, seconds, n / seconds if seconds > 0 else 0.0,
                     list(record.warnings))


_PREFETCH = ("auto", "process", "thread", "none")
def _frames_ahead(source: VideoSource, analyzer: Analyzer, *, prefetch: str) -> Iterable[Ahead]:
    """Decode and prepare the frames ahead of the analysis (see :func:`analyze_video`'s ``prefetch``).

    In a child process (:class:`pgv.video.ahead.DecodeAhead`) only the prepared frame crosses the pipe (the full
    frame stays None), and the work is balanced between the two processes: when at least ``ATTEND_AHEAD_LEAD``
    prepared frames are already waiting for the analysis, the child also computes the next frame's candidates
    (:meth:`Analyzer.attend`), which the analysis would otherwise compute itself. The CSVs are the same either way,
    since attention depends only on the frame. The child's decode counters, stage times and number of frames
    attended come back as the prefetcher's ``summary``.

    FFmpeg's threads in the child are chosen by the work itself: it starts with one per CPU and, after
    ``THREAD_PROBE_FRAMES`` frames, if it was ahead of the analysis on at least ``THREAD_PROBE_AHEAD`` of them (from
    frame ``THREAD_PROBE_FROM``, past the first frames' warm-up), decoding is the cheaper side and a second thread
    would only cost frame-threading overhead: it decodes again from the start with
    :func:`pgv.video.ahead.decoder_threads` threads and sends on from the frame after the last one sent (the frames
    decoded again are the same, and so is everything the run writes: ``tests/test_forked.py``). Otherwise (HD H.264:
    decoding is the slower side) it keeps them all.
    """
    # A fork while other threads run (a threaded Dask worker, an embedding application) could copy a lock one of
    # them holds into the child, so "auto" forks only a single-threaded process.
    alone = threading.active_count() == 1
    # The frames as the decoder's YUV planes (VideoSource.yuv_frames): no full-resolution colour conversion.
    in_turn = ((f.index, f.time_s, f.image, analyzer.prepare(f.image, position))
               for position, f in enumerate(source.yuv_frames()))
    if prefetch == "none":  # decode and prepare in the loop itself, on one core: FFmpeg too (its default is one
        source.decoder_threads = 1  # thread per CPU, which a batch's workers, one per core, would fight over)
        return in_turn
    if prefetch == "thread" or not fork_available() or (prefetch == "auto" and not alone):
        return Prefetcher(in_turn)
    ahead = DecodeAhead(source, analyzer)
    frames: ForkPrefetcher[Ahead] = ForkPrefetcher(ahead, finish=ahead.finish)
    ahead.frames = frames
    return frames


def _take_prefetch_summary(frames: Iterable[Ahead], source: VideoSource, analyzer: Analyzer) -> dict[str, Any]:
    """run.json's ``prefetch`` record; a decoding process's counters and stage times become the run's."""
    if not isinstance(frames, ForkPrefetcher):
        return {"mode": "thread" if isinstance(frames, Prefetcher) else "none", "frames_attended_ahead": 0}
    counters, child_timings, attended, threads = frames.summary
    if threads["kernels"] != kernels.implementation():  # the frames it attended would not be this run's numbers
        raise RuntimeError(f"the decoding process ran the {threads['kernels']} loops, the analysis the "
                           f"{kernels.implementation()} ones")
    source.restore_counters(counters)
    analyzer.timings["prepare"] = child_timings["prepare"]
    for stage in ("attention", "superpixels"):  # the frames the child attended, with those attended here
        analyzer.timings[stage] += child_timings[stage]
    return {
        "mode": "process",
        "started": "at start-up" if frames.from_spare else "forked",
        "frames_attended_ahead": attended,
        "decoder_threads": threads["final"],
        "decoder_threads_at_start": threads["start"],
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
