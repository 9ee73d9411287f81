"""Throughput of ``pgv analyze`` against decoding alone and a plain OpenCV KLT tracker (design §12), with accuracy.

On a generated dive (default 1280 × 720, 20 s at 20 frames/s, seed 3; rendered once by ``pgv simulate`` and cached,
see :mod:`dive_cache`) one run of this script measures, in interleaved rounds so that load from other processes
falls on all three alike:

* **decode**: ``cv2.VideoCapture.read`` of every frame (OpenCV's FFmpeg backend, default threads), nothing else;
* **KLT**: a plain OpenCV tracking pipeline at full resolution: decode, ``cvtColor`` to grey,
  ``goodFeaturesToTrack`` (``--corners`` corners, quality 0.01, spacing 10 px) every ``--redetect`` frames and
  ``calcOpticalFlowPyrLK`` (OpenCV's defaults: 21 × 21 window, 3 pyramid levels) every frame;
* **pgv**: :func:`pgv.run.analyze_video` at default settings into a temporary run folder, which is all that
  ``pgv analyze`` does after start-up: claim the folder, hash the input, decode, analyze, write and commit. By
  default it decodes in a forked child process (:mod:`pgv.video.forked`), which also attends to the frames while the
  analysis lags behind it; the per-stage table shows both processes' stages, the child's marked ``[background]``.

It prints each one's frames/s (median over the rounds), the ratios pgv/decode and pgv/KLT (median of the
per-round ratios, each round's three measurements being seconds apart) against the design §12 targets, where pgv's
time goes per stage (from the run manifest of the median round), and the accuracy of the analysis: for each
segment, the fraction of FOA rows on the target and the median 10-frame drift
(:func:`pgv.evaluation.metrics.lagged_drift`), on the benchmark dive and on the bundled sample (acceptance:
segments 2 and 3 at least 90% and at most 3 px). ``--json`` saves the results; ``--before`` prints a saved run's
beside them (e.g. one made on the code before a change, with ``PYTHONPATH`` pointing at that checkout).

Usage::

    .venv/bin/python benchmarks/bench_throughput.py [--rounds 3] [--prefetch thread] [--json after.json]
        [--before before.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from dive_cache import DEFAULT_CACHE, cached_dive

from pgv.evaluation.labels import on_target
from pgv.evaluation.metrics import lagged_drift
from pgv.perceptibility.params import AnalysisParams
from pgv.reports.tables import FOAS
from pgv.run import analyze_video
from pgv.synthetic.truth import read_truth, truth_path_for

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "reef_approach.mp4"
#: design §12: pgv at least this fraction of decode-only frames/s, and at least the KLT pipeline's.
TARGET_VS_DECODE = 0.5
TARGET_VS_KLT = 1.0
#: Acceptance of the analyzer (issue 4), checked on segments 2 and 3.
ON_TARGET_MIN = 0.90
DRIFT_MEDIAN_MAX_PX = 3.0
DRIFT_LAG = 10
#: Manifest timings, in the order of the data flow, and what they are called here.
STAGES = {
    "decode_s": "decode",
    "prepare_s": "prepare (mask resize, grey, halving)",
    "attention_ahead_s": "attention, of the frames attended ahead",
    "superpixels_ahead_s": "superpixels, of the frames attended ahead",
    "decode_wait_s": "waiting for decoded frames",
    "attention_s": "attention (colour, saliency)",
    "superpixels_s": "superpixels (SLIC, descriptors)",
    "tracking_s": "tracking (LK, matching, replacement)",
    "classification_s": "classification (hull, leave-one-out)",
    "servo_s": "servo",
    "write_s": "writing (rows, CSV)",
}


def measure_decode(video: Path) -> tuple[int, float]:
    """Frames decoded and seconds taken, reading every frame with OpenCV."""
    start = time.perf_counter()
    capture = cv2.VideoCapture(str(video), cv2.CAP_FFMPEG)
    frames = 0
    while capture.read()[0]:
        frames += 1
    capture.release()
    return frames, time.perf_counter() - start


def measure_klt(video: Path, *, corners: int, redetect: int) -> tuple[int, float]:
    """Frames and seconds of the plain KLT pipeline (module docstring) over the whole video."""
    start = time.perf_counter()
    capture = cv2.VideoCapture(str(video), cv2.CAP_FFMPEG)
    frames, previous, points = 0, None, None
    while True:
        ok, image = capture.read()
        if not ok:
            break
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if previous is not None and points is not None and len(points):
            points, status, _ = cv2.calcOpticalFlowPyrLK(previous, gray, points, None)
            points = points[status.ravel() == 1].reshape(-1, 1, 2)
        if frames % redetect == 0:
            points = cv2.goodFeaturesToTrack(gray, maxCorners=corners, qualityLevel=0.01, minDistance=10)
        previous = gray
        frames += 1
    capture.release()
    return frames, time.perf_counter() - start


def measure_pgv(video: Path, run_dir: Path, prefetch: str = "auto") -> tuple[int, float, dict[str, Any]]:
    """Frames, wall seconds and the manifest's stage timings (with its ``prefetch`` record) of ``analyze_video``."""
    start = time.perf_counter()
    result = analyze_video(video, run_dir, AnalysisParams(), force=True, prefetch=prefetch)
    seconds = time.perf_counter() - start
    manifest = json.loads((run_dir / "run.json").read_text())
    return result.frames, seconds, {**manifest["timings"], "prefetch": manifest.get("prefetch", {})}


def accuracy(run_dir: Path, truth_path: Path) -> dict[str, dict[str, float]]:
    """Per segment: fraction of FOA rows on the target and median ``DRIFT_LAG``-frame drift, pixels."""
    truth = read_truth(truth_path)
    out = {}
    for folder in sorted(run_dir.glob("segment_*"), key=lambda p: int(p.name.split("_")[1])):
        foas = pd.read_csv(folder / FOAS.file_name)
        xy = foas[["x_px", "y_px"]].to_numpy(dtype=float)
        inside = on_target(foas["frame"], xy, list(truth.target_polygon_px))
        drift = lagged_drift(foas["frame"], foas["foa_id"], xy, truth.H, lag=DRIFT_LAG)
        out[folder.name.split("_")[1]] = {
            "on_target": float(inside.mean()) if inside.size else math.nan,
            "drift_px": float(np.median(drift)) if drift.size else math.nan,
        }
    return out


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _cpu_seconds() -> tuple[float, float]:
    """(busy seconds of all CPUs from ``/proc/stat``, CPU seconds of this process); busy is NaN off Linux."""
    ours = sum(os.times()[:4])
    try:
        fields = [float(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except OSError:
        return math.nan, ours
    idle = fields[3] + fields[4]  # idle, iowait
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK"), ours


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Every measurement of the module docstring; returns the results (also what ``--json`` saves)."""
    width, height = (int(v) for v in args.size.lower().split("x"))
    video, truth = cached_dive(width, height, args.duration, fps=args.fps, seed=args.seed, cache=args.cache)
    load_before = _load()
    busy_before, ours_before = _cpu_seconds()
    start = time.perf_counter()
    rounds = []
    with tempfile.TemporaryDirectory(prefix="pgv-bench-") as tmp:
        for k in range(args.rounds):
            n_decode, s_decode = measure_decode(video)
            n_klt, s_klt = measure_klt(video, corners=args.corners, redetect=args.redetect)
            n_pgv, s_pgv, timings = measure_pgv(video, Path(tmp) / f"run{k}", args.prefetch)
            rounds.append({
                "decode_fps": n_decode / s_decode,
                "klt_fps": n_klt / s_klt,
                "pgv_fps": n_pgv / s_pgv,
                "frames": n_pgv,
                "timings": timings,
            })
            print(f"round {k + 1}: decode {rounds[-1]['decode_fps']:.1f}, KLT {rounds[-1]['klt_fps']:.1f}, "
                  f"pgv {rounds[-1]['pgv_fps']:.1f} frames/s", file=sys.stderr, flush=True)
        busy, ours = (after - before for after, before in zip(_cpu_seconds(), (busy_before, ours_before), strict=True))
        others = max(0.0, busy - ours) / (time.perf_counter() - start)  # CPUs' worth used by other processes
        median_round = sorted(range(args.rounds), key=lambda i: rounds[i]["pgv_fps"])[args.rounds // 2]
        dive_accuracy = accuracy(Path(tmp) / f"run{median_round}", truth)
        analyze_video(SAMPLE, Path(tmp) / "sample", AnalysisParams(), force=True)
        sample_accuracy = accuracy(Path(tmp) / "sample", truth_path_for(SAMPLE))
    return {
        "video": video.name,
        "size": [width, height],
        "frames": rounds[0]["frames"],
        "cpus": os.cpu_count(),
        "load_before": load_before,
        "load_after": _load(),
        "other_processes_cpus": others,
        "rounds": rounds,
        "decode_fps": statistics.median(r["decode_fps"] for r in rounds),
        "klt_fps": statistics.median(r["klt_fps"] for r in rounds),
        "pgv_fps": statistics.median(r["pgv_fps"] for r in rounds),
        "pgv_vs_decode": statistics.median(r["pgv_fps"] / r["decode_fps"] for r in rounds),
        "pgv_vs_klt": statistics.median(r["pgv_fps"] / r["klt_fps"] for r in rounds),
        "stages_ms": _stages_ms(rounds[median_round]["timings"], rounds[median_round]["frames"]),
        "prefetch": rounds[median_round]["timings"]["prefetch"],
        "accuracy": {"dive": dive_accuracy, "sample": sample_accuracy},
    }


def _stages_ms(timings: dict[str, Any], frames: int) -> dict[str, float]:
    """Milliseconds per frame of each manifest timing, plus what no stage accounts for and the wall total.

    Decode and prepare ran in the background (a thread or the decoding process, see ``pgv.run``), and with
    the decoding process part of attention and superpixels ran there too: ``attention_s`` and ``superpixels_s``
    here are what ran in the analysis, ``*_ahead_s`` what ran in the decoding process.
    """
    seconds = {**timings, **timings.get("prefetch", {})}
    for stage in ("attention", "superpixels"):  # the manifest's stage times are those of both processes
        seconds[f"{stage}_s"] -= seconds.get(f"{stage}_ahead_s", 0.0)
    stages = {key: 1e3 * seconds[key] / frames for key in STAGES if key in seconds}
    total = 1e3 * timings["total_s"] / frames
    background = _background(timings.get("prefetch", {}).get("mode"))
    stages["other_s"] = total - sum(v for k, v in stages.items() if k not in background)
    stages["total_s"] = total
    return stages


def _background(mode: str | None) -> set[str]:
    """Stages that ran beside the analysis (in the decoding thread or process), not in its loop."""
    return set() if mode == "none" else {"decode_s", "prepare_s", "attention_ahead_s", "superpixels_ahead_s"}


_WHERE = {
    "process": "in a forked process, which attended {attended} of the {frames} frames",
    "thread": "in a background thread",
    "none": "in the analysis loop",
}


def _verdict(value: float, target: float) -> str:
    return f"{value:.2f} (target >= {target:.2f}: {'met' if value >= target else 'MISSED'})"


def report(results: dict[str, Any], before: dict[str, Any] | None) -> str:
    """The printed report; with ``before``, the saved run's numbers in a column beside."""
    w, h = results["size"]
    lines = [
        f"pgv throughput: {results['video']} ({w}x{h}, {results['frames']} frames), {len(results['rounds'])} rounds, "
        f"{results['cpus']} CPUs, load average {results['load_before']} before, {results['load_after']} after;",
        f"other processes used {results['other_processes_cpus']:.2f} of the {results['cpus']} CPUs during the rounds",
        "",
        f"{'round':>6} {'decode fps':>11} {'KLT fps':>9} {'pgv fps':>9} {'pgv/decode':>11} {'pgv/KLT':>9}",
    ]
    for k, r in enumerate(results["rounds"], 1):
        lines.append(f"{k:>6} {r['decode_fps']:11.1f} {r['klt_fps']:9.1f} {r['pgv_fps']:9.1f} "
                     f"{r['pgv_fps'] / r['decode_fps']:11.2f} {r['pgv_fps'] / r['klt_fps']:9.2f}")
    lines += [
        f"{'median':>6} {results['decode_fps']:11.1f} {results['klt_fps']:9.1f} {results['pgv_fps']:9.1f} "
        f"{results['pgv_vs_decode']:11.2f} {results['pgv_vs_klt']:9.2f}",
        "",
        f"pgv / decode: {_verdict(results['pgv_vs_decode'], TARGET_VS_DECODE)}",
        f"pgv / KLT:    {_verdict(results['pgv_vs_klt'], TARGET_VS_KLT)}",
    ]
    if before is not None:
        lines.append(f"before: pgv {before['pgv_fps']:.1f} frames/s, pgv/decode {before['pgv_vs_decode']:.2f}, "
                     f"pgv/KLT {before['pgv_vs_klt']:.2f} (load average {before['load_before']})")
    names = {
        **STAGES,
        "other_s": "other (run set-up, frame loop, commit)",
        "total_s": "total (wall)",
    }
    prefetch = results.get("prefetch", {})
    names.update({key: names[key] + " [background]" for key in _background(prefetch.get("mode"))})
    where = _WHERE.get(prefetch.get("mode"), "?").format(
        attended=prefetch.get("frames_attended_ahead", 0), frames=results["frames"]
    )
    lines += ["", f"pgv time per frame by stage, ms (round with the median pgv frames/s; decoding {where}):"]
    lines.append(f"  {'stage':<52} {'after':>7}" + (f" {'before':>7}" if before else ""))
    for key, value in results["stages_ms"].items():
        old = "" if before is None else f" {before['stages_ms'].get(key, math.nan):7.2f}"
        lines.append(f"  {names.get(key, key):<52} {value:7.2f}{old}")
    lines += ["", f"accuracy (segments 2 and 3 need >= {ON_TARGET_MIN:.0%} on target and a median "
              f"{DRIFT_LAG}-frame drift <= {DRIFT_MEDIAN_MAX_PX:g} px):"]
    lines.append(f"  {'':<32} {'on target':>10} {'drift px':>9}" + (f" {'before':>10} {'before':>9}" if before else ""))
    for name, label in (("dive", "benchmark dive"), ("sample", "sample reef_approach")):
        for segment, values in results["accuracy"][name].items():
            row = f"  {label + ' segment ' + segment:<32} {values['on_target']:10.1%} {values['drift_px']:9.2f}"
            if before is not None:
                old = before["accuracy"][name].get(segment, {"on_target": math.nan, "drift_px": math.nan})
                row += f" {old['on_target']:10.1%} {old['drift_px']:9.2f}"
            lines.append(row)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="1280x720", help="dive frame size WIDTHxHEIGHT (default 1280x720)")
    parser.add_argument("--duration", type=float, default=20.0, help="dive length, seconds (default 20)")
    parser.add_argument("--fps", type=float, default=20.0, help="dive frame rate (default 20)")
    parser.add_argument("--seed", type=int, default=3, help="dive seed (default 3)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved measurement rounds (default 3)")
    parser.add_argument("--corners", type=int, default=300, help="KLT corners (default 300)")
    parser.add_argument("--redetect", type=int, default=10, help="KLT re-detection interval, frames (default 10)")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help=f"dive cache (default {DEFAULT_CACHE})")
    parser.add_argument("--prefetch", choices=("auto", "process", "thread", "none"), default="auto",
                        help="where pgv decodes ahead (pgv.run.analyze_video; default auto, as pgv analyze)")
    parser.add_argument("--json", type=Path, help="also save the results to this JSON file")
    parser.add_argument("--before", type=Path, help="JSON of an earlier run to print beside this one")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    results = run(args)
    before = json.loads(args.before.read_text()) if args.before else None
    print(report(results, before))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
