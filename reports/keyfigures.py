"""The key figures of a run and of each of its segments (design §9): what a report page and a batch summary show.

All come from the run folder's tables (:mod:`pgv.reports.tables`):

* ``frames``: analyzed frames (rows of ``overall.csv``); ``frames_classified``: those whose status is ``ok``;
* ``foa_rows``: FOA rows; ``tracks``: distinct FOA ids; ``median_track_length`` / ``max_track_length``: rows per
  FOA id, in analyzed frames (over the whole run a FOA that lives on into the next segment is one track);
* ``removed_rows``: rows of ``removed.csv`` (vertices removed by the rule);
* ``median_perceptibility``: median overall perceptibility ω over the classified frames (in the run's unit);
* ``median_abs_servo_error_px`` / ``max_abs_servo_error_px``: the servo error's length
  ``sqrt(error_x² + error_y²)`` in pixels over the frames where it exists (median and maximum).

A value that does not exist (no classified frame, no FOA) is NaN.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd

from pgv.reports.runfolder import RunData

__all__ = ["KeyFigures", "run_figures", "segment_figures"]

_OK = "ok"  # the status of a classified frame (pgv.perceptibility.classify.STATUS_OK)


@dataclass(frozen=True)
class KeyFigures:
    """The key figures of a run or a segment (see the module's notes for each definition)."""

    frames: int
    frames_classified: int
    foa_rows: int
    tracks: int
    median_track_length: float
    max_track_length: int
    removed_rows: int
    median_perceptibility: float
    median_abs_servo_error_px: float
    max_abs_servo_error_px: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict, NaN as None (for JSON)."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}


def _median(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else math.nan


def _figures(foas: pd.DataFrame, overall: pd.DataFrame, removed: pd.DataFrame) -> KeyFigures:
    ok = (overall["status"] == _OK).to_numpy()
    lengths = foas["foa_id"].value_counts().to_numpy() if len(foas) else np.empty(0, int)
    error = np.hypot(overall["error_x_px"].to_numpy(float), overall["error_y_px"].to_numpy(float))
    finite = error[np.isfinite(error)]
    return KeyFigures(
        frames=len(overall),
        frames_classified=int(ok.sum()),
        foa_rows=len(foas),
        tracks=int(lengths.size),
        median_track_length=float(np.median(lengths)) if lengths.size else math.nan,
        max_track_length=int(lengths.max()) if lengths.size else 0,
        removed_rows=len(removed),
        median_perceptibility=_median(overall["perceptibility"].to_numpy(float)[ok]),
        median_abs_servo_error_px=_median(error),
        max_abs_servo_error_px=float(finite.max()) if finite.size else math.nan,
    )


def segment_figures(run: RunData) -> dict[int, KeyFigures]:
    """The key figures of every segment of ``run``, by 1-based segment number."""
    return {k: _figures(s.foas, s.overall, s.removed) for k, s in run.segments.items()}


def run_figures(run: RunData) -> KeyFigures:
    """The key figures of the whole run (all segments' rows together)."""
    return _figures(run.foas, run.overall, run.removed)
