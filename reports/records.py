"""Turn one :class:`pgv.perceptibility.pipeline.FrameResult` into the rows of the three tables (design §8)."""

from __future__ import annotations

from typing import Any

from pgv.perceptibility.pipeline import FrameResult

__all__ = ["frame_rows"]


def frame_rows(r: FrameResult) -> tuple[list[dict[str, Any]], dict[str, Any], list[dict[str, Any]]]:
    """Rows for ``foas.csv`` (one per FOA), ``overall.csv`` (one) and ``removed.csv`` (one per removed vertex)."""
    foas = [
        {
            "frame": r.frame,
            "time_s": r.time_s,
            "foa_id": int(r.ids[i]),
            "x_px": r.xy[i, 0],
            "y_px": r.xy[i, 1],
            "saliency": r.saliency[i],
            "perceptibility": r.perceptibility[i],
            "is_vertex": bool(r.is_vertex[i]),
            "removed": bool(r.removed[i]),
            "is_new": bool(r.is_new[i]),
            "perceptibility_without": r.perceptibility_without[i],
        }
        for i in range(r.n_foas)
    ]
    x0, y0, x1, y1 = r.mask_box
    overall = {
        "frame": r.frame,
        "time_s": r.time_s,
        "segment": r.segment,
        "mask_scale": r.mask_scale,
        "n_foas": r.n_foas,
        "n_vertices": int(r.is_vertex.sum()),
        "perceptibility": r.overall,
        "threshold": r.threshold,
        "n_removed": int(r.removed.sum()),
        "hull_cx_px": r.hull_centre[0],
        "hull_cy_px": r.hull_centre[1],
        "error_x_px": r.error_px[0],
        "error_y_px": r.error_px[1],
        "yaw_rate_cmd": r.yaw_rate,
        "status": r.status,
        "error_x_deg": r.error_deg[0],
        "error_y_deg": r.error_deg[1],
        "pitch_rate_cmd": r.pitch_rate,
        "n_lost": r.n_lost,
        "n_new": r.n_new,
        "n_candidates": r.n_candidates,
        "mask_x0_px": x0,
        "mask_y0_px": y0,
        "mask_x1_px": x1,
        "mask_y1_px": y1,
        "most_relevant_x_px": r.most_relevant[0],
        "most_relevant_y_px": r.most_relevant[1],
    }
    removed = [
        {
            "frame": r.frame,
            "time_s": r.time_s,
            "foa_id": int(r.ids[i]),
            "x_px": r.xy[i, 0],
            "y_px": r.xy[i, 1],
            "perceptibility": r.perceptibility[i],
            "perceptibility_without": r.perceptibility_without[i],
            "threshold": r.threshold,
        }
        for i in range(r.n_foas)
        if r.removed[i]
    ]
    return foas, overall, removed
