"""Closed loop over scenarios and seeds: does pgv's servo keep the target centred? (README, "Closed loop").

For every scenario of the README's closed-loop table and every seed, the dive of ``pgv simulate --closed-loop``
(:func:`pgv.synthetic.closed_loop.fly_closed_loop`; the frames are rendered and analyzed in memory, no video is
written) is flown with the given analysis options and compared with the same vehicle open loop
(:func:`pgv.synthetic.closed_loop.open_loop_truths`). One row per scenario and seed: the fraction of frames with the
target centre within 10% of the image width of the image centre horizontally, and the median and 90th percentile of
``|dx|`` (:func:`pgv.evaluation.centring.centring_summary`), the same figures ``pgv simulate --closed-loop --json``
prints.

Usage::

    .venv/bin/python scripts/closed_loop_table.py [--seeds 7,11,12] [--kd 0.0002] [--mask-centre image|hull]
        [--policy every|persist|anticipate] [--rule RULE] [--jobs N]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from pgv.evaluation.centring import centring_summary
from pgv.evaluation.suite import numbers_argument
from pgv.perceptibility.params import (
    MASK_CENTRES,
    MASK_GROWTHS,
    POLICIES,
    RULES,
    SERVO_AIMS,
    SERVO_DERIVATIVES,
    AnalysisParams,
)
from pgv.synthetic import DiveSimulator, SimulationParams
from pgv.synthetic.closed_loop import (
    CLOSED_LOOP_AIM,
    CLOSED_LOOP_MASK_CENTRE,
    VehicleParams,
    fly_closed_loop,
    open_loop_truths,
)

__all__ = ["SCENARIOS", "main", "scenario_row"]

#: The README's scenarios: name -> (``pgv simulate`` options beyond the sample's settings, sway bound, vehicle).
SCENARIOS: dict[str, tuple[str, float | None, dict[str, float]]] = {
    "the bundled sample's settings": ("", None, {}),
    "off heading at the start": ("--initial-yaw 12", None, {"initial_yaw_deg": 12.0}),
    "strong sway": ("--sway 15", 15.0, {}),
    "still water": ("--drift 0 --drift-noise 0", None, {"drift_deg_s": 0.0, "drift_noise_deg_s": 0.0}),
    "drift to the left": ("--drift -1", None, {"drift_deg_s": -1.0}),
}


def scenario_row(job: tuple[str, int, dict[str, Any]]) -> dict[str, Any]:
    """Fly one scenario at one seed (640×360, 12 s, 20 fps) and return its centring figures."""
    name, seed, options = job
    _, sway, vehicle_kw = SCENARIOS[name]
    base = SimulationParams()
    trajectory = base.trajectory if sway is None else dataclasses.replace(base.trajectory, sway_deg=sway)
    params = SimulationParams(seed=seed, width=640, height=360, fps=20.0,
                              trajectory=dataclasses.replace(trajectory, duration_s=12.0))
    vehicle = dataclasses.replace(VehicleParams(), **vehicle_kw)
    analysis = AnalysisParams.from_options(**options)
    simulator = DiveSimulator(params)
    polygons = [f.frame.truth.target_polygon_px for f in fly_closed_loop(simulator, analysis, vehicle)]
    closed = centring_summary(polygons, simulator.camera)
    opened = centring_summary([t.target_polygon_px for t in open_loop_truths(simulator, vehicle)], simulator.camera)
    return {"scenario": name, "seed": seed, "closed": closed, "open": opened}


def main(argv: Sequence[str] | None = None) -> int:
    """Fly every scenario at every seed, print one markdown table; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=lambda s: numbers_argument(s, int), default=(7, 11, 12), help="default 7,11,12")
    parser.add_argument("--kp", type=float, default=None, help="yaw kp (default: ServoParams)")
    parser.add_argument("--kd", type=float, default=None, help="yaw kd (default: ServoParams)")
    parser.add_argument("--aim", choices=SERVO_AIMS, default=CLOSED_LOOP_AIM,
                        help=f"what the servo centres (default {CLOSED_LOOP_AIM}, as pgv simulate --closed-loop)")
    parser.add_argument("--derivative", choices=SERVO_DERIVATIVES, default=None,
                        help="source of the servo's error rate (default: ServoParams)")
    parser.add_argument("--mask-centre", choices=MASK_CENTRES, default=CLOSED_LOOP_MASK_CENTRE,
                        help=f"default {CLOSED_LOOP_MASK_CENTRE}, as pgv simulate --closed-loop")
    parser.add_argument("--growth", choices=MASK_GROWTHS, default=None, help="mask growth (default: MaskParams)")
    parser.add_argument("--policy", choices=POLICIES, default=None, help="default: the rule's")
    parser.add_argument("--rule", choices=RULES, default=None, help="default: DEFAULT_RULE")
    parser.add_argument("--persist", type=int, default=None, help="persist_frames (default: RemovalParams)")
    parser.add_argument("--refresh", type=int, default=None, help="refresh_frames (default: RemovalParams)")
    parser.add_argument("--scenario", action="append", choices=list(SCENARIOS), help="only these (repeatable)")
    parser.add_argument("--jobs", type=int, default=2, help="dives at once (default 2)")
    args = parser.parse_args(argv)
    options = {k: v for k, v in {"kp": args.kp, "kd": args.kd, "aim": args.aim, "derivative": args.derivative,
                                 "mask_centre": args.mask_centre, "policy": args.policy, "rule": args.rule,
                                 "persist": args.persist, "refresh": args.refresh,
                                 "growth": args.growth}.items()
               if v is not None}
    try:
        analysis = AnalysisParams.from_options(**options)
    except ValueError as exc:
        parser.error(str(exc))
    names = args.scenario or list(SCENARIOS)
    jobs = [(name, seed, options) for name in names for seed in args.seeds]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = list(pool.map(scenario_row, jobs))
    print(f"rule {analysis.rule}, policy {analysis.removal.policy}, mask centre {analysis.mask.centre}, "
          f"growth {analysis.mask.growth}, aim {analysis.servo.aim}, kp {analysis.servo.yaw_kp:g}, "
          f"kd {analysis.servo.yaw_kd:g}, derivative {analysis.servo.derivative}; 640x360, 12 s, 20 fps")
    print("| scenario | seed | closed loop: centred, median / p90 \\|dx\\| | open loop |")
    print("|---|---:|---|---|")
    worst = 1.0
    for r in rows:
        c, o = r["closed"], r["open"]
        worst = min(worst, c.within_horizontal)
        print(f"| {r['scenario']} | {r['seed']} | {100 * c.within_horizontal:.1f}%, {c.median_abs_dx_px:.1f} / "
              f"{c.p90_abs_dx_px:.1f} px | {100 * o.within_horizontal:.1f}%, {o.median_abs_dx_px:.1f} / "
              f"{o.p90_abs_dx_px:.1f} px |")
    print(f"worst closed-loop centring: {100 * worst:.1f}% of frames ({len(rows)} dives)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
