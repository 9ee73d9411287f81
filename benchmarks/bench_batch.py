"""Benchmark: ``pgv batch --jobs 2`` against ``--jobs 1`` (design §12 target: >= 1.7x the throughput on 2 cores).

Renders two synthetic dives (640 x 360, 30 s) and copies them into an archive of 32 videos in a temporary folder
(each copy is analyzed in full; copying only saves rendering time), then times the whole command, as a user runs it,
``python -m pgv batch ARCHIVE --out DIR --jobs J --force``, alternating J = 1 and 2 a few times. The best
wall time of each is kept (the machine may be shared: the best run is the least disturbed one), and the speed-up is
their ratio. Exit status 1 when it is below 1.7.

Starting the command and then its workers costs about 3 s whatever the number of jobs (two interpreters importing
pgv, one after the other), a serial part that bounds the speed-up: ``(S + W) / (S + W / 2)`` for ``W`` seconds of
analysis. The archive holds about 65 s of analysis on one core (an archive of real dives holds hours), so that the
start-up does not hide the parallel part.

Run: ``.venv/bin/python benchmarks/bench_batch.py`` (about four minutes on 2 cores).
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

N_RENDERED, COPIES, DURATION_S, SIZE = 2, 16, 30, "640x360"
N_DIVES = N_RENDERED * COPIES
REPEATS = 2
TARGET = 1.7


def pgv(*args: str) -> None:
    """Run ``python -m pgv ARGS``; a failure stops the benchmark with the command's stderr."""
    proc = subprocess.run([sys.executable, "-m", "pgv", *args], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        sys.exit(f"pgv {' '.join(args)} failed (exit {proc.returncode}):\n{proc.stderr}")


def render(archive: Path) -> None:
    """The rendered dives (seeds 1, 2, ..., two at a time), then their copies."""
    def one(seed: int) -> None:
        pgv("simulate", "--out", str(archive / f"dive{seed}_copy1.mp4"), "--seed", str(seed),
            "--duration", str(DURATION_S), "--size", SIZE, "--quiet")  # fmt: skip
        for copy in range(2, COPIES + 1):
            shutil.copyfile(archive / f"dive{seed}_copy1.mp4", archive / f"dive{seed}_copy{copy}.mp4")

    with ThreadPoolExecutor(2) as pool:
        list(pool.map(one, range(1, N_RENDERED + 1)))


def cpu_of_children() -> float:
    """User + system CPU seconds of the finished child processes (and theirs: the batch's workers)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed_batch(archive: Path, out: Path, jobs: int) -> tuple[float, float]:
    """Wall time and CPU time of one whole ``pgv batch`` command, seconds."""
    cpu, start = cpu_of_children(), time.perf_counter()
    pgv("batch", str(archive), "--out", str(out), "--jobs", str(jobs), "--force")
    return time.perf_counter() - start, cpu_of_children() - cpu


def main() -> int:
    print(f"pgv batch: {N_DIVES} dives of {DURATION_S} s at {SIZE} ({N_RENDERED} rendered, {COPIES} copies each), "
          f"{os.cpu_count()} CPUs, best of {REPEATS} alternating runs per setting")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "archive"
        archive.mkdir()
        start = time.perf_counter()
        render(archive)
        print(f"rendered the archive in {time.perf_counter() - start:.1f} s")
        times: dict[int, list[tuple[float, float]]] = {1: [], 2: []}
        for _ in range(REPEATS):
            for jobs in times:
                load = os.getloadavg()[0]
                wall, cpu = timed_batch(archive, Path(tmp) / f"out{jobs}", jobs)
                times[jobs].append((wall, cpu))
                print(f"  --jobs {jobs}: {wall:6.2f} s wall, {cpu:6.2f} s CPU   (load average before: {load:.2f})")
    best = {jobs: min(t) for jobs, t in times.items()}
    speedup = best[1][0] / best[2][0]
    print(f"{'jobs':>4} {'best wall s':>12} {'CPU s':>7} {'videos/s':>9}")
    for jobs, (wall, cpu) in best.items():
        print(f"{jobs:>4} {wall:12.2f} {cpu:7.2f} {N_DIVES / wall:9.2f}")
    print(f"speed-up of --jobs 2 over --jobs 1: {speedup:.2f}x (target >= {TARGET}x)")
    if speedup < TARGET:
        print(f"FAIL: speed-up {speedup:.2f}x < {TARGET}x")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
