"""Writing videos every browser plays: H.264 in MP4, ``yuv420p``, ``moov`` first (design §9).

:class:`H264Writer` encodes BGR frames with PyAV (its wheels carry FFmpeg with an H.264 encoder: ``libx264``, or
``libopenh264`` in some builds) into an MP4 whose ``moov`` box precedes the media data (FFmpeg's ``faststart``), so a
browser starts playing before the whole file has arrived. The pixel format is ``yuv420p``, the only one the H.264
profiles that browsers decode (Constrained Baseline, Main, High) all take; it needs even frame sides, so an odd
side is padded by one copied row or column.

:func:`open_video_writer` picks the writer: H.264 when PyAV and an H.264 encoder are there, else OpenCV's MPEG-4
Part 2 (``mp4v``) writer of :mod:`pgv.video.source`, with a warning saying that browsers will not play the file.

Like :class:`pgv.video.source.VideoWriter`, every writer here writes under a temporary name and renames the file
onto its final name only when its ``with`` block completes (:func:`pgv.atomic.atomic_path`).
"""

from __future__ import annotations

import importlib
import os
from contextlib import ExitStack
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from pgv.atomic import atomic_path
from pgv.errors import InputError
from pgv.video.source import FOURCC, VideoWriter

__all__ = ["H264_ENCODERS", "FrameWriter", "H264Writer", "h264_encoder", "open_video_writer"]

#: H.264 encoders tried, in order of preference (FFmpeg names).
H264_ENCODERS = ("libx264", "libopenh264", "h264")
#: What the H.264 writer writes: pixel format and the x264 options (constant quality, no B-frame surprises).
PIXEL_FORMAT = "yuv420p"
_X264_OPTIONS = {"crf": "23", "preset": "veryfast"}


class FrameWriter(Protocol):
    """What :func:`open_video_writer` returns: a context manager taking ``(height, width, 3)`` uint8 BGR frames."""

    path: Path
    width: int
    height: int
    frames_written: int
    codec: str

    def __enter__(self) -> FrameWriter: ...

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None: ...

    def write(self, image: NDArray[np.uint8]) -> None: ...


def _av() -> Any | None:
    try:
        return importlib.import_module("av")
    except ImportError:
        return None


def h264_encoder() -> str | None:
    """The first of :data:`H264_ENCODERS` that the installed PyAV can open for writing, or None (no PyAV, or none)."""
    av = _av()
    if av is None:
        return None
    for name in H264_ENCODERS:
        try:
            codec = av.codec.Codec(name, "w")
        except Exception:  # PyAV raises its own errors (UnknownCodecError, ValueError) across versions
            continue
        if codec.is_encoder and codec.type == "video":
            return name
    return None


def _rate(fps: float) -> Fraction:
    """The frame rate as a fraction (29.97 -> 2997/100); 25 fps when the container gave none."""
    return Fraction(fps).limit_denominator(100_000) if fps > 0 else Fraction(25)


class H264Writer:
    """Context manager writing BGR uint8 frames to an H.264 ``yuv420p`` MP4 with ``faststart``, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Final file name; it appears only when the ``with`` block completes without an exception.
    fps : float
        Frame rate, frames per second (0 or less: 25).
    width, height : int
        Frame size of the frames written, pixels; an odd side is padded to even in the file.
    encoder : str or None
        FFmpeg encoder name; None picks :func:`h264_encoder`.

    Raises
    ------
    InputError
        If the file cannot be created, or no H.264 encoder can be opened.
    ValueError
        If a frame has the wrong shape or type.
    """

    def __init__(
        self, path: str | os.PathLike[str], fps: float, width: int, height: int, *, encoder: str | None = None
    ) -> None:
        self.path = Path(path)
        self.fps, self.width, self.height = float(fps), int(width), int(height)
        self.codec = encoder or h264_encoder() or ""
        self.frames_written = 0
        self._stack = ExitStack()
        self._container: Any = None
        self._stream: Any = None

    def __enter__(self) -> H264Writer:
        av = _av()
        if av is None or not self.codec:
            raise InputError(f"cannot write {self.path}: no H.264 encoder (install PyAV, the 'av' package)")
        try:
            tmp = self._stack.enter_context(atomic_path(self.path, suffix=".mp4"))
        except OSError as exc:
            raise InputError(f"cannot write {self.path}: {exc.strerror or exc}") from exc
        try:
            container = av.open(str(tmp), mode="w", format="mp4", container_options={"movflags": "+faststart"})
            stream = container.add_stream(self.codec, rate=_rate(self.fps))
            stream.width, stream.height = self.width + self.width % 2, self.height + self.height % 2
            stream.pix_fmt = PIXEL_FORMAT
            if self.codec == "libx264":
                stream.options = dict(_X264_OPTIONS)
        except Exception as exc:  # PyAV's FFmpegError and ValueError
            self._stack.close()
            raise InputError(f"cannot write {self.path}: the {self.codec} encoder did not open ({exc})") from None
        self._container, self._stream = container, stream
        return self

    def write(self, image: NDArray[np.uint8]) -> None:
        """Append one frame, shape ``(height, width, 3)``, uint8, BGR."""
        if self._stream is None:
            raise RuntimeError("H264Writer.write called outside its with block")
        if image.dtype != np.uint8 or image.shape != (self.height, self.width, 3):
            raise ValueError(
                f"frames must be ({self.height}, {self.width}, 3) uint8 BGR, got {image.shape} {image.dtype}"
            )
        if self.width % 2 or self.height % 2:
            image = np.pad(image, ((0, self.height % 2), (0, self.width % 2), (0, 0)), mode="edge")
        av = _av()
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="bgr24")
        frame.pts = self.frames_written
        frame.time_base = 1 / _rate(self.fps)
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames_written += 1

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        container, self._container = self._container, None
        stream, self._stream = self._stream, None
        try:
            if container is not None:
                try:
                    if exc_type is None:
                        for packet in stream.encode(None):  # flush the encoder's delayed frames
                            container.mux(packet)
                finally:
                    container.close()  # writes the moov box, moved to the front (faststart)
        except Exception as error:
            self._stack.__exit__(type(error), error, error.__traceback__)
            raise InputError(f"cannot write {self.path}: {error}") from None
        self._stack.__exit__(exc_type, exc, tb)


def open_video_writer(
    path: str | os.PathLike[str], fps: float, width: int, height: int
) -> tuple[FrameWriter, list[str]]:
    """A writer for ``path`` (not yet entered) and the warnings to record about it.

    H.264 (:class:`H264Writer`) when an H.264 encoder is available; otherwise OpenCV's ``mp4v`` writer, with a
    warning that browsers and most players outside desktop video players cannot play the file.
    """
    encoder = h264_encoder()
    if encoder is not None:
        return H264Writer(path, fps, width, height, encoder=encoder), []
    writer = VideoWriter(path, fps, width, height)
    writer.codec = FOURCC  # type: ignore[attr-defined]
    why = "PyAV is not installed" if _av() is None else "PyAV has no H.264 encoder"
    return writer, [  # type: ignore[return-value]
        f"{Path(path).name} written as MPEG-4 Part 2 ({FOURCC}) because {why}: browsers will not play it"
    ]
