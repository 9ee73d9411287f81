"""The overlay video ``RUN/overlay.mp4`` (SPEC §9): every analyzed frame annotated as the paper's Fig. 5.

The video appears under its final name only when it is complete (``reports.atomic``); an error inside the
``with`` block leaves no file behind. The codec is MPEG-4 Part 2 (``mp4v``), the one OpenCV's bundled
FFmpeg can write everywhere pgv runs.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Self

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.errors import InputError
from reports.annotate import draw_analysis
from reports.atomic import atomic_path

if TYPE_CHECKING:
    from perceptibility.pipeline import FrameResult

__all__ = ["OverlayWriter", "result_annotation"]

_FOURCC = "mp4v"


class OverlayWriter:
    """Write annotated frames to an mp4 file, atomically.

    Parameters
    ----------
    path : path
        Destination, e.g. ``RUN/overlay.mp4``.
    fps : float
        Frame rate written in the container, frames per second.
    width, height : int
        Frame size in pixels; every frame written must have it.

    Examples
    --------
    >>> with OverlayWriter(run / "overlay.mp4", fps, width, height) as overlay:  # doctest: +SKIP
    ...     for frame, result in frames_and_results:
    ...         overlay.write(frame, **result_annotation(result, camera.centre))
    """

    def __init__(self, path: str | os.PathLike[str], fps: float, width: int, height: int) -> None:
        if not (fps > 0 and np.isfinite(fps)):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        if int(width) < 1 or int(height) < 1:
            raise ValueError(f"frame size must be positive, got {width}x{height}")
        self.path = Path(path)
        self.fps = float(fps)
        self.size = (int(width), int(height))
        self.frames_written = 0
        self._stack: contextlib.ExitStack | None = None
        self._writer: cv2.VideoWriter | None = None
        self._tmp: Path | None = None
        self._encoder_path: Path | None = None

    def __enter__(self) -> Self:
        stack = contextlib.ExitStack()
        try:
            self._tmp = stack.enter_context(atomic_path(self.path, suffix=".mp4"))
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write the overlay video ({exc.strerror})") from None
        # FFmpeg picks the container from the extension, and atomic_path's name ends in ".tmp".
        encoder_path = self._tmp.with_suffix("")
        stack.callback(encoder_path.unlink, missing_ok=True)
        writer = cv2.VideoWriter(str(encoder_path), cv2.VideoWriter_fourcc(*_FOURCC), self.fps, self.size)
        if not writer.isOpened():
            stack.close()
            raise InputError(f"{self.path}: OpenCV cannot open an {_FOURCC} video writer")
        self._encoder_path = encoder_path
        self._writer = writer
        self._stack = stack
        return self

    def write(self, frame_bgr: NDArray[np.uint8], **annotation: Any) -> None:
        """Annotate ``frame_bgr`` with :func:`reports.annotate.draw_analysis` (its keyword arguments) and append it.

        Raises
        ------
        ValueError
            If the frame is not ``height x width`` BGR.
        """
        if self._writer is None:
            raise RuntimeError("OverlayWriter.write outside its with block")
        if frame_bgr.shape[:2] != self.size[::-1]:
            height, width = frame_bgr.shape[:2]
            raise ValueError(f"frame is {width}x{height}, the video {self.size[0]}x{self.size[1]}")
        self._writer.write(draw_analysis(frame_bgr, **annotation))
        self.frames_written += 1

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> bool | None:
        assert self._writer is not None and self._stack is not None
        assert self._tmp is not None and self._encoder_path is not None
        self._writer.release()
        self._writer = None
        if exc_type is None:
            os.replace(self._encoder_path, self._tmp)
        return self._stack.__exit__(exc_type, exc, tb)


def result_annotation(result: FrameResult, image_centre: tuple[float, float], *, unit: str = "px^m") -> dict[str, Any]:
    """Keyword arguments of :meth:`OverlayWriter.write` for one analyzed frame.

    The marks of Fig. 5 plus three text lines: frame, time and segment; the overall perceptibility ω (in
    ``unit``) and the frame's status; the servo error and the yaw-rate command.
    """
    ex, ey = result.error_px
    return {
        "mask_box": result.mask_box,
        "foa_xy": result.xy,
        "foa_ids": result.ids,
        "is_vertex": result.is_vertex,
        "removed": result.removed,
        "hull_centre": result.hull_centre,
        "image_centre": image_centre,
        "text_lines": (
            f"frame {result.frame}  t = {result.time_s:.2f} s  segment {result.segment}",
            f"omega = {result.overall:.4g} {unit}  ({result.status})",
            f"error = ({ex:+.1f}, {ey:+.1f}) px  yaw rate = {result.yaw_rate:+.4f} rad/s",
        ),
    }
