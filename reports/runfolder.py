"""A complete run folder, read back (design §8): the manifest and every segment's three tables.

:func:`load_run` is how every reader of runs (``pgv plot``, ``pgv evaluate``) opens one: it refuses a folder that
is not a complete pgv run with one :class:`pgv.errors.InputError` sentence, and returns the tables as pandas
frames (booleans as ``bool``, empty cells as NaN).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from pgv.errors import InputError
from pgv.reports.manifest import require_complete
from pgv.reports.tables import FOAS, OVERALL, REMOVED, Schema, segment_dir_name

__all__ = ["RunData", "SegmentData", "load_run"]


@dataclass(frozen=True)
class SegmentData:
    """One segment of a run: its manifest entry and its three tables (design §8)."""

    index: int
    info: dict[str, Any]
    foas: pd.DataFrame
    overall: pd.DataFrame
    removed: pd.DataFrame


@dataclass(frozen=True)
class RunData:
    """A complete run folder, read: the manifest and every segment's tables."""

    path: Path
    manifest: dict[str, Any]
    segments: dict[int, SegmentData]

    @property
    def video_name(self) -> str:
        """File name of the analyzed video."""
        return str(self.manifest["input"].get("name") or Path(self.manifest["input"]["path"]).name)

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) of the video in pixels."""
        return int(self.manifest["input"]["width"]), int(self.manifest["input"]["height"])

    @property
    def image_centre(self) -> tuple[float, float]:
        """Principal point (cx, cy) in pixels."""
        camera = self.manifest["camera"]
        return float(camera["cx"]), float(camera["cy"])

    @property
    def foas(self) -> pd.DataFrame:
        """``foas.csv`` of every segment, one frame with a ``segment`` column (first), in segment order."""
        return self._table("foas")

    @property
    def overall(self) -> pd.DataFrame:
        """``overall.csv`` of every segment in one frame (the table has its own ``segment`` column)."""
        return self._table("overall")

    @property
    def removed(self) -> pd.DataFrame:
        """``removed.csv`` of every segment, one frame with a ``segment`` column (first), in segment order."""
        return self._table("removed")

    def _table(self, name: str) -> pd.DataFrame:
        parts = []
        for k, segment in sorted(self.segments.items()):
            table = getattr(segment, name)
            parts.append(table if "segment" in table.columns else table.assign(segment=k)[["segment", *table.columns]])
        return pd.concat(parts, ignore_index=True)


def _read_table(path: Path, schema: Schema) -> pd.DataFrame:
    if not path.is_file():
        raise InputError(f"{path}: missing (the run folder is incomplete)")
    try:
        table = pd.read_csv(path, dtype={"status": str}, keep_default_na=False, na_values=[""])
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: unreadable table ({exc})") from None
    missing = [c for c in schema.header if c not in table.columns]
    if missing:
        raise InputError(f"{path}: not a pgv {schema.file_name} (missing columns {', '.join(missing)})")
    for column in schema.columns:
        if column.fmt == "b":
            table[column.name] = table[column.name].astype(bool)
    return table


def load_run(run_dir: str | os.PathLike[str]) -> RunData:
    """Read a complete run folder.

    Raises
    ------
    InputError
        If the folder is not a pgv run, is not complete, or a table is missing or not pgv's.
    """
    path = Path(run_dir)
    manifest = require_complete(path)
    for key in ("input", "camera"):
        if not isinstance(manifest.get(key), dict):
            raise InputError(f"{path}: not a pgv manifest (no {key!r})")
    segments = {}
    for info in manifest["segments"]:
        k = int(info["index"])
        folder = path / segment_dir_name(k)
        foas, overall, removed = (_read_table(folder / s.file_name, s) for s in (FOAS, OVERALL, REMOVED))
        segments[k] = SegmentData(k, info, foas, overall, removed)
    if not segments:
        raise InputError(f"{path}: the run has no segments")
    return RunData(path, manifest, segments)
