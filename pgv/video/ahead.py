"""The decoding process's work, decoding ahead of the analysis (design §12): decode, prepare, attend when ahead.

:class:`DecodeAhead` is what a :class:`pgv.video.forked.ForkPrefetcher` runs in the child for a run
(:func:`pgv.run.analyze_video`): it decodes the video to YUV planes, does each frame's full-resolution work
(:meth:`~pgv.perceptibility.pipeline.Analyzer.prepare`), takes on the frame's attention and superpixels
(:meth:`~pgv.perceptibility.pipeline.Analyzer.attend`) while prepared frames wait for the analysis, and chooses its
FFmpeg threads by the work. It is an object rather than a closure, so that it pickles: the spare decoding process
started with the command (:func:`pgv.video.forked.start_spare`) receives it as its job, and this module imports only
what that job needs (the method and the video source, not the run's tables and reports).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator
from typing import Any

from pgv.perceptibility import kernels
from pgv.perceptibility.pipeline import Analyzer, PreparedFrame
from pgv.video.forked import ForkPrefetcher
from pgv.video.source import VideoFrame, VideoSource

__all__ = [
    "ATTEND_AHEAD_LEAD",
    "THREAD_PROBE_AHEAD",
    "THREAD_PROBE_FRAMES",
    "THREAD_PROBE_FROM",
    "THREAD_PROBE_MIN_REST",
    "Ahead",
    "DecodeAhead",
    "cpus",
    "decoder_threads",
]

#: Prepared frames waiting for the analysis from which the decoding process also computes the candidates.
ATTEND_AHEAD_LEAD = 2


#: Frames as the run loop takes them: ``(frame index, time_s, full frame or None, prepared frame)``.
Ahead = tuple[int, float, Any, PreparedFrame]


#: The decoding process's choice of FFmpeg threads (:class:`DecodeAhead`): it decodes with one thread per CPU for
#: its first ``THREAD_PROBE_FRAMES`` frames; if, from frame ``THREAD_PROBE_FROM`` on, it was ahead of the analysis
#: enough to take on the attention of at least ``THREAD_PROBE_AHEAD`` of them, decoding is the cheaper side and it
#: starts again with :func:`decoder_threads` (one thread fewer: the analysis holds a CPU), skipping the frames sent.
THREAD_PROBE_FROM, THREAD_PROBE_FRAMES, THREAD_PROBE_AHEAD = 5, 20, 5
#: Frames that must be left to analyze after the probe for the switch to fewer threads to be made: decoding the
#: probe's frames again costs ``THREAD_PROBE_FRAMES`` frames of decoding, and one thread saves 7–11% of a frame where
#: it is the better choice (:func:`decoder_threads`), so it repays itself only over a few hundred frames. Measured
#: (``analyze_video``, 10 alternating rounds, medians): the 100-frame 1374×900 render, which the probe switched in 6
#: of 10 rounds, took 0.581 s keeping two threads against 0.637 s with the switch.
THREAD_PROBE_MIN_REST = 200


def cpus() -> int:
    """CPUs this process may use (its affinity), at least one."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def decoder_threads() -> int:
    """FFmpeg threads of the decoding process where decoding is the cheaper side: one per CPU this process may
    use but one, and at least one.

    Measured (``analyze_video`` with 1 and 2 threads, alternating rounds, 2 CPUs, PyAV decoding to planes): where
    the analysis is the slower side, a second thread only adds frame-threading overhead (259 against 242 frames/s on
    the 720p synthetic dive, 234 against 210 on the 1374×900 MPEG-4 render made 600 frames long); where decoding is
    (H.264 at 8–12 Mbit/s: the 1374×900 render re-encoded, 126 against 144 frames/s, and upscaled to 1920×1080, 75
    against 84), the second thread uses the time the analysis leaves idle. :class:`DecodeAhead` starts with one
    thread per CPU and comes back to this many when decoding turns out to be the cheaper side.
    """
    return max(1, cpus() - 1)


class DecodeAhead:
    """Decode, prepare and attend ahead in the child of ``frames`` (the module docstring; the balance and the
    threads as :func:`pgv.run.analyze_video`'s prefetch describes them).

    Parameters
    ----------
    source : VideoSource
        The video, with the run's start, end and stride.
    analyzer : Analyzer
        The run's analyzer, fresh: the child prepares and attends with its own copy.

    Attributes
    ----------
    frames : ForkPrefetcher or None
        The prefetcher that runs this (its :meth:`~pgv.video.forked.ForkPrefetcher.lead` balances the work); set by
        the caller.
    """

    def __init__(self, source: VideoSource, analyzer: Analyzer) -> None:
        self.source, self.analyzer = source, analyzer
        self.frames: ForkPrefetcher[Ahead] | None = None  # the prefetcher that runs this (its lead)
        self.attended = 0
        self.start_threads = self.final_threads = cpus()
        self.probe_decode_s = 0.0  # decoding of the probe frames, when they are decoded again
        # The implementation of the compiled loops this process uses (PGV_KERNELS, kernels.using): the child uses the
        # same, whether it was forked now or started before this process chose (a spare: pgv.video.forked).
        self.kernels = kernels.implementation()

    def __call__(self) -> Iterator[Ahead]:
        source, analyzer, frames = self.source, self.analyzer, self.frames
        assert frames is not None
        kernels.select(self.kernels)
        source.decoder_threads = self.start_threads
        decoded: Iterator[VideoFrame] = source.yuv_frames()
        position, ahead_in_probe = 0, 0
        while (f := next(decoded, None)) is not None:
            prepared = analyzer.prepare(f.image, position)
            if frames.lead() >= ATTEND_AHEAD_LEAD:  # the analysis is the slower side: take its attention on
                prepared = analyzer.attend(prepared)
                self.attended += 1
                ahead_in_probe += THREAD_PROBE_FROM <= position < THREAD_PROBE_FRAMES
            yield f.index, f.time_s, None, prepared
            position += 1
            if (position == THREAD_PROBE_FRAMES and self.start_threads > decoder_threads()
                    and ahead_in_probe >= THREAD_PROBE_AHEAD and self._rest_repays_the_switch()):
                # Decoding is the cheaper side: the same frames again with fewer threads, those sent skipped.
                decoded.close()  # type: ignore[attr-defined]
                self.probe_decode_s = source.decode_s
                self.final_threads = source.decoder_threads = decoder_threads()
                decoded = itertools.islice(source.yuv_frames(), THREAD_PROBE_FRAMES, None)

    def _rest_repays_the_switch(self) -> bool:
        """Whether at least ``THREAD_PROBE_MIN_REST`` frames follow the probe (the container's count; a video that
        does not say is taken for a long one)."""
        expected = self.source.expected_frames
        return not expected or expected - THREAD_PROBE_FRAMES >= THREAD_PROBE_MIN_REST

    def finish(self) -> tuple[dict[str, Any], dict[str, float], int, dict[str, Any]]:
        """The child's decode counters, stage times, frames attended, and its FFmpeg threads and compiled loops'
        implementation (the prefetcher's summary)."""
        counters = self.source.counters()
        counters["decode_s"] += self.probe_decode_s
        return (counters, dict(self.analyzer.timings), self.attended,
                {"start": self.start_threads, "final": self.final_threads, "kernels": kernels.implementation()})
