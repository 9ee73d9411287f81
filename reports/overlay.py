"""The overlay video ``RUN/overlay.mp4`` (design §9): every analyzed frame annotated as the paper's Fig. 5.

The video appears under its final name only when it is complete (``pgv.atomic``); an error inside the
``with`` block leaves no file behind. The codec is MPEG-4 Part 2 (``mp4v``), the one OpenCV's bundled
FFmpeg can write everywhere pgv runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pgv.reports.annotate import draw_analysis
from pgv.video.source import VideoWriter

if TYPE_CHECKING:
    from pgv.perceptibility.pipeline import FrameResult

__all__ = ["OverlayWriter", "result_annotation"]


class OverlayWriter(VideoWriter):
    """Write annotated frames to an mp4 file, atomically (a :class:`pgv.video.source.VideoWriter`).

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

    def write(self, frame_bgr: NDArray[np.uint8], **annotation: Any) -> None:  # type: ignore[override]
        """Annotate ``frame_bgr`` with :func:`pgv.reports.annotate.draw_analysis` (its keyword arguments) and append it.

        Raises
        ------
        ValueError
            If the frame is not ``height x width`` BGR.
        """
        if frame_bgr.shape[:2] != (self.height, self.width):
            height, width = frame_bgr.shape[:2]
            raise ValueError(f"frame is {width}x{height}, the video {self.width}x{self.height}")
        super().write(draw_analysis(frame_bgr, **annotation))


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
