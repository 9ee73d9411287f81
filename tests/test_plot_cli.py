"""``pgv plot``: figures for each run, one clear line and exit 1 for a bad folder, exit 2 for bad options."""

import json
import subprocess
import sys

import pytest
from run_fixture import FixtureSpec, build_run
from typer.testing import CliRunner

from pgv.cli.app import app

runner = CliRunner()
SMALL = FixtureSpec(frames_per_segment=6, width=160, height=120, n_blobs=300)
N_FIGURES = 3 * 5 + 2


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return build_run(tmp_path_factory.mktemp("cli") / "run", spec=SMALL)


def one_error_line(result, prefix="pgv: error:"):
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(prefix), lines[0]
    return lines[0]


def test_plot_writes_every_figure_and_says_how_many(run_dir):
    result = runner.invoke(app, ["plot", str(run_dir)])
    assert result.exit_code == 0, result.stderr
    assert result.stdout == ""  # stdout: results only (--json); the summary is a message, on stderr
    assert f"{run_dir}: {N_FIGURES} figures in {run_dir / 'figures'}, report {run_dir / 'report.html'}" in result.stderr
    assert (run_dir / "report.html").is_file()
    assert len(list((run_dir / "figures").iterdir())) == N_FIGURES


def test_json_summary_lists_the_files(run_dir):
    result = runner.invoke(app, ["plot", str(run_dir), "--json", "--segments", "3", "--format", "svg"])
    assert result.exit_code == 0, result.stderr
    (entry,) = json.loads(result.stdout)["runs"]
    assert entry["status"] == "ok" and entry["run"] == str(run_dir)
    names = sorted(p.rsplit("/", 1)[1] for p in entry["figures"])
    assert len(names) == 5 + 2 and "fig5_frames_segment_3.png" in names and "servo.svg" in names
    assert all("segment_3" in n or n in ("overall_perceptibility.svg", "servo.svg") for n in names)


def test_quiet_prints_nothing(run_dir):
    result = runner.invoke(app, ["plot", str(run_dir), "--quiet", "--segments", "1"])
    assert result.exit_code == 0 and result.stdout == "" and result.stderr == ""


def _incomplete(tmp_path):
    return build_run(tmp_path / "run", spec=SMALL, status="running")


def _no_manifest(tmp_path):
    (tmp_path / "empty").mkdir()
    return tmp_path / "empty"


def _foreign(tmp_path):
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "run.json").write_text('{"name": "not pgv"}\n', encoding="utf-8")
    return tmp_path / "other"


def _missing(tmp_path):
    return tmp_path / "no-such-run"


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (_incomplete, "run is not complete (status running)"),
        (_no_manifest, "not a pgv run folder (no run.json)"),
        (_foreign, "not a pgv manifest"),
        (_missing, "not a folder"),
    ],
)
def test_bad_folders_fail_with_one_line_and_exit_1(tmp_path, make, message):
    folder = make(tmp_path)
    result = runner.invoke(app, ["plot", str(folder)])
    assert result.exit_code == 1
    assert message in one_error_line(result)
    assert not (folder / "figures").exists()


@pytest.mark.parametrize("args", [["--segments", "9"], ["--segments", "0"], ["--segments", "1,x"],
                                  ["--segments", "2,2"], ["--format", "gif"]])  # fmt: skip
def test_bad_options_are_usage_errors(run_dir, args):
    result = runner.invoke(app, ["plot", str(run_dir), *args])
    assert result.exit_code == 2
    one_error_line(result, prefix="pgv: ")


def test_several_runs_are_all_tried_and_any_failure_exits_1(tmp_path, run_dir):
    bad = _no_manifest(tmp_path)
    result = runner.invoke(app, ["plot", str(bad), str(run_dir), "--segments", "1"])
    assert result.exit_code == 1
    errors = [line for line in result.stderr.splitlines() if line.startswith("pgv: ")]
    assert len(errors) == 1 and str(bad) in errors[0]
    assert f"{run_dir}: 7 figures in {run_dir / 'figures'}" in result.stderr


def test_json_reports_failed_runs_too(tmp_path):
    bad = _no_manifest(tmp_path)
    result = runner.invoke(app, ["plot", str(bad), "--json"])
    assert result.exit_code == 1
    (entry,) = json.loads(result.stdout)["runs"]
    assert entry["status"] == "failed" and "no run.json" in entry["error"]
    one_error_line(result)


def test_plot_runs_headless_in_a_real_process(run_dir, tmp_path):
    no_display = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}  # no DISPLAY, no MPLBACKEND
    proc = subprocess.run(
        [sys.executable, "-m", "pgv", "plot", str(run_dir), "--segments", "2", "--quiet"],
        capture_output=True, text=True, check=False, env=no_display,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and proc.stdout == ""
