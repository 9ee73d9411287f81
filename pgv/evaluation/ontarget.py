"""The on-target fraction of a run whose video has a truth file beside it (design §10; the batch summary's column).

The fraction of the run's FOA rows that lie inside (or on) the target outline of their frame in the truth
(:func:`pgv.evaluation.labels.on_target`, the ``attention.on_target_fraction`` of ``pgv evaluate`` over the whole run).
"""

from __future__ import annotations

import os
from pathlib import Path

from pgv.errors import InputError
from pgv.evaluation.labels import on_target
from pgv.reports.runfolder import load_run
from pgv.synthetic.truth import read_truth, truth_path_for

__all__ = ["dive_on_target"]


def dive_on_target(run_dir: str | os.PathLike[str], video: str | os.PathLike[str]) -> float | None:
    """The on-target fraction of the run in ``run_dir``, in [0, 1]; None without a truth file beside ``video``.

    Raises
    ------
    InputError
        If the run folder or the truth file cannot be read, or the run has frames past the truth's.
    """
    truth_path = truth_path_for(Path(video))
    if not truth_path.is_file():
        return None
    truth = read_truth(truth_path)
    foas = load_run(run_dir).foas
    if len(foas) == 0:
        return None
    try:
        inside = on_target(foas["frame"].to_numpy(), foas[["x_px", "y_px"]].to_numpy(float),
                           list(truth.target_polygon_px))
    except ValueError as exc:
        raise InputError(f"{truth_path}: does not fit run {run_dir} ({exc})") from None
    return float(inside.mean())
