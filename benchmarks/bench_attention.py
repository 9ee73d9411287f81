"""Per-frame cost of attention, superpixels and FOA tracking (design §12), in milliseconds per stage.

Frames come from the real aquarium clip (``../shared/real``) resized to each size, or from a seeded synthetic
textured scene when the clip is absent; they are decoded before timing. For each frame size and mask scale
(the default segments: 1/3, 1/2, 1 of each side) the median time of each stage is printed:

* ``resize``: the mask sub-image to processing resolution; ``colour``: lαβ + stretch; ``saliency``: the
  Itti–Koch–Niebur map; ``slic``: superpixels and descriptors (the rest of ``find_candidates``);
* ``gray``: the caller's ``cv2.cvtColor`` for the tracker; ``update``: LK refinement + matching;
  ``replace``: refill to N FOAs; ``total``: the sum, the cost pgv adds per frame for this part;
* for reference, ``skimage slic`` at the same size and grid (3 iterations, no connectivity pass).

Usage::

    .venv/bin/python benchmarks/bench_attention.py [--frames 150] [--threads 1] [--malloc-tuning]

``--malloc-tuning`` raises glibc's mmap and trim thresholds first (as a CLI could at start-up): every numpy
temporary above 128 KB is otherwise a fresh mmap whose pages fault in on first touch.
"""

from __future__ import annotations

import argparse
import ctypes
import math
import time
from pathlib import Path

import cv2
import numpy as np

REAL_CLIP = Path(__file__).resolve().parents[2] / "shared" / "real" / "aquarium_rockwall_fish.mp4"
SIZES = ((640, 360), (1280, 720))
MASK_SCALES = (1 / 3, 1 / 2, 1.0)


def tune_malloc() -> None:
    """Keep freed memory in the heap instead of returning it to the OS (glibc ``mallopt``)."""
    libc = ctypes.CDLL("libc.so.6")
    m_trim_threshold, m_mmap_threshold = -1, -3
    libc.mallopt(m_mmap_threshold, 64 << 20)
    libc.mallopt(m_trim_threshold, 256 << 20)


def load_frames(n: int, size: tuple[int, int]) -> list[np.ndarray]:
    """``n`` BGR frames of ``size``: the real clip if present, else a drifting synthetic reef texture."""
    if REAL_CLIP.exists():
        capture = cv2.VideoCapture(str(REAL_CLIP))
        frames = []
        while len(frames) < n:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(cv2.resize(frame, size, interpolation=cv2.INTER_AREA))
        capture.release()
        return frames
    rng = np.random.default_rng(0)
    w, h = size
    texture = cv2.GaussianBlur(rng.normal(0, 1, (h + n, w + n)).astype(np.float32), (0, 0), 3.0)
    canvas = np.array([150, 135, 70], np.float32) + 300 * texture[..., None] * np.array([1, 0.9, 0.6], np.float32)
    for _ in range(40):
        cv2.circle(canvas, (int(rng.integers(w + n)), int(rng.integers(h + n))), 12, (60, 110, 230), -1)
    canvas = np.clip(canvas, 0, 255).astype(np.uint8)
    return [np.ascontiguousarray(canvas[k : k + h, k : k + w]) for k in range(n)]


def mask_box(width: int, height: int, scale: float) -> tuple[int, int, int, int]:
    """The centred mask of sides ``scale · (W, H)`` (as pgv.perceptibility.mask does)."""
    w, h = max(1, round(scale * width)), max(1, round(scale * height))
    x0, y0 = (width - w) // 2, (height - h) // 2
    return x0, y0, x0 + w, y0 + h


def bench(frames: list[np.ndarray], scale: float) -> dict[str, float]:
    """Median milliseconds per stage over ``frames`` with the mask at ``scale``."""
    from skimage.segmentation import slic

    from pgv.perceptibility.attention import downsample, lab_for_attention, processing_size, saliency_from_lab
    from pgv.perceptibility.params import AttentionParams, SuperpixelParams
    from pgv.perceptibility.superpixels import find_candidates
    from pgv.perceptibility.tracking import FoaTracker

    attention, superpixels = AttentionParams(), SuperpixelParams()
    tracker = FoaTracker()
    height, width = frames[0].shape[:2]
    x0, y0, x1, y1 = box = mask_box(width, height, scale)
    nominal = processing_size(x1 - x0, y1 - y0, long_side=attention.long_side)
    step = max(1, round(math.sqrt(nominal[0] * nominal[1] / superpixels.n_segments)))
    size = processing_size(x1 - x0, y1 - y0, long_side=attention.long_side, multiple=step)
    times: dict[str, list[float]] = {}

    def timed(name, fn, *args, **kwargs):
        start = time.perf_counter()
        out = fn(*args, **kwargs)
        times.setdefault(name, []).append((time.perf_counter() - start) * 1e3)
        return out

    for frame in frames:
        small = timed("resize", downsample, frame[y0:y1, x0:x1], size)
        lab = timed("colour", lab_for_attention, small, params=attention)
        timed("saliency", saliency_from_lab, lab, params=attention)
        candidates = timed("find_candidates", find_candidates, frame, box)
        gray = timed("gray", cv2.cvtColor, frame, cv2.COLOR_BGR2GRAY)
        timed("update", tracker.update, candidates, gray)
        timed("replace", tracker.replace, [], candidates)
        timed(
            "skimage slic",
            slic,
            lab,
            n_segments=(size[0] // step) * (size[1] // step),
            compactness=superpixels.compactness,
            max_num_iter=superpixels.n_iter,
            convert2lab=False,
            enforce_connectivity=False,
            start_label=0,
        )
    median = {name: float(np.median(values)) for name, values in times.items()}
    median["slic"] = median["find_candidates"] - median["resize"] - median["colour"] - median["saliency"]
    median["total"] = median["find_candidates"] + median["gray"] + median["update"] + median["replace"]
    median["processing_px"] = size[0] * size[1]
    return median


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150, help="frames per size (default 150)")
    parser.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (default 1, as in batch workers)")
    parser.add_argument("--malloc-tuning", action="store_true", help="raise glibc's mmap/trim thresholds first")
    args = parser.parse_args()
    if args.malloc_tuning:
        tune_malloc()
    cv2.setNumThreads(args.threads)
    source = "real clip" if REAL_CLIP.exists() else "synthetic texture"
    print(f"frames: {args.frames} from the {source}; cv2 threads: {args.threads}; malloc tuning: {args.malloc_tuning}")
    columns = ("resize", "colour", "saliency", "slic", "gray", "update", "replace", "total", "skimage slic")
    print(f"{'size':>10} {'mask':>5} " + " ".join(f"{c:>12}" for c in columns))
    for size in SIZES:
        frames = load_frames(args.frames, size)
        for scale in MASK_SCALES:
            result = bench(frames, scale)
            label = f"{size[0]}x{size[1]}"
            print(f"{label:>10} {scale:5.2f} " + " ".join(f"{result[c]:12.2f}" for c in columns))


if __name__ == "__main__":
    main()
