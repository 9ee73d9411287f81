"""A small, realistic pgv run folder for tests, made without the analyzer (design §8).

A camera approaches a reef-like scene of coloured Gaussian blobs with a sinusoidal yaw sway; the video is
the scene warped by that motion. FOAs are blob centres inside the attention mask, tracked by blob identity
(lost when they leave the mask), classified as the paper does under ``rot2`` (Eq. 3: individual
perceptibility ``f² + u² + v²``; overall ``sqrt(det(JᵀJ))``; Section IV-A with the ``paper`` rule) and replaced
by the unused blobs nearest the most relevant point. A PD law gives the yaw-rate command. A short occlusion
in segment 2 leaves two FOAs (status ``too_few_foas``). Everything comes from one seeded generator.

Use :func:`build_run`; other tests may import it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import ConvexHull

from pgv.reports.manifest import file_sha256, write_manifest
from pgv.reports.tables import FOAS, OVERALL, REMOVED, SegmentTables, segment_dir_name


@dataclass(frozen=True)
class FixtureSpec:
    """What :func:`build_run` makes: image size in px, frame rate in fps, segment lengths in frames."""

    width: int = 320
    height: int = 240
    fps: float = 10.0
    frames_per_segment: int = 30
    mask_scales: tuple[float, ...] = (1 / 3, 1 / 2, 1.0)
    n_foas: int = 10
    n_blobs: int = 500
    seed: int = 0
    kp: float = 0.002
    kd: float = 0.0005
    #: frames of segment 2 (0-based within it) where an occlusion leaves only two FOAs
    occluded: tuple[int, ...] = (12, 13)

    @property
    def focal(self) -> float:
        """fx = fy for a 90° horizontal field of view, px."""
        return self.width / 2.0


_SCENE = (1200, 900)  # scene texture size, px


def _scene(spec: FixtureSpec, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scene texture (BGR), blob centres (B, 2) in scene px and blob saliencies (B,)."""
    w, h = _SCENE
    texture = np.zeros((h, w, 3), np.float32)
    texture[:] = (110, 90, 30)  # blue-green water tint, BGR
    centres = rng.uniform((60, 60), (w - 60, h - 60), size=(spec.n_blobs, 2))
    centres[0] = (w / 2 + 8, h / 2 - 5)  # the prominent target region, near the centre
    saliency = rng.uniform(0.15, 0.8, spec.n_blobs)
    saliency[0] = 1.0
    for (x, y), s in zip(centres, saliency, strict=True):
        colour = (40 + 60 * rng.random(), 60 + 120 * s, 120 + 135 * s)  # warmer blobs are more salient
        cv2.circle(texture, (round(x), round(y)), round(6 + 8 * s), colour, -1, cv2.LINE_AA)
    texture = cv2.GaussianBlur(texture, (0, 0), 3.0)
    return np.clip(texture, 0, 255).astype(np.uint8), centres, saliency


def _camera_motion(spec: FixtureSpec, t: float, duration: float) -> tuple[float, np.ndarray]:
    """Zoom (image px per scene px) and image shift (px) at time t: an approach with yaw sway."""
    zoom = 0.35 + 0.75 * (t / duration) ** 1.5
    shift = np.array([18.0 * np.sin(2 * np.pi * t / 4.0), 6.0 * np.sin(2 * np.pi * t / 7.0 + 1.0)])
    return zoom, shift


def _to_image(points: np.ndarray, zoom: float, shift: np.ndarray, spec: FixtureSpec) -> np.ndarray:
    centre_img = np.array([(spec.width - 1) / 2, (spec.height - 1) / 2])
    return (points - np.array(_SCENE) / 2) * zoom + centre_img + shift


def _jacobian_rot2(uv: np.ndarray, f: float) -> np.ndarray:
    """Stacked rotation-only interaction matrix (design §2, columns ωx, ωy), shape (2N, 2)."""
    u, v = uv[:, 0], uv[:, 1]
    rows = np.empty((len(uv), 2, 2))
    rows[:, 0, 0] = u * v / f
    rows[:, 0, 1] = -(f**2 + u**2) / f
    rows[:, 1, 0] = (f**2 + v**2) / f
    rows[:, 1, 1] = -u * v / f
    return rows.reshape(-1, 2)


def _overall(uv: np.ndarray, f: float) -> float:
    """Overall perceptibility sqrt(det(JᵀJ)) (k > m), px²."""
    j = _jacobian_rot2(uv, f)
    return float(np.sqrt(max(np.linalg.det(j.T @ j), 0.0)))


def _mask_box(spec: FixtureSpec, scale: float) -> tuple[float, float, float, float]:
    mw, mh = scale * spec.width, scale * spec.height
    x0, y0 = (spec.width - mw) / 2, (spec.height - mh) / 2
    return x0, y0, x0 + mw, y0 + mh


def _inside(xy: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    x0, y0, x1, y1 = box
    return (xy[:, 0] >= x0) & (xy[:, 0] < x1) & (xy[:, 1] >= y0) & (xy[:, 1] < y1)


def build_run(
    run_dir: Path,
    *,
    spec: FixtureSpec = FixtureSpec(),
    video_path: Path | None = None,
    status: str = "complete",
) -> Path:
    """Write a run folder (``run.json`` and every segment's three tables) and its video.

    Parameters
    ----------
    run_dir : Path
        The run folder to create.
    spec : FixtureSpec
        Sizes, segments and seed.
    video_path : Path, optional
        Where the video goes (named in the manifest); default ``run_dir.parent / "reef_fixture.mp4"``.
    status : str
        Manifest status to write (``"running"`` makes an incomplete run).

    Returns
    -------
    Path
        ``run_dir``.
    """
    rng = np.random.default_rng(spec.seed)
    video_path = video_path or run_dir.parent / "reef_fixture.mp4"
    run_dir.mkdir(parents=True, exist_ok=True)
    texture, blobs, blob_saliency = _scene(spec, rng)
    f = spec.focal
    centre = np.array([(spec.width - 1) / 2, (spec.height - 1) / 2])
    n_frames = spec.frames_per_segment * len(spec.mask_scales)
    duration = n_frames / spec.fps

    writer = cv2.VideoWriter(str(video_path), cv2.VideoWriter_fourcc(*"mp4v"), spec.fps, (spec.width, spec.height))
    foa_blob: dict[int, int] = {}  # FOA id -> blob index
    new_ids: set[int] = set()
    next_id = 0
    prev_error: np.ndarray | None = None
    segments = []
    frame = 0
    for k, scale in enumerate(spec.mask_scales, start=1):
        tables = SegmentTables(run_dir / segment_dir_name(k))
        box = _mask_box(spec, scale)
        first = frame
        for local in range(spec.frames_per_segment):
            t = frame / spec.fps
            zoom, shift = _camera_motion(spec, t, duration)
            affine = np.array([[zoom, 0, 0], [0, zoom, 0]], dtype=np.float64)
            affine[:, 2] = _to_image(np.zeros((1, 2)), zoom, shift, spec)[0]  # where the scene origin lands
            image = cv2.warpAffine(texture, affine, (spec.width, spec.height), flags=cv2.INTER_LINEAR)
            noise = rng.normal(0.0, 2.0, image.shape)
            writer.write(np.clip(image + noise, 0, 255).astype(np.uint8))

            blob_xy = _to_image(blobs, zoom, shift, spec)
            candidates = np.flatnonzero(_inside(blob_xy, box))
            relevant = candidates[np.argmax(blob_saliency[candidates])]
            if not foa_blob:  # first frame: the N most salient candidates
                for c in candidates[np.argsort(-blob_saliency[candidates])][: spec.n_foas]:
                    foa_blob[next_id] = int(c)
                    new_ids.add(next_id)
                    next_id += 1
            lost = [i for i, b in foa_blob.items() if not _inside(blob_xy[b : b + 1], box)[0]]
            if k == 2 and local in spec.occluded:
                lost += [i for i in sorted(foa_blob)[2:] if i not in lost]
            for i in lost:
                del foa_blob[i]
            ids = np.array(sorted(foa_blob), dtype=int)
            xy = blob_xy[[foa_blob[i] for i in ids]].reshape(-1, 2) + rng.normal(0.0, 0.3, (len(ids), 2))
            uv = xy - centre
            individual = f**2 + (uv**2).sum(axis=1)
            is_vertex = np.zeros(len(ids), bool)
            removed = np.zeros(len(ids), bool)
            without = np.full(len(ids), np.nan)
            threshold = np.nan
            if len(ids) >= 3:
                status_text = "ok"
                vertices = ConvexHull(xy).vertices
                is_vertex[vertices] = True
                for j in vertices:
                    without[j] = _overall(np.delete(uv, j, axis=0), f)
                threshold = float(np.nanmean(without[vertices]))
                removed = is_vertex & (without > threshold)  # Section IV-A steps 4-5, rule "paper"
                hull_c = _polygon_centroid(xy[vertices])
            else:
                status_text = "too_few_foas"
                hull_c = xy.mean(axis=0) if len(ids) else centre.copy()
            error = hull_c - centre
            d_error = np.zeros(2) if prev_error is None else (error - prev_error) * spec.fps
            command = spec.kp * error + spec.kd * d_error
            prev_error = error

            tables.write(
                FOAS,
                [
                    {
                        "frame": frame, "time_s": t, "foa_id": int(i), "x_px": xy[n, 0], "y_px": xy[n, 1],
                        "saliency": float(np.clip(blob_saliency[foa_blob[i]] + rng.normal(0, 0.02), 0, 1)),
                        "perceptibility": individual[n], "is_vertex": is_vertex[n], "removed": removed[n],
                        "is_new": int(i) in new_ids, "perceptibility_without": without[n],
                    }
                    for n, i in enumerate(ids)
                ],
            )  # fmt: skip
            tables.write(
                REMOVED,
                [
                    {
                        "frame": frame, "time_s": t, "foa_id": int(ids[n]), "x_px": xy[n, 0], "y_px": xy[n, 1],
                        "perceptibility": individual[n], "perceptibility_without": without[n],
                        "threshold": threshold,
                    }
                    for n in np.flatnonzero(removed)
                ],
            )  # fmt: skip
            n_new = len(new_ids)
            for n in np.flatnonzero(removed):
                del foa_blob[int(ids[n])]
            # Section 5.3: refill to N with the unused candidates nearest the most relevant point; new ids next frame.
            used = set(foa_blob.values())
            free = [c for c in candidates if c not in used]
            free.sort(key=lambda c: np.hypot(*(blob_xy[c] - blob_xy[relevant])))
            new_ids = set()
            for c in free[: max(0, spec.n_foas - len(foa_blob))]:
                foa_blob[next_id] = int(c)
                new_ids.add(next_id)
                next_id += 1
            tables.write(
                OVERALL,
                [
                    {
                        "frame": frame, "time_s": t, "segment": k, "mask_scale": scale, "n_foas": len(ids),
                        "n_vertices": int(is_vertex.sum()), "perceptibility": _overall(uv, f) if len(ids) else np.nan,
                        "threshold": threshold, "n_removed": int(removed.sum()),
                        "hull_cx_px": hull_c[0], "hull_cy_px": hull_c[1],
                        "error_x_px": error[0], "error_y_px": error[1], "yaw_rate_cmd": command[0],
                        "status": status_text,
                        "error_x_deg": np.degrees(np.arctan(error[0] / f)),
                        "error_y_deg": np.degrees(np.arctan(error[1] / f)),
                        "pitch_rate_cmd": command[1], "n_lost": len(lost), "n_new": n_new,
                        "n_candidates": len(candidates),
                        "mask_x0_px": box[0], "mask_y0_px": box[1], "mask_x1_px": box[2], "mask_y1_px": box[3],
                        "most_relevant_x_px": blob_xy[relevant, 0], "most_relevant_y_px": blob_xy[relevant, 1],
                    }
                ],
            )  # fmt: skip
            frame += 1
        tables.commit()
        segments.append(
            {
                "index": k,
                "first_frame": first,
                "last_frame": frame - 1,
                "first_time_s": first / spec.fps,
                "last_time_s": (frame - 1) / spec.fps,
                "mask_scale_start": scale,
                "mask_scale_end": scale,
                "frames": frame - first,
            }
        )
    writer.release()

    write_manifest(
        run_dir,
        {
            "status": status,
            "pgv_version": "0.1.0",
            "input": {
                "path": str(video_path.resolve()),
                "name": video_path.name,
                "size_bytes": video_path.stat().st_size,
                "sha256": file_sha256(video_path),
                "frames": n_frames,
                "fps": spec.fps,
                "width": spec.width,
                "height": spec.height,
                "decode_failures": 0,
            },
            "camera": {"width": spec.width, "height": spec.height, "fx": f, "fy": f, "cx": centre[0], "cy": centre[1]},
            "parameters": {"rule": "paper", "task": "rot2", "n_foas": spec.n_foas, "kp": spec.kp, "kd": spec.kd},
            "segments": segments,
            "timings": {"total_s": 1.0},
            "counts": {"frames": n_frames, "foa_ids": next_id},
            "warnings": [],
        },
    )
    return run_dir


def _polygon_centroid(vertices: np.ndarray) -> np.ndarray:
    """Area centroid of a convex polygon given its vertices in hull order, px."""
    x, y = vertices[:, 0], vertices[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = cross.sum() / 2
    return np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6 * area)
