"""Signal handling, in one place (design §11, §13): how each process of pgv reacts to Ctrl-C and SIGTERM.

* the command (:func:`terminate_as_interrupt`, entered by the command group): SIGTERM unwinds like Ctrl-C, so that a
  killed run is marked ``interrupted`` rather than left ``running`` and temporary files are removed;
* a run putting its files in place (:class:`HeldSignals`): both signals are held until the run is complete;
* a batch's workers: started ignoring SIGINT (:func:`children_ignore_sigint`; Ctrl-C reaches the whole process
  group, and the parent alone decides), stopped by the parent with SIGTERM, which interrupts them once
  (:func:`interrupt_once_on_sigterm`);
* the forked decoding process (:func:`leave_signals_to_parent`): ignores Ctrl-C, dies of SIGTERM.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

__all__ = [
    "HeldSignals",
    "children_ignore_sigint",
    "interrupt_once_on_sigterm",
    "leave_signals_to_parent",
    "terminate_as_interrupt",
]


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`KeyboardInterrupt` (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class HeldSignals:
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


@contextlib.contextmanager
def children_ignore_sigint() -> Iterator[None]:
    """Processes started within the block ignore SIGINT from birth: an ignored signal stays ignored across exec,
    and Python then installs no KeyboardInterrupt handler. (Main thread only; elsewhere a no-op.)

    Ctrl-C reaches every process of the terminal's group; the parent alone decides, and stops workers with SIGTERM.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _interrupt_once(signum: int, frame: FrameType | None) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one interruption: let the run's manifest be written
    raise KeyboardInterrupt(f"signal {signum}")


def interrupt_once_on_sigterm() -> None:
    """From now on the first SIGTERM raises :class:`KeyboardInterrupt` and later ones are ignored (a batch worker)."""
    signal.signal(signal.SIGTERM, _interrupt_once)


def leave_signals_to_parent() -> None:
    """Ignore Ctrl-C and die of SIGTERM (the forked decoding process: its parent decides and reaps it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
