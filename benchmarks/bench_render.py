"""Benchmark: rendering speed of synthetic dives (issue 3 target: >= 30 frames/s at 640 x 360 on one core).

For each frame size, builds the default simulation (seed 7) and times, on one OpenCV thread:

* scene generation (once per dive),
* rendering alone: ``DiveRenderer.render`` along the default 12 s approach,
* rendering plus mp4v encoding (``pgv.video.source.VideoWriter``, written to a temporary folder),

and prints a table in frames per second. Each rate is over the whole approach (far frames and close ones cost
about the same). Exit status 1 when rendering alone at 640 x 360 is below 30 frames/s.

Run: ``.venv/bin/python benchmarks/bench_render.py`` (about half a minute).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import cv2

from pgv.synthetic import DiveSimulator, SimulationParams
from pgv.video.source import VideoWriter

SIZES = ((640, 360), (1280, 720))
FPS, SEED = 20.0, 7
TARGET_SIZE, TARGET_FPS = (640, 360), 30.0


def bench(width: int, height: int, folder: Path) -> tuple[float, float, float]:
    """(scene generation s, render frames/s, render + encode frames/s) for one frame size."""
    start = time.perf_counter()
    simulator = DiveSimulator(SimulationParams(seed=SEED, width=width, height=height, fps=FPS))
    generation_s = time.perf_counter() - start
    times = [i / FPS for i in range(simulator.frame_count)]
    poses = [simulator.trajectory.pose_at(t) for t in times]
    simulator.renderer.render(poses[0], times[0])  # warm-up

    start = time.perf_counter()
    for pose, t in zip(poses, times, strict=True):
        simulator.renderer.render(pose, t)
    render_fps = len(times) / (time.perf_counter() - start)

    start = time.perf_counter()
    with VideoWriter(folder / f"bench_{width}x{height}.mp4", FPS, width, height) as writer:
        for pose, t in zip(poses, times, strict=True):
            writer.write(simulator.renderer.render(pose, t))
    encode_fps = len(times) / (time.perf_counter() - start)
    return generation_s, render_fps, encode_fps


def main() -> int:
    cv2.setNumThreads(1)
    print(f"pgv simulate rendering, one OpenCV thread, default 12 s approach at {FPS:g} fps (seed {SEED})")
    print(f"{'size':>10} {'scene s':>8} {'render fps':>11} {'+encode fps':>12}")
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        for width, height in SIZES:
            generation_s, render_fps, encode_fps = bench(width, height, Path(tmp))
            print(f"{width:>5}x{height:<4} {generation_s:8.2f} {render_fps:11.1f} {encode_fps:12.1f}")
            if (width, height) == TARGET_SIZE and render_fps < TARGET_FPS:
                failures.append(f"rendering at {width}x{height} runs at {render_fps:.1f} frames/s < {TARGET_FPS:g}")
    for failure in failures:
        print(f"FAIL: {failure}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
