"""HTML pages a person opens in a browser (design §9): ``RUN/report.html`` per run, ``BATCH/index.html`` per batch.

Each page is one self-contained file: its style is inline, it runs no script and loads nothing from the network;
figures, the overlay and other runs are linked by paths relative to the page, so a run folder (or a batch folder)
can be moved or copied as a whole and its pages still work. Every text taken from a run (file names, parameters,
warnings, errors) is HTML-escaped, and every link is percent-encoded.

The run report shows the input, the run's parameters and warnings, the key figures of the run and of each segment
(:mod:`pgv.reports.keyfigures`), the overlay video (``<video>``, H.264 plays in any browser) and the figures of
``RUN/figures/`` (drawn by ``pgv plot``). The batch index has one row per dive of ``batch_summary.csv`` with its
per-dive results and links to its report, overlay and run folder.
"""

from __future__ import annotations

import csv
import html
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any
from urllib.parse import quote

from pgv._version import __version__
from pgv.atomic import write_text_atomic
from pgv.errors import InputError, printable
from pgv.perceptibility.params import PERCEPTIBILITY_UNITS
from pgv.reports.keyfigures import KeyFigures, run_figures, segment_figures
from pgv.reports.layout import FIGURES_DIR, INDEX_NAME, OVERLAY_NAME, REPORT_NAME
from pgv.reports.runfolder import RunData, load_run
from pgv.reports.tables import BATCH_SUMMARY

__all__ = ["batch_index_html", "run_report_html", "write_batch_index", "write_run_report"]

_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 1100px; padding: 0 1em; color: #1d2330; }
h1 { font-size: 1.5em; margin-bottom: .2em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccd; }
table { border-collapse: collapse; margin: .5em 0; } td, th { padding: .2em .7em; border-bottom: 1px solid #e3e6ee; }
th { text-align: left; background: #f3f5f9; } td.n { text-align: right; font-variant-numeric: tabular-nums; }
.muted { color: #667; } .warn { color: #a04000; } .failed { color: #b00020; font-weight: 600; }
figure { display: inline-block; margin: .5em 1em .5em 0; vertical-align: top; }
figure img { max-width: 520px; border: 1px solid #dde; } figcaption { font-size: .85em; color: #556; }
video { max-width: 100%; background: #000; } img.thumb { width: 160px; vertical-align: middle; }
"""

#: The figure shown small for each dive of a batch index (when the run has it).
THUMBNAIL = "overall_perceptibility"
#: Rows of the key-figure tables: (attribute of KeyFigures, label, number format).
_FIGURE_ROWS: tuple[tuple[str, str, str], ...] = (
    ("frames", "frames analyzed", "d"),
    ("frames_classified", "frames classified", "d"),
    ("foa_rows", "FOA rows", "d"),
    ("tracks", "FOAs (tracks)", "d"),
    ("median_track_length", "median track length, frames", ".1f"),
    ("max_track_length", "longest track, frames", "d"),
    ("removed_rows", "removed vertices (rows)", "d"),
    ("median_perceptibility", "median overall perceptibility ω", ".4g"),
    ("median_abs_servo_error_px", "median |servo error|, px", ".1f"),
    ("max_abs_servo_error_px", "max |servo error|, px", ".1f"),
)
#: Columns of the batch index taken from batch_summary.csv: (column, heading, number format or "s").
_INDEX_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("status", "status", "s"),
    ("frames", "frames", "d"),
    ("frames_classified", "classified", "d"),
    ("median_track_length", "median track length", ".1f"),
    ("removed_rows", "removed", "d"),
    ("median_abs_servo_error_px", "median |servo error| px", ".1f"),
    ("on_target_fraction", "on target", "%"),
    ("seconds", "seconds", ".1f"),
)


def _e(value: object) -> str:
    """Text for the page: escaped, and valid UTF-8 (a file name's bytes that are not UTF-8 become escapes)."""
    return html.escape(printable(str(value)), quote=True)


def _href(path: str | os.PathLike[str]) -> str:
    """A relative link to ``path`` (POSIX separators, percent-encoded from the file name's own bytes)."""
    return _e(quote(os.fsencode(Path(path).as_posix()), safe="/"))


def _number(value: object, fmt: str) -> str:
    if value is None or value == "":
        return "–"
    if fmt == "s":
        return _e(value)
    x = float(value)  # type: ignore[arg-type]
    if not math.isfinite(x):
        return "–"
    if fmt == "%":
        return f"{100 * x:.1f} %"
    return format(int(x), "d") if fmt == "d" else format(x, fmt)


def _page(title: str, body: Iterable[str]) -> str:
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f'<meta name="generator" content="pgv {_e(__version__)}">',
        f"<title>{_e(title)}</title>",
        f"<style>{_STYLE}</style>",
        "</head>",
        "<body>",
        *body,
        "</body>",
        "</html>",
        "",
    ])


def _rows_table(rows: Iterable[tuple[str, str]], numeric: bool = False) -> list[str]:
    cell = ' class="n"' if numeric else ""
    return ["<table>", *(f"<tr><th>{_e(k)}</th><td{cell}>{v}</td></tr>" for k, v in rows), "</table>"]


def _flatten(prefix: str, value: Any) -> Iterable[tuple[str, Any]]:
    if isinstance(value, Mapping):
        for key in sorted(value):
            yield from _flatten(f"{prefix}.{key}" if prefix else str(key), value[key])
    else:
        yield prefix, value


def _figures_table(whole: KeyFigures, segments: Mapping[int, KeyFigures], unit: str) -> list[str]:
    head = "".join(f"<th>segment {k}</th>" for k in segments)
    lines = ["<table>", f"<tr><th></th><th>whole run</th>{head}</tr>"]
    for attr, label, fmt in _FIGURE_ROWS:
        label = f"{label}, {unit}" if attr == "median_perceptibility" else label
        cells = "".join(f'<td class="n">{_number(getattr(f, attr), fmt)}</td>' for f in (whole, *segments.values()))
        lines.append(f"<tr><th>{_e(label)}</th>{cells}</tr>")
    lines.append("</table>")
    return lines


def _figure_files(run_dir: Path) -> list[Path]:
    """The figures in ``RUN/figures/``: the whole-run ones first, then by segment and figure number."""
    folder = run_dir / FIGURES_DIR
    if not folder.is_dir():
        return []
    files = [p for p in folder.iterdir() if p.suffix in (".png", ".svg") and not p.name.startswith(".")]

    def key(p: Path) -> tuple[int, str]:
        stem = p.stem
        segment = int(stem.rsplit("_", 1)[1]) if "_segment_" in stem and stem.rsplit("_", 1)[1].isdigit() else 0
        return segment, stem

    return sorted(files, key=key)


def run_report_html(run: RunData) -> str:
    """The HTML of ``RUN/report.html`` for a complete run."""
    manifest = run.manifest
    inp = manifest["input"]
    name = run.video_name
    body = [f"<h1>pgv run: {_e(name)}</h1>",
            f'<p class="muted">{_e(run.path.name)} · pgv {_e(manifest.get("pgv_version", ""))} · '
            f'{_e(manifest.get("status", ""))}</p>']
    body += ["<h2>Input</h2>", *_rows_table([
        ("video", _e(inp.get("path", name))),
        ("size", f"{int(inp['width'])} × {int(inp['height'])} px"),
        ("frame rate", f"{float(inp.get('fps') or 0):g} frames/s"),
        ("frames in the video", _e(inp.get("frames", ""))),
    ])]
    warnings = manifest.get("warnings") or []
    if warnings:
        body += ["<h2>Warnings</h2>", "<ul>", *(f'<li class="warn">{_e(w)}</li>' for w in warnings), "</ul>"]
    body += ["<h2>Key figures</h2>", *_figures_table(run_figures(run), segment_figures(run), PERCEPTIBILITY_UNITS.get(
        str((manifest.get("parameters") or {}).get("task")), "px^m"))]
    body.append("<h2>Overlay</h2>")
    overlay = run.path / OVERLAY_NAME
    if overlay.is_file():
        codec = (manifest.get("outputs") or {}).get("overlay_codec", "")
        body += [f'<video id="overlay" src="{_href(OVERLAY_NAME)}" controls muted playsinline preload="auto" '
                 f'width="{int(inp["width"])}"></video>',
                 f'<p><a href="{_href(OVERLAY_NAME)}">{_e(OVERLAY_NAME)}</a>'
                 + (f' <span class="muted">({_e(codec)})</span>' if codec else "") + "</p>"]
    else:
        body.append(f'<p class="muted">No overlay: analyze with --overlay to write {_e(OVERLAY_NAME)}.</p>')
    body.append("<h2>Figures</h2>")
    figures = _figure_files(run.path)
    if figures:
        for path in figures:
            rel = Path(FIGURES_DIR) / path.name
            body.append(f'<figure><a href="{_href(rel)}"><img src="{_href(rel)}" alt="{_e(path.stem)}" '
                        f'loading="eager"></a><figcaption>{_e(path.stem.replace("_", " "))}</figcaption></figure>')
    else:
        body.append(f'<p class="muted">No figures yet: pgv plot {_e(run.path.name)} draws them.</p>')
    params = [(k, _e(v)) for k, v in _flatten("", manifest.get("parameters", {}))]
    body += ["<h2>Parameters</h2>", *_rows_table(params)]
    return _page(f"pgv run {name}", body)


def write_run_report(run_dir: str | os.PathLike[str]) -> Path:
    """Write ``RUN/report.html`` (atomically) for a complete run folder and return its path.

    Raises
    ------
    InputError
        If the folder is not a complete run, or the page cannot be written.
    """
    run = load_run(run_dir)
    path = run.path / REPORT_NAME
    try:
        write_text_atomic(path, run_report_html(run))
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path


def read_batch_summary(batch_dir: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of ``BATCH/batch_summary.csv`` as dicts of strings.

    Raises
    ------
    InputError
        If the file is missing, unreadable, or not a pgv batch summary.
    """
    path = Path(batch_dir) / BATCH_SUMMARY.file_name
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            reader = csv.DictReader(fh)
            header = list(reader.fieldnames or [])
            rows = list(reader)
    except FileNotFoundError:
        raise InputError(f"{batch_dir}: not a batch folder (no {BATCH_SUMMARY.file_name})") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: unreadable ({exc})") from None
    missing = [c for c in ("video", "status", "run_dir") if c not in header]
    if missing:
        raise InputError(f"{path}: not a pgv batch summary (missing columns {', '.join(missing)})")
    return rows


def batch_index_html(batch_dir: Path, rows: list[dict[str, str]]) -> str:
    """The HTML of ``BATCH/index.html`` over the rows of the batch summary."""
    head = "".join(f"<th>{_e(h)}</th>" for _, h, _ in _INDEX_COLUMNS)
    lines = ["<h1>pgv batch</h1>", f'<p class="muted">{_e(batch_dir.name)} · {len(rows)} dives · '
             f'<a href="{_href(BATCH_SUMMARY.file_name)}">{_e(BATCH_SUMMARY.file_name)}</a></p>',
             "<table>", f"<tr><th>dive</th>{head}<th>links</th></tr>"]
    for row in rows:
        run_dir = Path(row["run_dir"])
        links = []
        if (batch_dir / run_dir / REPORT_NAME).is_file():
            links.append(f'<a href="{_href(run_dir / REPORT_NAME)}">report</a>')
        thumbnail = Path(FIGURES_DIR) / f"{THUMBNAIL}.png"
        if (batch_dir / run_dir / thumbnail).is_file():
            target = run_dir / (REPORT_NAME if (batch_dir / run_dir / REPORT_NAME).is_file() else thumbnail)
            links.insert(0, f'<a href="{_href(target)}"><img class="thumb" src="{_href(run_dir / thumbnail)}" '
                         f'alt="overall perceptibility of {_e(row["video"])}" loading="eager"></a>')
        if (batch_dir / run_dir / OVERLAY_NAME).is_file():
            links.append(f'<a href="{_href(run_dir / OVERLAY_NAME)}">overlay</a>')
        if (batch_dir / run_dir).is_dir():
            links.append(f'<a href="{_href(run_dir)}/">run folder</a>')
        cells = []
        for column, _, fmt in _INDEX_COLUMNS:
            value = row.get(column, "")
            css = ' class="failed"' if column == "status" and value not in ("complete", "skipped") else (
                "" if fmt == "s" else ' class="n"')
            cells.append(f"<td{css}>{_number(value, fmt)}</td>")
        error = row.get("error") or ""
        title = f' title="{_e(error)}"' if error else ""
        lines.append(f"<tr{title}><td>{_e(row['video'])}</td>{''.join(cells)}<td>{' · '.join(links)}</td></tr>")
    lines.append("</table>")
    failed = [r for r in rows if r.get("error")]
    if failed:
        lines += ["<h2>Errors</h2>", "<ul>",
                  *(f'<li><b>{_e(r["video"])}</b>: <span class="failed">{_e(r["error"])}</span></li>' for r in failed),
                  "</ul>"]
    return _page(f"pgv batch {batch_dir.name}", lines)


def write_batch_index(batch_dir: str | os.PathLike[str], *, run_reports: bool = True) -> tuple[Path, list[Path]]:
    """Write ``BATCH/index.html`` and, with ``run_reports``, the report of every complete run it lists.

    Returns
    -------
    (Path, list of Path)
        The index, and the run reports written.

    Raises
    ------
    InputError
        If the folder holds no batch summary, or a page cannot be written.
    """
    folder = Path(batch_dir)
    rows = read_batch_summary(folder)
    reports = []
    if run_reports:
        for row in rows:
            if row["status"] in ("complete", "skipped"):
                try:
                    reports.append(write_run_report(folder / row["run_dir"]))
                except InputError:  # a run removed or damaged since the batch: the index lists it without a report
                    continue
    path = folder / INDEX_NAME
    try:
        write_text_atomic(path, batch_index_html(folder, rows))
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path, reports
