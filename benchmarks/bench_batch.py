"""Benchmark: ``pgv batch --jobs 2`` against ``--jobs 1``, and a rerun of a complete batch (design §12).

Targets: ``--jobs 2`` at least 1.7x the throughput of ``--jobs 1`` on 2 cores, and a rerun of a batch whose runs are
all complete within 1 s (it only reads the manifests: planning imports neither numpy nor OpenCV nor the analysis).

Renders two synthetic dives (640 x 360, 10 s, seeds 1 and 2) and copies them into an archive of 8 videos in a
temporary folder (each copy is analyzed in full; copying only saves rendering time), then times whole commands, as a
user runs them, ``python -m pgv batch ARCHIVE --out DIR --jobs J --force``, alternating J = 1 and 2 for ``--rounds``
rounds; the speed-up is the median of the per-round ratios (each round's two runs are seconds apart, so load from
other processes falls on both alike). Then it times the same command without ``--force`` on the complete output
folder (the rerun), median of the rounds. ``--dives`` and ``--duration`` change the archive.

Starting the command costs ~0.3 s and each worker imports numpy, OpenCV and the analysis once (~0.5 s, in parallel
with the other workers); that serial part bounds the speed-up: ``(S + W) / (S + W / 2)`` for ``W`` seconds of
analysis on one core.

Exit status 1 when a target is missed. Run: ``.venv/bin/python benchmarks/bench_batch.py [--rounds 3]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from bytecode import ensure_bytecode

N_RENDERED, SIZE = 2, "640x360"
TARGET_SPEEDUP = 1.7
TARGET_RERUN_S = 1.0


def pgv(*args: str) -> None:
    """Run ``python -m pgv ARGS``; a failure stops the benchmark with the command's stderr."""
    proc = subprocess.run([sys.executable, "-m", "pgv", *args], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        sys.exit(f"pgv {' '.join(args)} failed (exit {proc.returncode}):\n{proc.stderr}")


def render(archive: Path, dives: int, duration_s: float) -> None:
    """The rendered dives (seeds 1, 2, two at a time), then copies up to ``dives`` videos."""
    copies = -(-dives // N_RENDERED)

    def one(seed: int) -> None:
        first = archive / f"dive{seed}_copy1.mp4"
        pgv("simulate", "--out", str(first), "--seed", str(seed), "--duration", f"{duration_s:g}", "--size", SIZE,
            "--quiet")
        for copy in range(2, copies + 1):
            if (seed - 1) * copies + copy <= dives:
                shutil.copyfile(first, archive / f"dive{seed}_copy{copy}.mp4")

    with ThreadPoolExecutor(N_RENDERED) as pool:
        list(pool.map(one, range(1, N_RENDERED + 1)))


def cpu_of_children() -> float:
    """User + system CPU seconds of the finished child processes (and theirs: the batch's workers)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed_batch(archive: Path, out: Path, jobs: int, *, force: bool = True) -> tuple[float, float]:
    """Wall time and CPU time of one whole ``pgv batch`` command, seconds."""
    cpu, start = cpu_of_children(), time.perf_counter()
    pgv("batch", str(archive), "--out", str(out), "--jobs", str(jobs), "--quiet", *(["--force"] if force else []))
    return time.perf_counter() - start, cpu_of_children() - cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dives", type=int, default=8, help="videos in the archive (default 8)")
    parser.add_argument("--duration", type=float, default=10.0, help="length of each dive, seconds (default 10)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds (default 3)")
    args = parser.parse_args()
    ensure_bytecode()
    print(f"pgv batch: {args.dives} dives of {args.duration:g} s at {SIZE} ({N_RENDERED} rendered, the others "
          f"copies), {os.cpu_count()} CPUs, {args.rounds} alternating rounds")
    with tempfile.TemporaryDirectory(prefix="pgv-bench-batch-") as tmp:
        archive = Path(tmp) / "archive"
        archive.mkdir()
        start = time.perf_counter()
        render(archive, args.dives, args.duration)
        print(f"rendered the archive in {time.perf_counter() - start:.1f} s")
        times: dict[int, list[tuple[float, float]]] = {1: [], 2: []}
        reruns = []
        for _ in range(args.rounds):
            for jobs in times:
                load = os.getloadavg()[0]
                wall, cpu = timed_batch(archive, Path(tmp) / f"out{jobs}", jobs)
                times[jobs].append((wall, cpu))
                print(f"  --jobs {jobs}: {wall:6.2f} s wall, {cpu:6.2f} s CPU   (load average before: {load:.2f})")
            wall, _ = timed_batch(archive, Path(tmp) / "out2", 2, force=False)
            reruns.append(wall)
            print(f"  rerun of the complete batch: {wall:6.2f} s wall")
    speedups = [one[0] / two[0] for one, two in zip(times[1], times[2], strict=True)]
    speedup, rerun = statistics.median(speedups), statistics.median(reruns)
    print(f"{'jobs':>4} {'median wall s':>14} {'CPU s':>7} {'videos/s':>9}")
    for jobs, rows in times.items():
        wall = statistics.median(w for w, _ in rows)
        cpu = statistics.median(c for _, c in rows)
        print(f"{jobs:>4} {wall:14.2f} {cpu:7.2f} {args.dives / wall:9.2f}")
    print(f"speed-up of --jobs 2 over --jobs 1: median {speedup:.2f}x of rounds "
          f"{', '.join(f'{s:.2f}' for s in speedups)} (target >= {TARGET_SPEEDUP}x: "
          f"{'met' if speedup >= TARGET_SPEEDUP else 'MISSED'})")
    print(f"rerun of a complete batch: median {rerun:.2f} s (target <= {TARGET_RERUN_S:g} s: "
          f"{'met' if rerun <= TARGET_RERUN_S else 'MISSED'})")
    return 0 if speedup >= TARGET_SPEEDUP and rerun <= TARGET_RERUN_S else 1


if __name__ == "__main__":
    sys.exit(main())
