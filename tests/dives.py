"""Generated dives for the analyzer's tests: rendered once per test session, with their truth."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pgv.synthetic.render import DiveSimulator, SimulationParams
from pgv.synthetic.trajectory import TrajectoryParams
from pgv.synthetic.truth import record_dive, truth_path_for


def make_dive(folder: Path, *, seed: int, duration_s: float, width: int = 640, height: int = 360,
              fps: float = 20.0) -> tuple[Path, Path]:
    """Render ``folder/dive_<seed>.mp4`` and its truth; returns (video, truth) paths."""
    params = SimulationParams(
        seed=seed, width=width, height=height, fps=fps,
        trajectory=dataclasses.replace(TrajectoryParams(), duration_s=duration_s),
    )
    video = folder / f"dive_{seed}_{width}x{height}_{duration_s:g}s.mp4"
    record_dive(DiveSimulator(params), video)
    return video, truth_path_for(video)


def make_run(folder: Path, *, seed: int, duration_s: float, width: int = 640, height: int = 360,
             fps: float = 20.0) -> tuple[Path, Path, Path]:
    """:func:`make_dive`, then its run at default settings in ``folder/run``; returns (run, video, truth) paths."""
    from pgv.perceptibility.params import AnalysisParams
    from pgv.run import analyze_video

    video, truth = make_dive(folder, seed=seed, duration_s=duration_s, width=width, height=height, fps=fps)
    analyze_video(video, folder / "run", AnalysisParams())
    return folder / "run", video, truth
