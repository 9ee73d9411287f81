"""The on-target fraction of a run whose video has a truth file beside it (design §10; the batch summary's column).

The fraction of the run's FOA rows that lie inside (or on) the target outline of their frame in the truth
(:func:`pgv.evaluation.labels.on_target`, the ``attention.on_target_fraction`` of ``pgv evaluate`` over the whole run).

A batch rerun over complete runs must not read every run's tables and truth again (it only reads manifests):
:func:`cached_on_target` keeps each fraction with the size and modification time of the run's manifest and of the
truth file it came from, and computes it again only when one of them changed. Nothing heavy is imported until then.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from pgv.errors import InputError
from pgv.reports.layout import MANIFEST_NAME
from pgv.synthetic.names import truth_path_for

__all__ = ["cached_on_target", "dive_on_target", "remember_on_target"]


def _stamp(path: Path) -> list[int]:
    stat = path.stat()
    return [stat.st_size, stat.st_mtime_ns]


def _key(run_dir: str | os.PathLike[str], truth_path: Path) -> dict[str, list[int]]:
    """What a cache entry is valid for: the size and modification time of the run's manifest and of the truth.

    Raises
    ------
    OSError
        If either cannot be stamped.
    """
    return {"manifest": _stamp(Path(run_dir) / MANIFEST_NAME), "truth": _stamp(truth_path)}


def cached_on_target(
    cache: dict[str, Any], run_dir: str | os.PathLike[str], video: str | os.PathLike[str]
) -> float | None:
    """:func:`dive_on_target`, taken from ``cache`` (run folder -> entry, updated in place) while still valid.

    An entry holds the fraction and the size and modification time of ``RUN/run.json`` and of the truth file; a
    rerun that changed neither reads no table.
    """
    truth_path = truth_path_for(Path(video))
    if not truth_path.is_file():
        return None
    try:
        key = _key(run_dir, truth_path)
    except OSError:
        return dive_on_target(run_dir, video)
    entry = cache.get(str(run_dir))
    if isinstance(entry, dict) and {k: entry.get(k) for k in key} == key and "fraction" in entry:
        return entry["fraction"]
    fraction = dive_on_target(run_dir, video)
    cache[str(run_dir)] = {**key, "fraction": fraction}
    return fraction


def remember_on_target(
    cache: dict[str, Any], run_dir: str | os.PathLike[str], video: str | os.PathLike[str], fraction: float | None
) -> None:
    """Put a fraction computed elsewhere (by the batch worker that made the run, right after it) in ``cache``, with
    the stamps :func:`cached_on_target` checks; nothing if the manifest or the truth file cannot be stamped."""
    try:
        key = _key(run_dir, truth_path_for(Path(video)))
    except OSError:
        return
    cache[str(run_dir)] = {**key, "fraction": fraction}


def dive_on_target(run_dir: str | os.PathLike[str], video: str | os.PathLike[str]) -> float | None:
    """The on-target fraction of the run in ``run_dir``, in [0, 1]; None without a truth file beside ``video``.

    Raises
    ------
    InputError
        If the run folder or the truth file cannot be read, or the run has frames past the truth's.
    """
    import numpy as np

    from pgv.evaluation.labels import on_target
    from pgv.reports.runfolder import read_columns
    from pgv.synthetic.truth import read_truth

    truth_path = truth_path_for(Path(video))
    if not truth_path.is_file():
        return None
    truth = read_truth(truth_path)
    foas = read_columns(run_dir, "foas.csv", ("frame", "x_px", "y_px"))  # no pandas: ~0.25 s a batch worker spares
    if len(foas["frame"]) == 0:
        return None
    try:
        inside = on_target(foas["frame"], np.column_stack([foas["x_px"], foas["y_px"]]),
                           list(truth.target_polygon_px))
    except ValueError as exc:
        raise InputError(f"{truth_path}: does not fit run {run_dir} ({exc})") from None
    return float(inside.mean())
