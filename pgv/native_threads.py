"""Thread pools of the native libraries pgv's processes load (OpenMP, the BLAS under numpy): one thread each.

pgv's parallelism is processes: a decoding process beside the analysis (``pgv analyze``), one worker per core
(``pgv batch``). Its numpy work is on small arrays (ten FOAs, 128-pixel images), where a BLAS library's own
threads only cost: OpenBLAS's worker threads spin for a while after each call, taking the CPU from the other
process. Measured (whole ``pgv analyze`` commands, one thread against two, OpenBLAS's default here, 6 alternating
rounds, medians): 2.94 against 3.11 s on the 720p synthetic dive (``total_s`` 2.47 against 2.68 s), 3.03 against
3.04 s on the 1374×900 render made 600 frames long, 4.70 against 4.80 s on it as 1080p H.264; the rounds vary by
±20% on this machine, and 4 earlier rounds on the 720p dive gave ``total_s`` 2.27 against 2.60 s. The libraries
read these sizes when they load, so they are set in the environment before numpy is imported: by the command
line for its own process (:func:`pgv.cli.app.main`, :func:`one_thread_each`; a value the user set is kept) and for
batch workers (:func:`pgv.batch.local.one_thread_per_process`).
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

__all__ = ["THREAD_VARIABLES", "one_thread_each"]

#: Thread-pool sizes read by OpenMP and the BLAS libraries (OpenBLAS, MKL, Accelerate) when they load.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


def one_thread_each(environ: MutableMapping[str, str] = os.environ) -> None:
    """One thread for each library of :data:`THREAD_VARIABLES` that loads from now on, unless ``environ`` says
    otherwise already (the user's choice is kept)."""
    for name in THREAD_VARIABLES:
        environ.setdefault(name, "1")
