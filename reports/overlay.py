"""The overlay video ``RUN/overlay.mp4`` (design §9): every analyzed frame annotated as the paper's Fig. 5.

The video appears under its final name only when it is complete (``pgv.atomic``); an error inside the
``with`` block leaves no file behind. The codec is H.264 in MP4, ``yuv420p``, ``moov`` first
(:mod:`pgv.video.encode`), which browsers play; where no H.264 encoder is installed the overlay falls back to
MPEG-4 Part 2 (``mp4v``) and :attr:`OverlayWriter.warnings` says so (the run records it in ``run.json``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pgv.reports.annotate import draw_analysis
from pgv.video.encode import open_video_writer

if TYPE_CHECKING:
    from pgv.perceptibility.pipeline import FrameResult

__all__ = ["OverlayWriter", "result_annotation"]


class OverlayWriter:
    """Write annotated frames to an mp4 file, atomically (through :func:`pgv.video.encode.open_video_writer`).

    Parameters
    ----------
    path : path
        Destination, e.g. ``RUN/overlay.mp4``.
    fps : float
        Frame rate written in the container, frames per second.
    width, height : int
        Frame size in pixels; every frame written must have it.

    Attributes
    ----------
    codec : str
        The encoder used: an H.264 encoder's name (``libx264``), or ``mp4v`` for the fallback.
    warnings : list of str
        Why the fallback was used, if it was (for the run manifest).
    frames_written : int
        Frames written so far.

    Examples
    --------
    >>> with OverlayWriter(run / "overlay.mp4", fps, width, height) as overlay:  # doctest: +SKIP
    ...     for frame, result in frames_and_results:
    ...         overlay.write(frame, **result_annotation(result, camera.centre))
    """

    def __init__(self, path: str | os.PathLike[str], fps: float, width: int, height: int) -> None:
        self._writer, self.warnings = open_video_writer(path, fps, width, height)
        self.path, self.width, self.height = Path(path), int(width), int(height)
        self.codec: str = self._writer.codec

    @property
    def frames_written(self) -> int:
        """Frames written so far."""
        return self._writer.frames_written

    def __enter__(self) -> OverlayWriter:
        self._writer.__enter__()
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self._writer.__exit__(exc_type, exc, tb)

    def write(self, frame_bgr: NDArray[np.uint8], **annotation: Any) -> None:
        """Annotate ``frame_bgr`` with :func:`pgv.reports.annotate.draw_analysis` (its keyword arguments) and append it.

        Raises
        ------
        ValueError
            If the frame is not ``height x width`` BGR.
        """
        if frame_bgr.shape[:2] != (self.height, self.width):
            height, width = frame_bgr.shape[:2]
            raise ValueError(f"frame is {width}x{height}, the video {self.width}x{self.height}")
        self._writer.write(draw_analysis(frame_bgr, **annotation))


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
