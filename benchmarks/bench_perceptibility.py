"""Benchmark: fast vs naive leave-one-out and greedy selection (design §12; paper Section IV-A, Eq. 4, Eq. 5).

Times both methods of :func:`pgv.perceptibility.leave_one_out` and :func:`pgv.perceptibility.greedy_select` on random
points of a 1280 x 720 image, for tasks ``rot2`` and ``full6`` and n = 10, 50, 200, 1000, checks that they agree
(values to 1e-9 relative, selections identical) and prints a table. Each time is the best of several repetitions
(fewer for the slow naive runs). Exit status 1 when the methods disagree or when fast leave-one-out at n = 200 is less
than 50x faster than naive (design §12).

Run: ``.venv/bin/python benchmarks/bench_perceptibility.py`` (about half a minute).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np

from pgv.perceptibility import Camera, greedy_select, leave_one_out

SIZES = (10, 50, 200, 1000)
TASK_NAMES = ("rot2", "full6")
GREEDY_K = 20
TARGET_N, TARGET_SPEEDUP = 200, 50.0
AGREEMENT_RTOL = 1e-9
#: A timing sample runs the function this long at least (many calls for fast functions), and sampling stops at
#: the first of MAX_REPEATS samples or SAMPLE_BUDGET_S seconds, after at least MIN_REPEATS samples.
MIN_SAMPLE_S, MIN_REPEATS, MAX_REPEATS, SAMPLE_BUDGET_S = 0.02, 3, 7, 1.0


def best_time(fn: Callable[[], object]) -> tuple[float, object]:
    """Best time per call of ``fn`` in seconds, and its result."""
    result = fn()  # warm-up, and the result to check
    calls = 1
    while True:
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        elapsed = time.perf_counter() - start
        if elapsed >= MIN_SAMPLE_S:
            break
        calls *= 10
    samples = [elapsed / calls]
    budget_end = time.perf_counter() + SAMPLE_BUDGET_S
    while len(samples) < MIN_REPEATS or (len(samples) < MAX_REPEATS and time.perf_counter() < budget_end):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls)
    return min(samples), result


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(np.abs(b), np.finfo(float).tiny)
    return float(np.max(np.abs(a - b) / scale, initial=0.0))


def run_case(camera: Camera, task: str, points: np.ndarray, depths: np.ndarray) -> tuple[str, list[str]]:
    """Time one (task, n) case; return its table row and its failures."""
    n = len(points)
    k = min(n, GREEDY_K)
    loo, greedy = {}, {}
    for method in ("naive", "fast"):
        loo[method] = best_time(lambda m=method: leave_one_out(points, camera, task=task, depths=depths, method=m))
        greedy[method] = best_time(lambda m=method: greedy_select(points, camera, k, task, depths, method=m))
    diff = relative_difference(loo["fast"][1], loo["naive"][1])
    agree = diff <= AGREEMENT_RTOL and np.array_equal(greedy["fast"][1], greedy["naive"][1])
    loo_ratio = loo["naive"][0] / loo["fast"][0]
    greedy_ratio = greedy["naive"][0] / greedy["fast"][0]
    row = (
        f"{task:<6} {n:>5} | {loo['naive'][0] * 1e3:>12.3f} {loo['fast'][0] * 1e3:>11.3f} {loo_ratio:>6.1f}x | "
        f"{k:>3} {greedy['naive'][0] * 1e3:>15.3f} {greedy['fast'][0] * 1e3:>14.3f} {greedy_ratio:>5.1f}x | "
        f"{'yes' if agree else 'NO':<5}"
    )
    failures = []
    if not agree:
        failures.append(f"{task} n={n}: fast and naive disagree (LOO max relative difference {diff:.2e})")
    if n == TARGET_N and loo_ratio < TARGET_SPEEDUP:
        failures.append(f"{task} n={n}: fast leave-one-out only {loo_ratio:.1f}x faster than naive")
    return row, failures


def main() -> int:
    camera = Camera(1280, 720, 640.0)
    rng = np.random.default_rng(20240601)
    header = (
        f"{'task':<6} {'n':>5} | {'LOO naive ms':>12} {'LOO fast ms':>11} {'ratio':>7} | "
        f"{'k':>3} {'greedy naive ms':>15} {'greedy fast ms':>14} {'ratio':>6} | {'agree':<5}"
    )
    print(header)
    print("-" * len(header))
    failures = []
    for task in TASK_NAMES:
        for n in SIZES:
            points = rng.uniform([0.0, 0.0], [1279.0, 719.0], size=(n, 2))
            depths = rng.uniform(1.0, 10.0, size=n)
            row, case_failures = run_case(camera, task, points, depths)
            print(row, flush=True)
            failures += case_failures
    print()
    print(f"target (§12): fast leave-one-out >= {TARGET_SPEEDUP:.0f}x naive at n = {TARGET_N}, identical results")
    for failure in failures:
        print(f"FAIL: {failure}")
    print("PASS" if not failures else f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
