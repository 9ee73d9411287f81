"""Does it work? Simulate, analyze and evaluate a set of synthetic dives and print one table (design §10).

For every seed × turbidity: ``pgv simulate`` (:func:`pgv.synthetic.truth.record_dive`) renders a dive into a temporary
folder, ``pgv analyze`` (:func:`pgv.run.analyze_video`) analyzes it with the default settings except the rule,
and ``pgv evaluate`` (:func:`pgv.evaluation.report.evaluate_run`) measures the run against the dive's truth. One row per
dive, then one row per turbidity and one for all dives together, go to stdout and, as markdown, to ``--out``
(default ``docs/evaluation_suite.md``), which records the command that made it. Nothing else is kept.

The runs use the paper's rule (``--rule paper``) unless told otherwise: ``pgv evaluate`` scores every rule on the
FOAs of the run, and the question "does the rule predict which FOAs leave the field of view?" needs FOAs that are
left to leave it. The paper's rule replaces inner vertices and keeps the outer ones until they exit; the
``contribution`` rule replaces the outer vertices every frame, so its runs have next to no exits to predict.

Aggregate rows: fractions, errors and switch rates are means over the dives; ROC AUC is the mean over the dives
where it is defined (a dive with no exit has none); precision and recall are pooled: ``Σ true positives`` over
``Σ predicted`` and over ``Σ exits``.

Usage::

    .venv/bin/python scripts/evaluation_suite.py [--seeds 1,2,3,4,5] [--turbidity 1,2.5] [--jobs N]
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import tempfile
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pgv._version import __version__
from pgv.evaluation.report import PREDICTORS, evaluate_run
from pgv.perceptibility.params import RULES, AnalysisParams
from pgv.run import analyze_video
from pgv.synthetic import DiveSimulator, SimulationParams, TrajectoryParams, WaterParams
from pgv.synthetic.truth import record_dive, truth_path_for

__all__ = ["DiveRow", "SuiteSettings", "evaluate_dive", "main", "markdown_table", "run_suite", "summary_rows"]

#: Where the markdown table goes, relative to the repository root.
DEFAULT_OUT = Path("docs/evaluation_suite.md")


@dataclass(frozen=True)
class SuiteSettings:
    """The dives of the suite: every seed at every turbidity, all else the ``pgv simulate`` defaults.

    Parameters
    ----------
    seeds : tuple of int
    turbidities : tuple of float
        Particle load of the water (``pgv simulate --turbidity``): 1 a typical reef, 3 murky.
    width, height : int
        Frame size, pixels.
    duration_s : float
        Length of each dive, seconds.
    fps : float
        Frame rate, frames per second.
    rule : str
        Classification rule of the runs (:data:`pgv.perceptibility.params.RULES`; module docstring).
    """

    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    turbidities: tuple[float, ...] = (1.0, 2.5)
    width: int = SimulationParams.width
    height: int = SimulationParams.height
    duration_s: float = TrajectoryParams.duration_s
    fps: float = SimulationParams.fps
    rule: str = "paper"

    def simulation(self, seed: int, turbidity: float) -> SimulationParams:
        """Parameters of the dive of ``seed`` at ``turbidity``."""
        base = SimulationParams()
        return SimulationParams(
            seed=seed,
            width=self.width,
            height=self.height,
            fps=self.fps,
            trajectory=replace(base.trajectory, duration_s=self.duration_s),
            water=replace(base.water, turbidity=turbidity),
        )


@dataclass(frozen=True)
class DiveRow:
    """The evaluation of one dive (:func:`pgv.evaluation.report.evaluate_run`), reduced to the table's columns.

    Attributes
    ----------
    label : str
        ``seed N`` for one dive, or the name of an aggregate.
    turbidity : float
    dives : int
        Dives behind the row.
    on_target_seg2, on_target_seg3 : float
        Fraction of FOA rows on the target region in segments 2 and 3.
    tracking_error_px : float
        Median FOA reprojection error against the truth, pixels (whole dive).
    switches_per_100 : float
        Identity switches per 100 analyzed frames.
    exits : int
        Hull-vertex rows whose point leaves the view within K frames.
    vertex_rows : int
        Hull-vertex rows with a known label.
    auc, precision, recall : dict of str to float
        Per predictor (:data:`pgv.evaluation.report.PREDICTORS`) on the hull-vertex rows.
    true_positives, predicted : dict of str to int
        Per predictor, the counts behind ``precision`` and ``recall``.
    centring_px : float
        Median distance of the target centre from the image centre, pixels.
    """

    label: str
    turbidity: float
    dives: int
    on_target_seg2: float
    on_target_seg3: float
    tracking_error_px: float
    switches_per_100: float
    exits: int
    vertex_rows: int
    auc: dict[str, float]
    precision: dict[str, float]
    recall: dict[str, float]
    true_positives: dict[str, int]
    predicted: dict[str, int]
    centring_px: float


def _segment(report: dict[str, Any], index: int) -> dict[str, Any]:
    return next(s for s in report["segments"] if s["index"] == index)


def row_from_report(report: dict[str, Any], *, label: str, turbidity: float) -> DiveRow:
    """The table row of one ``evaluate_run`` report."""
    overall = report["overall"]
    scores = overall["classification"]["vertex_rows"]
    return DiveRow(
        label=label,
        turbidity=turbidity,
        dives=1,
        on_target_seg2=_segment(report, 2)["attention"]["on_target_fraction"],
        on_target_seg3=_segment(report, 3)["attention"]["on_target_fraction"],
        tracking_error_px=overall["tracking"]["reprojection_error_px"]["median"],
        switches_per_100=overall["tracking"]["identity_switches_per_100_frames"],
        exits=int(scores["velocity"]["exits"]),
        vertex_rows=int(scores["velocity"]["rows"]),
        auc={p: scores[p]["auc"] for p in PREDICTORS},
        precision={p: scores[p]["precision"] for p in PREDICTORS},
        recall={p: scores[p]["recall"] for p in PREDICTORS},
        true_positives={
            p: 0 if scores[p]["predicted"] == 0 else round(scores[p]["precision"] * scores[p]["predicted"])
            for p in PREDICTORS
        },
        predicted={p: int(scores[p]["predicted"]) for p in PREDICTORS},
        centring_px=overall["servo"]["centring_error_px"]["median"],
    )


def evaluate_dive(seed: int, turbidity: float, settings: SuiteSettings, work_dir: Path) -> DiveRow:
    """Simulate, analyze (default settings) and evaluate the dive of ``seed`` at ``turbidity`` in ``work_dir``."""
    name = f"seed{seed}_turbidity{turbidity:g}"
    video = work_dir / f"{name}.mp4"
    record_dive(DiveSimulator(settings.simulation(seed, turbidity)), video)
    run_dir = work_dir / f"{name}_run"
    analyze_video(video, run_dir, AnalysisParams(rule=settings.rule))
    report = evaluate_run(run_dir, truth_path_for(video))
    return row_from_report(report, label=f"seed {seed}", turbidity=turbidity)


def _evaluate_job(job: tuple[int, float, SuiteSettings, Path]) -> DiveRow:
    return evaluate_dive(*job)


def run_suite(settings: SuiteSettings, work_dir: Path, *, jobs: int = 1) -> list[DiveRow]:
    """Every dive of ``settings``, evaluated, in (turbidity, seed) order; ``jobs`` processes at once."""
    todo = [(seed, t, settings, work_dir) for t in settings.turbidities for seed in settings.seeds]
    if jobs <= 1:
        return [_evaluate_job(job) for job in todo]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(_evaluate_job, todo))


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


def aggregate(rows: Sequence[DiveRow], *, label: str, turbidity: float) -> DiveRow:
    """One row for several dives (module docstring: means, mean AUC, pooled precision)."""
    tp = {p: sum(r.true_positives[p] for r in rows) for p in PREDICTORS}
    predicted = {p: sum(r.predicted[p] for r in rows) for p in PREDICTORS}
    exits = sum(r.exits for r in rows)
    return DiveRow(
        label=label,
        turbidity=turbidity,
        dives=len(rows),
        on_target_seg2=_mean([r.on_target_seg2 for r in rows]),
        on_target_seg3=_mean([r.on_target_seg3 for r in rows]),
        tracking_error_px=_mean([r.tracking_error_px for r in rows]),
        switches_per_100=_mean([r.switches_per_100 for r in rows]),
        exits=exits,
        vertex_rows=sum(r.vertex_rows for r in rows),
        auc={p: _mean([r.auc[p] for r in rows]) for p in PREDICTORS},
        precision={p: tp[p] / predicted[p] if predicted[p] else math.nan for p in PREDICTORS},
        recall={p: tp[p] / exits if exits else math.nan for p in PREDICTORS},
        true_positives=tp,
        predicted=predicted,
        centring_px=_mean([r.centring_px for r in rows]),
    )


def summary_rows(rows: Sequence[DiveRow]) -> list[DiveRow]:
    """The dives' rows, each turbidity's aggregate after its dives, and the aggregate of all dives last."""
    out: list[DiveRow] = []
    turbidities = sorted({r.turbidity for r in rows})
    for t in turbidities:
        these = [r for r in rows if r.turbidity == t]
        out.extend(these)
        out.append(aggregate(these, label=f"**mean of {len(these)}**", turbidity=t))
    if len(turbidities) > 1:
        out.append(aggregate(rows, label=f"**all {len(rows)} dives**", turbidity=math.nan))
    return out


def _fmt(value: float, kind: str) -> str:
    if not math.isfinite(value):
        return "–"
    if kind == "%":
        return f"{100 * value:.1f}"
    return f"{value:.{kind}f}"


_SHORT = {"paper": "paper", "contribution": "contrib.", "individual": "indiv.", "velocity": "velocity"}


def markdown_table(rows: Sequence[DiveRow]) -> str:
    """The rows as one GitHub-flavoured markdown table."""
    header = (
        ["dive", "turbidity", "on target seg 2 (%)", "on target seg 3 (%)", "tracking error (px)",
         "id switches / 100 fr", "exits / vertex rows"]
        + [f"AUC {_SHORT[p]}" for p in PREDICTORS]
        + [f"precision {_SHORT[p]} (%)" for p in PREDICTORS]
        + [f"recall {_SHORT[p]} (%)" for p in PREDICTORS]
        + ["centring error (px)"]
    )
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|"]
    for r in rows:
        cells = (
            [r.label, "all" if not math.isfinite(r.turbidity) else f"{r.turbidity:g}",
             _fmt(r.on_target_seg2, "%"), _fmt(r.on_target_seg3, "%"), _fmt(r.tracking_error_px, "2"),
             _fmt(r.switches_per_100, "2"), f"{r.exits} / {r.vertex_rows}"]
            + [_fmt(r.auc[p], "2") for p in PREDICTORS]
            + [_fmt(r.precision[p], "%") for p in PREDICTORS]
            + [_fmt(r.recall[p], "%") for p in PREDICTORS]
            + [_fmt(r.centring_px, "1")]
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def ranking(row: DiveRow) -> str:
    """One sentence ranking the predictors by mean ROC AUC on ``row`` (normally the all-dives row)."""
    order = sorted(PREDICTORS, key=lambda p: -row.auc[p] if math.isfinite(row.auc[p]) else math.inf)
    return "Mean ROC AUC, best first: " + ", ".join(f"{p} {_fmt(row.auc[p], '2')}" for p in order) + "."


def document(rows: Sequence[DiveRow], settings: SuiteSettings, command: str) -> str:
    """The markdown file: what was run, the table, the legend (the same dives give the same text)."""
    table = summary_rows(rows)
    analysis = AnalysisParams(rule=settings.rule)
    return "\n".join([
        "# Evaluation suite",
        "",
        f"Generated by `{command}` (pgv {__version__}, {len(rows)} dives); do not edit by hand.",
        "",
        f"Dives: `pgv simulate` defaults (8 m to 1 m approach, {TrajectoryParams.sway_deg:g}° sway bound) at "
        f"{settings.width}×{settings.height}, {settings.duration_s:g} s at {settings.fps:g} frames/s, seeds "
        f"{', '.join(map(str, settings.seeds))}, turbidity {', '.join(f'{t:g}' for t in settings.turbidities)} "
        f"(default {WaterParams.turbidity:g}). Analysis: `pgv analyze --rule {analysis.rule}`, defaults otherwise "
        f"(task `{analysis.task}`, {analysis.tracking.n_foas} FOAs); every rule is scored on the FOAs of these runs. "
        "Evaluation: `pgv evaluate` defaults.",
        "",
        markdown_table(table),
        ranking(table[-1]),
        "",
        "Columns: *on target*: FOA rows inside the target region; *tracking error*: median reprojection error of the "
        "FOAs against the truth; *exits / vertex rows*: hull-vertex rows whose point leaves the field of view within "
        "K frames, of those with a known label; *AUC*, *precision*, *recall*: how well each rule (and the velocity "
        "time-to-exit predictor) predicts that exit on the hull-vertex rows (AUC 0.5 is chance, below 0.5 is "
        "inverted); *centring error*: median distance of the target centre from the image centre. Aggregate rows: "
        "means over the dives (AUC over the dives with an exit), precision and recall pooled over the dives.",
        "",
    ])


def _jobs_default() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _numbers(text: str, kind: type) -> tuple:
    try:
        return tuple(kind(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the suite, print the table, write the markdown; returns the exit code."""
    defaults = SuiteSettings()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=lambda s: _numbers(s, int), default=defaults.seeds,
                        help="comma-separated seeds (default 1,2,3,4,5)")
    parser.add_argument("--turbidity", type=lambda s: _numbers(s, float), default=defaults.turbidities,
                        help="comma-separated turbidity levels (default 1,2.5)")
    parser.add_argument("--size", default=f"{defaults.width}x{defaults.height}", help="frame size WIDTHxHEIGHT")
    parser.add_argument("--duration", type=float, default=defaults.duration_s, help="dive length, seconds")
    parser.add_argument("--fps", type=float, default=defaults.fps, help="frame rate")
    parser.add_argument("--rule", choices=RULES, default=defaults.rule,
                        help=f"classification rule of the runs (default {defaults.rule})")
    parser.add_argument("--jobs", type=int, default=_jobs_default(), help="dives at once (default: the CPUs)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"markdown file (default {DEFAULT_OUT})")
    args = parser.parse_args(argv)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
        settings = SuiteSettings(tuple(args.seeds), tuple(args.turbidity), width, height, args.duration, args.fps,
                                 args.rule)
        settings.simulation(settings.seeds[0], settings.turbidities[0])
    except (ValueError, IndexError) as exc:
        parser.error(str(exc) or "no seed or turbidity given")
    command = shlex.join([".venv/bin/python", "scripts/evaluation_suite.py", *(sys.argv[1:] if argv is None else argv)])
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="pgv-suite-") as tmp:
        rows = run_suite(settings, Path(tmp), jobs=args.jobs)
    text = document(rows, settings, command)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(text, end="")
    print(f"{len(rows)} dives in {time.perf_counter() - start:.0f} s; written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
