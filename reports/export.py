"""Exports of a run's FOA tracks and tables to formats other tools read (design §9): VIAME CSV, MOTChallenge, Parquet.

Every FOA is a track: its id is the track id, one detection per analyzed frame in which the FOA exists.

VIAME CSV (what VIAME and its annotator DIVE import; "Detection File Formats" in the VIAME manual, and DIVE's
"Data Formats" page and its ``viame.py`` serializer). Two ``#`` comment lines (the column legend, then
``# metadata`` with ``fps``), then one row per detection, grouped by track and ordered by frame:

1. track id (``foa_id``); 2. video identifier: the frame's time stamp ``HH:MM:SS.ffffff`` (as DIVE writes for a
video); 3. frame, 0-based; 4-7. box ``TL_x, TL_y, BR_x, BR_y`` in pixels; 8. confidence: the FOA's saliency in
[0, 1]; 9. target length: ``-1`` (none); 10-11. one species/confidence pair, ``foa`` and the saliency; then
``(kp) head X Y``, the FOA's point (DIVE reads the keypoints named ``head`` and ``tail``), and ``(atr) NAME VALUE``
attributes: ``saliency``, ``perceptibility``, ``perceptibility_without`` (vertices only), ``is_vertex``,
``removed`` (``true`` on the frames where the classification removed the FOA), ``is_new`` and ``segment``.

MOTChallenge (Milan et al. 2016, "MOT16: a benchmark for multi-object tracking", arXiv:1603.00831; the
``mot15-2D`` layout that py-motmetrics' ``loadtxt`` and TrackEval read): comma-separated, no header, one row per
detection ``frame, id, bb_left, bb_top, bb_width, bb_height, conf, x, y, z`` with 1-based frames (video frame + 1),
1-based pixel coordinates (the benchmark's MATLAB convention: pgv's pixel ``x`` is MOT's ``x + 1``; py-motmetrics
subtracts the 1 when it reads the file), ``conf`` the saliency and ``x, y, z = -1`` (a 2-D result). The columns
MOT has no place for go to a sidecar CSV keyed by the same ``frame, id``.

Parquet: one file per table (``foas``, ``overall``, ``removed``) holding every segment's rows, with a ``segment``
column; each column's unit and meaning from :mod:`pgv.reports.tables` are in its Arrow field metadata.

The box of a FOA is the nominal size of its superpixel: a square of side ``S = sqrt(mask area / n_segments)``, the
SLIC grid step of that frame's attention mask (Achanta et al. 2012), centred on the FOA and clipped to the image;
``box_px`` replaces it with a fixed side. Same run, same options: byte-identical files.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from pgv._version import __version__
from pgv.atomic import atomic_path, write_text_atomic
from pgv.errors import InputError, UsageError
from pgv.perceptibility.params import SuperpixelParams
from pgv.reports.layout import EXPORT_FORMATS, MOT_NAME, MOT_SIDECAR_NAME, PARQUET_DIR, VIAME_NAME
from pgv.reports.runfolder import RunData, load_run
from pgv.reports.tables import FOAS, OVERALL, REMOVED, Column, Schema, format_value

__all__ = ["FORMATS", "export_run", "foa_boxes", "mot_rows", "viame_rows", "write_mot", "write_parquet",
           "write_viame"]

#: Export formats, as ``pgv export --format`` names them.
FORMATS = EXPORT_FORMATS

#: The two comment lines that open a VIAME CSV: the column legend (as VIAME's and DIVE's writers spell it).
VIAME_LEGEND = (
    "# 1: Detection or Track-id", "2: Video or Image Identifier", "3: Unique Frame Identifier",
    "4-7: Img-bbox(TL_x", "TL_y", "BR_x", "BR_y)", "8: Detection or Length Confidence",
    "9: Target Length (0 or -1 if invalid)", "10-11+: Repeated Species", "Confidence Pairs or Attributes",
)
#: The species name of every FOA detection.
VIAME_SPECIES = "foa"
#: Columns of the MOT sidecar, after MOT's own ``frame`` and ``id``.
MOT_SIDECAR = Schema(
    MOT_SIDECAR_NAME,
    "what a MOTChallenge row has no place for, one row per row of the MOT file",
    (
        Column("frame", "-", "MOT frame number: the video frame + 1", "d"),
        Column("id", "-", "MOT identity: the FOA id", "d"),
        Column("video_frame", "-", "frame index in the video, 0-based", "d"),
        Column("segment", "-", "segment number, 1-based", "d"),
        *(c for c in FOAS.columns if c.name not in ("frame", "foa_id")),
    ),
)


def _timestamp(seconds: float) -> str:
    """``HH:MM:SS.ffffff`` of a time in seconds (DIVE's video time stamps)."""
    micros = round(seconds * 1e6)
    hours, rest = divmod(micros, 3_600_000_000)
    minutes, rest = divmod(rest, 60_000_000)
    secs, micros = divmod(rest, 1_000_000)
    return f"{hours:02d}:{minutes:02d}:{secs:02d}.{micros:06d}"


def _foa_table(run: RunData) -> pd.DataFrame:
    """Every segment's FOA rows with ``segment`` and the frame's mask box, ordered by frame and FOA id."""
    parts = []
    for k, seg in run.segments.items():
        masks = seg.overall[["frame", "mask_x0_px", "mask_y0_px", "mask_x1_px", "mask_y1_px"]]
        parts.append(seg.foas.assign(segment=k).merge(masks, on="frame", how="left", validate="many_to_one"))
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    return table.sort_values(["frame", "foa_id"], kind="stable", ignore_index=True)


def foa_boxes(run: RunData, table: pd.DataFrame, box_px: float | None = None) -> np.ndarray:
    """Boxes ``(N, 4)`` ``x0, y0, x1, y1`` in pixels of the FOA rows of ``table`` (see the module's notes).

    Parameters
    ----------
    run : RunData
        The run (its image size and superpixel count).
    table : DataFrame
        FOA rows with ``x_px, y_px`` and the frame's ``mask_*_px`` columns (from ``_foa_table``).
    box_px : float, optional
        A fixed box side in pixels; default the SLIC grid step of each frame's mask.
    """
    width, height = run.image_size
    if box_px is None:
        superpixels = (run.manifest.get("parameters") or {}).get("superpixels") or {}
        n_segments = int(superpixels.get("n_segments", SuperpixelParams().n_segments))
        area = (table["mask_x1_px"] - table["mask_x0_px"]) * (table["mask_y1_px"] - table["mask_y0_px"])
        side = np.sqrt(np.maximum(area.to_numpy(float), 1.0) / n_segments)
    else:
        side = np.full(len(table), float(box_px))
    x, y = table["x_px"].to_numpy(float), table["y_px"].to_numpy(float)
    half = side / 2.0
    return np.column_stack([
        np.clip(x - half, 0, width - 1), np.clip(y - half, 0, height - 1),
        np.clip(x + half, 0, width - 1), np.clip(y + half, 0, height - 1),
    ])


def _flag(value: object) -> str:
    return "true" if bool(value) else "false"


def viame_rows(run: RunData, box_px: float | None = None) -> list[list[str]]:
    """The VIAME CSV rows of ``run`` (the two comment lines first), as lists of fields."""
    table = _foa_table(run)
    boxes = foa_boxes(run, table, box_px)
    order = np.lexsort((table["frame"].to_numpy(), table["foa_id"].to_numpy()))  # by track, then frame
    rows: list[list[str]] = [list(VIAME_LEGEND), ["# metadata", f"fps: {run.manifest['input']['fps']:g}",
                                                  f"exported_by: pgv {__version__}"]]
    for i in order:
        r = table.iloc[int(i)]
        saliency = format_value(r["saliency"], ".6f")
        row = [
            str(int(r["foa_id"])), _timestamp(float(r["time_s"])), str(int(r["frame"])),
            *(format_value(v, ".2f") for v in boxes[i]), saliency, "-1", VIAME_SPECIES, saliency,
            f"(kp) head {format_value(r['x_px'], '.3f')} {format_value(r['y_px'], '.3f')}",
            f"(atr) saliency {saliency}",
            f"(atr) perceptibility {format_value(r['perceptibility'], '.9g')}",
        ]
        if not math.isnan(float(r["perceptibility_without"])):
            row.append(f"(atr) perceptibility_without {format_value(r['perceptibility_without'], '.9g')}")
        row += [f"(atr) is_vertex {_flag(r['is_vertex'])}", f"(atr) removed {_flag(r['removed'])}",
                f"(atr) is_new {_flag(r['is_new'])}", f"(atr) segment {int(r['segment'])}"]
        rows.append(row)
    return rows


def mot_rows(run: RunData, box_px: float | None = None) -> tuple[list[list[str]], list[list[str]]]:
    """The MOTChallenge rows of ``run`` and the sidecar's rows (its header first), ordered by frame and id."""
    table = _foa_table(run)
    boxes = foa_boxes(run, table, box_px)
    mot, sidecar = [], [MOT_SIDECAR.header]
    for i, r in enumerate(table.itertuples(index=False)):
        x0, y0, x1, y1 = boxes[i]
        frame, foa = int(r.frame) + 1, int(r.foa_id)
        mot.append([str(frame), str(foa), *(format_value(v, ".2f") for v in (x0 + 1, y0 + 1, x1 - x0, y1 - y0)),
                    format_value(r.saliency, ".6f"), "-1", "-1", "-1"])
        values = {**r._asdict(), "frame": frame, "id": foa, "video_frame": int(r.frame)}
        sidecar.append([format_value(values[c.name], c.fmt) for c in MOT_SIDECAR.columns])
    return mot, sidecar


def _csv_text(rows: Iterable[list[str]]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows(rows)
    return buffer.getvalue()


def write_viame(run: RunData, path: Path, box_px: float | None = None) -> list[Path]:
    """Write ``run``'s VIAME CSV to ``path`` (atomically); returns ``[path]``."""
    write_text_atomic(path, _csv_text(viame_rows(run, box_px)))
    return [path]


def write_mot(run: RunData, path: Path, box_px: float | None = None) -> list[Path]:
    """Write ``run``'s MOTChallenge file to ``path`` and its sidecar beside it; returns both paths."""
    mot, sidecar = mot_rows(run, box_px)
    side = path.with_name(f"{path.name.split('.')[0]}{MOT_SIDECAR_NAME.removeprefix('tracks')}")
    write_text_atomic(path, _csv_text(mot))
    write_text_atomic(side, _csv_text(sidecar))
    return [path, side]


def _arrow_table(frame: pd.DataFrame, schema: Schema) -> object:
    import pyarrow as pa

    table = pa.Table.from_pandas(frame, preserve_index=False)
    described = {c.name: c for c in schema.columns}
    fields = []
    for field in table.schema:
        column = described.get(field.name)
        if column is None and field.name == "segment":
            column = Column("segment", "-", "segment number, 1-based", "d")
        meta = {"unit": column.unit, "description": column.description} if column else {}
        fields.append(field.with_metadata(meta))
    return table.cast(pa.schema(fields, metadata={"pgv_table": schema.file_name, "pgv_version": __version__}))


def write_parquet(run: RunData, folder: Path) -> list[Path]:
    """Write one Parquet file per table of ``run`` into ``folder`` (created); returns their paths."""
    import pyarrow.parquet as pq

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for schema, attr in ((FOAS, "foas"), (OVERALL, "overall"), (REMOVED, "removed")):
        frame = getattr(run, attr)  # every segment's rows, with a segment column
        first = ["segment"] + [c for c in schema.header if c != "segment"]
        frame = frame[first + [c for c in frame.columns if c not in first]]
        for column in schema.columns:  # an all-empty column reads back as float; keep the schema's type
            if column.fmt == "d":
                frame[column.name] = frame[column.name].astype("int64")
            elif column.fmt == "s":
                frame[column.name] = frame[column.name].astype(object).where(frame[column.name].notna(), "")
        path = folder / f"{Path(schema.file_name).stem}.parquet"
        with atomic_path(path, suffix=".parquet") as tmp:
            pq.write_table(_arrow_table(frame, schema), tmp, compression="zstd")
        written.append(path)
    return written


def default_output(run_dir: Path, fmt: str) -> Path:
    """Where ``pgv export`` writes a format when no ``--out`` is given: inside the run folder."""
    return run_dir / {"viame": VIAME_NAME, "mot": MOT_NAME, "parquet": PARQUET_DIR}[fmt]


_WRITERS: dict[str, Callable[..., list[Path]]] = {"viame": write_viame, "mot": write_mot}


def export_run(
    run_dir: str | os.PathLike[str], fmt: str, out: str | os.PathLike[str] | None = None,
    *, box_px: float | None = None,
) -> list[Path]:
    """Export a complete run folder to ``fmt`` (one of :data:`FORMATS`).

    Parameters
    ----------
    run_dir : path
        A complete run folder.
    fmt : str
        ``viame``, ``mot`` or ``parquet``.
    out : path, optional
        The file (``viame``, ``mot``; the MOT sidecar goes beside it) or folder (``parquet``) to write; default
        :func:`default_output`.
    box_px : float, optional
        Fixed box side in pixels (default: the superpixel grid step of each frame's mask).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    UsageError
        If ``fmt`` is unknown or ``box_px`` is not positive.
    InputError
        If the folder is not a complete run, or the output cannot be written.
    """
    if fmt not in FORMATS:
        raise UsageError(f"--format must be one of {', '.join(FORMATS)}; got {fmt!r}")
    if box_px is not None and not (math.isfinite(box_px) and box_px > 0):
        raise UsageError(f"--box must be a positive number of pixels, got {box_px!r}")
    run = load_run(run_dir)
    target = Path(out) if out is not None else default_output(Path(run_dir), fmt)
    try:
        if fmt == "parquet":
            return write_parquet(run, target)
        if target.is_dir():
            raise InputError(f"cannot write {target}: it is a folder (give a file name)")
        return _WRITERS[fmt](run, target, box_px)
    except OSError as exc:
        raise InputError(f"cannot write {target}: {exc.strerror or exc}") from None
