"""The batch summary's on-target fraction: computed from the run and its truth, kept until either changes."""

from __future__ import annotations

import os

import pytest

import pgv.evaluation.ontarget as ontarget


@pytest.fixture(scope="module")
def analyzed(tmp_path_factory):
    from dives import make_run

    return make_run(tmp_path_factory.mktemp("ontarget"), seed=5, duration_s=2.0, width=320, height=180, fps=10.0)


def test_the_fraction_is_kept_until_the_run_or_the_truth_changes(analyzed, monkeypatch):
    run, video, truth = analyzed
    computed = []
    real = ontarget.dive_on_target
    monkeypatch.setattr(ontarget, "dive_on_target", lambda r, v: computed.append(r) or real(r, v))
    cache: dict = {}
    first = ontarget.cached_on_target(cache, run, video)
    assert 0.0 <= first <= 1.0 and len(computed) == 1
    assert ontarget.cached_on_target(cache, run, video) == first and len(computed) == 1  # read no table
    os.utime(truth, ns=(truth.stat().st_atime_ns, truth.stat().st_mtime_ns + 10**9))
    assert ontarget.cached_on_target(cache, run, video) == first and len(computed) == 2  # the truth changed
    assert ontarget.cached_on_target(cache, run, video.with_name("no-truth.mp4")) is None


def test_a_batch_takes_the_fraction_from_its_worker_and_computes_none_itself(analyzed, tmp_path, monkeypatch):
    """The worker that analyzed a dive computes its fraction right after the run (in parallel with the other workers);
    the parent, which would otherwise compute it for every dive after them all, only keeps it."""
    import csv
    import json
    import shutil

    from typer.testing import CliRunner

    from pgv.cli.app import app

    _, video, truth = analyzed
    archive = tmp_path / "archive"
    archive.mkdir()
    shutil.copy(video, archive / video.name)
    shutil.copy(truth, archive / truth.name)
    expected = ontarget.dive_on_target(analyzed[0], video)

    def refuse(*args):
        raise AssertionError("the batch's parent computed an on-target fraction")

    monkeypatch.setattr(ontarget, "dive_on_target", refuse)  # the parent's module; the spawned worker has its own
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["batch", str(archive), "--out", str(out), "--jobs", "1", "--quiet"])
    assert result.exit_code == 0, result.output
    with open(out / "batch_summary.csv", encoding="utf-8", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert float(row["on_target_fraction"]) == pytest.approx(expected, abs=5e-5)
    cache = json.loads((out / ".pgv-on-target.json").read_text(encoding="utf-8"))
    assert [entry["fraction"] for entry in cache.values()] == [pytest.approx(expected)]
    # the next batch skips the complete run and reads the fraction from the cache: still nothing computed here
    again = CliRunner().invoke(app, ["batch", str(archive), "--out", str(out), "--jobs", "1", "--quiet"])
    assert again.exit_code == 0, again.output
    with open(out / "batch_summary.csv", encoding="utf-8", newline="") as fh:
        assert float(next(csv.DictReader(fh))["on_target_fraction"]) == pytest.approx(expected, abs=5e-5)
