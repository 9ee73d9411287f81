"""Decode ahead in a forked process: the frames' full-resolution work on the second core, without the GIL (design §12).

:class:`pgv.video.prefetch.Prefetcher` decodes in a thread. OpenCV releases the GIL while it decodes, but the
analysis is many small numpy calls that hold it, so the two threads wait on each other and both slow down.
:class:`ForkPrefetcher` runs the producer in a child process made with ``fork()`` instead: the child starts
instantly with the parent's state (the open video's path, the analyzer's parameters and mask schedule), decodes
and prepares each frame, and sends the small result down a pipe. Only what the analysis needs crosses it (for
pgv a 128-pixel mask image and a 320-pixel grayscale frame, ~85 kB a frame at 720p), never the full frame.

Protocol: every message is a 9-byte header (kind, payload length) and a pickled payload: an item, the end of the
stream with the value of ``finish()`` in the child (counters the parent cannot see otherwise), or an exception
raised by the producer. The pipe is the bounded queue: when it is full (``pipe_bytes``, a few frames), the
child blocks, so memory stays flat however long the video is.

A spare child (:func:`start_spare`): a decoding process forked early in the command, once numpy and OpenCV are
imported and before anything else heavy. It imports the decoder (PyAV) and pgv's method on the second core while
the command imports typer, its modules and the same method on the first, then waits for its job: the first
:class:`ForkPrefetcher` iterated in this process sends itself, pickled, down a second pipe, and the spare runs it
as a freshly forked child would. Without it the analysis waits for the child's PyAV import (50–80 ms here) before
its first frame. A job that does not pickle (a lambda) or that the spare cannot load is run by a forked child as
before, and a spare nobody took is killed at exit.

Fork safety: the child runs only the producer, in the thread that forked, and leaves with ``os._exit``. OpenCV's
thread pool does not survive a fork (a child that reconfigures the pool it copied deadlocks), so the child is made
with OpenCV set to one thread, which it never changes.

Stopping: when the consumer stops early (``break``, an exception, Ctrl-C) the child is killed and reaped; the
child ignores SIGINT (Ctrl-C reaches the whole process group, and the parent decides), and a child whose parent
has gone gets a broken pipe at its next write and exits. A child that dies without ending the stream (killed,
out of memory, a crash in a decoder), or that sends nothing for ``stall_s`` seconds (a deadlock), is reported as a
:class:`DecodingProcessLost` in the consumer, never a hang.

:func:`fork_available` says whether this works here: Linux or another POSIX system with ``os.fork``. On other
systems pgv falls back to the thread.
"""

from __future__ import annotations

import mmap
import os
import pickle
import select
import signal
import struct
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Generic, NoReturn, TypeVar

from pgv.signals import leave_signals_to_parent

__all__ = [
    "DEFAULT_PIPE_BYTES",
    "DEFAULT_STALL_S",
    "DecodingProcessLost",
    "ForkPrefetcher",
    "fork_available",
    "start_spare",
]

T = TypeVar("T")

#: Pipe capacity asked for (Linux ``F_SETPIPE_SZ``; capped by ``/proc/sys/fs/pipe-max-size``): ~6 prepared 720p frames.
DEFAULT_PIPE_BYTES = 1 << 19
_HEADER = struct.Struct("!BQ")
_COUNT = struct.Struct("=q")
_ITEM, _END, _FAILURE, _DECLINED = 1, 2, 3, 4  # _DECLINED: a spare could not load its job
# How long a reaped child may take to exit after the end of its stream, seconds, before it is killed.
_EXIT_GRACE_S = 5.0
#: A child that sends nothing for this long is taken for stuck (no frame takes a minute to decode), seconds.
DEFAULT_STALL_S = 60.0
#: The largest job a spare takes, bytes (a pipe holds it without waiting for the spare to read: Linux's default
#: capacity; pgv's run sends ~3.5 kB).
_JOB_MAX_BYTES = 1 << 16
#: OpenCV threads in the child. It is set in the parent just before the fork (and restored there just after), so the
#: child never touches a thread pool copied from the parent, and on a busy machine one thread is cheaper.
CHILD_CV_THREADS = 1


class DecodingProcessLost(ChildProcessError):
    """The child could not be started, died without ending its stream, or sent nothing for ``stall_s`` seconds."""
_F_SETPIPE_SZ = 1031  # fcntl.F_SETPIPE_SZ (Linux), not exported by the fcntl module before Python 3.10 on all builds


def fork_available() -> bool:
    """Whether :class:`ForkPrefetcher` can run here (a POSIX ``os.fork``)."""
    return hasattr(os, "fork") and sys.platform != "darwin"  # macOS: fork without exec is unsafe with its frameworks


class ForkPrefetcher(Generic[T]):
    """Iterate ``produce()`` in a forked child process, a pipe's worth of items ahead of the consumer.

    Parameters
    ----------
    produce : callable
        Called in the child, once per iteration; returns the iterable to send. Items must be picklable.
    finish : callable, optional
        Called in the child after the last item; its (picklable) value becomes :attr:`summary` in the parent.
    pipe_bytes : int
        Capacity asked for the pipe, bytes: how far ahead the child may run.
    stall_s : float
        Seconds without a message after which the child is taken for stuck: it is killed and the consumer gets a
        :class:`DecodingProcessLost` (a deadlock must not hang a batch over an archive).

    Attributes
    ----------
    wait_s : float
        Time the consumer spent waiting for items during the last iteration, seconds.
    summary : object
        ``finish()`` of the last complete iteration (None before one, or without ``finish``).
    child_pid : int or None
        The child of the iteration in progress.
    from_spare : bool
        Whether the child of the last iteration was the spare (:func:`start_spare`) rather than forked for it.

    Examples
    --------
    >>> source = VideoSource("dive.mp4")  # doctest: +SKIP
    >>> frames = ForkPrefetcher(lambda: ((i, t, prepare(img)) for i, t, img in source),
    ...                         finish=lambda: source.decode_s)
    >>> for index, time_s, prepared in frames:  # doctest: +SKIP
    ...     ...
    >>> frames.summary  # the child's decode time  # doctest: +SKIP
    """

    def __init__(
        self,
        produce: Callable[[], Iterable[T]],
        *,
        finish: Callable[[], Any] | None = None,
        pipe_bytes: int = DEFAULT_PIPE_BYTES,
        stall_s: float = DEFAULT_STALL_S,
    ) -> None:
        if isinstance(pipe_bytes, bool) or not isinstance(pipe_bytes, int) or pipe_bytes < 1:
            raise ValueError(f"pipe_bytes must be a positive integer, got {pipe_bytes!r}")
        self.produce = produce
        self.finish = finish
        self.pipe_bytes = pipe_bytes
        self.stall_s = float(stall_s)
        self.wait_s = 0.0
        self.summary: Any = None
        self.child_pid: int | None = None
        self.from_spare = False
        self._started: tuple[int, int] | None = None  # the child and pipe of start(), not yet iterated
        self._taken: mmap.mmap | None = None  # items the consumer has taken, shared with the child
        self._sent = 0  # items the child has sent (in the child)

    def lead(self) -> int:
        """In the child, during ``produce()``: items sent that the consumer has not taken yet (0 elsewhere).

        A producer can use it to balance the work: with items waiting, the consumer is the slower side, and the
        producer may take on work the consumer would otherwise do (pgv's run computes a frame's attention in the
        child then). The count is read without a lock: it may be one item stale, which is harmless for that.
        """
        if self._taken is None or self.child_pid != 0:
            return 0
        return self._sent - _COUNT.unpack_from(self._taken)[0]

    def start(self) -> None:
        """Start the next iteration's child now (it decodes a pipe's worth ahead), before the consumer iterates.

        The caller may then do other work (pgv's run claims its folder and hashes the video) while the first items
        are made; :meth:`cancel` stops the child if the iteration never comes.

        Raises
        ------
        DecodingProcessLost
            If no child can be started.
        """
        if self._started is None:
            self._started = self._start()

    def cancel(self) -> None:
        """Stop the child of :meth:`start` if it has not been iterated (no-op otherwise)."""
        started, self._started = self._started, None
        if started is not None:
            pid, read_fd = started
            os.close(read_fd)
            _kill(pid)
            self._forget_child()

    def _forget_child(self) -> None:
        """The iteration's child is gone: no pid, and the shared count closed."""
        self.child_pid = None
        if self._taken is not None:
            self._taken.close()
        self._taken = None

    def __iter__(self) -> Iterator[T]:
        """Yield the items of ``produce()`` in order, made ahead in a child process."""
        self.wait_s = 0.0
        started, self._started = self._started, None
        pid, read_fd = started if started is not None else self._start()
        taken, ended = 0, False
        try:
            while True:
                t0 = time.perf_counter()
                message = _receive(read_fd, self.stall_s)
                self.wait_s += time.perf_counter() - t0
                if message is not None and message[0] == _ITEM:
                    taken += 1
                    _COUNT.pack_into(self._taken, 0, taken)
                    yield pickle.loads(message[1])
                    continue
                status = _reap(pid, grace_s=_EXIT_GRACE_S)  # the stream has ended, one way or another
                if message is not None and message[0] == _DECLINED and taken == 0:
                    os.close(read_fd)  # the spare could not load the job: a child forked now runs it
                    read_fd = -1
                    pid, read_fd = self._start(spare=False)
                    continue
                ended = True
                if message is None:
                    raise DecodingProcessLost(f"the decoding process ended unexpectedly ({_describe(status)})")
                kind, payload = message
                if kind == _END:
                    self.summary = pickle.loads(payload)
                    return
                raise pickle.loads(payload)
        finally:
            if read_fd >= 0:
                os.close(read_fd)
            if not ended:  # stopped early: the child's work is not wanted
                _kill(pid)
            self._forget_child()

    def __getstate__(self) -> dict[str, Any]:
        """The prefetcher as a spare's job (:func:`start_spare`): everything but the iteration in progress."""
        state = self.__dict__.copy()
        state.update(_taken=None, child_pid=None, _sent=0, _started=None)
        return state

    def _start(self, *, spare: bool = True) -> tuple[int, int]:
        """Start the child of an iteration: the spare if there is one and the job pickles, else a fork.

        Returns the child's pid and the read end of its pipe; sets :attr:`child_pid` and the shared count.

        Raises
        ------
        DecodingProcessLost
            If no child can be started.
        """
        started = _give_to_spare(self) if spare else None
        self.from_spare = started is not None
        if started is not None:
            pid, read_fd, self._taken = started
            _grow_pipe(read_fd, self.pipe_bytes)
            self._sent, self.child_pid = 0, pid
            return pid, read_fd
        self._taken, self._sent = mmap.mmap(-1, _COUNT.size), 0
        read_fd, write_fd = os.pipe()
        _grow_pipe(write_fd, self.pipe_bytes)
        import cv2  # noqa: F401  (imported, so that the child is made with OpenCV at one thread: _fork)

        try:
            pid = _fork()
        except OSError as exc:  # out of processes or memory: the caller may decode another way
            os.close(read_fd)
            os.close(write_fd)
            self._taken.close()
            self._taken = None
            raise DecodingProcessLost(f"cannot start the decoding process ({exc.strerror or exc})") from None
        if pid == 0:  # the child never returns from here
            self.child_pid = 0
            os.close(read_fd)
            self._child(write_fd)
        os.close(write_fd)
        self.child_pid = pid
        return pid, read_fd

    def _child(self, fd: int) -> None:
        """The child: send every item, then the end (or the failure), and leave with ``os._exit``."""
        code = 0
        try:
            leave_signals_to_parent()
            try:
                for item in self.produce():
                    _send(fd, _ITEM, pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL))
                    self._sent += 1
                summary = None if self.finish is None else self.finish()
                _send(fd, _END, pickle.dumps(summary, protocol=pickle.HIGHEST_PROTOCOL))
            except BrokenPipeError:
                code = 0  # the consumer has gone
            except BaseException as exc:  # carried to the consumer, with the child's traceback as a note
                _send(fd, _FAILURE, _pickled_exception(exc))
        except BrokenPipeError:
            code = 0
        except BaseException:
            code = 1
        finally:
            os._exit(code)


def _fork() -> int:
    """``os.fork()``, with OpenCV (if this process has imported it) at ``CHILD_CV_THREADS`` threads for the fork and
    back to its count in the parent after: the child never reconfigures a pool it copied (module docstring).

    Raises
    ------
    OSError
        As ``os.fork``.
    """
    cv2 = sys.modules.get("cv2")
    threads = None if cv2 is None else cv2.getNumThreads()
    if cv2 is not None:
        cv2.setNumThreads(CHILD_CV_THREADS)
    pid = -1
    try:
        with warnings.catch_warnings():
            # Python >= 3.12 warns when a process with threads forks. The child touches no lock another thread
            # may hold: it opens its own decoder, computes, writes to its pipe and leaves with os._exit.
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
    finally:
        if pid != 0 and cv2 is not None:
            cv2.setNumThreads(threads)
    return pid


class _Spare:
    """A child forked by :func:`start_spare`, waiting for its job."""

    def __init__(self, pid: int, job_fd: int, items_fd: int, taken: mmap.mmap) -> None:
        self.pid, self.job_fd, self.items_fd, self.taken = pid, job_fd, items_fd, taken
        self.owner = os.getpid()  # a process forked from this one does not own the spare


_spare: _Spare | None = None


def start_spare(modules: Sequence[str] = ()) -> bool:
    """Fork the decoding process of this process's first :class:`ForkPrefetcher` now, early in the command.

    The spare imports ``modules`` (those a job needs: the decoder, numpy, OpenCV, the producer's module), then
    waits for one job. Call it early, from a process that runs no other thread and may analyze a video (the command
    line does, for ``pgv analyze``); a spare that is never used is killed at exit.

    Parameters
    ----------
    modules : sequence of str
        Modules the spare imports while it waits. A module that fails to import is left for the job to import.

    Returns
    -------
    bool
        Whether a spare was started: not without ``fork``, with another thread running or with a spare already.

    Notes
    -----
    Modules imported before the call are the spare's for free (the command line imports numpy and OpenCV first,
    so that the spare only adds PyAV and pgv's method). If OpenCV is among them, it is set to one thread for the
    fork and back here after, so that the spare never reconfigures a pool it copied (module docstring); a spare
    that imports OpenCV itself sets its own.
    """
    global _spare
    import threading

    if _spare is not None or not fork_available() or threading.active_count() != 1:
        return False
    taken = mmap.mmap(-1, _COUNT.size)
    job_r, job_w = os.pipe()
    _grow_pipe(job_w, _JOB_MAX_BYTES)
    items_r, items_w = os.pipe()
    _grow_pipe(items_w, DEFAULT_PIPE_BYTES)
    opencv_set = "cv2" in sys.modules  # then _fork gives the spare OpenCV at one thread
    try:
        pid = _fork()
    except OSError:
        for fd in (job_r, job_w, items_r, items_w):
            os.close(fd)
        taken.close()
        return False
    if pid == 0:
        os.close(job_w)
        os.close(items_r)
        _serve(job_r, items_w, taken, modules, opencv_set=opencv_set)
    os.close(job_r)
    os.close(items_w)
    _spare = _Spare(pid, job_w, items_r, taken)
    import atexit

    atexit.register(_discard_spare)
    return True


def _give_to_spare(prefetcher: ForkPrefetcher[Any]) -> tuple[int, int, mmap.mmap] | None:
    """Send ``prefetcher`` to the spare as its job: the spare's pid, items pipe and shared count; None if there is
    no spare of this process's or the job does not pickle (the spare is then kept for another)."""
    global _spare
    spare = _spare
    if spare is None or spare.owner != os.getpid():
        return None
    try:
        job = pickle.dumps(prefetcher, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # a lambda, a local function, an open file: not a job for a process already running
        return None
    if len(job) > _JOB_MAX_BYTES:  # it would not fit in the pipe, and a stuck spare would block this write
        return None
    _spare = None
    try:
        view = memoryview(job)
        while view:
            view = view[os.write(spare.job_fd, view):]
    except OSError:  # the spare has gone (killed, out of memory)
        _close_spare(spare)
        return None
    os.close(spare.job_fd)  # the end of the job: the spare reads to it
    return spare.pid, spare.items_fd, spare.taken


def _serve(job_fd: int, items_fd: int, taken: mmap.mmap, modules: Sequence[str], *, opencv_set: bool) -> NoReturn:
    """The spare: import ``modules``, read the job to the end of its pipe, run it as a forked child would.
    ``opencv_set``: OpenCV came with the fork, already at one thread (never to be changed here)."""
    code = 0
    try:
        leave_signals_to_parent()
        null = os.open(os.devnull, os.O_RDWR)  # the command's stdin and stdout are not the spare's
        os.dup2(null, 0)
        os.dup2(null, 1)
        os.close(null)
        import importlib

        for name in modules:
            try:
                importlib.import_module(name)
            except Exception:  # imported again where the job needs it, and its error reported there
                pass
        job = bytearray()
        while chunk := os.read(job_fd, 1 << 16):
            job += chunk
        os.close(job_fd)
        if not job:  # the command ended without a job (another way of decoding, or an error)
            os._exit(0)
        try:
            prefetcher = pickle.loads(job)
        except Exception:
            _send(items_fd, _DECLINED, b"")
            os._exit(0)
        prefetcher._taken, prefetcher.child_pid = taken, 0
        if not opencv_set and "cv2" in sys.modules:  # its own OpenCV, set as a forked child's is
            sys.modules["cv2"].setNumThreads(CHILD_CV_THREADS)
        prefetcher._child(items_fd)
    except BaseException:
        code = 1
    finally:
        os._exit(code)


def _close_spare(spare: _Spare) -> None:
    for fd in (spare.job_fd, spare.items_fd):
        try:
            os.close(fd)
        except OSError:
            pass
    spare.taken.close()
    _kill(spare.pid)


def _discard_spare() -> None:
    """At exit: kill and reap a spare nobody took (it would otherwise finish its imports for nothing)."""
    global _spare
    spare, _spare = _spare, None
    if spare is not None and spare.owner == os.getpid():
        _close_spare(spare)


def _pickled_exception(exc: BaseException) -> bytes:
    """``exc`` pickled with the child's traceback as a note; a RuntimeError of its text if it does not pickle."""
    note = "in the decoding process:\n" + "".join(traceback.format_exception(exc)).rstrip()
    try:
        exc.add_note(note)
        payload = pickle.dumps(exc, protocol=pickle.HIGHEST_PROTOCOL)
        pickle.loads(payload)
        return payload
    except Exception:
        stand_in = RuntimeError(f"{type(exc).__name__}: {exc}")
        stand_in.add_note(note)
        return pickle.dumps(stand_in, protocol=pickle.HIGHEST_PROTOCOL)


def _grow_pipe(fd: int, size: int) -> None:
    """Ask for a pipe of ``size`` bytes (Linux); the default capacity elsewhere, or if refused."""
    try:
        import fcntl

        fcntl.fcntl(fd, getattr(fcntl, "F_SETPIPE_SZ", _F_SETPIPE_SZ), size)
    except (ImportError, OSError):
        pass


def _send(fd: int, kind: int, payload: bytes) -> None:
    """Write one message, all of it (a write to a pipe may be partial)."""
    view = memoryview(_HEADER.pack(kind, len(payload)) + payload)
    while view:
        view = view[os.write(fd, view):]


def _receive(fd: int, stall_s: float) -> tuple[int, bytearray] | None:
    """Read one message; None at the end of the pipe (the child has gone without ending the stream).

    Raises
    ------
    DecodingProcessLost
        If no byte arrives for ``stall_s`` seconds.
    """
    header = _read_exactly(fd, _HEADER.size, stall_s)
    if header is None:
        return None
    kind, size = _HEADER.unpack(header)
    payload = _read_exactly(fd, size, stall_s)
    return None if payload is None else (kind, payload)


def _read_exactly(fd: int, size: int, stall_s: float) -> bytearray | None:
    """``size`` bytes from ``fd``; None at its end."""
    out = bytearray()
    while len(out) < size:
        ready, _, _ = select.select([fd], [], [], stall_s)
        if not ready:
            raise DecodingProcessLost(f"the decoding process sent nothing for {stall_s:g} s; it was stopped")
        chunk = os.read(fd, min(size - len(out), 1 << 20))
        if not chunk:
            return None
        out += chunk
    return out


def _reap(pid: int, *, grace_s: float) -> int:
    """Wait for the child to exit (killing it after ``grace_s``); its wait status."""
    deadline = time.monotonic() + grace_s
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return status
        if time.monotonic() > deadline:
            _kill(pid)
            return -signal.SIGKILL
        time.sleep(0.001)


def _kill(pid: int) -> None:
    """Kill and reap the child (it may have exited already)."""
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass


def _describe(status: int) -> str:
    if status < 0:
        return f"killed by signal {-status}"
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exit status {os.waitstatus_to_exitcode(status)}"
