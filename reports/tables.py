"""The per-segment CSV tables of a run folder: the one place that owns their schemas (design §8).

Each column is declared once, here: its name, unit, meaning, number format and where its value comes from in a
:class:`pgv.perceptibility.pipeline.FrameResult`. The header, every row and the README's column tables are made from
these declarations (``tests/test_readme.py`` checks the README against them).

Each table is RFC-4180 CSV (comma separated, CRLF line ends, one header row, no preamble). Frames are 0-based;
``time_s`` comes from the stream's timestamps. Coordinates are pixels, origin top-left, x right, y down.
Booleans are written ``0``/``1``; a value that does not exist (a threshold on a frame that could not be
classified) is an empty field. Floats use fixed formats so that the same input and parameters give
byte-identical files.

:class:`SegmentTables` streams rows to temporary files while a segment runs and renames them onto their
final names only in :meth:`SegmentTables.commit`, so a reader never sees a half-written table.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pgv.perceptibility.pipeline import FrameResult

from pgv.atomic import temporary_beside
from pgv.errors import printable
from pgv.reports.layout import segment_dir_name

__all__ = [
    "BATCH_SUMMARY",
    "FOAS",
    "OVERALL",
    "REMOVED",
    "SCHEMAS",
    "Column",
    "Schema",
    "SegmentTables",
    "format_value",
    "segment_dir_name",
    "text_cell",
]


@dataclass(frozen=True)
class Column:
    """One CSV column: its name, unit, meaning, number format and value.

    Attributes
    ----------
    name, unit, description : str
    fmt : str
        ``"d"`` integer, ``"b"`` 0/1, ``"s"`` text, or a float format spec.
    value : callable, optional
        ``value(result)`` for a :class:`~pgv.perceptibility.pipeline.FrameResult`: the column's value at that frame
        (a scalar), or for a per-FOA table either a scalar (the same on every row) or an ``(n,)`` array over the FOAs.
        ``None`` for tables not made from frame results (the batch summary).
    """

    name: str
    unit: str
    description: str
    fmt: str = ".6f"
    value: Callable[[FrameResult], Any] | None = None


@dataclass(frozen=True)
class Schema:
    """A table's file name and ordered columns, and which rows a frame gives it.

    ``rows`` is ``"frame"`` (one row per frame), ``"foas"`` (one per FOA) or ``"removed"`` (one per removed FOA).
    """

    file_name: str
    description: str
    columns: tuple[Column, ...]
    rows: str = "frame"

    @property
    def header(self) -> list[str]:
        """Column names in file order."""
        return [c.name for c in self.columns]

    def markdown(self) -> str:
        """The table's columns as the README documents them: a Markdown table of column, unit and meaning."""
        lines = ["| column | unit | meaning |", "|---|---|---|"]
        lines += [f"| `{c.name}` | {c.unit} | {c.description} |" for c in self.columns]
        return "\n".join(lines) + "\n"

    def frame_rows(self, result: FrameResult) -> list[list[str]]:
        """The formatted cells of the rows that frame ``result`` gives this table."""
        values = [c.value(result) for c in self.columns]  # type: ignore[misc]
        if self.rows == "frame":
            return [[format_value(v, c.fmt) for v, c in zip(values, self.columns, strict=True)]]
        chosen = slice(None) if self.rows == "foas" else result.removed.nonzero()[0]
        n = result.n_foas if self.rows == "foas" else len(chosen)
        if n == 0:
            return []
        cells = [
            format_cells(v[chosen], c.fmt) if hasattr(v, "__len__") and not isinstance(v, str)
            else [format_value(v, c.fmt)] * n
            for v, c in zip(values, self.columns, strict=True)
        ]
        return [list(row) for row in zip(*cells, strict=True)]


def _field(name: str) -> Callable[[FrameResult], Any]:
    return lambda r: getattr(r, name)


def _x(r: FrameResult) -> Any:
    return r.xy[:, 0]


def _y(r: FrameResult) -> Any:
    return r.xy[:, 1]


def _mask(k: int) -> Callable[[FrameResult], Any]:
    return lambda r: r.mask_box[k]


_FRAME = Column("frame", "-", "frame index in the video, 0-based", "d", _field("frame"))
_TIME = Column("time_s", "s", "presentation time of the frame from the stream's timestamps", ".6f", _field("time_s"))
_ID = Column("foa_id", "-", "FOA identity, stable while the FOA is matched; never reused within a run", "d",
             _field("ids"))
_X = Column("x_px", "px", "FOA x in full-image pixels (origin top-left, x right)", ".3f", _x)
_Y = Column("y_px", "px", "FOA y in full-image pixels (origin top-left, y down)", ".3f", _y)
_THRESH = Column(
    "threshold", "px^m", "Section IV-A step 3 threshold: mean of the vertices' perceptibility_without", ".9g",
    _field("threshold"),
)

FOAS = Schema(
    "foas.csv",
    "one row per FOA per analyzed frame",
    (
        _FRAME,
        _TIME,
        _ID,
        _X,
        _Y,
        Column("saliency", "-", "mean saliency of the FOA's superpixel, in [0, 1]", ".6f", _field("saliency")),
        Column("perceptibility", "px^m", "individual motion perceptibility of the FOA (its own 2 x m block)", ".9g",
               _field("perceptibility")),
        Column("is_vertex", "bool", "1 if the FOA is a vertex of the convex hull of the FOAs", "b",
               _field("is_vertex")),
        Column("removed", "bool",
               "1 if this FOA was removed at this frame (flagged by the rule, removed by the removal policy)", "b",
               _field("removed")),
        Column("is_new", "bool", "1 if the FOA was created (initialized or replaced) at this frame", "b",
               _field("is_new")),
        Column("perceptibility_without", "px^m", "overall perceptibility without this FOA (vertices only)", ".9g",
               _field("perceptibility_without")),
    ),
    rows="foas",
)

OVERALL = Schema(
    "overall.csv",
    "one row per analyzed frame",
    (
        _FRAME,
        _TIME,
        Column("segment", "-", "segment number, 1-based", "d", _field("segment")),
        Column("mask_scale", "-", "side of the square attention mask as a fraction of the image side", ".6f",
               _field("mask_scale")),
        Column("n_foas", "-", "number of FOAs classified at this frame", "d", _field("n_foas")),
        Column("n_vertices", "-", "number of convex-hull vertices", "d", lambda r: r.is_vertex.sum()),
        Column("perceptibility", "px^m", "overall motion perceptibility of all FOAs (all rows stacked)", ".9g",
               _field("overall")),
        _THRESH,
        Column("n_removed", "-", "number of vertices removed (flagged by the rule and removed by the removal policy)",
               "d",
               lambda r: r.removed.sum()),
        Column("hull_cx_px", "px", "x of the convex-hull centroid (mean of the FOAs when degenerate)", ".3f",
               lambda r: r.hull_centre[0]),
        Column("hull_cy_px", "px", "y of the convex-hull centroid (mean of the FOAs when degenerate)", ".3f",
               lambda r: r.hull_centre[1]),
        Column("error_x_px", "px", "servo error hull_cx - cx (positive: hull centre right of the image centre)", ".3f",
               lambda r: r.error_px[0]),
        Column("error_y_px", "px", "servo error hull_cy - cy (positive: hull centre below the image centre)", ".3f",
               lambda r: r.error_px[1]),
        Column("yaw_rate_cmd", "rad/s", "PD yaw-rate command; positive turns the camera right (towards +x)", ".6f",
               _field("yaw_rate")),
        Column("status", "-", "ok, or why the frame could not be classified", "s", _field("status")),
        Column("error_x_deg", "deg", "servo error as an angle, atan(error_x_px / fx)", ".4f",
               lambda r: r.error_deg[0]),
        Column("error_y_deg", "deg", "servo error as an angle, atan(error_y_px / fy)", ".4f",
               lambda r: r.error_deg[1]),
        Column("pitch_rate_cmd", "rad/s", "PD pitch-rate command (omega_x); positive turns the camera up (towards -y)",
               ".6f", _field("pitch_rate")),
        Column("n_lost", "-", "FOAs lost by the tracker at this frame (no candidate within the gate)", "d",
               _field("n_lost")),
        Column("n_new", "-", "FOAs created at this frame (initialization or replacement)", "d", _field("n_new")),
        Column("n_candidates", "-", "superpixel candidates found in the mask", "d", _field("n_candidates")),
        Column("mask_x0_px", "px", "left edge of the attention mask", ".1f", _mask(0)),
        Column("mask_y0_px", "px", "top edge of the attention mask", ".1f", _mask(1)),
        Column("mask_x1_px", "px", "right edge of the attention mask (exclusive)", ".1f", _mask(2)),
        Column("mask_y1_px", "px", "bottom edge of the attention mask (exclusive)", ".1f", _mask(3)),
        Column("most_relevant_x_px", "px", "x of the most relevant point (top-saliency candidate)", ".3f",
               lambda r: r.most_relevant[0]),
        Column("most_relevant_y_px", "px", "y of the most relevant point (top-saliency candidate)", ".3f",
               lambda r: r.most_relevant[1]),
    ),
)

REMOVED = Schema(
    "removed.csv",
    "one row per removed hull vertex per frame",
    (
        _FRAME,
        _TIME,
        _ID,
        _X,
        _Y,
        Column("perceptibility", "px^m", "individual perceptibility of the removed vertex", ".9g",
               _field("perceptibility")),
        Column("perceptibility_without", "px^m", "overall perceptibility of the FOAs without this vertex", ".9g",
               _field("perceptibility_without")),
        _THRESH,
    ),
    rows="removed",
)

SCHEMAS: tuple[Schema, ...] = (FOAS, OVERALL, REMOVED)


#: First characters that make a spreadsheet read a cell as a formula (=1+1, +cmd, -2+3, @SUM; tab and CR too).
_FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def text_cell(text: str) -> str:
    """A text cell as pgv writes it: valid UTF-8 (:func:`pgv.errors.printable`) and never read as a formula by a
    spreadsheet: a cell that begins like one gets a leading ``'`` (the OWASP advice against CSV injection), which
    spreadsheets show as text and hide.
    """
    text = printable(text)
    return "'" + text if text.startswith(_FORMULA_STARTS) else text


def format_value(value: object, fmt: str) -> str:
    """Format one cell: ints, 0/1 booleans, strings, and floats with an empty field for NaN/None."""
    if value is None:
        return ""
    if fmt == "s":
        return text_cell(str(value))
    if fmt == "b":
        return "1" if value else "0"
    if fmt == "d":
        return str(int(value))  # type: ignore[call-overload]
    return _float_text(float(value), fmt)  # type: ignore[arg-type]


def _float_text(x: float, fmt: str) -> str:
    """A float cell: empty for NaN and infinities, and no minus sign on a value that rounds to zero."""
    if not math.isfinite(x):
        return ""
    text = format(x, fmt)
    return "0" + text[2:] if text.startswith("-0") and float(text) == 0.0 else text


def format_cells(values: Any, fmt: str) -> list[str]:
    """:func:`format_value` of each element of a 1-D array (the same strings), one column of a per-FOA table.

    A column at a time: the per-cell function call and conversions cost more than the formatting itself.
    """
    items = values.tolist() if hasattr(values, "tolist") else list(values)
    if fmt in ("s", "b", "d"):
        return [format_value(v, fmt) for v in items]
    cells = []
    for v in items:
        if v is None:
            cells.append("")
            continue
        text = format(v if type(v) is float else float(v), fmt)
        # _float_text's two exceptions, found by the first character: "nan", "inf", "-inf"; a "-0..." that is zero.
        first = text[0]
        if first == "n" or first == "i" or (first == "-" and text[1] == "i"):
            text = ""
        elif first == "-" and text[1] == "0" and float(text) == 0.0:
            text = "0" + text[2:]
        cells.append(text)
    return cells


class SegmentTables:
    """Streams the three tables of one segment to temporary files; :meth:`commit` gives them their names.

    Writing a run's tables takes three steps, so that a run is either complete with every table verified or has
    no table under a final name: :meth:`write` streams rows to a temporary file per table (a name unique to this
    process, ``.foas.csv.XXXX.tmp``); :meth:`close` flushes, fsyncs and closes them, reporting any error of those
    calls (a full disk shows up there, not only in ``write``) and checking that each file holds every byte written;
    :meth:`commit` renames them onto their final names. :meth:`abort` undoes whichever steps were done.

    Parameters
    ----------
    segment_dir : path
        ``RUN/segment_<k>``; created if missing.
    """

    def __init__(self, segment_dir: str | os.PathLike[str]) -> None:
        self.directory = Path(segment_dir)
        self.directory.mkdir(parents=True, exist_ok=True)
        self._files: dict[str, IO[str]] = {}
        self._writers: dict[str, object] = {}
        self._tmp: dict[str, Path] = {}
        self._sizes: dict[str, int] = {}
        self._committed: list[str] = []
        self.rows: dict[str, int] = {}
        try:
            for schema in SCHEMAS:
                fd, tmp = temporary_beside(self.directory / schema.file_name)
                self._tmp[schema.file_name] = tmp  # recorded before any other call: abort removes it
                fh = open(fd, "w", encoding="utf-8", newline="")
                self._files[schema.file_name] = fh
                writer = csv.writer(fh, lineterminator="\r\n")
                writer.writerow(schema.header)
                self._writers[schema.file_name] = writer
                self.rows[schema.file_name] = 0
        except BaseException:
            self.abort()
            raise

    def write(self, schema: Schema, rows: Sequence[Mapping[str, object]]) -> None:
        """Append rows (mappings from column name to value) to ``schema``'s table."""
        cols = schema.columns
        self._append(schema, [[format_value(row[c.name], c.fmt) for c in cols] for row in rows])

    def write_frame(self, result: FrameResult) -> dict[str, list[list[str]]]:
        """Append the rows of one analyzed frame to the three tables; returns them, formatted, per file name."""
        written = {}
        for schema in SCHEMAS:
            rows = schema.frame_rows(result)
            self._append(schema, rows)
            written[schema.file_name] = rows
        return written

    def _append(self, schema: Schema, cells: list[list[str]]) -> None:
        self._writers[schema.file_name].writerows(cells)  # type: ignore[attr-defined]
        self.rows[schema.file_name] += len(cells)

    def close(self) -> None:
        """Flush, fsync and close every temporary table, and check its size on disk.

        Raises
        ------
        OSError
            From the flush, fsync or close (a full disk, a lost mount), or when a file on disk is shorter than
            what was written to it.
        """
        for name, fh in list(self._files.items()):
            fh.flush()
            written = fh.tell()
            os.fsync(fh.fileno())
            on_disk = os.fstat(fh.fileno()).st_size
            del self._files[name]
            fh.close()
            if on_disk != written:
                raise OSError(errno.EIO, f"{name}: {on_disk} bytes on disk of {written} written")
            self._sizes[name] = written

    def commit(self) -> None:
        """Close the tables if still open (:meth:`close`) and rename every table onto its final name.

        Raises
        ------
        OSError
            As :meth:`close`, or when a renamed table does not have the size written.
        """
        self.close()
        for name, size in self._sizes.items():
            final = self.directory / name
            os.replace(self._tmp.pop(name), final)
            self._committed.append(name)
            if final.stat().st_size != size:
                raise OSError(errno.EIO, f"{final}: {final.stat().st_size} bytes of {size} written")
        self._sizes.clear()

    def abort(self) -> None:
        """Delete the temporary files, and the tables already committed: nothing is left under a final name.

        For a run that fails or is interrupted, also after some or all of its tables were renamed into place (the
        final manifest could not be written).
        """
        for fh in self._files.values():
            with contextlib.suppress(OSError):  # closing flushes, which fails again on a full disk
                fh.close()
        for tmp in self._tmp.values():
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        for name in self._committed:
            with contextlib.suppress(FileNotFoundError):
                (self.directory / name).unlink()
        self._files.clear()
        self._tmp.clear()
        self._sizes.clear()
        self._committed.clear()


BATCH_SUMMARY = Schema(
    "batch_summary.csv",
    "one row per video of a pgv batch, in the order the videos were found (written to the batch's output folder)",
    (
        Column("video", "-", "path of the video relative to its archive (or its list file's folder)", "s"),
        Column("status", "-", "complete, skipped (already complete), failed or interrupted", "s"),
        Column("frames", "-", "frames analyzed (for a skipped video, by the run that completed it)", "d"),
        Column("seconds", "s", "wall time spent on the video in this batch (0 when skipped)", ".3f"),
        Column("error", "-", "why the video failed or was not finished; empty otherwise", "s"),
        Column("run_dir", "-", "the video's run folder, relative to the batch's output folder", "s"),
        Column("frames_classified", "-", "analyzed frames whose status is ok (empty unless the run is complete)", "d"),
        Column("median_track_length", "frames", "median number of analyzed frames per FOA id", ".1f"),
        Column("removed_rows", "-", "hull vertices removed by the rule, rows of removed.csv over all segments", "d"),
        Column("median_abs_servo_error_px", "px", "median length of the servo error (error_x_px, error_y_px)", ".3f"),
        Column("on_target_fraction", "-", "fraction of FOA rows inside the target outline of the truth file beside "
               "the video (DIVE.truth.json); empty without one", ".4f"),
    ),
)
