"""Mask schedule and segments (design §6; paper Section V, Fig. 4).

Attention runs on a sub-image centred on the image centre whose sides are ``s · W`` and ``s · H``: the
paper's "squared mask ... with the same coordinate center" that grows until it "matched the size of the
original image". (A literal square of side ``s · min(W, H)`` could never match a non-square image at
``s = 1``, so pgv scales both sides by ``s``.)

The dive is split into segments (default three of equal duration, scales 1/3, 1/2, 1: far, medium, close).
With ``growth="step"`` the scale is constant within a segment; with ``growth="linear"`` it grows linearly
from the first segment's scale to the last's over the whole dive, the paper's "gradually"; the segments
then only group the output tables.

With ``MaskParams.centre = "hull"`` the box keeps its size (the schedule is unchanged) but is centred on a given
point, the hull centre of the previous frame's kept FOAs (:class:`pgv.perceptibility.pipeline.Analyzer`), and
shifted to lie inside the image, so the mask follows the tracked target instead of the image centre.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

from pgv.perceptibility.params import MaskParams

__all__ = ["MaskSchedule", "Segment", "mask_box"]


@dataclass(frozen=True)
class Segment:
    """One segment: analyzed-frame positions ``first_frame..last_frame`` (inclusive, 0-based) and its mask scales."""

    index: int
    first_frame: int
    last_frame: int
    scale_start: float
    scale_end: float


def mask_box(
    width: int, height: int, scale: float, centre: tuple[float, float] | None = None
) -> tuple[int, int, int, int]:
    """Pixel box ``(x0, y0, x1, y1)`` (x1, y1 exclusive) of the centred mask of side ``scale · (W, H)``.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    scale : float
        Mask side as a fraction of the image side, in (0, 1].
    centre : (float, float), optional, pixels (x, y)
        Where to centre the box; ``None`` (or a non-finite point) is the image centre. The box is shifted to lie
        inside the image.

    Returns
    -------
    tuple of int
        At least 1 × 1 pixel, centred (to the nearest pixel) on the image centre or on ``centre``.
    """
    if not (0.0 < scale <= 1.0):
        raise ValueError(f"mask scale must be in (0, 1], got {scale!r}")
    w = max(1, min(width, round(scale * width)))
    h = max(1, min(height, round(scale * height)))
    if centre is None or not all(math.isfinite(c) for c in centre):
        x0 = (width - w) // 2
        y0 = (height - h) // 2
    else:
        # The box whose centre ((x0 + x1 - 1) / 2 in pixel-centre coordinates) is nearest ``centre``, kept inside.
        x0 = min(max(round(centre[0] - (w - 1) / 2), 0), width - w)
        y0 = min(max(round(centre[1] - (h - 1) / 2), 0), height - h)
    return x0, y0, x0 + w, y0 + h


class MaskSchedule:
    """Which segment a frame belongs to and the mask scale at that frame.

    Parameters
    ----------
    n_frames : int
        Number of analyzed frames; the schedule is indexed by a frame's position ``0 .. n_frames - 1`` among
        them.
    fps : float
        Frame rate of the video, used to turn boundaries given in seconds into video frames.
    params : MaskParams
        Scales, growth and optional explicit boundaries (video frames or seconds).
    start, stride : int
        The analyzed frames are video frames ``start, start + stride, ...`` (``--start``, ``--stride``);
        explicit boundaries are mapped from video frames to positions with them.
    """

    def __init__(self, n_frames: int, fps: float, params: MaskParams, *, start: int = 0, stride: int = 1) -> None:
        if n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {n_frames}")
        self.params = params
        self.n_frames = n_frames
        starts = self._segment_starts(n_frames, fps, params, start, stride)
        ends = [*(s - 1 for s in starts[1:]), n_frames - 1]
        scales = params.scales
        self.segments: tuple[Segment, ...] = tuple(
            Segment(i + 1, s, e, *self._scale_range(i, s, e, scales))
            for i, (s, e) in enumerate(zip(starts, ends, strict=True))
        )

    @staticmethod
    def _segment_starts(n_frames: int, fps: float, params: MaskParams, start: int, stride: int) -> list[int]:
        k = len(params.scales)
        if params.boundaries is None:
            return [(i * n_frames) // k for i in range(k)]
        unit = fps if params.boundaries_in_seconds else 1.0
        # video frame -> position of the first analyzed frame at or after it
        starts = [max(0, math.ceil((round(b * unit) - start) / stride)) for b in params.boundaries]
        if len(starts) != k:
            raise ValueError(f"{len(starts)} segment boundaries given for {k} mask scales")
        if starts[0] != 0:
            raise ValueError(f"the first segment boundary ({params.boundaries[0]:g}) must be the first analyzed frame "
                             f"({start}): the frames before it would be in no segment")
        if any(b >= a for a, b in zip(starts[1:], starts[:-1], strict=True)):
            raise ValueError(f"segment boundaries must increase (in analyzed frames), got {list(params.boundaries)}")
        if starts[-1] > n_frames - 1:
            raise ValueError(f"segment boundary {params.boundaries[-1]:g} is past the end of the analyzed range")
        return starts

    def _scale_range(self, i: int, start: int, end: int, scales: Sequence[float]) -> tuple[float, float]:
        if self.params.growth == "step":
            return scales[i], scales[i]
        return self._linear_scale(start), self._linear_scale(end)

    def _linear_scale(self, position: int) -> float:
        lo, hi = self.params.scales[0], self.params.scales[-1]
        t = 0.0 if self.n_frames <= 1 else position / (self.n_frames - 1)
        return float(lo + (hi - lo) * min(max(t, 0.0), 1.0))

    def segment_of(self, frame: int) -> Segment:
        """The segment that contains ``frame`` (frames outside the range clamp to the first/last segment)."""
        starts = [s.first_frame for s in self.segments]  # a few segments: bisect, as np.searchsorted(side="right")
        return self.segments[max(0, bisect.bisect_right(starts, frame) - 1)]

    def scale_at(self, frame: int) -> float:
        """Mask scale at ``frame``."""
        seg = self.segment_of(frame)
        if self.params.growth == "step":
            return seg.scale_start
        return self._linear_scale(frame)

    def box_at(
        self, frame: int, width: int, height: int, centre: tuple[float, float] | None = None
    ) -> tuple[int, int, int, int]:
        """Mask box ``(x0, y0, x1, y1)`` in pixels at ``frame``, centred on ``centre`` if given (:func:`mask_box`)."""
        return mask_box(width, height, self.scale_at(frame), centre)
