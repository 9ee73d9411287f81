"""The local pool of a batch: spawned worker processes, one video each at a time, fed over their own pipes."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Iterator
from multiprocessing.connection import Connection, wait
from typing import Any

from pgv.batch.job import failed, run_video
from pgv.batch.plan import BatchPlan, Job
from pgv.errors import Interrupted
from pgv.native_threads import THREAD_VARIABLES
from pgv.result import RunResult
from pgv.signals import children_ignore_sigint, interrupt_once_on_sigterm

__all__ = ["OnFrames", "OnResult", "one_thread_per_process", "run_local"]

#: ``on_result(index, result, figures)``: video ``index`` of the plan is done; ``figures`` is what its job computed
#: beside the run (:func:`pgv.batch.job.run_video`).
OnResult = Callable[[int, RunResult, dict[str, Any]], None]
OnFrames = Callable[[int, int, int], None]
#: Seconds between two frame-progress messages from a worker.
_PROGRESS_PERIOD_S = 0.2
#: Seconds a stopped worker gets to mark its run interrupted and exit before it is killed.
_STOP_TIMEOUT_S = 10.0


@contextlib.contextmanager
def one_thread_per_process() -> Iterator[None]:
    """Processes started within the block get one OpenMP/BLAS thread (read at import, so set in their environment)."""
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(THREAD_VARIABLES, "1"))
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _worker_main(conn: Connection) -> None:
    """Body of a local worker process: analyze the jobs the parent sends until it sends ``None``, or SIGTERM."""
    interrupt_once_on_sigterm()
    last = 0.0

    def report(done: int, total: int) -> None:
        nonlocal last
        now = time.monotonic()
        if now - last >= _PROGRESS_PERIOD_S or done == total:
            last = now
            conn.send(("frames", (done, total)))

    with contextlib.suppress(KeyboardInterrupt, Interrupted, EOFError, BrokenPipeError):
        while (job := conn.recv()) is not None:
            conn.send(("done", run_video(*job, on_progress=report)))
        # Told to stop with nothing left to do: leave without the interpreter's teardown of numpy, OpenCV and pandas
        # (~0.3 s that the batch's parent, joining its last worker, would wait for). Every file the worker wrote
        # was synced and renamed in place before its result was sent; nothing is left to flush.
        conn.close()
        os._exit(0)


def _exit_text(code: int | None) -> str:
    if code is not None and code < 0:
        return f"killed by signal {-code}: {signal.strsignal(-code)}"
    return f"exit code {code}"


class _Worker:
    """A spawned worker process, the parent's end of its pipe, and the video it is analyzing (``index``, ``job``)."""

    def __init__(self, context: multiprocessing.context.SpawnContext, index: int, job: Job) -> None:
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child,), name="pgv-batch-worker", daemon=True)
        with children_ignore_sigint():
            self.process.start()
        child.close()  # the parent keeps no copy, so the pipe reads EOF when the worker dies
        self.start(index, job)

    def start(self, index: int, job: Job) -> None:
        """Send video ``index`` (a worker that died meanwhile shows up as EOF in :meth:`receive`)."""
        self.index, self.job = index, job
        with contextlib.suppress(BrokenPipeError):
            self.conn.send(job)

    def receive(self, finish: OnResult, on_frames: OnFrames | None) -> bool:
        """Handle the messages that arrived; True when the video is done, or the worker died (its video failed)."""
        try:
            while self.conn.poll():
                kind, payload = self.conn.recv()
                if kind == "done":
                    figures = payload.pop("figures", {})
                    finish(self.index, RunResult(**payload), figures)
                    return True
                if on_frames is not None:
                    on_frames(self.index, *payload)
            return False
        except (EOFError, OSError):
            self.process.join()
            finish(self.index, failed(*self.job[:2], f"the worker process died ({_exit_text(self.process.exitcode)})"),
                   {})
            return True

    def close(self) -> None:
        """Ask the worker to exit and wait for it (killing it after a grace period)."""
        with contextlib.suppress(OSError):
            self.conn.send(None)
        self.process.join(_STOP_TIMEOUT_S)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def run_local(plan: BatchPlan, jobs: int, finish: OnResult, on_frames: OnFrames | None) -> bool:
    """Run the plan's jobs on up to ``jobs`` spawned worker processes; True when interrupted."""
    queue = deque(plan.todo)
    context = multiprocessing.get_context("spawn")
    workers: dict[Connection, _Worker] = {}
    try:
        with one_thread_per_process():
            while queue or workers:
                while queue and len(workers) < jobs:
                    index = queue.popleft()
                    worker = _Worker(context, index, plan.job(index))
                    workers[worker.conn] = worker
                for conn in wait(list(workers)):
                    worker = workers[conn]
                    if not worker.receive(finish, on_frames):
                        continue
                    if queue and worker.process.is_alive():
                        index = queue.popleft()
                        worker.start(index, plan.job(index))
                    else:
                        del workers[conn]
                        worker.close()
    except KeyboardInterrupt:
        return True
    finally:
        for worker in workers.values():
            worker.process.terminate()  # SIGTERM: a running analysis marks its run interrupted
        for worker in workers.values():
            worker.close()
    return False
