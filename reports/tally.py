"""The key figures of a run, counted while its rows are written (design §8): what ``run.json`` records under
``results`` so that a batch summary reads them from the manifest alone, without reading any table.

The figures are those of :mod:`pgv.reports.keyfigures` (which reads them back from the tables for the report pages),
computed from the same formatted cells the tables receive, so both give the same numbers (``tests/test_report.py``).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

from pgv.perceptibility.policy import column_median
from pgv.reports.tables import FOAS, OVERALL, REMOVED

__all__ = ["RunTally"]

_OK = "ok"  # the status of a classified frame (pgv.perceptibility.classify.STATUS_OK)
_ID = FOAS.header.index("foa_id")
_STATUS, _OMEGA, _EX, _EY = (OVERALL.header.index(c) for c in ("status", "perceptibility", "error_x_px", "error_y_px"))


def _number(cell: str) -> float:
    return float(cell) if cell else math.nan  # an empty cell is a value that does not exist


class RunTally:
    """Counts the rows of a run as :meth:`pgv.reports.tables.SegmentTables.write_frame` formats them."""

    def __init__(self) -> None:
        self.frames = 0
        self.tracks: Counter[str] = Counter()
        self.removed_rows = 0
        self.omega_ok: list[float] = []
        self.error: list[tuple[float, float]] = []
        self.classified = 0

    def add(self, rows: dict[str, list[list[str]]]) -> None:
        """Count one frame's rows (file name -> its formatted rows)."""
        for row in rows[OVERALL.file_name]:
            self.frames += 1
            if row[_STATUS] == _OK:
                self.classified += 1
                self.omega_ok.append(_number(row[_OMEGA]))
            self.error.append((_number(row[_EX]), _number(row[_EY])))
        self.tracks.update(row[_ID] for row in rows[FOAS.file_name])
        self.removed_rows += len(rows[REMOVED.file_name])

    def figures(self) -> dict[str, Any]:
        """The key figures (:class:`pgv.reports.keyfigures.KeyFigures` fields), JSON-ready (None for NaN)."""
        lengths = np.array(list(self.tracks.values()), dtype=np.int64)
        ex, ey = (np.array(v, dtype=float) for v in zip(*self.error, strict=True)) if self.error else (np.empty(0),) * 2
        error = np.hypot(ex, ey)
        finite = error[np.isfinite(error)]
        omega = np.array(self.omega_ok, dtype=float)
        omega = omega[np.isfinite(omega)]
        values = {
            "frames": self.frames,
            "frames_classified": self.classified,
            "foa_rows": int(lengths.sum()),
            "tracks": int(lengths.size),
            "median_track_length": float(column_median(lengths)) if lengths.size else math.nan,
            "max_track_length": int(lengths.max()) if lengths.size else 0,
            "removed_rows": self.removed_rows,
            "median_perceptibility": float(column_median(omega)) if omega.size else math.nan,
            "median_abs_servo_error_px": float(column_median(finite)) if finite.size else math.nan,
            "max_abs_servo_error_px": float(finite.max()) if finite.size else math.nan,
        }
        return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in values.items()}
