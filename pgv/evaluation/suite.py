"""Does it work? Simulate, analyze and evaluate a set of synthetic dives and print one table (design §10).

For every seed × turbidity: ``pgv simulate`` (:func:`pgv.synthetic.truth.record_dive`) renders a dive into a temporary
folder; for every *configuration* (a rule and a removal policy, :data:`DEFAULT_CONFIGS`), ``pgv analyze``
(:func:`pgv.run.analyze_video`) analyzes it with the default settings otherwise, and ``pgv evaluate``
(:func:`pgv.evaluation.report.evaluate_run`) measures the run against the dive's truth and against the look-ahead
labels from the video (:mod:`pgv.evaluation.lookahead`, computed once per dive), which it compares with the truth's.
One row per configuration and dive, then one row per configuration and turbidity and one per configuration for all
dives together, go to stdout and, as markdown, to ``--out`` (default ``docs/evaluation_suite.md``), which records the
command that made it. Nothing else is kept.

Each configuration is scored on its own run: its removals decide which FOAs live and which leave, so "removed before
leaving" (recall) is over the FOAs that would have left in that run, and precision is against that run's base rate.
The rules' AUCs are recomputed on each run's FOAs (``pgv evaluate``).

Aggregate rows: fractions, errors and switch rates are means over the dives; ROC AUC is the mean over the dives
where it is defined (a dive with no exit has none); precision, recall and the look-ahead agreement are pooled (sums
of counts over sums of counts).

Usage::

    .venv/bin/python scripts/evaluation_suite.py [--seeds 1,2,3,4,5] [--turbidity 1,2.5] [--configs ...] [--jobs N]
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
from pgv.evaluation.lookahead import FrameMotions, video_motions
from pgv.evaluation.report import PREDICTORS, evaluate_run
from pgv.perceptibility.params import POLICIES, RULES, AnalysisParams
from pgv.run import analyze_video
from pgv.synthetic import DiveSimulator, SimulationParams, TrajectoryParams, WaterParams
from pgv.synthetic.truth import record_dive, truth_path_for

__all__ = [
    "DEFAULT_CONFIGS",
    "ClipRow",
    "DiveRow",
    "SuiteSettings",
    "clip_table",
    "evaluate_clip",
    "evaluate_dive",
    "main",
    "markdown_table",
    "parse_configs",
    "run_suite",
    "summary_rows",
]

#: Where the markdown table goes, relative to the repository root.
DEFAULT_OUT = Path("docs/evaluation_suite.md")
#: The configurations compared: (rule, removal policy). The paper literally, the former default (the reversed rule,
#: removed every frame), and the reversed rule with persistence, with anticipation, and with both (the default).
DEFAULT_CONFIGS: tuple[tuple[str, str], ...] = (
    ("paper", "every"), ("contribution", "every"), ("contribution", "persist"), ("contribution", "anticipate"),
    ("contribution", "hybrid"),
)


def parse_configs(text: str) -> tuple[tuple[str, str], ...]:
    """``"paper/every,contribution/anticipate"`` -> ``(("paper", "every"), ("contribution", "anticipate"))``."""
    out = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        rule, _, policy = part.partition("/")
        if rule not in RULES or policy not in POLICIES:
            raise ValueError(f"configuration {part!r} is not RULE/POLICY (rules {', '.join(RULES)}; policies "
                             f"{', '.join(POLICIES)})")
        out.append((rule, policy))
    if not out:
        raise ValueError("no configuration given")
    return tuple(out)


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
    configs : tuple of (str, str)
        The (rule, policy) configurations each dive is analyzed with (module docstring).
    """

    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    turbidities: tuple[float, ...] = (1.0, 2.5)
    width: int = SimulationParams.width
    height: int = SimulationParams.height
    duration_s: float = TrajectoryParams.duration_s
    fps: float = SimulationParams.fps
    configs: tuple[tuple[str, str], ...] = DEFAULT_CONFIGS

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
    """The evaluation of one run (:func:`pgv.evaluation.report.evaluate_run`), reduced to the table's columns.

    Counts are kept beside the fractions so that aggregates can pool them.

    Attributes
    ----------
    config : str
        ``RULE/POLICY`` of the run.
    label : str
        ``seed N`` for one dive, or the name of an aggregate.
    turbidity : float
    dives : int
        Dives behind the row.
    on_target_seg2, on_target_seg3 : float
        Fraction of FOA rows on the target region in segments 2 and 3.
    drift_px : float
        Median 10-frame drift of the FOAs against the truth, pixels (the worst of the three segments).
    tracking_error_px : float
        Median whole-track reprojection error against the truth, pixels.
    median_track : float
        Median FOA track length, analyzed frames.
    removed_per_frame : float
        Mean vertices removed per analyzed frame.
    exit_events, caught : int
        FOA ids with a hull-vertex row that leaves the image within K frames (truth), and those removed before.
    removals, removals_leaving : int
        Removed rows with a known label, and those whose point leaves within K frames.
    exits, vertex_rows : int
        Hull-vertex rows that leave within K frames, of those with a known label (the base rate).
    auc : dict of str to float
        Per predictor (:data:`pgv.evaluation.report.PREDICTORS`) on the hull-vertex rows.
    lookahead_rows, lookahead_labelled, lookahead_both, lookahead_agree, lookahead_exits, lookahead_found : int
        All FOA rows with a known truth label; of those, labelled by the look-ahead; labelled by both and agreeing;
        the truth's exits and those the look-ahead found.
    centring_px : float
        Median distance of the target centre from the image centre, pixels.
    """

    config: str
    label: str
    turbidity: float
    dives: int
    on_target_seg2: float
    on_target_seg3: float
    drift_px: float
    tracking_error_px: float
    median_track: float
    removed_per_frame: float
    exit_events: int
    caught: int
    removals: int
    removals_leaving: int
    exits: int
    vertex_rows: int
    auc: dict[str, float]
    lookahead_rows: int
    lookahead_labelled: int
    lookahead_agree: int
    lookahead_exits: int
    lookahead_found: int
    centring_px: float

    @property
    def recall(self) -> float:
        """Exit events removed before leaving."""
        return self.caught / self.exit_events if self.exit_events else math.nan

    @property
    def precision(self) -> float:
        """Removals whose point leaves within K frames."""
        return self.removals_leaving / self.removals if self.removals else math.nan

    @property
    def base_rate(self) -> float:
        """Hull-vertex rows whose point leaves within K frames."""
        return self.exits / self.vertex_rows if self.vertex_rows else math.nan

    @property
    def labelled(self) -> float:
        """Rows with a truth label that the look-ahead labels."""
        return self.lookahead_labelled / self.lookahead_rows if self.lookahead_rows else math.nan

    @property
    def agreement(self) -> float:
        """Rows labelled by both on which the labels agree."""
        return self.lookahead_agree / self.lookahead_labelled if self.lookahead_labelled else math.nan

    @property
    def exits_found(self) -> float:
        """The truth's exits the look-ahead finds."""
        return self.lookahead_found / self.lookahead_exits if self.lookahead_exits else math.nan


def _segment(report: dict[str, Any], index: int) -> dict[str, Any]:
    return next(s for s in report["segments"] if s["index"] == index)


def row_from_report(report: dict[str, Any], *, config: str, label: str, turbidity: float) -> DiveRow:
    """The table row of one ``evaluate_run`` report (with a truth and the look-ahead)."""
    overall = report["overall"]
    scores = overall["classification"]["vertex_rows"]
    removal = overall["removal"]
    agreement = report["lookahead"]["agreement"]["all_rows"]
    labelled = round(agreement["labelled"] * agreement["rows"]) if agreement["rows"] else 0
    drifts = [s["tracking"]["drift_10_frames_px"]["median"] for s in report["segments"]]
    return DiveRow(
        config=config,
        label=label,
        turbidity=turbidity,
        dives=1,
        on_target_seg2=_segment(report, 2)["attention"]["on_target_fraction"],
        on_target_seg3=_segment(report, 3)["attention"]["on_target_fraction"],
        drift_px=max((d for d in drifts if d is not None and math.isfinite(d)), default=math.nan),
        tracking_error_px=overall["tracking"]["reprojection_error_px"]["median"],
        median_track=overall["tracking"]["median_track_length_frames"],
        removed_per_frame=report["lookahead"]["overall"]["removed_per_frame"],
        exit_events=int(removal["exit_events"]),
        caught=int(removal["caught"]),
        removals=int(removal["removals"]),
        removals_leaving=0 if not removal["removals"] else round(removal["precision"] * removal["removals"]),
        exits=round(removal["base_rate"] * removal["vertex_rows"]) if removal["vertex_rows"] else 0,
        vertex_rows=int(removal["vertex_rows"]),
        auc={p: scores[p]["auc"] for p in PREDICTORS},
        lookahead_rows=int(agreement["rows"]),
        lookahead_labelled=labelled,
        lookahead_agree=round(agreement["agreement"] * labelled) if labelled else 0,
        lookahead_exits=int(agreement["exits"]),
        lookahead_found=round(agreement["exits_found"] * agreement["exits"]) if agreement["exits"] else 0,
        centring_px=overall["servo"]["centring_error_px"]["median"],
    )


def evaluate_dive(seed: int, turbidity: float, settings: SuiteSettings, work_dir: Path) -> list[DiveRow]:
    """Simulate the dive of ``seed`` at ``turbidity`` in ``work_dir``; analyze and evaluate it in each configuration."""
    name = f"seed{seed}_turbidity{turbidity:g}"
    video = work_dir / f"{name}.mp4"
    truth = record_dive(DiveSimulator(settings.simulation(seed, turbidity)), video)
    motions: FrameMotions = video_motions(video, 0, len(truth) - 1)
    rows = []
    for rule, policy in settings.configs:
        run_dir = work_dir / f"{name}_{rule}_{policy}_run"
        analyze_video(video, run_dir, AnalysisParams.from_options(rule=rule, policy=policy))
        report = evaluate_run(run_dir, truth_path_for(video), motions=motions)
        rows.append(row_from_report(report, config=f"{rule}/{policy}", label=f"seed {seed}", turbidity=turbidity))
    return rows


def _evaluate_job(job: tuple[int, float, SuiteSettings, Path]) -> list[DiveRow]:
    return evaluate_dive(*job)


def run_suite(settings: SuiteSettings, work_dir: Path, *, jobs: int = 1) -> list[DiveRow]:
    """Every dive of ``settings`` in every configuration, evaluated, in (turbidity, seed, configuration) order."""
    todo = [(seed, t, settings, work_dir) for t in settings.turbidities for seed in settings.seeds]
    if jobs <= 1:
        return [r for job in todo for r in _evaluate_job(job)]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return [r for rows in pool.map(_evaluate_job, todo) for r in rows]


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


_POOLED = ("exit_events", "caught", "removals", "removals_leaving", "exits", "vertex_rows", "lookahead_rows",
           "lookahead_labelled", "lookahead_agree", "lookahead_exits", "lookahead_found")
_MEANS = ("on_target_seg2", "on_target_seg3", "drift_px", "tracking_error_px", "median_track", "removed_per_frame",
          "centring_px")


def aggregate(rows: Sequence[DiveRow], *, label: str, turbidity: float) -> DiveRow:
    """One row for several dives of one configuration (module docstring: means, mean AUC, pooled counts)."""
    return DiveRow(
        config=rows[0].config,
        label=label,
        turbidity=turbidity,
        dives=len(rows),
        auc={p: _mean([r.auc[p] for r in rows]) for p in PREDICTORS},
        **{name: sum(getattr(r, name) for r in rows) for name in _POOLED},
        **{name: _mean([getattr(r, name) for r in rows]) for name in _MEANS},
    )


def summary_rows(rows: Sequence[DiveRow]) -> list[DiveRow]:
    """Per configuration (in order of appearance): its dives' rows, each turbidity's aggregate after its dives, and
    the aggregate of all its dives last."""
    out: list[DiveRow] = []
    for config in dict.fromkeys(r.config for r in rows):
        mine = [r for r in rows if r.config == config]
        turbidities = sorted({r.turbidity for r in mine})
        for t in turbidities:
            these = [r for r in mine if r.turbidity == t]
            out.extend(these)
            out.append(aggregate(these, label=f"**mean of {len(these)}**", turbidity=t))
        if len(turbidities) > 1:
            out.append(aggregate(mine, label=f"**all {len(mine)} dives**", turbidity=math.nan))
    return out


def _fmt(value: float, kind: str) -> str:
    if value is None or not math.isfinite(value):
        return "–"
    if kind == "%":
        return f"{100 * value:.1f}"
    return f"{value:.{kind}f}"


def _ratio(row: DiveRow) -> float:
    return row.precision / row.base_rate if row.base_rate and math.isfinite(row.base_rate) else math.nan


_HEADER = ["configuration", "dive", "turbidity", "on target seg 2 (%)", "on target seg 3 (%)", "10-frame drift (px)",
           "median track (frames)", "removed / frame", "exit events", "removed before leaving (%)",
           "removal precision (%)", "base rate (%)", "precision / base rate", "AUC contrib.", "AUC velocity",
           "look-ahead labelled (%)", "look-ahead agrees (%)", "look-ahead exits found (%)", "centring error (px)"]


def _cells(r: DiveRow) -> list[str]:
    return [f"`{r.config}`", r.label, "all" if not math.isfinite(r.turbidity) else f"{r.turbidity:g}",
            _fmt(r.on_target_seg2, "%"), _fmt(r.on_target_seg3, "%"), _fmt(r.drift_px, "2"),
            _fmt(r.median_track, "0"), _fmt(r.removed_per_frame, "2"), str(r.exit_events), _fmt(r.recall, "%"),
            _fmt(r.precision, "%"), _fmt(r.base_rate, "%"), _fmt(_ratio(r), "1"), _fmt(r.auc["contribution"], "2"),
            _fmt(r.auc["velocity"], "2"), _fmt(r.labelled, "%"), _fmt(r.agreement, "%"), _fmt(r.exits_found, "%"),
            _fmt(r.centring_px, "1")]


def markdown_table(rows: Sequence[DiveRow]) -> str:
    """The rows as one GitHub-flavoured markdown table."""
    lines = ["| " + " | ".join(_HEADER) + " |", "|" + "|".join(["---", "---"] + ["---:"] * (len(_HEADER) - 2)) + "|"]
    lines += ["| " + " | ".join(_cells(r)) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def ranking(rows: Sequence[DiveRow]) -> str:
    """One sentence per configuration's all-dives row: recall, precision over the base rate, track length."""
    last = {r.config: r for r in rows if r.label.startswith("**")}  # the last aggregate of each configuration
    return " ".join(
        f"`{c}`: {_fmt(r.recall, '%')}% of the exit events removed before leaving, precision {_fmt(r.precision, '%')}%"
        f" ({_fmt(_ratio(r), '1')}× the base rate), median track {_fmt(r.median_track, '0')} frames."
        for c, r in last.items()
    )


def document(rows: Sequence[DiveRow], settings: SuiteSettings, command: str) -> str:
    """The markdown file: what was run, the table, the legend (the same dives give the same text)."""
    table = summary_rows(rows)
    analysis = AnalysisParams()
    n_dives = len(settings.seeds) * len(settings.turbidities)
    return "\n".join([
        "# Evaluation suite",
        "",
        f"Generated by `{command}` (pgv {__version__}, {n_dives} dives × {len(settings.configs)} configurations); "
        "do not edit by hand.",
        "",
        f"Dives: `pgv simulate` defaults (8 m to 1 m approach, {TrajectoryParams.sway_deg:g}° sway bound) at "
        f"{settings.width}×{settings.height}, {settings.duration_s:g} s at {settings.fps:g} frames/s, seeds "
        f"{', '.join(map(str, settings.seeds))}, turbidity {', '.join(f'{t:g}' for t in settings.turbidities)} "
        f"(default {WaterParams.turbidity:g}). Analysis: `pgv analyze` with `rule = RULE` and `policy = POLICY` "
        f"for each configuration, defaults otherwise (task `{analysis.task}`, {analysis.tracking.n_foas} FOAs, removal "
        f"horizon {analysis.removal.horizon_frames:g} frames, persistence {analysis.removal.persist_frames} "
        "frames). Evaluation: `pgv evaluate` defaults (K = 10 frames), with the truth and the look-ahead labels.",
        "",
        markdown_table(table),
        ranking(table),
        "",
        "Columns: *on target*: FOA rows inside the target region; *10-frame drift*: median over a segment's FOA rows "
        "of the distance between the position and where the truth carries the same FOA's position 10 frames "
        "earlier (the worst segment); *median track*: analyzed frames per FOA id; *exit events*: FOA ids with a "
        "hull-vertex row whose point leaves the image within K frames (truth); *removed before leaving*: of those, "
        "the ids the run removed (recall); *removal precision*: removals whose point would have left within K "
        "frames; *base rate*: hull-vertex rows that leave within K frames; *AUC*: the `contribution` rule's margin "
        "and the velocity time-to-exit as scores of that exit on the run's hull-vertex rows; *look-ahead*: the "
        "labels of `pgv evaluate` without the truth (chained frame-to-frame homographies) against the truth's, on "
        "all FOA rows with a known truth label (labelled: not unknown; agrees: the same label; exits found: the "
        "truth's exits it labels as exits); *centring error*: median distance of the target centre from the image "
        "centre. Aggregate rows: means over the dives (AUC over the dives with an exit), counts pooled.",
        "",
    ])


@dataclass(frozen=True)
class ClipRow:
    """One configuration on one real clip, evaluated without truth (look-ahead labels; ``pgv evaluate RUN``)."""

    config: str
    clip: str
    frames: int
    median_track: float
    single_frame_fraction: float
    removed_per_frame: float
    removed_fraction_of_vertices: float
    hull_jitter_px: float
    unknown_fraction: float
    base_rate: float
    exit_events: int
    recall: float
    precision: float
    auc_contribution: float
    auc_velocity: float


def evaluate_clip(video: Path, rule: str, policy: str, work_dir: Path, motions: FrameMotions | None = None) -> ClipRow:
    """Analyze a real clip in one configuration and evaluate the run without truth (``motions``: the clip's, if
    already estimated)."""
    run_dir = work_dir / f"{video.stem}_{rule}_{policy}_run"
    analyze_video(video, run_dir, AnalysisParams.from_options(rule=rule, policy=policy), force=True)
    report = evaluate_run(run_dir, motions=motions)
    m = report["lookahead"]["overall"]
    return ClipRow(
        config=f"{rule}/{policy}", clip=video.name, frames=m["frames"], median_track=m["tracks"]["median"],
        single_frame_fraction=m["tracks"]["single_frame_fraction"], removed_per_frame=m["removed_per_frame"],
        removed_fraction_of_vertices=m["removed_fraction_of_vertices"], hull_jitter_px=m["hull_jitter_px"]["median"],
        unknown_fraction=m["unknown_fraction"], base_rate=m["exit_rate"], exit_events=m["removal"]["exit_events"],
        recall=m["removal"]["recall"], precision=m["removal"]["precision"],
        auc_contribution=m["predictors"].get("contribution", {}).get("auc", math.nan),
        auc_velocity=m["predictors"]["velocity"]["auc"],
    )


def _clip_job(job: tuple[Path, tuple[tuple[str, str], ...], Path]) -> list[ClipRow]:
    """Every configuration on one clip, with the clip's motions estimated once."""
    video, configs, work_dir = job
    motions = video_motions(video, 0, 10**9)
    return [evaluate_clip(video, rule, policy, work_dir, motions) for rule, policy in configs]


def clip_table(rows: Sequence[ClipRow]) -> str:
    """The real clips' rows as a markdown table."""
    header = ["configuration", "clip", "frames", "median track (frames)", "one-frame tracks (%)", "removed / frame",
              "removed / vertices (%)", "hull-centre jitter (px)", "look-ahead unknown (%)", "base rate (%)",
              "exit events", "removed before leaving (%)", "removal precision (%)", "AUC contrib.", "AUC velocity"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---", "---"] + ["---:"] * (len(header) - 2)) + "|"]
    for r in rows:
        lines.append("| " + " | ".join([
            f"`{r.config}`", r.clip, str(r.frames), _fmt(r.median_track, "0"), _fmt(r.single_frame_fraction, "%"),
            _fmt(r.removed_per_frame, "2"), _fmt(r.removed_fraction_of_vertices, "%"), _fmt(r.hull_jitter_px, "2"),
            _fmt(r.unknown_fraction, "%"), _fmt(r.base_rate, "%"), str(r.exit_events), _fmt(r.recall, "%"),
            _fmt(r.precision, "%"), _fmt(r.auc_contribution, "2"), _fmt(r.auc_velocity, "2"),
        ]) + " |")
    return "\n".join(lines) + "\n"


def _jobs_default() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def numbers_argument(text: str, kind: type) -> tuple:
    """An argparse value of comma-separated numbers of type ``kind`` (``--seeds 1,2,3``)."""
    try:
        return tuple(kind(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the suite, print the table, write the markdown; returns the exit code."""
    defaults = SuiteSettings()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=lambda s: numbers_argument(s, int), default=defaults.seeds,
                        help="comma-separated seeds (default 1,2,3,4,5)")
    parser.add_argument("--turbidity", type=lambda s: numbers_argument(s, float), default=defaults.turbidities,
                        help="comma-separated turbidity levels (default 1,2.5)")
    parser.add_argument("--size", default=f"{defaults.width}x{defaults.height}", help="frame size WIDTHxHEIGHT")
    parser.add_argument("--duration", type=float, default=defaults.duration_s, help="dive length, seconds")
    parser.add_argument("--fps", type=float, default=defaults.fps, help="frame rate")
    parser.add_argument("--configs", type=parse_configs, default=defaults.configs,
                        help="comma-separated RULE/POLICY configurations (default: "
                             + ",".join(f"{r}/{p}" for r, p in defaults.configs) + ")")
    parser.add_argument("--jobs", type=int, default=_jobs_default(), help="dives at once (default: the CPUs)")
    parser.add_argument("--real", type=Path, default=None,
                        help="also analyze every .mp4 in this folder in each configuration and evaluate it without "
                             "truth (e.g. ../shared/real)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"markdown file (default {DEFAULT_OUT})")
    args = parser.parse_args(argv)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
        settings = SuiteSettings(tuple(args.seeds), tuple(args.turbidity), width, height, args.duration, args.fps,
                                 tuple(args.configs))
        settings.simulation(settings.seeds[0], settings.turbidities[0])
    except (ValueError, IndexError) as exc:
        parser.error(str(exc) or "no seed or turbidity given")
    command = shlex.join([".venv/bin/python", "scripts/evaluation_suite.py", *(sys.argv[1:] if argv is None else argv)])
    start = time.perf_counter()
    clips = sorted(args.real.glob("*.mp4")) if args.real is not None else []
    if args.real is not None and not clips:
        parser.error(f"no .mp4 in {args.real}")
    with tempfile.TemporaryDirectory(prefix="pgv-suite-") as tmp:
        rows = run_suite(settings, Path(tmp), jobs=args.jobs)
        todo = [(clip, settings.configs, Path(tmp)) for clip in clips]
        with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            real = [r for rows in pool.map(_clip_job, todo) for r in rows] if todo else []
    text = document(rows, settings, command)
    if real:
        text += "\n".join([
            "## Real clips, without truth",
            "",
            f"Every `.mp4` in `{args.real}` analyzed in each configuration and evaluated by `pgv evaluate RUN` "
            "(look-ahead labels from the clip's own future frames, K = 10 frames).",
            "",
            clip_table(real),
        ])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(text, end="")
    print(f"{len(rows)} runs in {time.perf_counter() - start:.0f} s; written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
