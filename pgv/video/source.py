"""Reading and writing video files: a small source interface over OpenCV, and an atomic mp4 writer.

:class:`VideoSource` is how pgv reads any video: it opens and checks the file once (so a missing, unreadable or
empty file fails early, as an :class:`pgv.errors.InputError` with one clear sentence), reports the container's
metadata, and yields decoded frames with their timestamps, optionally over a frame range and with a stride.
The core never touches ``cv2.VideoCapture``. :meth:`VideoSource.yuv_frames` yields the same frames
decoded by PyAV as the codec's YUV 4:2:0 planes, without OpenCV's conversion of every frame to a full-resolution
BGR image: the analysis reads them that way (design §12). FFmpeg's and OpenCV's own log lines about damaged files are
silenced (unless ``OPENCV_FFMPEG_LOGLEVEL`` or ``OPENCV_LOG_LEVEL`` is set): pgv reports those problems itself,
as one error line or as counts and warnings in the run manifest.

:class:`VideoWriter` writes BGR frames to an ``.mp4`` (MPEG-4 Part 2, fourcc ``mp4v``: the encoder this
OpenCV build has) under a temporary name and renames it onto the final name only when the block completes.
"""

from __future__ import annotations

import contextlib
import math
import os
import struct
import tempfile
import time
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.atomic import atomic_path
from pgv.errors import InputError, printable
from pgv.perceptibility.planes import YuvFrame

__all__ = ["FOURCC", "VideoFrame", "VideoSource", "VideoWriter", "opencv_name"]

#: Codec of the videos pgv writes.
FOURCC = "mp4v"
#: Consecutive failed reads after which a stream counts as ended (a few corrupt frames are skipped and counted).
MAX_CONSECUTIVE_FAILURES = 8
# What VideoSource.__iter__ counts (VideoSource.counters).
_COUNTERS = ("decode_failures", "frames_decoded", "decode_s", "_timestamp_fallbacks", "_reached_end")

# OpenCV reads FFmpeg's level when it first loads it, so this must run before any capture opens; -8 is AV_LOG_QUIET.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
if "OPENCV_LOG_LEVEL" not in os.environ:
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)


class VideoFrame(NamedTuple):
    """One decoded frame: ``index`` (0-based, counting the stream's frames, skipped corrupt ones too), ``time_s``
    and the BGR ``image``."""

    index: int
    time_s: float
    image: NDArray[np.uint8]


def _missing_bytes(path: Path) -> int:
    """Bytes missing from the end of an MP4/MOV file whose last box is longer than the file (0 if none, or not MP4).

    An ISO-BMFF file is a sequence of boxes, each starting with its size; a recording cut off by a full card or a
    dead battery ends inside a box. Only the box headers are read.
    """
    size = path.stat().st_size
    pos = 0
    with open(path, "rb") as fh:
        while pos + 8 <= size:
            fh.seek(pos)
            head = fh.read(16)
            box_size, kind = struct.unpack(">I4s", head[:8])
            if box_size == 1 and len(head) == 16:
                (box_size,) = struct.unpack(">Q", head[8:])
            if (pos == 0 and kind != b"ftyp") or box_size < 8:  # not ISO-BMFF, or a box running to the end
                return 0
            pos += box_size
    return max(0, pos - size)


@contextlib.contextmanager
def opencv_name(path: str | os.PathLike[str]) -> Iterator[str]:
    """A name under which OpenCV can open the existing file ``path``, to read or to write it, within the block.

    OpenCV takes file names as UTF-8 text; a name that is not valid UTF-8 (``caf\\xe9.mp4`` from a Latin-1 file
    system, held by Python as lone surrogates), in the file's own name or in a folder's, crashes it. Such a file is
    passed as a symbolic link with an ASCII name and the same extension (FFmpeg picks a container by it), in a
    private temporary folder removed after the block; the decoder or encoder opens the file during the block and
    keeps it open.

    Raises
    ------
    InputError
        If the name is not UTF-8 and the link cannot be made.
    """
    name = os.fspath(path)
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        pass
    else:
        yield name
        return
    with tempfile.TemporaryDirectory(prefix="pgv-name-") as folder:
        link = os.path.join(folder, "file" + printable(Path(name).suffix))
        try:
            os.symlink(os.path.abspath(name), link)
        except OSError as exc:
            raise InputError(f"cannot open {printable(name)}: its name is not valid UTF-8 and no link to it could "
                             f"be made ({exc.strerror or exc})") from None
        yield link


def _open_capture(path: Path, threads: int | None = None) -> cv2.VideoCapture:
    options = [] if threads is None else [cv2.CAP_PROP_N_THREADS, int(threads)]
    with opencv_name(path) as name:  # the decoder opens the file here and keeps it open
        cap = cv2.VideoCapture(name, cv2.CAP_FFMPEG, options)
    if not cap.isOpened():
        cap.release()
        missing = _missing_bytes(path)
        if missing:
            raise InputError(f"cannot read video {path}: the file is truncated (at least {missing} bytes missing)")
        raise InputError(
            f"cannot read video {path}: OpenCV could not open it (not a video, a damaged file, or an unknown codec)"
        )
    return cap


class VideoSource:
    """A video file, decoded frame by frame.

    Parameters
    ----------
    path : str or os.PathLike
        The video file.
    start : int
        First frame to yield (0-based, counted in decoded frames).
    end : int or None
        One past the last frame to yield; None for the end of the stream.
    stride : int
        Yield every ``stride``-th frame from ``start`` (the others are still decoded, since video frames depend on
        their predecessors, but not converted to images).

    Raises
    ------
    InputError
        If the file is missing, is a directory or not a regular file (a pipe), cannot be read, is empty, cannot be
        opened as a video (a message that says so when the file is truncated) or has no decodable frame.
    ValueError
        If ``start``, ``end`` or ``stride`` are out of range.

    Notes
    -----
    Iteration opens a fresh decoder each time, so a source can be iterated more than once. ``time_s`` comes from
    the stream's timestamps (``CAP_PROP_POS_MSEC``) and always increases: a frame without a timestamp, or with one
    not after the previous frame's (duplicated container timestamps), gets the previous frame's time plus the
    frames between them at ``fps`` (1 frame/s when unknown; ``index / fps`` for a stream without any). A read that
    fails before the container's frame count is reached is retried; failed reads followed by a decoded frame were
    frames skipped, counted in :attr:`decode_failures`. After
    ``MAX_CONSECUTIVE_FAILURES`` failures in a row the stream counts as ended: a truncated file shows up as fewer
    frames decoded than the container reports, and in :meth:`warnings`. Indices count the frames of the stream, a
    skipped one included: the frames after it keep their numbers (``index ≈ time_s · fps`` at a constant rate).

    Attributes
    ----------
    width, height : int
        Frame size, pixels (from the first decoded frame).
    fps : float
        Frame rate from the container (0 if unknown).
    frame_count : int
        Frame count from the container (0 if unknown); it may be an estimate, iteration is the truth.
    decode_failures : int
        Frames skipped during the last iteration because they failed to decode (not the failed reads that end a
        truncated stream).
    frames_decoded : int
        Frames decoded during the last iteration, including those skipped by ``start`` and ``stride``.
    missing_bytes : int
        Bytes missing from the end of a truncated MP4/MOV file (0 if it is whole, or not MP4/MOV).
    decode_s : float
        Time spent decoding during the last iteration, seconds.
    decoder_threads : int or None
        Threads FFmpeg decodes with in the next iteration; None (the default) lets OpenCV choose (one per CPU).
    """

    def __init__(
        self, path: str | os.PathLike[str], *, start: int = 0, end: int | None = None, stride: int = 1
    ) -> None:
        if int(start) != start or start < 0:
            raise ValueError(f"start must be a non-negative frame index, got {start!r}")
        if end is not None and (int(end) != end or end <= start):
            raise ValueError(f"end must be a frame index after start ({start}), got {end!r}")
        if int(stride) != stride or stride < 1:
            raise ValueError(f"stride must be a positive integer, got {stride!r}")
        self.path = Path(path)
        self.start, self.end, self.stride = int(start), None if end is None else int(end), int(stride)
        if not self.path.exists():
            raise InputError(f"video not found: {self.path}")
        if self.path.is_dir():
            raise InputError(f"{self.path} is a directory, not a video file")
        if not self.path.is_file():  # a named pipe, a socket, a device: read once at most, and never hashed
            raise InputError(f"{self.path} is not a regular file (a pipe, socket or device), not a video file")
        if not os.access(self.path, os.R_OK):
            raise InputError(f"cannot read video {self.path}: permission denied")
        if self.path.stat().st_size == 0:
            raise InputError(f"video {self.path} is an empty file")
        cap = _open_capture(self.path)
        try:
            ok, image = cap.read()
            if not ok or image is None:
                raise InputError(f"video {self.path} has no decodable frames")
            self.height, self.width = int(image.shape[0]), int(image.shape[1])
            fps = float(cap.get(cv2.CAP_PROP_FPS))
            self.fps = fps if math.isfinite(fps) and fps > 0 else 0.0
            count = float(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            self.frame_count = int(count) if math.isfinite(count) and count > 0 else 0
        finally:
            cap.release()
        self.missing_bytes = _missing_bytes(self.path)
        self.decode_failures = 0
        self.frames_decoded = 0
        self.decode_s = 0.0
        self.decoder_threads: int | None = None
        self._timestamp_fallbacks = 0
        self._reached_end = False

    def __repr__(self) -> str:
        return (
            f"VideoSource({str(self.path)!r}, {self.width}x{self.height}, {self.fps:g} fps, {self.frame_count} frames)"
        )

    @property
    def duration_s(self) -> float:
        """``frame_count / fps`` from the container, seconds (0 if unknown)."""
        return self.frame_count / self.fps if self.fps else 0.0

    @property
    def expected_frames(self) -> int:
        """Frames that iteration should yield by the container's count, start, end and stride (0 if unknown)."""
        last = self.frame_count if self.end is None else min(self.end, self.frame_count or self.end)
        return max(0, -(-(last - self.start) // self.stride))

    def warnings(self) -> list[str]:
        """Problems seen during the last iteration, one sentence each (empty if none)."""
        out = []
        if self.missing_bytes:
            out.append(f"{self.path}: the file is truncated (at least {self.missing_bytes} bytes missing); "
                       "frames near the end may be missing or damaged")
        if self.decode_failures:
            out.append(f"{self.path}: {self.decode_failures} frame(s) failed to decode and were skipped")
        if self._timestamp_fallbacks:
            out.append(
                f"{self.path}: {self._timestamp_fallbacks} frame(s) had no usable timestamp (missing, or not after the "
                "previous frame's); their time steps on from the previous frame at the frame rate"
            )
        if self._reached_end and self.frame_count and self.frames_decoded != self.frame_count:
            out.append(f"{self.path}: the container reports {self.frame_count} frames, {self.frames_decoded} decoded")
        return out

    def counters(self) -> dict[str, Any]:
        """What the last iteration counted, to carry it across processes (:meth:`restore_counters`)."""
        return {name: getattr(self, name) for name in _COUNTERS}

    def restore_counters(self, counters: dict[str, Any]) -> None:
        """Take the counters of an iteration made elsewhere (e.g. in a :class:`pgv.video.forked.ForkPrefetcher`)."""
        for name in _COUNTERS:
            setattr(self, name, counters[name])

    def __iter__(self) -> Iterator[VideoFrame]:
        """Decode the stream and yield the selected frames as :class:`VideoFrame` ``(index, time_s, image)``."""
        count = _Numbering(self)
        cap = _open_capture(self.path, self.decoder_threads)
        try:
            while self.end is None or count.read < self.end:
                t0 = time.perf_counter()
                grabbed = cap.grab()
                self.decode_s += time.perf_counter() - t0
                if not grabbed:
                    if count.read + count.failures < self.frame_count and count.failures < MAX_CONSECUTIVE_FAILURES:
                        count.failures += 1
                        continue
                    self._reached_end = True
                    return
                index = count.decoded()
                if index is None:
                    continue
                t0 = time.perf_counter()
                ok, image = cap.retrieve()
                ms = float(cap.get(cv2.CAP_PROP_POS_MSEC))
                self.decode_s += time.perf_counter() - t0
                if not ok or image is None:
                    self.decode_failures += 1
                    continue
                yield VideoFrame(index, count.time_of(index, ms / 1000.0), image)
        finally:
            cap.release()

    def yuv_frames(self) -> Iterator[VideoFrame]:
        """Decode the stream with PyAV and yield the selected frames with their YUV 4:2:0 planes as ``image``
        (:class:`pgv.perceptibility.planes.YuvFrame`), converted to nothing (design §12).

        The same frames, indices, timestamps, counters and warnings as :meth:`__iter__`, which converts every
        selected frame to a full-resolution BGR image first; this decodes at about twice its rate on HD video. A
        packet that fails to decode, followed by a decoded frame, is a skipped frame (counted in
        :attr:`decode_failures`, its index kept); frames in another pixel format (4:2:2, 4:4:4, 10-bit, grey) are
        converted to 8-bit 4:2:0 by FFmpeg's scaler. If PyAV cannot open a file OpenCV could (the constructor
        checked it), or decodes frames of another size than OpenCV (which turns frames by the container's rotation
        metadata, a phone held upright; PyAV leaves them as stored), the frames come from :meth:`__iter__`, as BGR
        images.
        """
        import av

        try:
            stack = ExitStack()
            name = stack.enter_context(opencv_name(self.path))
            container = stack.enter_context(av.open(name, metadata_errors="ignore"))
            stream = container.streams.video[0]
        except (av.error.FFmpegError, IndexError, OSError):
            stack.close()
            yield from self
            return
        with stack:
            frames = self._pyav_frames(container, stream, av)
            first = next(frames, None)
            if first is not None and first.image.shape != (self.height, self.width):
                frames.close()  # not the frames OpenCV reported: decode them as OpenCV does
                stack.close()
                yield from self
                return
            if first is not None:
                yield first
            yield from frames

    def _pyav_frames(self, container: Any, stream: Any, av: Any) -> Iterator[VideoFrame]:
        """:meth:`yuv_frames` on an open PyAV container (the same bookkeeping as :meth:`__iter__`)."""
        count = _Numbering(self)
        stream.thread_type = "AUTO"
        stream.codec_context.thread_count = 0 if self.decoder_threads is None else int(self.decoder_threads)
        start_pts = stream.start_time or 0
        time_base = float(stream.time_base) if stream.time_base else 0.0
        packets = container.demux(stream)
        while True:
            t0 = time.perf_counter()
            try:
                decoded = next(packets).decode()
            except StopIteration:
                self.decode_s += time.perf_counter() - t0
                self._reached_end = True
                return
            except av.error.FFmpegError:  # a damaged packet: a skipped frame if a decoded one follows
                self.decode_s += time.perf_counter() - t0
                count.failures += 1
                continue
            self.decode_s += time.perf_counter() - t0
            for frame in decoded:
                if self.end is not None and count.read >= self.end:
                    return
                index = count.decoded()
                if index is None:
                    continue
                t0 = time.perf_counter()
                planes = _yuv_planes(frame)
                self.decode_s += time.perf_counter() - t0
                time_s = (frame.pts - start_pts) * time_base if frame.pts is not None and time_base else math.nan
                yield VideoFrame(index, count.time_of(index, time_s), planes)


class _Numbering:
    """Frame numbers and times of one iteration of a :class:`VideoSource` (both decoders), and its counters.

    ``index`` counts the frames of the stream: those decoded and those whose read failed before a later frame
    decoded (skipped), so a skipped frame keeps its place and the frames after it their numbers. Resets the
    source's counters.
    """

    def __init__(self, source: VideoSource) -> None:
        self.source = source
        source.decode_failures = source.frames_decoded = source._timestamp_fallbacks = 0
        source.decode_s = 0.0
        source._reached_end = False
        self.failures = 0  # failed reads since the last decoded frame
        self.skipped = 0
        self.last_s, self.last_index = -math.inf, -1

    @property
    def read(self) -> int:
        """Frames of the stream so far: decoded and skipped."""
        return self.source.frames_decoded + self.skipped

    def decoded(self) -> int | None:
        """A frame has decoded: its index, or None if ``start`` and ``stride`` leave it out."""
        source = self.source
        source.decode_failures += self.failures
        self.skipped += self.failures
        self.failures = 0
        index = self.read
        source.frames_decoded += 1
        return None if index < source.start or (index - source.start) % source.stride else index

    def time_of(self, index: int, time_s: float) -> float:
        """The time of frame ``index`` from its timestamp ``time_s`` (seconds, NaN if none; class docstring)."""
        if not (math.isfinite(time_s) and time_s > self.last_s and (time_s > 0 or index == 0)):
            # no timestamp, or one not after the previous frame's (duplicated or reordered container
            # timestamps): step on from the previous frame at the frame rate, so time never goes back
            rate = self.source.fps or 1.0
            time_s = index / rate if self.last_index < 0 else self.last_s + (index - self.last_index) / rate
            self.source._timestamp_fallbacks += 1
        self.last_s, self.last_index = time_s, index
        return time_s


#: Pixel formats whose planes are taken as they are: 8-bit 4:2:0, limited range and full (JPEG) range.
_YUV420 = {"yuv420p": False, "yuvj420p": True}


def _yuv_planes(frame: Any) -> YuvFrame:
    """The 8-bit 4:2:0 planes of a PyAV video frame, as views into its buffers (other formats converted first)."""
    full = _YUV420.get(frame.format.name)
    if full is None:
        full = False
        frame = frame.reformat(format="yuv420p")
    elif not full and getattr(frame, "color_range", 0) == 2:  # yuv420p flagged as full range (AVCOL_RANGE_JPEG)
        full = True
    planes = []
    for plane in frame.planes:
        rows = np.frombuffer(plane, np.uint8).reshape(plane.height, plane.line_size)
        planes.append(rows[:, : plane.width])
    return YuvFrame(planes[0], planes[1], planes[2], full_range=full)


class VideoWriter:
    """Context manager writing BGR uint8 frames to an ``.mp4`` file atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Final file name; it appears only when the ``with`` block completes without an exception.
    fps : float
        Frame rate.
    width, height : int
        Frame size, pixels (even numbers).

    Raises
    ------
    InputError
        If the file cannot be created or the encoder cannot be opened.
    ValueError
        If a frame has the wrong shape or type.

    """

    def __init__(self, path: str | os.PathLike[str], fps: float, width: int, height: int) -> None:
        self.path = Path(path)
        self.fps, self.width, self.height = float(fps), int(width), int(height)
        self.frames_written = 0
        self._stack = ExitStack()
        self._writer: cv2.VideoWriter | None = None
        self._tmp: Path | None = None

    def __enter__(self) -> VideoWriter:
        try:
            tmp = self._stack.enter_context(atomic_path(self.path, suffix=".mp4"))
        except OSError as exc:
            raise InputError(f"cannot write {self.path}: {exc.strerror or exc}") from exc
        self._tmp = tmp
        fourcc = cv2.VideoWriter_fourcc(*FOURCC)
        with opencv_name(tmp) as name:
            writer = cv2.VideoWriter(name, cv2.CAP_FFMPEG, fourcc, self.fps, (self.width, self.height))
        if not writer.isOpened():
            self._stack.close()
            raise InputError(f"cannot write {self.path}: the {FOURCC} video encoder did not open")
        self._writer = writer
        return self

    def write(self, image: NDArray[np.uint8]) -> None:
        """Append one frame, shape ``(height, width, 3)``, uint8, BGR."""
        if self._writer is None:
            raise RuntimeError("VideoWriter.write called outside its with block")
        if image.dtype != np.uint8 or image.shape != (self.height, self.width, 3):
            raise ValueError(
                f"frames must be ({self.height}, {self.width}, 3) uint8 BGR, got {image.shape} {image.dtype}"
            )
        self._writer.write(image)
        self.frames_written += 1

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._stack.__exit__(exc_type, exc, tb)
