"""The Dask path of a batch: the same jobs as the local pool, submitted to a cluster (``pgv-reef[distributed]``)."""

from __future__ import annotations

import contextlib
from typing import Any

from pgv.batch import DASK_RETRIES, SCHEDULER_LOCAL
from pgv.batch.job import describe, failed, run_video
from pgv.batch.local import OnResult, one_thread_per_process
from pgv.batch.plan import BatchPlan
from pgv.errors import InputError, UsageError
from pgv.result import RunResult

__all__ = ["run_dask"]

_CONNECT_TIMEOUT = "10s"


def run_dask(plan: BatchPlan, scheduler: str, jobs: int, finish: OnResult) -> bool:
    """Submit the plan's jobs to a Dask cluster (started here when ``scheduler`` is ``"local"``); True when interrupted.

    Closing the client on interruption releases its futures, so the scheduler drops the jobs not yet started.
    """
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UsageError("a Dask scheduler needs the distributed extra: pip install 'pgv-reef[distributed]'") from None
    try:
        with contextlib.ExitStack() as stack:
            if scheduler == SCHEDULER_LOCAL:
                with one_thread_per_process():
                    cluster = stack.enter_context(
                        LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
                    )
                client = stack.enter_context(Client(cluster, set_as_default=False))
            else:
                try:
                    client = stack.enter_context(Client(scheduler, timeout=_CONNECT_TIMEOUT, set_as_default=False))
                except (OSError, ValueError) as exc:
                    raise InputError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
            futures = {
                client.submit(run_video, *plan.job(i), retries=DASK_RETRIES, pure=False): i for i in plan.todo
            }
            for future in as_completed(futures, loop=client.loop):
                index = futures[future]
                figures: dict[str, Any] = {}
                try:
                    payload = future.result()
                    figures = payload.pop("figures", {})
                    result = RunResult(**payload)
                except Exception as exc:  # the cluster's failure (a worker that died for good, ...)
                    result = failed(*plan.job(index)[:2], f"dask: {describe(exc)}")
                finish(index, result, figures)
    except KeyboardInterrupt:
        return True
    return False
