"""Process helpers for the tests that start, signal and look for processes (Linux ``/proc`` where named).

Other tests may import it.
"""

from __future__ import annotations

import os
import signal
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


def processes_naming(text: str) -> list[int]:
    """Processes whose command line contains ``text`` (Linux ``/proc``)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if text.encode() in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux ``/proc``)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:  # the field after the state: the parent's pid
                found.append(int(entry.name))
    return found
