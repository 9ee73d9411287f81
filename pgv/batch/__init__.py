"""Dive archives (``pgv.batch``, design §11): ``plan`` (find the videos, skip the complete runs), ``job`` (one
video, failure-isolated), ``local`` (the pool of spawned workers), ``dask`` (the same jobs on a Dask cluster) and
``run`` (the batch and its summary).

Layout. Each video gets a run folder under the batch's output folder ``DIR`` that mirrors its path relative to the
archive, without the extension: ``archive/2024/reefA/dive1.mp4`` -> ``DIR/2024/reefA/dive1/``. The entries of a list
file are relative to the list's folder, which plays the archive's part; an entry outside that folder keeps its whole
path (``/mnt/cam/dive1.mp4`` -> ``DIR/mnt/cam/dive1/``). With several sources (archive folders and a list), each
source's paths start with its folder's name (``DIR/archive/2024/reefA/dive1/``), so resume a batch with the same
sources. Hidden files and folders, the output folder itself and run folders (any folder holding a ``run.json``: its
``overlay.mp4`` is pgv's output) are never searched, and a listed video inside a run folder is left out: pgv's own
outputs are never inputs, even with the output folder inside the archive (``pgv batch A --out A``).

Ownership. The output folder is locked for the whole batch (:func:`pgv.lock.hold_folder`), before any manifest is
read or video hashed; a second batch on it is refused with one line and writes nothing. Each run folder is locked in
turn by the worker that analyzes it.

Resuming. A video is skipped when its run folder is complete and was made from the same file (size and SHA-256 in the
manifest) with the same parameters (and has the overlay, if one is asked for). Anything else (no run, a failed,
interrupted or killed run, another file, other parameters) is analyzed again from scratch.

Isolation. :func:`pgv.batch.job.run_video` is the job for one video: a top-level function of plain, picklable
arguments that catches every failure and returns it as a record, so one corrupt file never stops the others. Locally,
each worker is a spawned process fed over its own pipe, with one OpenCV and one BLAS thread; a worker that dies (a
crash in a decoder, out of memory) fails only the video it was analyzing and is replaced. With a Dask scheduler the
same jobs go to the cluster, whose workers must see the archive and ``DIR`` at the same paths (a shared file system).

Interruption. SIGINT or SIGTERM stops the batch: nothing new starts, the local workers get SIGTERM and mark the run
they are analyzing ``interrupted`` (never ``complete``), and :func:`pgv.batch.run.run_batch` returns with the
unfinished videos recorded as interrupted.

This module holds the batch's constants and imports nothing, so that the command line can show them in its help.
"""

__all__ = ["DASK_RETRIES", "DEFAULT_PATTERNS", "SCHEDULER_LOCAL", "STATUS_SKIPPED"]

#: File-name patterns of the videos searched for when none are given (matched case-insensitively).
DEFAULT_PATTERNS = ("*.mp4", "*.mov", "*.avi", "*.mkv", "*.m4v")
#: ``scheduler`` value that starts a Dask cluster on this machine.
SCHEDULER_LOCAL = "local"
#: Batch status of a video whose run folder was already complete.
STATUS_SKIPPED = "skipped"
#: Times Dask re-runs a job that raised (``run_video`` returns its failures; this covers the cluster's own errors).
DASK_RETRIES = 2
