"""Decode ahead: iterate a frame source in a background thread, a few frames ahead of the analysis (design §12).

OpenCV releases the GIL while it decodes and converts a frame, so a thread that decodes frame ``t + 1`` while the
main thread analyzes frame ``t`` puts decoding on the second core: a run then takes about the longer of the two
instead of their sum. The queue between them is bounded (``depth`` frames, 2–4 is plenty), so memory stays flat
however long the video is.

:class:`Prefetcher` wraps any iterable (pgv uses it on :class:`pgv.video.source.VideoSource`). The wrapped iterable
is iterated entirely in the background thread, and iteration of the wrapper ends only after that thread has
finished, so the source's counters (``decode_s``, ``decode_failures``, …) are final and safe to read once the
loop is over. An exception raised by the source is re-raised in the consumer, with its traceback. When the
consumer stops early (``break``, an exception, Ctrl-C), the background thread is told to stop, the queue is
drained so it is not left blocked, and the source is closed in its own thread (its ``finally`` blocks run there).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Iterable, Iterator
from typing import Generic, TypeVar

__all__ = ["DEFAULT_DEPTH", "Prefetcher"]

T = TypeVar("T")

#: Frames decoded ahead by default: enough to absorb a slow frame on either side, ~8 MB of 720p frames.
DEFAULT_DEPTH = 3
# How often a blocked producer checks whether the consumer has gone, seconds.
_POLL_S = 0.05


class _End:
    """Marks the end of the stream in the queue."""


class _Failure:
    """Carries an exception raised by the source to the consumer."""

    def __init__(self, exc: BaseException) -> None:
        self.exc = exc


class Prefetcher(Generic[T]):
    """Iterate ``source`` in a background thread, at most ``depth`` items ahead of the consumer.

    Parameters
    ----------
    source : iterable
        What to iterate, e.g. a :class:`pgv.video.source.VideoSource`. It is iterated (and so opened) afresh each
        time the prefetcher is.
    depth : int
        Largest number of items waiting in the queue; bounds the memory held ahead, ``>= 1``.

    Attributes
    ----------
    wait_s : float
        Time the consumer spent waiting for items during the last iteration, seconds: the part of decoding that
        the analysis did not hide.

    Raises
    ------
    ValueError
        If ``depth`` is not a positive integer.

    Examples
    --------
    >>> for index, time_s, image in Prefetcher(VideoSource("dive.mp4")):  # doctest: +SKIP
    ...     analyzer.process(image, index, time_s)
    """

    def __init__(self, source: Iterable[T], *, depth: int = DEFAULT_DEPTH) -> None:
        if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
            raise ValueError(f"depth must be a positive integer, got {depth!r}")
        self.source = source
        self.depth = depth
        self.wait_s = 0.0

    def __iter__(self) -> Iterator[T]:
        """Yield the items of ``source`` in order, decoded ahead in a background thread."""
        self.wait_s = 0.0
        items: queue.Queue[object] = queue.Queue(maxsize=self.depth)
        stop = threading.Event()
        worker = threading.Thread(target=self._produce, args=(items, stop), name="pgv-prefetch", daemon=True)
        worker.start()
        try:
            while True:
                t0 = time.perf_counter()
                item = items.get()
                self.wait_s += time.perf_counter() - t0
                if isinstance(item, _End):
                    return
                if isinstance(item, _Failure):
                    raise item.exc
                yield item  # type: ignore[misc]
        finally:
            stop.set()
            while worker.is_alive():
                try:
                    while True:
                        items.get_nowait()
                except queue.Empty:
                    pass
                worker.join(_POLL_S)

    def _produce(self, items: queue.Queue[object], stop: threading.Event) -> None:
        """Background thread: iterate the source into ``items`` until it ends, fails or ``stop`` is set."""
        iterator = iter(self.source)
        try:
            for item in iterator:
                if not self._put(items, item, stop):
                    return
            self._put(items, _End(), stop)
        except BaseException as exc:  # re-raised in the consumer
            self._put(items, _Failure(exc), stop)
        finally:
            close = getattr(iterator, "close", None)
            if close is not None:
                close()

    @staticmethod
    def _put(items: queue.Queue[object], item: object, stop: threading.Event) -> bool:
        """Queue ``item`` unless the consumer has gone; whether it was queued."""
        while not stop.is_set():
            try:
                items.put(item, timeout=_POLL_S)
                return True
            except queue.Full:
                continue
        return False
