"""``pgv analyze`` through typer's CliRunner and as a real subprocess: options, manifest, run folder rules."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from dives import make_dive
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.reports.tables import SCHEMAS

runner = CliRunner()


@pytest.fixture(scope="module")
def dive(tmp_path_factory) -> Path:
    video, _ = make_dive(tmp_path_factory.mktemp("dives"), seed=5, duration_s=1.5, width=192, height=108)
    return video


def _manifest(run: Path) -> dict:
    return json.loads((run / "run.json").read_text(encoding="utf-8"))


def _stderr_lines(result) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.strip()]


def test_run_folder_has_manifest_and_three_segments_with_spec_columns(dive, tmp_path):
    run = tmp_path / "R"
    result = runner.invoke(app, ["analyze", str(dive), "--out", str(run), "--quiet"])
    assert result.exit_code == 0, result.stderr
    manifest = _manifest(run)
    assert manifest["status"] == "complete"
    assert manifest["input"]["frames"] == 30 and manifest["input"]["sha256"]
    assert [s["index"] for s in manifest["segments"]] == [1, 2, 3]
    assert sum(s["frames"] for s in manifest["segments"]) == 30
    for k in (1, 2, 3):
        for schema in SCHEMAS:
            table = pd.read_csv(run / f"segment_{k}" / schema.file_name)
            assert list(table.columns) == schema.header
    assert not list(run.rglob("*.tmp*"))


def test_every_option_lands_in_the_manifest(dive, tmp_path):
    run = tmp_path / "R"
    args = ["analyze", str(dive), "--out", str(run), "--quiet", "--foas", "7", "--rule", "paper", "--task", "full6",
            "--depth", "4.5", "--focal", "250", "--segments", "0,10,20", "--scales", "1/2,3/4,1", "--growth", "linear",
            "--stride", "2", "--start", "2", "--end", "28", "--kp", "0.003", "--kd", "0.001"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.stderr
    m = _manifest(run)
    p = m["parameters"]
    assert p["tracking"]["n_foas"] == 7 and p["rule"] == "paper" and p["task"] == "full6" and p["depth_m"] == 4.5
    assert p["focal_px"] == 250 and m["camera"]["fx"] == 250
    assert p["mask"]["boundaries"] == [0, 10, 20] and p["mask"]["growth"] == "linear"
    assert p["mask"]["scales"] == pytest.approx([0.5, 0.75, 1.0])
    assert (p["stride"], p["start"], p["end"]) == (2, 2, 28)
    assert (p["servo"]["yaw_kp"], p["servo"]["yaw_kd"]) == (0.003, 0.001)
    frames = pd.read_csv(run / "segment_1" / "overall.csv").frame.tolist()
    assert frames[:2] == [2, 4]
    assert m["segments"][0]["first_frame"] == 2
    foas = pd.concat(pd.read_csv(run / f"segment_{k}" / "foas.csv") for k in (1, 2, 3))
    assert foas.groupby("frame").size().max() <= 7


def test_config_file_fills_options_and_command_line_wins(dive, tmp_path):
    cfg = tmp_path / "pgv.toml"
    cfg.write_text('hfov = 100\n[analyze]\nfoas = 6\nrule = "individual"\n', encoding="utf-8")
    run = tmp_path / "R"
    result = runner.invoke(app, ["analyze", str(dive), "--out", str(run), "--config", str(cfg), "--foas", "5", "-q"])
    assert result.exit_code == 0, result.stderr
    p = _manifest(run)["parameters"]
    assert (p["tracking"]["n_foas"], p["rule"], p["hfov_deg"]) == (5, "individual", 100)


def test_existing_run_is_refused_without_force(dive, tmp_path):
    run = tmp_path / "R"
    assert runner.invoke(app, ["analyze", str(dive), "--out", str(run), "-q"]).exit_code == 0
    again = runner.invoke(app, ["analyze", str(dive), "--out", str(run), "-q"])
    assert again.exit_code == 1
    lines = _stderr_lines(again)
    assert len(lines) == 1 and "already holds a run" in lines[0] and "--force" in lines[0]
    forced = runner.invoke(app, ["analyze", str(dive), "--out", str(run), "-q", "--force"])
    assert forced.exit_code == 0 and _manifest(run)["status"] == "complete"


def test_same_input_gives_byte_identical_csvs(dive, tmp_path):
    for name in ("a", "b"):
        assert runner.invoke(app, ["analyze", str(dive), "--out", str(tmp_path / name), "-q"]).exit_code == 0
    for k in (1, 2, 3):
        for schema in SCHEMAS:
            a = (tmp_path / "a" / f"segment_{k}" / schema.file_name).read_bytes()
            assert a == (tmp_path / "b" / f"segment_{k}" / schema.file_name).read_bytes()


def test_several_videos_give_one_run_folder_each_and_json(dive, tmp_path):
    other = tmp_path / "other.mp4"
    other.write_bytes(dive.read_bytes())
    out = tmp_path / "runs"
    result = runner.invoke(app, ["analyze", str(dive), str(other), "--out", str(out), "--json", "-q"])
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert [Path(r["run_dir"]).name for r in summary["runs"]] == [dive.stem, "other"]
    assert all(r["status"] == "complete" and r["frames"] == 30 for r in summary["runs"])
    assert all(_manifest(out / n)["status"] == "complete" for n in (dive.stem, "other"))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rule", "bogus"], "rule"),
        (["--task", "full6"], "depth"),
        (["--scales", "1/3,x"], "mask scale"),
        (["--segments", "0,5"], "boundaries"),
        (["--stride", "0"], "stride"),
        (["--foas", "many"], "foas"),
    ],
)
def test_bad_options_are_one_line_usage_errors(dive, tmp_path, args, message):
    result = runner.invoke(app, ["analyze", str(dive), "--out", str(tmp_path / "R"), "-q", *args])
    assert result.exit_code == 2
    lines = _stderr_lines(result)
    assert len(lines) == 1 and message in lines[0]
    assert not (tmp_path / "R" / "run.json").exists()


def test_progress_and_summary_go_to_stderr_not_stdout(dive, tmp_path):
    result = runner.invoke(app, ["analyze", str(dive), "--out", str(tmp_path / "R")])
    assert result.exit_code == 0
    assert result.stdout == ""
    assert "frames/s" in result.stderr


def test_installed_pgv_runs_as_a_subprocess(dive, tmp_path):
    exe = Path(sys.executable).with_name("pgv")
    assert exe.is_file(), "the pgv console script is not installed beside this Python"
    run = tmp_path / "sub"
    env = {k: v for k, v in os.environ.items() if k != "PGV_DEBUG"}
    proc = subprocess.run([str(exe), "analyze", str(dive), "--out", str(run), "--json"], capture_output=True,
                          text=True, env=env, check=False, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["runs"][0]["status"] == "complete"
    assert _manifest(run)["status"] == "complete"
    assert "Traceback" not in proc.stderr
