"""The console command's entry point (``pgv``, ``python -m pgv``): what happens before the command line loads.

:func:`main` sets the native libraries' thread pools to one thread (:mod:`pgv.native_threads`) before a command
imports numpy and, for ``pgv analyze``, imports numpy and OpenCV (which every analysis needs) and starts the
decoding process at once (:func:`pgv.video.forked.start_spare`): it gets those two with the fork and imports PyAV
and the method on the second core while this process imports typer, the command line and the method on the first
(design §12). Then it runs the command line (:func:`pgv.cli.app.main`). For any other command this module imports
nothing but the standard library and one small pgv module.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

__all__ = ["SPARE_IMPORTS", "forget_stale_interrupt", "main", "starts_spare"]

#: What the spare decoding process imports while it waits for its job: the decoder, then everything the job's
#: unpickling and first frame need (pgv.video.ahead brings the method and the video source; not the run's tables
#: and reports, which only the command needs). numpy and OpenCV come with the fork.
SPARE_IMPORTS = ("av", "pgv.video.ahead")


def starts_spare(argv: Sequence[str]) -> bool:
    """Whether the command line ``argv`` (without the program name) gets a spare decoding process: ``pgv analyze``
    naming at least one existing file (a video to analyze), without ``--overlay`` (which decodes in a thread) or a
    request for help. A command that will fail on its arguments (a usage error, a missing video) gets none, and
    imports nothing heavy in any process."""
    if len(argv) < 2 or argv[0] != "analyze":
        return False
    if any(a in ("--help", "-h", "--overlay") for a in argv[1:]):
        return False
    return any(not a.startswith("-") and os.path.isfile(a) for a in argv[1:])


def main() -> None:
    """Run the ``pgv`` command line (:func:`pgv.cli.app.main`), the spare decoding process started first.

    Ctrl-C while the command line's modules import is held until they are in, then ends the command as it does
    later: ``pgv: interrupted`` on stderr, exit 130, no traceback. (A KeyboardInterrupt raised inside an import can
    be swallowed by the import system's own callbacks, which print it and go on, or leave the process to die of
    the signal; holding it avoids both.)
    """
    import signal

    held: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        from pgv.native_threads import one_thread_each

        one_thread_each()  # before any command imports numpy, and before the spare forks
        if starts_spare(sys.argv[1:]):
            try:
                import cv2  # noqa: F401  (numpy with it) before the fork: the spare gets them for free
            except ImportError:  # a broken installation: the command reports it in its own words
                pass
            else:
                from pgv.video.forked import start_spare

                start_spare(SPARE_IMPORTS)
        from pgv.cli.app import main as run_command_line
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        if held:
            raise KeyboardInterrupt
        run_command_line()
    except KeyboardInterrupt:
        print("pgv: interrupted", file=sys.stderr)
        raise SystemExit(130) from None  # the exit handlers run: a spare is killed
    finally:
        forget_stale_interrupt()


def forget_stale_interrupt() -> None:
    """Clear CPython's record of an unhandled KeyboardInterrupt, so that the exit status is the command's own.

    CPython 3.11-3.13 record a KeyboardInterrupt that leaves an ``exec`` or ``eval`` of source text as unhandled
    even when a caller catches it (``run_eval_code_obj``, Python/pythonrun.c), and under ``python -m`` the
    interpreter then ends by SIGINT whatever status the program chose (``Py_RunMain``, Modules/main.c). dataclasses
    and namedtuple build their methods that way, so a Ctrl-C while a command imports a module could end
    ``python -m pgv`` killed by the signal after it printed ``pgv: interrupted`` (the console script ``pgv`` was not
    affected: its SystemExit ends the interpreter directly). pgv's entry point handles every KeyboardInterrupt, so
    the record is stale by the time :func:`main` returns; evaluating source text clears it (the next evaluation
    starts by clearing it), and does nothing on versions that keep no such record.
    """
    exec("None", {})  # clears the record (see above); no name is read or bound
