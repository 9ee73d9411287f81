"""The Python API: ``pgv.analyze`` and ``pgv.load_run`` give the tables of all segments with a ``segment`` column."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import pgv
import pgv.perceptibility
from pgv.reports.keyfigures import run_figures

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "reef_approach.mp4"


def test_analyze_returns_the_run_that_load_run_reads(tmp_path):
    run = pgv.analyze(SAMPLE, tmp_path / "run", foas=6, segments="0,10,20", end=30)
    assert run.manifest["status"] == "complete"
    assert run.manifest["parameters"]["tracking"]["n_foas"] == 6
    assert list(run.foas.columns[:2]) == ["segment", "frame"]
    assert sorted(run.foas["segment"].unique()) == [1, 2, 3]
    assert len(run.overall) == 30 and run.overall["frame"].tolist() == list(range(30))
    assert run.foas.groupby("frame").size().max() <= 6
    assert len(run.removed) == int(run.overall["n_removed"].sum())
    again = pgv.load_run(tmp_path / "run")
    for name in ("foas", "overall", "removed"):
        pd.testing.assert_frame_equal(getattr(run, name), getattr(again, name))
    per_segment = pd.concat([s.foas for s in again.segments.values()], ignore_index=True)
    pd.testing.assert_frame_equal(again.foas.drop(columns="segment"), per_segment)
    # the key figures run.json records while the rows are written are those read back from the tables
    assert run.manifest["results"] == run_figures(run).to_dict()


def test_analyze_refuses_an_unknown_option(tmp_path):
    with pytest.raises(ValueError, match="unknown analysis option 'fooas'"):
        pgv.analyze(SAMPLE, tmp_path / "run", fooas=6)
    assert not (tmp_path / "run").exists()


def test_the_method_names_are_reexported():
    assert {"Camera", "classify_vertices", "leave_one_out", "Analyzer", "FrameResult", "AnalysisParams"} <= set(
        pgv.perceptibility.__all__
    )
    assert pgv.perceptibility.Camera.__module__ == "pgv.perceptibility.camera"
    with pytest.raises(AttributeError):
        pgv.perceptibility.no_such_name  # noqa: B018


def test_importing_pgv_costs_nothing():
    code = "import sys, pgv, pgv.perceptibility; print(sorted({'numpy', 'cv2', 'pandas'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    assert pgv.__version__.count(".") >= 2


def test_the_installed_metadata_carries_the_version_pgv_states():
    from importlib.metadata import version

    from pgv._version import DISTRIBUTION

    assert version(DISTRIBUTION) == pgv.__version__
