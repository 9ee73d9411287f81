"""The figures of a run folder (design §9): the paper's Fig. 5-9 per segment, overall perceptibility and the servo.

:func:`plot_run` reads only the run folder (``run.json`` and the segment tables; Fig. 5 also takes its frames
from the video the manifest names, when that file is still there) and writes into ``RUN/figures/``:

* ``fig5_frames_segment_<k>.png``: one frame of segment k annotated as the paper's Fig. 5 (always PNG);
* ``fig6_foa_coordinates_segment_<k>``: x and y of each FOA over time;
* ``fig7_individual_perceptibility_segment_<k>``: each FOA's individual perceptibility over time;
* ``fig8_removed_vertices_coordinates_segment_<k>``: removed vertices by image coordinates, coloured by time;
* ``fig9_removed_vertices_perceptibility_segment_<k>``: removed vertices by ω without them, with the threshold;
* ``overall_perceptibility`` and ``servo``: the whole run, segment boundaries marked.

Every figure function takes a :class:`pgv.reports.runfolder.RunData` (from :func:`pgv.reports.runfolder.load_run`, also
importable from here) and returns a matplotlib :class:`~matplotlib.figure.Figure` built without pyplot, so no GUI
backend or window is ever involved.
FOA ids have the same colour in every figure and in the annotated frames (:func:`pgv.reports.annotate.foa_colour`).
"""

from __future__ import annotations

import functools
import math
import os
import re
import warnings
from collections.abc import Callable, Iterable, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from pgv.atomic import remove_debris, temporary_beside
from pgv.errors import InputError, UsageError, printable
from pgv.lock import hold_folder
from pgv.reports.annotate import (
    CENTRE_BGR,
    ERROR_BGR,
    FOA_PALETTE_SIZE,
    MASK_BGR,
    REMOVED_BGR,
    VERTEX_BGR,
    draw_analysis,
    foa_colour,
)
from pgv.reports.layout import FIGURE_FORMATS, FIGURES_DIR
from pgv.reports.runfolder import RunData, SegmentData, load_run
from pgv.reports.tables import FOAS, OVERALL, REMOVED, Schema
from pgv.video.source import opencv_name

__all__ = [
    "FIGURES_DIR",
    "FIGURE_FORMATS",
    "RunData",
    "SegmentData",
    "fig5_frame",
    "fig5_frame_index",
    "fig6_foa_coordinates",
    "fig7_individual_perceptibility",
    "fig8_removed_vertices_coordinates",
    "fig9_removed_vertices_perceptibility",
    "frame_annotation",
    "load_run",
    "overall_perceptibility",
    "plot_run",
    "servo",
]

_DPI = 150
#: FOA ids named in a legend; the rest are counted as "+k more" (their colours still follow the id).
_LEGEND_IDS = 12
#: Task-space dimension m, for the units of perceptibility (px^m). full6 mixes px/m and px, so it keeps "m".
_TASK_DIM = {"rot2": 2, "yaw": 1}
_NOT_OK = "#d62728"
_SEGMENT_SHADES = ("#f2f2f2", "#ffffff")
#: Marker per round of the 18-colour palette, so ids 3 and 21 (same colour) still differ in Fig. 6-7 and legends.
_ROUND_MARKERS = ("o", "s", "^", "D", "v", "P")


# ---------------------------------------------------------------------------------------------- labels and titles


def _unit(run: RunData, schema: Schema, column: str) -> str:
    """The column's unit from its schema, as mathtext, with the task dimension m substituted (px^m -> px²)."""
    unit = next(c.unit for c in schema.columns if c.name == column)
    match = re.fullmatch(r"px\^\(?(\d*)m\)?", unit)
    if match is None:
        return unit
    m = _TASK_DIM.get(str(run.manifest.get("parameters", {}).get("task")))
    factor = int(match.group(1) or 1)
    if m is None:
        return f"px$^{{{match.group(1)}m}}$"
    return "px" if factor * m == 1 else f"px$^{{{factor * m}}}$"


def _label(run: RunData, name: str, schema: Schema, column: str) -> str:
    return f"{name} ({_unit(run, schema, column)})"


def _scale_text(scale: float) -> str:
    fraction = Fraction(scale).limit_denominator(12)
    return str(fraction) if math.isclose(float(fraction), scale, abs_tol=1e-6) else f"{scale:.2f}"


def _segment_text(segment: SegmentData) -> str:
    """ "segment k · frames a–b (t0–t1 s) · mask s", from the analyzed frames (video frame indices)."""
    info = segment.info
    start, end = float(info["mask_scale_start"]), float(info["mask_scale_end"])
    mask = _scale_text(start) if math.isclose(start, end) else f"{_scale_text(start)} → {_scale_text(end)}"
    span = _segment_span(segment)
    if span is None:
        return f"segment {segment.index} · no analyzed frame · mask {mask}"
    frames = segment.overall["frame"]
    return (
        f"segment {segment.index} · frames {frames.min()}–{frames.max()} ({span[0]:.2f}–{span[1]:.2f} s) · mask {mask}"
    )


def _segment_span(segment: SegmentData) -> tuple[float, float] | None:
    """First and last analyzed time of a segment in seconds; None when it has no analyzed frame."""
    times = segment.overall["time_s"]
    return None if times.empty else (float(times.min()), float(times.max()))


def _new_figure(run: RunData, topic: str, context: str, size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, dpi=_DPI, layout="constrained")
    fig.suptitle(f"{topic}\n{run.video_name} — {context}", fontsize=11)
    return fig


def _no_data(ax: Any, text: str, color: str = "0.4") -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color=color)


# ------------------------------------------------------------------------------------------------ FOA-id legend


def _id_legend(ax: Any, foas: pd.DataFrame, extra: Sequence[Any] = ()) -> None:
    """Legend right of ``ax`` naming the longest-tracked FOA ids, with "+k more" for the rest."""
    frames_per_id = foas.groupby("foa_id").size().sort_values(ascending=False, kind="stable")
    shown = frames_per_id.index[:_LEGEND_IDS]
    handles = list(extra) + [
        Line2D([], [], markersize=4, label=f"FOA {i} ({frames_per_id[i]} fr)", **_foa_style(i)) for i in sorted(shown)
    ]
    hidden = len(frames_per_id) - len(shown)
    if hidden:
        handles.append(Line2D([], [], linestyle="none", label=f"+{hidden} more ids\n(shorter tracks)"))
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=7,
        title=f"{len(frames_per_id)} FOA ids, frames tracked",
        title_fontsize=7,
        frameon=False,
    )


def _foa_style(foa_id: int) -> dict[str, Any]:
    """Line style of an FOA id: its palette colour and a marker that changes each time the palette wraps."""
    return {"color": foa_colour(foa_id), "marker": _ROUND_MARKERS[(foa_id // FOA_PALETTE_SIZE) % len(_ROUND_MARKERS)]}


def _per_foa_series(ax: Any, foas: pd.DataFrame, column: str) -> None:
    """One line per FOA id of ``column`` against time, in the id's style (Fig. 6 and 7)."""
    for foa_id, track in foas.groupby("foa_id", sort=True):
        ax.plot(track["time_s"], track[column], lw=1.0, ms=2.5, **_foa_style(int(foa_id)))


def _sci(ax: Any) -> None:
    """Perceptibility grows as f², so its axis gets a power-of-ten offset instead of seven-digit labels."""
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useMathText=True)


def _time_label(run: RunData) -> str:
    return _label(run, "time", FOAS, "time_s")


# ------------------------------------------------------------------------------------------------------ Fig. 5


def fig5_frame_index(segment: SegmentData) -> int | None:
    """The frame shown in Fig. 5: the middle one of the segment's frames with status ``ok``.

    Falls back to the middle analyzed frame when none is ``ok``; None when the segment has no frames.
    """
    overall = segment.overall
    ok = overall.loc[overall["status"] == "ok", "frame"].to_numpy()
    frames = ok if len(ok) else overall["frame"].to_numpy()
    return int(frames[len(frames) // 2]) if len(frames) else None


def _video_frame(run: RunData, frame: int) -> tuple[np.ndarray | None, str]:
    """Frame ``frame`` of the analyzed video, or None and why not."""
    video = run.manifest["input"]
    path = Path(str(video.get("path", "")))
    if not path.is_file():
        return None, "video not found"
    if video.get("size_bytes") is not None and path.stat().st_size != int(video["size_bytes"]):
        return None, "video changed since the analysis"
    with opencv_name(path) as name:
        capture = cv2.VideoCapture(name)
    try:
        capture.set(cv2.CAP_PROP_POS_FRAMES, frame)
        ok, image = capture.read()
    finally:
        capture.release()
    if not ok or image is None or image.shape[1::-1] != run.image_size:
        return None, f"frame {frame} does not decode"
    return image, f"frame from {printable(path.name)}"


def frame_annotation(run: RunData, k: int, frame: int) -> dict[str, Any]:
    """Keyword arguments of :func:`pgv.reports.annotate.draw_analysis` for frame ``frame`` of segment k (tables).

    Raises
    ------
    KeyError
        If the frame was not analyzed in segment k.
    """
    segment = run.segments[k]
    rows = segment.overall[segment.overall["frame"] == frame]
    if rows.empty:
        raise KeyError(f"frame {frame} is not in segment {k}")
    row = rows.iloc[0]
    foas = segment.foas[segment.foas["frame"] == frame]
    return {
        "mask_box": tuple(float(row[c]) for c in ("mask_x0_px", "mask_y0_px", "mask_x1_px", "mask_y1_px")),
        "foa_xy": foas[["x_px", "y_px"]].to_numpy(),
        "foa_ids": foas["foa_id"].to_numpy(),
        "is_vertex": foas["is_vertex"].to_numpy(),
        "removed": foas["removed"].to_numpy(),
        "hull_centre": (float(row["hull_cx_px"]), float(row["hull_cy_px"])),
        "image_centre": run.image_centre,
    }


def _rgb(bgr: tuple[int, int, int]) -> tuple[float, float, float]:
    return bgr[2] / 255, bgr[1] / 255, bgr[0] / 255


def _fig5_legend() -> list[Any]:
    ring = {"linestyle": "none", "marker": "o", "markerfacecolor": "none", "markersize": 9, "markeredgewidth": 2}
    return [
        Patch(facecolor="none", edgecolor=_rgb(MASK_BGR), label="attention mask"),
        Line2D([], [], linestyle="none", marker="o", color="0.8", markersize=5, label="FOA (colour: id)"),
        Line2D([], [], color=_rgb(VERTEX_BGR), markeredgecolor=_rgb(VERTEX_BGR), label="hull / vertex", **ring),
        Line2D([], [], linestyle="none", marker="x", color=_rgb(REMOVED_BGR), markersize=8, mew=2,
               label="removed vertex"),
        Line2D([], [], color=_rgb(CENTRE_BGR), markeredgecolor=_rgb(CENTRE_BGR), label="hull centre", **ring),
        Line2D([], [], linestyle="none", marker="+", color="white", markersize=10, mew=1.5, label="image centre"),
        Line2D([], [], color=_rgb(ERROR_BGR), lw=1.5, label="servo error"),
    ]  # fmt: skip


def fig5_frame(run: RunData, k: int) -> Figure:
    """Paper Fig. 5: one frame of segment k with mask, FOAs, hull, vertices, removed vertices and hull centre.

    The frame is :func:`fig5_frame_index`'s, read from the video named in the manifest; when that video is
    gone, changed or does not decode, the marks are drawn on a neutral canvas and the title says so.
    """
    segment = run.segments[k]
    width, height = run.image_size
    frame = fig5_frame_index(segment)
    fig = Figure(figsize=(8.0, 7.6 * height / width + 1.3), dpi=_DPI, layout="constrained")
    ax = fig.add_subplot()
    ax.set_axis_off()
    if frame is None:
        image, source = np.full((height, width, 3), 64, np.uint8), "no analyzed frames"
        _no_data(ax, "no analyzed frames in this segment", color="0.9")
    else:
        image, source = _video_frame(run, frame)
        if image is None:
            image, source = np.full((height, width, 3), 64, np.uint8), f"neutral canvas: {source}"
        image = draw_analysis(image, **frame_annotation(run, k, frame))
    ax.imshow(image[:, :, ::-1], interpolation="antialiased")
    row = segment.overall[segment.overall["frame"] == frame]
    detail = ""
    if len(row):
        r = row.iloc[0]
        detail = (
            f"\nframe {frame} at {float(r['time_s']):.2f} s, status {r['status']}, {int(r['n_foas'])} FOAs, "
            f"{int(r['n_vertices'])} vertices, {int(r['n_removed'])} removed, ω = {float(r['perceptibility']):.4g} "
            f"{_unit(run, OVERALL, 'perceptibility')}\n({source})"
        )
    fig.suptitle(
        f"Vertices and centre of the convex hull (paper Fig. 5)\n{run.video_name} — {_segment_text(segment)}{detail}",
        fontsize=10,
    )
    fig.legend(
        handles=_fig5_legend(), loc="outside lower center", ncols=4, fontsize=8, facecolor="0.25",
        labelcolor="white", framealpha=1.0,
    )  # fmt: skip
    return fig


# ------------------------------------------------------------------------------------------------ Fig. 6 and 7


def _mask_edges(ax: Any, overall: pd.DataFrame, low: str, high: str) -> Line2D:
    line = None
    for column in (low, high):
        (line,) = ax.plot(overall["time_s"], overall[column], color="0.55", ls="--", lw=0.8, drawstyle="steps-mid")
    return line  # type: ignore[return-value]


def fig6_foa_coordinates(run: RunData, k: int) -> Figure:
    """Paper Fig. 6: x and y of each FOA over time in segment k, one colour per FOA id, mask edges dashed."""
    segment = run.segments[k]
    fig = _new_figure(run, "FOA coordinates over time (paper Fig. 6)", _segment_text(segment), (9.0, 5.6))
    ax_x, ax_y = fig.subplots(2, 1, sharex=True)
    mask = None
    for ax, column, name, edges in (
        (ax_x, "x_px", "x", ("mask_x0_px", "mask_x1_px")),
        (ax_y, "y_px", "y", ("mask_y0_px", "mask_y1_px")),
    ):
        _per_foa_series(ax, segment.foas, column)
        mask = _mask_edges(ax, segment.overall, *edges)
        ax.set_ylabel(_label(run, f"{name}, image {'right' if name == 'x' else 'down'}", FOAS, column))
        ax.grid(alpha=0.3)
    ax_y.set_xlabel(_time_label(run))
    if segment.foas.empty:
        _no_data(ax_x, "no FOAs in this segment")
    mask.set_label("mask edges")  # type: ignore[union-attr]
    _id_legend(ax_x, segment.foas, extra=[mask])
    return fig


def fig7_individual_perceptibility(run: RunData, k: int) -> Figure:
    """Paper Fig. 7: each FOA's individual perceptibility over time in segment k; removals marked ×."""
    segment = run.segments[k]
    fig = _new_figure(run, "Individual perceptibility of the FOAs (paper Fig. 7)", _segment_text(segment), (9.0, 4.8))
    ax = fig.add_subplot()
    _per_foa_series(ax, segment.foas, "perceptibility")
    gone = segment.foas[segment.foas["removed"]]
    removed = ax.scatter(gone["time_s"], gone["perceptibility"], marker="x", color="k", s=22, lw=1.0, zorder=3,
                         label="removed at this frame")  # fmt: skip
    ax.set_xlabel(_time_label(run))
    ax.set_ylabel(_label(run, "individual perceptibility ω", FOAS, "perceptibility"))
    _sci(ax)
    ax.grid(alpha=0.3)
    if segment.foas.empty:
        _no_data(ax, "no FOAs in this segment")
    _id_legend(ax, segment.foas, extra=[removed])
    return fig


# ------------------------------------------------------------------------------------------------ Fig. 8 and 9


def fig8_removed_vertices_coordinates(run: RunData, k: int) -> Figure:
    """Paper Fig. 8: the removed vertices of segment k at their image coordinates, coloured by time.

    Grey dots are every FOA position of the segment, for context; the axes keep the image's orientation
    (y down) and square pixels, and span the attention mask.
    """
    segment = run.segments[k]
    width, height = run.image_size
    fig = _new_figure(run, "Removed vertices by image coordinates (paper Fig. 8)", _segment_text(segment), (8.0, 6.2))
    ax = fig.add_subplot()
    foas, removed = segment.foas, segment.removed
    context = ax.scatter(foas["x_px"], foas["y_px"], s=4, color="0.75", lw=0, label="FOA positions (all frames)")
    first, last = segment.overall.iloc[[0, -1]].itertuples() if len(segment.overall) else ((), ())
    boxes = [first, last] if first else []
    for row in boxes:
        ax.add_patch(Rectangle((row.mask_x0_px, row.mask_y0_px), row.mask_x1_px - row.mask_x0_px,
                               row.mask_y1_px - row.mask_y0_px, fill=False, ec="0.4", ls="--", lw=0.8))  # fmt: skip
    cx, cy = run.image_centre
    centre = ax.scatter([cx], [cy], marker="+", s=120, color="k", lw=1.2, label="image centre")
    points = ax.scatter(
        removed["x_px"], removed["y_px"], c=removed["time_s"], cmap="viridis", s=28, ec="k", lw=0.4, zorder=3,
        label=f"removed vertex ({len(removed)})",
    )  # fmt: skip
    if len(removed):
        fig.colorbar(points, ax=ax, label=_time_label(run), shrink=0.85)
    else:
        _no_data(ax, "no vertices were removed in this segment")
    x0, y0, x1, y1 = _extent(foas, removed, boxes, width, height)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y1, y0)  # image rows grow downwards
    ax.set_aspect("equal")
    ax.set_xlabel(_label(run, "x, image right", REMOVED, "x_px"))
    ax.set_ylabel(_label(run, "y, image down", REMOVED, "y_px"))
    ax.grid(alpha=0.3)
    mask = Line2D([], [], color="0.4", ls="--", lw=0.8, label="attention mask")
    ax.legend(handles=[points, context, mask, centre], loc="best", fontsize=8)
    return fig


def _extent(foas: pd.DataFrame, removed: pd.DataFrame, boxes: Iterable[Any], width: int, height: int) -> tuple:
    """Axis limits (x0, y0, x1, y1) covering the mask and every point, padded by 4 %, within the image."""
    xs = [*foas["x_px"], *removed["x_px"]] + [v for b in boxes for v in (b.mask_x0_px, b.mask_x1_px)]
    ys = [*foas["y_px"], *removed["y_px"]] + [v for b in boxes for v in (b.mask_y0_px, b.mask_y1_px)]
    if not xs:
        return -0.5, -0.5, width - 0.5, height - 0.5
    pad = 0.04 * max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
    return (
        max(-0.5, min(xs) - pad), max(-0.5, min(ys) - pad),
        min(width - 0.5, max(xs) + pad), min(height - 0.5, max(ys) + pad),
    )  # fmt: skip


def fig9_removed_vertices_perceptibility(run: RunData, k: int) -> Figure:
    """Paper Fig. 9: ω without each removed vertex over time in segment k, with the threshold τ.

    Removed vertices are coloured by FOA id; the vertices that were kept are grey, so the figure shows
    which side of τ the rule removes (Section IV-A; rule from the manifest).
    """
    segment = run.segments[k]
    rule = run.manifest.get("parameters", {}).get("rule", "?")
    fig = _new_figure(
        run, f"Removed vertices by perceptibility without them (paper Fig. 9, rule {rule!r})",
        _segment_text(segment), (9.0, 4.8),
    )  # fmt: skip
    ax = fig.add_subplot()
    foas, removed, overall = segment.foas, segment.removed, segment.overall
    kept = foas[foas["is_vertex"] & ~foas["removed"]]
    unit = _unit(run, REMOVED, "perceptibility_without")
    ax.plot(overall["time_s"], overall["threshold"], color="k", lw=1.2, drawstyle="steps-mid",
            label="threshold τ: mean ω₋ⱼ of the vertices")  # fmt: skip
    ax.scatter(kept["time_s"], kept["perceptibility_without"], s=10, color="0.65", lw=0, label="kept vertex")
    ax.scatter(
        removed["time_s"], removed["perceptibility_without"], s=26, ec="k", lw=0.4, zorder=3,
        c=[foa_colour(i) for i in removed["foa_id"]], label=f"removed vertex, colour: FOA id ({len(removed)})",
    )  # fmt: skip
    ax.set_xlabel(_time_label(run))
    ax.set_ylabel(f"ω₋ⱼ, overall perceptibility without vertex j ({unit})")
    _sci(ax)
    ax.grid(alpha=0.3)
    if removed.empty:
        _no_data(ax, "no vertices were removed in this segment")
    ax.legend(loc="best", fontsize=8)
    return fig


# ------------------------------------------------------------------------------------------------ whole run


def _whole_run(run: RunData) -> pd.DataFrame:
    return pd.concat([s.overall for s in run.segments.values()], ignore_index=True).sort_values("frame")


def _mark_segments(ax: Any, run: RunData, label: bool) -> None:
    """Shade each segment's time span, draw its boundary, and (on ``label`` axes) name it at the top."""
    for n, segment in enumerate(run.segments.values()):
        span = _segment_span(segment)
        if span is None:
            continue
        t0, t1 = span
        ax.axvspan(t0, t1, color=_SEGMENT_SHADES[n % 2], zorder=0, lw=0)
        if n:
            ax.axvline(t0, color="0.35", ls="--", lw=0.9, zorder=1)
        if label:
            scale = _scale_text(float(segment.info["mask_scale_start"]))
            ax.text((t0 + t1) / 2, 1.01, f"segment {segment.index} (mask {scale})", transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=8)  # fmt: skip


def _mark_not_ok(ax: Any, overall: pd.DataFrame) -> None:
    bad = overall[overall["status"] != "ok"]
    if len(bad):
        statuses = ", ".join(sorted(set(bad["status"])))
        ax.scatter(bad["time_s"], np.zeros(len(bad)), transform=ax.get_xaxis_transform(), marker="|", s=80,
                   color=_NOT_OK, clip_on=False, label=f"not classified ({statuses})")  # fmt: skip


def overall_perceptibility(run: RunData) -> Figure:
    """Overall perceptibility ω of the FOAs over the whole run, with the threshold and segment boundaries."""
    overall = _whole_run(run)
    fig = _new_figure(run, "Overall motion perceptibility", f"whole run, {len(overall)} frames", (9.0, 4.6))
    ax = fig.add_subplot()
    _mark_segments(ax, run, label=True)
    ax.plot(overall["time_s"], overall["perceptibility"], color="k", lw=1.3, label="overall ω (all FOAs)")
    ax.plot(overall["time_s"], overall["threshold"], color="#1f77b4", lw=0.9, ls=":", label="threshold τ")
    _mark_not_ok(ax, overall)
    ax.set_xlabel(_time_label(run))
    ax.set_ylabel(_label(run, "overall perceptibility ω", OVERALL, "perceptibility"))
    _sci(ax)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig


def servo(run: RunData) -> Figure:
    """Servo error (hull centre − image centre) and the PD rate commands over the whole run (design §7)."""
    overall = _whole_run(run)
    fig = _new_figure(run, "Visual servo: error and rate commands", f"whole run, {len(overall)} frames", (9.0, 5.6))
    ax_e, ax_r = fig.subplots(2, 1, sharex=True)
    _mark_segments(ax_e, run, label=True)
    _mark_segments(ax_r, run, label=False)
    ax_e.axhline(0.0, color="0.3", lw=0.7)
    t = overall["time_s"]
    ax_e.plot(t, overall["error_x_px"], color="#d62728", lw=1.2, label="error x (hull right of centre > 0)")
    ax_e.plot(t, overall["error_y_px"], color="#1f77b4", lw=1.2, label="error y (hull below centre > 0)")
    _mark_not_ok(ax_e, overall)
    ax_e.set_ylabel(_label(run, "error", OVERALL, "error_x_px"))
    ax_r.axhline(0.0, color="0.3", lw=0.7)
    ax_r.plot(overall["time_s"], overall["yaw_rate_cmd"], color="#d62728", lw=1.2, label="yaw rate (turn right > 0)")
    if overall["pitch_rate_cmd"].abs().max() > 0:
        ax_r.plot(overall["time_s"], overall["pitch_rate_cmd"], color="#1f77b4", lw=1.2,
                  label="pitch rate (turn down > 0)")  # fmt: skip
    ax_r.set_ylabel(_label(run, "command", OVERALL, "yaw_rate_cmd"))
    ax_r.set_xlabel(_time_label(run))
    for ax in (ax_e, ax_r):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return fig


# ------------------------------------------------------------------------------------------------ writing


_SEGMENT_FIGURES: tuple[tuple[str, Callable[[RunData, int], Figure]], ...] = (
    ("fig6_foa_coordinates", fig6_foa_coordinates),
    ("fig7_individual_perceptibility", fig7_individual_perceptibility),
    ("fig8_removed_vertices_coordinates", fig8_removed_vertices_coordinates),
    ("fig9_removed_vertices_perceptibility", fig9_removed_vertices_perceptibility),
)
_RUN_FIGURES: tuple[tuple[str, Callable[[RunData], Figure]], ...] = (
    ("overall_perceptibility", overall_perceptibility),
    ("servo", servo),
)


def _render(fig: Figure, path: Path, fmt: str) -> Path:
    """Save ``fig`` to a new temporary file beside ``path`` and close it; returns the temporary file's path.

    SVGs carry no date so that re-plotting does not churn them.
    """
    metadata = {"Date": None} if fmt == "svg" else None
    fd, tmp = temporary_beside(path, f".{fmt}")
    try:  # from the first call on (pgv.atomic.temporary_beside)
        os.close(fd)
        fig.savefig(tmp, format=fmt, dpi=_DPI, metadata=metadata)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def plot_run(
    run_dir: str | os.PathLike[str], *, fmt: str = "png", segments: Sequence[int] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Write every figure of a complete run into ``RUN/figures/``.

    Parameters
    ----------
    run_dir : path
        A run folder written by ``pgv analyze``.
    fmt : {"png", "svg"}
        Format of every figure but Fig. 5, which is always PNG.
    segments : sequence of int, optional
        1-based segments whose per-segment figures to draw; default all. The whole-run figures are always drawn.
    on_progress : callable, optional
        Called as ``on_progress(figures_written, figures_to_write)`` after each figure.

    Returns
    -------
    list of Path
        The files written, per segment then the whole-run figures.

    Raises
    ------
    InputError
        If the folder is not a complete pgv run (every field and cell is checked before anything is drawn), is
        being written by another process, or the figures folder cannot be written. Every figure is drawn to a
        temporary file before any is renamed into place: an error or an interruption leaves the figures as they were.
    UsageError
        If a requested segment is not in the run.
    """
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"fmt must be one of {FIGURE_FORMATS}, got {fmt!r}")
    if not Path(run_dir).is_dir():
        load_run(run_dir)  # says why
    with hold_folder(run_dir):  # no analysis redoing the run (nor another plot) while its figures are drawn
        return _plot_run(run_dir, fmt, segments, on_progress)


def _plot_run(
    run_dir: str | os.PathLike[str], fmt: str, segments: Sequence[int] | None,
    on_progress: Callable[[int, int], None] | None,
) -> list[Path]:
    run = load_run(run_dir)
    chosen = list(run.segments) if segments is None else list(segments)
    absent = [k for k in chosen if k not in run.segments]
    if absent:
        have = ", ".join(map(str, run.segments))
        raise UsageError(f"{run.path}: no segment {', '.join(map(str, absent))} (the run has segments {have})")
    out = run.path / FIGURES_DIR
    todo: list[tuple[Callable[[], Figure], Path, str]] = []
    for k in chosen:
        todo.append((functools.partial(fig5_frame, run, k), out / f"fig5_frames_segment_{k}.png", "png"))
        todo += [(functools.partial(build, run, k), out / f"{stem}_segment_{k}.{fmt}", fmt)
                 for stem, build in _SEGMENT_FIGURES]
    todo += [(functools.partial(build, run), out / f"{stem}.{fmt}", fmt) for stem, build in _RUN_FIGURES]
    rendered: dict[Path, Path] = {}  # final name -> temporary file: every figure is drawn before any is put in place
    done = False
    try:
        out.mkdir(exist_ok=True)
        remove_debris(out)  # of a plot killed outright (we hold the run folder)
        with warnings.catch_warnings():
            # values so large that drawing them overflows: an input problem, not a warning on stderr
            warnings.filterwarnings("error", message="overflow", category=RuntimeWarning)
            for build, path, kind in todo:
                try:
                    rendered[path] = _render(build(), path, kind)
                except RuntimeWarning as exc:
                    raise InputError(f"{run.path}: cannot draw {path.name}: {exc} (values out of range)") from None
                if on_progress is not None:
                    on_progress(len(rendered), len(todo))
        for path in list(rendered):
            os.replace(rendered.pop(path), path)
        done = True
    except OSError as exc:
        raise InputError(f"{out}: cannot write figures ({exc.strerror or exc})") from None
    finally:
        if not done:  # an error or an interruption (SIGINT, SIGTERM) leaves no temporary file, not even one the loop
            remove_debris(out)  # had not recorded yet: the figures folder is ours (we hold the run folder)
    return [path for _, path, _ in todo]
