"""The job of one video in a batch: analyze it into its run folder, and return every failure as a record."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from pgv.errors import Interrupted, PgvError
from pgv.perceptibility.params import AnalysisParams
from pgv.reports.manifest import STATUS_FAILED
from pgv.result import RunResult

__all__ = ["describe", "failed", "on_target_figures", "run_video"]


def failed(video: str, run_dir: str, error: str, seconds: float = 0.0) -> RunResult:
    return RunResult(video, run_dir, STATUS_FAILED, seconds=seconds, error=error)


def describe(exc: Exception) -> str:
    """A pgv error's own sentence; anything else with its type, since its message alone may say little."""
    return str(exc) if isinstance(exc, PgvError) else f"{type(exc).__name__}: {exc}"


def run_video(
    video: str,
    run_dir: str,
    params: AnalysisParams,
    overlay: bool = False,
    plot: bool = False,
    on_progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Analyze one video into its run folder (redoing whatever is there): the job of a batch worker.

    Sets OpenCV to one thread and decodes in turn with the analysis (``prefetch="none"``: no decoding thread or
    process), since the batch runs one video per core: the workers (``--jobs``, one per CPU by default) are what
    use the cores, and with every core busy a decoding thread or process would only add overhead. Every failure
    (an unreadable or corrupt video, no frame, an unwritable folder, an unexpected error) is returned as a
    ``failed`` record, never raised.

    Parameters
    ----------
    video, run_dir : str
        The video file and its run folder, as seen by the process that runs the job.
    params : AnalysisParams
        The analysis parameters.
    overlay : bool
        Also write ``RUN/overlay.mp4``.
    plot : bool
        Also draw the run's figures into ``RUN/figures/``. A failure there fails the video, but its run stays
        complete (and is skipped by the next batch; ``pgv plot RUN`` draws the figures again).
    on_progress : callable, optional
        Called as ``on_progress(frames_done, frames_expected)``.

    Returns
    -------
    dict
        :meth:`RunResult.to_dict` of the outcome, status ``complete`` or ``failed`` (with ``error``), and under
        ``"figures"`` what the job computed beside the run: for a complete run of a video with a truth file beside
        it (a synthetic dive), its on-target fraction (:func:`on_target_figures`). The figure is computed here, in
        the worker, so that the batch's parent, which waits for all the workers, does not compute it for every
        video after them.

    Raises
    ------
    Interrupted, KeyboardInterrupt
        When the process is interrupted (an analysis in progress then marks its run ``interrupted``).
    """
    import cv2  # here, not at the top: the batch's parent imports this module and never analyzes

    from pgv.run import analyze_video

    cv2.setNumThreads(1)
    start = time.perf_counter()
    try:
        result = analyze_video(
            Path(video), Path(run_dir), params, force=True, overlay=overlay, on_progress=on_progress, prefetch="none"
        )
    except Interrupted:
        raise
    except Exception as exc:  # anything: one video never stops the batch
        return {**failed(video, run_dir, describe(exc), time.perf_counter() - start).to_dict(), "figures": {}}
    figures = on_target_figures(video, run_dir)
    if plot:
        try:
            from pgv.reports.figures import plot_run  # pandas and matplotlib, only for --plot

            plot_run(run_dir)
        except Exception as exc:
            result = replace(result, status=STATUS_FAILED, error=f"figures: {describe(exc)}")
    return {**result.to_dict(), "figures": figures}


def on_target_figures(video: str, run_dir: str) -> dict[str, Any]:
    """``{"on_target_fraction": f}`` of a complete run whose video has a truth file beside it; ``{}`` without one;
    ``{"on_target_error": sentence}`` when the truth file does not fit the run (the batch warns and leaves the
    column empty)."""
    from pgv.evaluation.ontarget import dive_on_target  # the truth reader and pandas: only for a dive with a truth
    from pgv.synthetic.names import truth_path_for

    if not truth_path_for(Path(video)).is_file():
        return {}
    try:
        return {"on_target_fraction": dive_on_target(run_dir, video)}
    except Exception as exc:  # a figure must not fail a complete run
        return {"on_target_error": describe(exc)}
