"""Peak memory of ``pgv analyze`` on a dive and on one 10× longer (design §12: the ratio must be at most 1.1).

Each run is a fresh ``python -m pgv analyze`` subprocess at default settings; its peak resident set size is the
kernel's ``ru_maxrss`` from ``os.wait4`` of that one child, which on Linux is the largest of the child and the
descendants it reaped (its decoding process). The dives are ``pgv simulate`` renders (default
640 × 360 at 20 frames/s, 3 s and 30 s, seed 3), made once and cached (:mod:`dive_cache`). A ratio above 1.1 means
something accumulates per frame: look for per-frame results kept in lists, or tables buffered in memory.

Usage::

    .venv/bin/python benchmarks/bench_memory.py [--size 640x360] [--short 3] [--factor 10]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bytecode import ensure_bytecode
from dive_cache import DEFAULT_CACHE, cached_dive

#: design §12: peak RSS on the longer dive at most this multiple of the shorter one's.
TARGET_RATIO = 1.1


def peak_rss_mb(video: Path, run_dir: Path) -> tuple[float, float]:
    """Peak RSS (MB) and wall seconds of one ``pgv analyze`` subprocess on ``video``."""
    start = time.perf_counter()
    command = [sys.executable, "-m", "pgv", "analyze", str(video), "--out", str(run_dir), "--force", "--quiet"]
    process = subprocess.Popen(command, cwd=run_dir.parent)  # outside the checkout: PYTHONPATH picks the pgv
    _, status, usage = os.wait4(process.pid, 0)  # this child and its reaped decoder, not every child
    process.returncode = os.waitstatus_to_exitcode(status)
    seconds = time.perf_counter() - start
    if process.returncode:
        raise subprocess.CalledProcessError(process.returncode, command)
    return usage.ru_maxrss / 1024, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x360", help="dive frame size WIDTHxHEIGHT (default 640x360)")
    parser.add_argument("--short", type=float, default=3.0, help="length of the short dive, seconds (default 3)")
    parser.add_argument("--factor", type=float, default=10.0, help="the long dive is this many times longer")
    parser.add_argument("--fps", type=float, default=20.0, help="dive frame rate (default 20)")
    parser.add_argument("--seed", type=int, default=3, help="dive seed (default 3)")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help=f"dive cache (default {DEFAULT_CACHE})")
    args = parser.parse_args()
    ensure_bytecode()
    width, height = (int(v) for v in args.size.lower().split("x"))
    short, _ = cached_dive(width, height, args.short, fps=args.fps, seed=args.seed, cache=args.cache)
    long, _ = cached_dive(width, height, args.short * args.factor, fps=args.fps, seed=args.seed, cache=args.cache)
    with tempfile.TemporaryDirectory(prefix="pgv-bench-memory-") as tmp:
        rss_short, s_short = peak_rss_mb(short, Path(tmp) / "short")
        rss_long, s_long = peak_rss_mb(long, Path(tmp) / "long")
    ratio = rss_long / rss_short
    verdict = "met" if ratio <= TARGET_RATIO else "MISSED"
    print(f"pgv analyze peak RSS ({width}x{height}, default settings, one subprocess each):")
    print(f"  {short.name:<48} {rss_short:8.1f} MB  ({s_short:.1f} s)")
    print(f"  {long.name:<48} {rss_long:8.1f} MB  ({s_long:.1f} s)")
    print(f"  ratio {ratio:.3f} (target <= {TARGET_RATIO}: {verdict})")


if __name__ == "__main__":
    main()
