"""Throughput of the whole ``pgv analyze`` command against decoding alone, on a generated HD dive and on real clips.

Videos: the generated dive of ``pgv simulate --seed 21 --duration 20 --fps 30 --size 1280x720`` (600 frames; rendered
once and cached, see :mod:`dive_cache`) and every ``*.mp4`` in the real-footage folder (``$PGV_REAL_DIR``, default
``../shared/real/`` from the project root; skipped when absent). In each round, every video is measured in turn,
each measurement seconds from the others of its video, so that load from other processes falls on all alike:

* **decode**: ``cv2.VideoCapture`` ``grab``/``retrieve`` of every frame in this process (OpenCV's FFmpeg backend,
  its default threads), nothing else: the baseline of the issue's table;
* **pgv's decoding** (information, not a baseline): PyAV decoding to the codec's YUV planes as the analysis reads
  them (``VideoSource.yuv_frames``), without the conversion of every frame to BGR that decode-only includes;
* **decode process**: the same in a fresh ``python`` process, from its start to its exit (interpreter, ``import
  cv2``, decode): the baseline of a whole command that does nothing but decode;
* **ceilings** (not baselines): a fresh ``python`` that decodes every frame to the codec's planes with PyAV and
  FFmpeg's default threads (one per CPU), nothing else, from process start to exit; once importing only PyAV
  (**decoder ceiling**), once importing first the stack every analysis of pgv's loads, numpy, OpenCV and PyAV
  (**stack ceiling**). A command that decodes every frame in such a process is not faster than the ceiling (pgv's
  decoding is this, and its analysis adds its own work), so a target above the stack ceiling cannot be met on the
  machine by any analysis made with pgv's dependencies, however cheap;
* **pgv command**: ``python -m pgv analyze VIDEO --out RUN --force --quiet`` from process start to exit, as a user
  runs it (start-up, imports, hashing, decoding, analysis, tables, commit); and **pgv internal**, the frames over
  the run's own ``total_s`` (``run.json``: from claiming the run folder to the last table committed);
* **made longer**: a real clip at least 1280 px wide but shorter than ``--long-real`` frames (default 600) is
  also measured in a version of that length (:func:`dive_cache.cached_long_clip`: its frames forward and backward,
  re-encoded with its own codec and bit rate, cached): the same footage at a dive segment's length, where a
  command's fixed start-up (~0.3 s) no longer outweighs the frames; reported beside the clip's own figures;
* **as 1080p H.264**: each such clip also as a camera of the kind that films most dives would record it
  (``--hd-h264``, default 360 frames: forward-backward, cropped to 16:9, resized to 1920×1080 and encoded with
  libx264 at 12 Mbit/s, cached): H.264 at that size costs several times more to decode a frame than the render's
  MPEG-4, which moves the balance between decoding and analysis (information, like the made-longer clip);
* **KLT** (the generated dive only): a plain OpenCV tracking pipeline at full resolution, as design §12's second
  baseline: decode, grey, ``goodFeaturesToTrack`` (300 corners) every 10 frames, ``calcOpticalFlowPyrLK`` every frame.

It prints, per video, each one's frames/s (median over the rounds) and the median of the per-round ratios: command /
decode (targets: >= 0.8 on the generated dive, >= 0.6 on real clips at least 1280 px wide), command / decode process,
the ceilings / decode (a target above the stack ceiling is marked), internal / decode and, for the generated dive,
internal / KLT (design §12: >= 1.0); where the time goes, per stage, in the round with the median command time (from
``run.json``); and the accuracy of the analysis on the generated dive and on the bundled sample (on-target fraction
and median 10-frame drift per segment; acceptance: segments 2 and 3 at least 90% and at most 3 px).
``--baseline-python`` also times, in the same rounds, the command of the pgv installed for another interpreter (the
code before a change, in its own checkout and environment): before and after under the same load, the two commands
in turn first and second from round to round. ``--json`` saves the results; ``--before`` prints a saved run's beside
them.

Usage::

    .venv/bin/python benchmarks/bench_throughput.py [--rounds 5] [--json after.json] [--before before.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from bytecode import ensure_bytecode
from dive_cache import DEFAULT_CACHE, cached_dive, cached_long_clip

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "reef_approach.mp4"
REAL_DIR = Path(os.environ.get("PGV_REAL_DIR", ROOT.parent / "shared" / "real"))
#: The issue's targets: whole command / decode-only on the generated HD dive, and on real clips this wide or wider.
TARGET_SYNTHETIC = 0.8
TARGET_REAL = 0.6
REAL_MIN_WIDTH = 1280
#: design §12: pgv's own rate at least the plain KLT pipeline's.
TARGET_VS_KLT = 1.0
#: Acceptance of the analyzer (issue 4), checked on segments 2 and 3.
ON_TARGET_MIN = 0.90
DRIFT_MEDIAN_MAX_PX = 3.0
DRIFT_LAG = 10
#: Manifest timings, in the order of the data flow, and what they are called here.
STAGES = {
    "decode_s": "decode",
    "prepare_s": "prepare (mask downsample, grey, halving)",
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
_BACKGROUND = {"decode_s", "prepare_s", "attention_ahead_s", "superpixels_ahead_s"}
_DECODE_SCRIPT = """
import sys, cv2
capture = cv2.VideoCapture(sys.argv[1], cv2.CAP_FFMPEG)
frames = 0
while capture.grab():
    capture.retrieve()
    frames += 1
print(frames)
"""
_PLANES_SCRIPT = """
import sys, av
with av.open(sys.argv[1]) as container:
    stream = container.streams.video[0]
    stream.thread_type = "AUTO"
    frames = 0
    for frame in container.decode(stream):
        frame.planes
        frames += 1
print(frames)
"""
_STACK_SCRIPT = "import numpy, cv2\n" + _PLANES_SCRIPT


def measure_decode(video: Path) -> tuple[int, float]:
    """Frames and seconds of decoding every frame in this process (OpenCV's default threads)."""
    start = time.perf_counter()
    capture = cv2.VideoCapture(str(video), cv2.CAP_FFMPEG)
    frames = 0
    while capture.grab():
        capture.retrieve()
        frames += 1
    capture.release()
    return frames, time.perf_counter() - start


def measure_decode_planes(video: Path) -> tuple[int, float]:
    """Frames and seconds of decoding every frame as pgv's analysis does: PyAV, the codec's YUV planes, no
    conversion (``VideoSource.yuv_frames``, FFmpeg's default threads), in this process. Not a baseline: it shows
    how much of the decode-only time is OpenCV's conversion of every frame to BGR, which pgv does not make."""
    from pgv.video.source import VideoSource

    source = VideoSource(video)
    start = time.perf_counter()
    frames = sum(1 for _ in source.yuv_frames())
    return frames, time.perf_counter() - start


def measure_decode_process(video: Path, script: str = _DECODE_SCRIPT) -> tuple[int, float]:
    """Frames and seconds, process start to exit, of a fresh interpreter that imports cv2 and decodes ``video``
    (``script``: :data:`_PLANES_SCRIPT` and :data:`_STACK_SCRIPT` decode to planes with PyAV, the ceilings)."""
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", script, str(video)], capture_output=True, text=True,
                         check=True).stdout
    return int(out.split()[-1]), time.perf_counter() - start


def measure_klt(video: Path, *, corners: int = 300, redetect: int = 10) -> tuple[int, float]:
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


def measure_command(video: Path, run_dir: Path, python: str = sys.executable) -> tuple[int, float, dict[str, Any]]:
    """Frames, seconds from process start to exit, and the manifest of one ``pgv analyze`` command.

    ``python`` is the interpreter that runs ``-m pgv``: another checkout's environment measures that code.
    """
    command = [python, "-m", "pgv", "analyze", str(video), "--out", str(run_dir), "--force", "--quiet"]
    start = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True, check=False, cwd=run_dir.parent)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"{' '.join(command)} failed (exit {proc.returncode}):\n{proc.stderr}")
    manifest = json.loads((run_dir / "run.json").read_text())
    return manifest["counts"]["frames_analyzed"], seconds, manifest


def accuracy(run_dir: Path, truth_path: Path) -> dict[str, dict[str, float]]:
    """Per segment: fraction of FOA rows on the target and median ``DRIFT_LAG``-frame drift, pixels."""
    import pandas as pd  # the benchmark's own reading of the tables; pgv analyze never imports pandas

    from pgv.evaluation.labels import on_target
    from pgv.evaluation.metrics import lagged_drift
    from pgv.reports.tables import FOAS
    from pgv.synthetic.truth import read_truth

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


def _stages_ms(manifest: dict[str, Any]) -> dict[str, float]:
    """Milliseconds per frame of each manifest timing, what no stage of the analysis accounts for, and the total.

    With a decoding process, decode, prepare and the ``*_ahead_s`` attention ran there, beside the analysis:
    ``attention_s`` and ``superpixels_s`` here are what ran in the analysis itself.
    """
    timings, prefetch = manifest["timings"], manifest.get("prefetch", {})
    frames = manifest["counts"]["frames_analyzed"]
    seconds = {**timings, **{k: v for k, v in prefetch.items() if k.endswith("_s")}}
    for stage in ("attention", "superpixels"):
        seconds[f"{stage}_s"] -= seconds.get(f"{stage}_ahead_s", 0.0)
    stages = {key: 1e3 * seconds[key] / frames for key in STAGES if key in seconds}
    total = 1e3 * timings["total_s"] / frames
    background = set() if prefetch.get("mode") == "none" else _BACKGROUND
    stages["other_s"] = total - sum(v for k, v in stages.items() if k not in background)
    stages["total_s"] = total
    return stages


def _videos(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The generated dive (with its truth) and the real clips found, as dicts of name, path, size, kind."""
    width, height = (int(v) for v in args.size.lower().split("x"))
    dive, truth = cached_dive(width, height, args.duration, fps=args.fps, seed=args.seed, cache=args.cache)
    videos = [{"name": dive.name, "path": dive, "truth": truth, "kind": "synthetic"}]
    if REAL_DIR.is_dir() and not args.no_real:
        videos += [{"name": p.name, "path": p, "truth": None, "kind": "real"} for p in sorted(REAL_DIR.glob("*.mp4"))]
    for video in videos:
        capture = cv2.VideoCapture(str(video["path"]), cv2.CAP_FFMPEG)
        video["size"] = [int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)), int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))]
        video["frame_count"] = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        capture.release()
    longer = []
    for video in videos:  # a short HD real clip measures mostly start-up: also its dive-length version
        if video["kind"] == "real" and video["size"][0] >= REAL_MIN_WIDTH and 0 < video["frame_count"] < args.long_real:
            path = cached_long_clip(video["path"], args.long_real, cache=args.cache)
            longer.append({**video, "name": path.name, "path": path, "kind": "real, made longer",
                           "frame_count": args.long_real})
        if video["kind"] == "real" and video["size"][0] >= REAL_MIN_WIDTH and args.hd_h264:
            path = cached_long_clip(video["path"], args.hd_h264, size=(1920, 1080), codec="libx264",
                                    bit_rate=12_000_000, cache=args.cache)
            longer.append({**video, "name": path.name, "path": path, "kind": "real, as 1080p H.264",
                           "size": [1920, 1080], "frame_count": args.hd_h264})
    return videos + longer


def _target(video: dict[str, Any]) -> float | None:
    if video["kind"] == "synthetic":
        return TARGET_SYNTHETIC
    return TARGET_REAL if video["size"][0] >= REAL_MIN_WIDTH else None  # also the made-longer versions (information)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Every measurement of the module docstring; returns the results (also what ``--json`` saves)."""
    videos = _videos(args)
    load_before = _load()
    rounds: dict[str, list[dict[str, Any]]] = {v["name"]: [] for v in videos}
    manifests: dict[str, list[dict[str, Any]]] = {v["name"]: [] for v in videos}
    with tempfile.TemporaryDirectory(prefix="pgv-bench-") as tmp:
        for k in range(args.rounds):
            for video in videos:
                path, name = video["path"], video["name"]
                n_decode, s_decode = measure_decode(path)
                n_planes, s_planes = measure_decode_planes(path)
                n_process, s_process = measure_decode_process(path)
                n_ceiling, s_ceiling = measure_decode_process(path, _PLANES_SCRIPT)
                n_stack, s_stack = measure_decode_process(path, _STACK_SCRIPT)
                old_first = args.baseline_python and k % 2 == 1  # alternate which command goes first
                if old_first:
                    baseline = measure_command(path, Path(tmp) / f"{path.stem}_{k}_baseline", args.baseline_python)
                n_pgv, s_pgv, manifest = measure_command(path, Path(tmp) / f"{path.stem}_{k}")
                row = {
                    "decode_fps": n_decode / s_decode,
                    "planes_fps": n_planes / s_planes,
                    "decode_process_fps": n_process / s_process,
                    "ceiling_fps": n_ceiling / s_ceiling,
                    "stack_ceiling_fps": n_stack / s_stack,
                    "command_fps": n_pgv / s_pgv,
                    "internal_fps": n_pgv / manifest["timings"]["total_s"],
                    "frames": n_pgv,
                    "command_s": s_pgv,
                    "outside_run_s": s_pgv - manifest["timings"]["total_s"],
                }
                if video["kind"] == "synthetic":
                    n_klt, s_klt = measure_klt(path)
                    row["klt_fps"] = n_klt / s_klt
                if args.baseline_python:
                    if not old_first:
                        baseline = measure_command(path, Path(tmp) / f"{path.stem}_{k}_baseline", args.baseline_python)
                    n_old, s_old, old = baseline
                    row["baseline_command_fps"] = n_old / s_old
                    row["baseline_internal_fps"] = n_old / old["timings"]["total_s"]
                rounds[name].append(row)
                manifests[name].append(manifest)
                print(f"round {k + 1} {name}: decode {row['decode_fps']:.1f}, decode process "
                      f"{row['decode_process_fps']:.1f}, pgv command {row['command_fps']:.1f}, internal "
                      f"{row['internal_fps']:.1f} frames/s", file=sys.stderr, flush=True)
        results = []
        for video in videos:
            name, rows = video["name"], rounds[video["name"]]
            median_round = sorted(range(len(rows)), key=lambda i: rows[i]["command_s"])[len(rows) // 2]
            entry = {
                "name": name,
                "kind": video["kind"],
                "size": video["size"],
                "frames": rows[0]["frames"],
                "target": _target(video),
                "rounds": rows,
                **{f"{key}": statistics.median(r[key] for r in rows) for key in rows[0] if key.endswith("_fps")},
                "command_vs_decode": statistics.median(r["command_fps"] / r["decode_fps"] for r in rows),
                "command_vs_decode_process": statistics.median(
                    r["command_fps"] / r["decode_process_fps"] for r in rows
                ),
                "internal_vs_decode": statistics.median(r["internal_fps"] / r["decode_fps"] for r in rows),
                "ceiling_vs_decode": statistics.median(r["ceiling_fps"] / r["decode_fps"] for r in rows),
                "stack_ceiling_vs_decode": statistics.median(r["stack_ceiling_fps"] / r["decode_fps"] for r in rows),
                "outside_run_s": statistics.median(r["outside_run_s"] for r in rows),
                "stages_ms": _stages_ms(manifests[name][median_round]),
                "prefetch": manifests[name][median_round].get("prefetch", {}),
                "kernels": manifests[name][median_round].get("kernels", "numpy"),
            }
            if "baseline_command_fps" in rows[0]:
                entry["baseline_command_vs_decode"] = statistics.median(
                    r["baseline_command_fps"] / r["decode_fps"] for r in rows
                )
                entry["baseline_internal_vs_decode"] = statistics.median(
                    r["baseline_internal_fps"] / r["decode_fps"] for r in rows
                )
            if "klt_fps" in rows[0]:
                entry["internal_vs_klt"] = statistics.median(r["internal_fps"] / r["klt_fps"] for r in rows)
            if video["truth"] is not None:
                entry["accuracy"] = accuracy(Path(tmp) / f"{video['path'].stem}_{median_round}", video["truth"])
            results.append(entry)
        sample_accuracy = {}
        if not args.no_accuracy:
            from pgv.synthetic.truth import truth_path_for

            measure_command(SAMPLE, Path(tmp) / "sample")
            sample_accuracy = accuracy(Path(tmp) / "sample", truth_path_for(SAMPLE))
    return {
        "cpus": os.cpu_count(),
        "rounds": args.rounds,
        "baseline_python": args.baseline_python,
        "load_before": load_before,
        "load_after": _load(),
        "videos": results,
        "sample_accuracy": sample_accuracy,
    }


def _verdict(value: float, target: float | None, ceiling: float | None = None) -> str:
    if target is None:
        return f"{value:.2f} (no target: narrower than {REAL_MIN_WIDTH} px)"
    verdict = f"{value:.2f} (target >= {target:.2f}: {'met' if value >= target else 'MISSED'}"
    if ceiling is not None and ceiling < target:
        verdict += f"; above the stack ceiling {ceiling:.2f}: not reachable here"
    return verdict + ")"


def report(results: dict[str, Any], before: dict[str, Any] | None) -> str:
    """The printed report; with ``before``, the saved run's figures beside (matched by video name)."""
    previous = {v["name"]: v for v in before["videos"]} if before else {}
    lines = [
        f"pgv analyze, whole command: {results['rounds']} rounds, {results['cpus']} CPUs, load average "
        f"{results['load_before']} before, {results['load_after']} after",
    ]
    for v in results["videos"]:
        w, h = v["size"]
        old = previous.get(v["name"])
        lines += [
            "",
            f"{v['name']} ({v['kind']}, {w}x{h}, {v['frames']} frames)",
            f"  {'round':>6} {'decode':>8} {'decode proc':>12} {'command':>8} {'internal':>9} {'cmd/decode':>11}",
        ]
        for k, r in enumerate(v["rounds"], 1):
            lines.append(f"  {k:>6} {r['decode_fps']:8.1f} {r['decode_process_fps']:12.1f} {r['command_fps']:8.1f} "
                         f"{r['internal_fps']:9.1f} {r['command_fps'] / r['decode_fps']:11.2f}")
        lines += [
            f"  {'median':>6} {v['decode_fps']:8.1f} {v['decode_process_fps']:12.1f} {v['command_fps']:8.1f} "
            f"{v['internal_fps']:9.1f} {v['command_vs_decode']:11.2f}   (frames/s)",
            f"  command / decode:         "
            f"{_verdict(v['command_vs_decode'], v['target'], v.get('stack_ceiling_vs_decode'))}",
            f"  command / decode process: {v['command_vs_decode_process']:.2f}",
            f"  ceilings, a process that decodes to planes (PyAV, all threads) and does nothing else: importing "
            f"only PyAV {v['ceiling_fps']:.1f} frames/s, {v['ceiling_vs_decode']:.2f}x decode-only; importing "
            f"numpy, OpenCV and PyAV {v['stack_ceiling_fps']:.1f} frames/s, {v['stack_ceiling_vs_decode']:.2f}x",
            f"  pgv's own decoding (PyAV, YUV planes, no BGR): {v['planes_fps']:.1f} frames/s, "
            f"{v['planes_fps'] / v['decode_fps']:.2f}x decode-only",
            f"  internal / decode:        {v['internal_vs_decode']:.2f}",
            f"  command outside the run (start-up, imports, exit): {v.get('outside_run_s', math.nan):.3f} s",
        ]
        if "internal_vs_klt" in v:
            lines.append(f"  internal / KLT ({v['klt_fps']:.1f} frames/s): "
                         f"{_verdict(v['internal_vs_klt'], TARGET_VS_KLT)}")
        if "baseline_command_vs_decode" in v:
            lines.append(f"  baseline ({results['baseline_python']}), same rounds: command "
                         f"{v['baseline_command_fps']:.1f}, internal {v['baseline_internal_fps']:.1f} frames/s; "
                         f"command / decode {v['baseline_command_vs_decode']:.2f}, internal / decode "
                         f"{v['baseline_internal_vs_decode']:.2f}")
        if old:
            lines.append(f"  before: decode {old['decode_fps']:.1f}, command {old['command_fps']:.1f}, internal "
                         f"{old['internal_fps']:.1f} frames/s; command / decode {old['command_vs_decode']:.2f}, "
                         f"internal / decode {old['internal_vs_decode']:.2f}")
        prefetch = v["prefetch"]
        lines.append(f"  ms per frame by stage (round with the median command time; decoding: "
                     f"{prefetch.get('mode', '?')}, {prefetch.get('frames_attended_ahead', 0)} frames attended "
                     f"there; {v['kernels']} loops):")
        names = {**STAGES, "other_s": "other (run set-up, frame loop, commit)", "total_s": "total (internal, wall)"}
        background = set() if prefetch.get("mode") == "none" else _BACKGROUND
        for key, value in v["stages_ms"].items():
            label = names.get(key, key) + (" [decoding process]" if key in background else "")
            was = f" {old['stages_ms'].get(key, math.nan):7.2f}" if old else ""
            lines.append(f"    {label:<58} {value:7.2f}{was}")
    lines += ["", f"accuracy (segments 2 and 3 need >= {ON_TARGET_MIN:.0%} on target and a median "
              f"{DRIFT_LAG}-frame drift <= {DRIFT_MEDIAN_MAX_PX:g} px):"]
    tables = [(f"{v['name']}", v.get("accuracy", {}), previous.get(v["name"], {}).get("accuracy", {}))
              for v in results["videos"] if "accuracy" in v]
    tables.append(("sample reef_approach", results["sample_accuracy"], (before or {}).get("sample_accuracy", {})))
    for label, table, old_table in tables:
        for segment, values in table.items():
            row = f"  {label + ' segment ' + segment:<56} {values['on_target']:7.1%} {values['drift_px']:6.2f} px"
            if segment in old_table:
                row += f"   before {old_table[segment]['on_target']:7.1%} {old_table[segment]['drift_px']:6.2f} px"
            lines.append(row)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="1280x720", help="generated dive frame size WIDTHxHEIGHT (default 1280x720)")
    parser.add_argument("--duration", type=float, default=20.0, help="generated dive length, seconds (default 20)")
    parser.add_argument("--fps", type=float, default=30.0, help="generated dive frame rate (default 30)")
    parser.add_argument("--seed", type=int, default=21, help="generated dive seed (default 21)")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved measurement rounds (default 5)")
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help=f"dive cache (default {DEFAULT_CACHE})")
    parser.add_argument("--no-real", action="store_true", help=f"skip the real clips of {REAL_DIR}")
    parser.add_argument("--hd-h264", type=int, default=360, metavar="FRAMES",
                        help=f"also measure each real clip at least {REAL_MIN_WIDTH} px wide as a FRAMES-frame "
                        "1920x1080 H.264 clip at 12 Mbit/s (cropped, resized, re-encoded; default 360; 0: none)")
    parser.add_argument("--long-real", type=int, default=600, metavar="FRAMES",
                        help="also measure a FRAMES-frame version (forward-backward, re-encoded alike) of each real "
                        f"clip at least {REAL_MIN_WIDTH} px wide and shorter than that (default 600; 0: none)")
    parser.add_argument("--no-accuracy", action="store_true", help="skip the run on the bundled sample")
    parser.add_argument("--baseline-python", metavar="PYTHON", help="also time the command of the pgv installed "
                        "for this interpreter (e.g. another checkout's .venv/bin/python) in the same rounds")
    parser.add_argument("--json", type=Path, help="also save the results to this JSON file")
    parser.add_argument("--before", type=Path, help="JSON of an earlier run to print beside this one")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    for python in filter(None, (sys.executable, args.baseline_python)):  # time the code, not its compilation
        ensure_bytecode(python)
    results = run(args)
    before = json.loads(args.before.read_text()) if args.before else None
    print(report(results, before))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
