"""pgv's Python API for notebooks and scripts: analyze a video, read a run back (re-exported as ``pgv.analyze``,
``pgv.load_run`` and ``pgv.Run``).

Example::

    import pgv

    run = pgv.analyze("dive.mp4", "runs/dive", foas=8, rule="paper")  # the same options as pgv analyze
    run.overall[["frame", "segment", "perceptibility", "error_x_px"]]
    run.foas.groupby("foa_id").size().median()                          # track lengths, frames
    run.manifest["parameters"]["tracking"]["n_foas"]                     # 8

    again = pgv.load_run("runs/dive")                                   # any complete run folder

The method itself (arrays in, arrays out) is :mod:`pgv.perceptibility`: ``pgv.perceptibility.Camera``,
``classify_vertices``, ``leave_one_out``, ``Analyzer``, ...
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from pgv.reports.runfolder import RunData as Run
from pgv.reports.runfolder import load_run

__all__ = ["Run", "analyze", "load_run"]


def analyze(
    video: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    *,
    force: bool = False,
    overlay: bool = False,
    **options: Any,
) -> Run:
    """Analyze ``video`` into the run folder ``out`` (as ``pgv analyze``) and return the run, read back.

    Parameters
    ----------
    video : path
        The dive video.
    out : path, optional
        The run folder; default ``pgv-runs/<video stem>/``.
    force : bool
        Redo an existing run folder.
    overlay : bool
        Also write ``RUN/overlay.mp4``.
    **options
        The analysis options of ``pgv analyze``, by their names (:data:`pgv.perceptibility.params.ANALYSIS_OPTIONS`):
        ``foas``, ``rule``, ``task``, ``depth``, ``hfov``, ``focal``, ``segments`` (``"0,80,160"``, ``"0s,4s,8s"``
        or a list of frames), ``scales`` (``"1/3,1/2,1"`` or a list), ``growth``, ``stride``, ``start``, ``end``,
        ``kp``, ``kd``, ``pitch_kp``, ``pitch_kd``.

    Returns
    -------
    Run
        The manifest and the tables: ``run.foas``, ``run.overall``, ``run.removed`` (one DataFrame each over all
        segments, with a ``segment`` column), ``run.segments[k]`` per segment.

    Raises
    ------
    ValueError
        An unknown option or an invalid value.
    pgv.errors.InputError
        The video cannot be read, or the run folder cannot be written.
    """
    from pgv.perceptibility.params import AnalysisParams
    from pgv.run import analyze_video, default_run_dir

    params = AnalysisParams.from_options(**options)
    run_dir = Path(out) if out is not None else default_run_dir(Path(video))
    analyze_video(Path(video), run_dir, params, force=force, overlay=overlay)
    return load_run(run_dir)
