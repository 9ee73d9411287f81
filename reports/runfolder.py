"""A complete run folder, read back (design §8): the manifest and every segment's three tables.

:func:`load_run` is how every reader of runs (``pgv plot``, ``pgv evaluate``) opens one: it refuses a folder that
is not a complete pgv run with one :class:`pgv.errors.InputError` sentence, and returns the tables as pandas
frames (booleans as ``bool``, empty cells as NaN). :func:`read_columns` reads a few numeric columns of one table the
same way, checked alike, without pandas (whose import, ~0.25 s, a batch worker would otherwise pay for one figure).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pgv.errors import InputError, printable
from pgv.reports.manifest import MANIFEST_NAME, require_complete
from pgv.reports.tables import FOAS, OVERALL, REMOVED, SCHEMAS, Column, Schema, segment_dir_name

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["RunData", "SegmentData", "load_run", "read_columns"]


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
        """File name of the analyzed video, printable (:func:`pgv.errors.printable`)."""
        return printable(str(self.manifest["input"].get("name") or Path(self.manifest["input"]["path"]).name))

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
        import pandas as pd

        parts = []
        for k, segment in sorted(self.segments.items()):
            table = getattr(segment, name)
            parts.append(table if "segment" in table.columns else table.assign(segment=k)[["segment", *table.columns]])
        return pd.concat(parts, ignore_index=True)


def _number(manifest_path: Path, where: str, value: object, *, integer: bool = False, positive: bool = False,
            optional: bool = False) -> None:
    """Check one manifest field: a finite number (an integer if ``integer``, > 0 if ``positive``; None allowed if
    ``optional``)."""
    if value is None and optional:
        return
    if value is None:
        raise InputError(f"{manifest_path}: {where} is missing")
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (not integer or float(value).is_integer()) and (not positive or value > 0)
    if not ok:
        kind = "a positive " if positive else "a "
        raise InputError(f"{manifest_path}: {where} must be {kind}{'integer' if integer else 'number'}, "
                         f"got {value!r}")


def _check_manifest(path: Path, manifest: dict[str, Any]) -> None:
    """The manifest fields the readers of a run use, each of the right type; else one line naming the field."""
    where = path / MANIFEST_NAME
    for key in ("input", "camera"):
        if not isinstance(manifest.get(key), dict):
            raise InputError(f"{where}: {key} is missing or not an object")
    video, camera = manifest["input"], manifest["camera"]
    for key in ("width", "height"):
        _number(where, f"input.{key}", video.get(key), integer=True, positive=True)
    _number(where, "input.size_bytes", video.get("size_bytes"), integer=True, optional=True)
    for key in ("name", "path"):
        if not isinstance(video.get(key, ""), str):
            raise InputError(f"{where}: input.{key} must be a string, got {video[key]!r}")
    if not (video.get("name") or video.get("path")):
        raise InputError(f"{where}: input.name is missing")
    for key in ("cx", "cy"):
        _number(where, f"camera.{key}", camera.get(key))
    for key in ("fx", "fy"):
        _number(where, f"camera.{key}", camera.get(key), positive=True)
    for key in ("width", "height"):
        _number(where, f"camera.{key}", camera.get(key), integer=True, positive=True)
    if not isinstance(manifest.get("parameters", {}), dict):
        raise InputError(f"{where}: parameters is not an object")
    segments = manifest["segments"]
    if not isinstance(segments, list) or not segments:
        raise InputError(f"{where}: segments must be a non-empty list")
    seen: set[int] = set()
    for i, info in enumerate(segments):
        if not isinstance(info, dict):
            raise InputError(f"{where}: segments[{i}] is not an object")
        _number(where, f"segments[{i}].index", info.get("index"), integer=True, positive=True)
        if int(info["index"]) in seen:
            raise InputError(f"{where}: segments[{i}].index {info['index']} appears twice")
        seen.add(int(info["index"]))
        for key in ("mask_scale_start", "mask_scale_end"):
            _number(where, f"segments[{i}].{key}", info.get(key), positive=True)
        for key in ("first_time_s", "last_time_s", "first_frame", "last_frame"):
            _number(where, f"segments[{i}].{key}", info.get(key), optional=True)
        _number(where, f"segments[{i}].frames", info.get("frames", 0), integer=True)


#: How far from the image a pixel value may lie, in image sizes: a position or an error in pixels is within about
#: one image size of the image; beyond this it is not a value of this run (and overflows the figures' arithmetic).
_PX_REACH = 10


def _expected(column: Column, reach: float) -> str:
    """What a cell of ``column`` must be, as the error says it."""
    if column.unit == "px":
        return f"{'an integer' if column.fmt == 'd' else 'a number'} within ±{reach:g} px" + (
            "" if column.fmt == "d" else " or empty")
    return {"b": "0 or 1", "d": "an integer"}.get(column.fmt, "a number or empty")


def _read_table(path: Path, schema: Schema, image_side: float = math.inf) -> pd.DataFrame:
    """One table, every cell checked against its column's format (else one line naming the file, column and row).

    Pixel columns (unit ``px``) must lie within ``_PX_REACH`` times ``image_side`` (the larger image side) of 0.
    """
    import pandas as pd

    if not path.is_file():
        raise InputError(f"{path}: missing (the run folder is incomplete)")
    try:
        text = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: unreadable table ({exc})") from None
    missing = [c for c in schema.header if c not in text.columns]
    if missing:
        raise InputError(f"{path}: not a pgv {schema.file_name} (missing columns {', '.join(missing)})")
    table = pd.DataFrame(index=text.index)
    for column in schema.columns:
        cells = text[column.name]
        if column.fmt == "s":
            table[column.name] = cells.where(cells != "", np.nan)
            continue
        values = pd.to_numeric(cells.where(cells != "", None), errors="coerce").astype(float)
        bad = (cells != "") & ~np.isfinite(values.to_numpy())
        if column.fmt == "b":
            bad |= ~cells.isin(("0", "1"))
        elif column.fmt == "d":
            bad |= (cells == "") | (np.isfinite(values) & (values != np.round(values)))
        reach = _PX_REACH * image_side if column.unit == "px" else math.inf
        bad |= np.abs(values.fillna(0.0)) > reach
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(f"{path}: column {column.name}, row {row + 1}: {cells.iloc[row]!r} is not "
                             f"{_expected(column, reach)}")
        if column.fmt == "b":
            table[column.name] = cells == "1"
        elif column.fmt == "d":
            table[column.name] = values.astype(np.int64)
        else:
            table[column.name] = values
    return table


def load_run(run_dir: str | os.PathLike[str], *, tables: Collection[str] = ("foas", "overall", "removed")) -> RunData:
    """Read a complete run folder.

    Every field of the manifest the readers use and every cell of every table is checked first, so that a
    tampered or damaged run folder is refused with one line naming the file and the field before anything is drawn
    or measured. ``tables`` names the tables to read (``"foas"``, ``"overall"``, ``"removed"``); the others are
    left empty (their columns, no row), for a reader that needs one table only.

    Raises
    ------
    InputError
        If the folder is not a pgv run, is not complete, a table is missing or not pgv's, or a field or cell does
        not have its type.
    """
    import pandas as pd

    path = Path(run_dir)
    manifest = require_complete(path)
    _check_manifest(path, manifest)
    segments = {}
    for info in manifest["segments"]:
        k = int(info["index"])
        folder = path / segment_dir_name(k)
        side = max(float(manifest["input"]["width"]), float(manifest["input"]["height"]))
        foas, overall, removed = (
            _read_table(folder / s.file_name, s, side) if name in tables else pd.DataFrame(columns=s.header)
            for name, s in (("foas", FOAS), ("overall", OVERALL), ("removed", REMOVED))
        )
        segments[k] = SegmentData(k, info, foas, overall, removed)
    return RunData(path, manifest, segments)


def read_columns(run_dir: str | os.PathLike[str], table: str, columns: Sequence[str]) -> dict[str, NDArray[Any]]:
    """Numeric ``columns`` of ``table`` (a file name, e.g. ``"foas.csv"``) of every segment, in segment order.

    The same run and tables as :func:`load_run` reads, with its checks of the manifest, of each table's header and
    of every cell of these columns (the same sentences), by the ``csv`` module instead of pandas: for a reader that
    needs a few columns of one table, e.g. the on-target fraction a batch worker computes of the run it has just
    written. An empty table or a row with more cells than the header is an unreadable table.

    Returns
    -------
    dict of str to (rows,) ndarray
        Integer columns as int64, the others as float64 (NaN for an empty cell).

    Raises
    ------
    InputError
        As :func:`load_run`; ValueError for a table or column that is not pgv's, or a text column.
    """
    schema = next((s for s in SCHEMAS if s.file_name == table), None)
    if schema is None:
        raise ValueError(f"no pgv table {table!r}")
    by_name = {c.name: c for c in schema.columns}
    others = [name for name in columns if name not in by_name or by_name[name].fmt == "s"]
    if others:
        raise ValueError(f"{table}: {others} are not numeric columns of it ({', '.join(schema.header)})")
    wanted = [by_name[name] for name in columns]
    path = Path(run_dir)
    manifest = require_complete(path)
    _check_manifest(path, manifest)
    side = max(float(manifest["input"]["width"]), float(manifest["input"]["height"]))
    values: dict[str, list[float]] = {name: [] for name in columns}
    for info in manifest["segments"]:
        _read_cells(path / segment_dir_name(int(info["index"])) / table, schema, wanted, side, values)
    return {c.name: np.array(values[c.name], np.int64 if c.fmt in ("d", "b") else np.float64) for c in wanted}


def _read_cells(path: Path, schema: Schema, wanted: Sequence[Column], image_side: float,
                values: dict[str, list[float]]) -> None:
    """:func:`read_columns` of one table file, appended to ``values``; each cell checked as :func:`_read_table`."""
    if not path.is_file():
        raise InputError(f"{path}: missing (the run folder is incomplete)")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: unreadable table ({exc})") from None
    if not rows:
        raise InputError(f"{path}: unreadable table (no header)")
    header = rows[0]
    long = next((k for k, record in enumerate(rows[1:]) if len(record) > len(header)), None)
    if long is not None:
        raise InputError(f"{path}: unreadable table (row {long + 1} has {len(rows[long + 1])} cells, the header "
                         f"{len(header)})")
    missing = [c for c in schema.header if c not in header]
    if missing:
        raise InputError(f"{path}: not a pgv {schema.file_name} (missing columns {', '.join(missing)})")
    for column in wanted:
        k = header.index(column.name)
        reach = _PX_REACH * image_side if column.unit == "px" else math.inf
        out = values[column.name]
        for row, record in enumerate(rows[1:]):
            cell = record[k] if k < len(record) else ""
            value = _cell_value(cell, column, reach)
            if value is None:
                raise InputError(f"{path}: column {column.name}, row {row + 1}: {cell!r} is not "
                                 f"{_expected(column, reach)}")
            out.append(value)


def _cell_value(cell: str, column: Column, reach: float) -> float | None:
    """The number in one cell of a numeric column (NaN for an empty float cell), or None if the cell is not valid."""
    if column.fmt == "b":
        return {"0": 0.0, "1": 1.0}.get(cell)
    if cell == "":
        return None if column.fmt == "d" else math.nan
    try:
        value = float(cell)
    except ValueError:
        return None
    if not math.isfinite(value) or abs(value) > reach or (column.fmt == "d" and not value.is_integer()):
        return None
    return value
