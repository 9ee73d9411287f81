"""Process helpers for the tests that start, signal and look for processes (Linux ``/proc`` where named).

Other tests may import it.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path


def default_sigint() -> None:
    """``preexec_fn`` for a child that is to be stopped by SIGINT: the default disposition.

    A child inherits an ignored SIGINT (a test run started in the background of a script) and Python then keeps
    ignoring it; restored, the child's Python turns SIGINT into KeyboardInterrupt.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def exists(pid: int) -> bool:
    """Whether ``pid`` is a process (a zombie counts: it was not reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _each_process(name: str) -> Iterator[tuple[int, bytes]]:
    """``(pid, contents of /proc/PID/NAME)`` for every process still there when it is read (Linux ``/proc``)."""
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                yield int(entry.name), (entry / name).read_bytes()
            except OSError:  # gone meanwhile
                continue


def processes_naming(text: str) -> list[int]:
    """Processes whose command line contains ``text`` (Linux ``/proc``)."""
    return [pid for pid, cmdline in _each_process("cmdline") if text.encode() in cmdline]


def children(parent: int) -> list[int]:
    """The processes whose parent is ``parent`` (Linux ``/proc``)."""
    # /proc/PID/stat: "pid (name) state ppid ...": the parent's pid is the field after the state
    return [pid for pid, stat in _each_process("stat") if int(stat.rsplit(b")", 1)[1].split()[1]) == parent]
