"""A progress line on stderr: ``analyze dive.mp4  120/240 frames  55.3 frames/s  eta 2 s``.

On a terminal the line is redrawn in place a few times a second; when stderr is a file or a pipe (logs of
an overnight batch) a line is printed every 10% instead, so logs stay short. ``--quiet`` disables it.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Report ``done / total`` units of work with a rate, on ``stream`` (stderr by default).

    Parameters
    ----------
    label : str
        What is being done, e.g. ``"analyze dive.mp4"``.
    total : int
        Expected number of units (frames); 0 or less when unknown.
    unit : str
        Name of the unit, plural.
    enabled : bool
        ``False`` makes every call a no-op (``--quiet``).
    """

    def __init__(self, label: str, total: int, unit: str = "frames", *, enabled: bool = True,
                 stream: TextIO | None = None) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self._last_draw = 0.0
        self._last_decile = -1
        self.done = 0

    def _line(self) -> str:
        elapsed = max(time.perf_counter() - self.start, 1e-9)
        rate = self.done / elapsed
        count = f"{self.done}/{self.total}" if self.total > 0 else f"{self.done}"
        eta = ""
        if self.total > 0 and rate > 0 and self.done < self.total:
            eta = f"  eta {(self.total - self.done) / rate:.0f} s"
        return f"{self.label}  {count} {self.unit}  {rate:.1f} {self.unit}/s{eta}"

    def update(self, done: int) -> None:
        """Set the number of units done and redraw if it is time to."""
        self.done = done
        if not self.enabled:
            return
        if self.tty:
            now = time.perf_counter()
            if now - self._last_draw >= 0.2:
                self._last_draw = now
                self.stream.write("\r" + self._line() + "\x1b[K")
                self.stream.flush()
        elif self.total > 0:
            decile = min(10, (10 * done) // self.total)
            if decile > self._last_decile:
                self._last_decile = decile
                self.stream.write(self._line() + "\n")
                self.stream.flush()

    def close(self) -> None:
        """Draw the final state and end the line; nothing when no unit was done (no progress line before an error)."""
        if not self.enabled or self.done == 0:
            if self.enabled and self.tty and self._last_draw:  # a line drawn at 0 is ended
                self.stream.write("\n")
                self.stream.flush()
            return
        if self.tty:
            self.stream.write("\r" + self._line() + "\x1b[K\n")
        elif self.total <= 0 or self._last_decile < 10:
            self.stream.write(self._line() + "\n")
        self.stream.flush()
