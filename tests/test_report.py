"""Key figures, RUN/report.html, BATCH/index.html, ``pgv report``, and the per-dive results of batch_summary.csv."""

import csv
import json
import math
import shutil

import numpy as np
import pytest
from run_fixture import FixtureSpec, build_run
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.evaluation.report import evaluate_run
from pgv.reports.html import run_report_html, write_batch_index, write_run_report
from pgv.reports.keyfigures import run_figures, segment_figures
from pgv.reports.runfolder import load_run
from pgv.reports.tables import BATCH_SUMMARY

runner = CliRunner()
SMALL = FixtureSpec(frames_per_segment=15, width=160, height=120, n_blobs=300)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return build_run(tmp_path_factory.mktemp("report") / "run", spec=SMALL)


def test_key_figures_are_the_tables_counted(run_dir):
    run = load_run(run_dir)
    whole, per_segment = run_figures(run), segment_figures(run)
    foas, overall = run.foas, run.overall
    assert whole.frames == len(overall) == 45 and sum(f.frames for f in per_segment.values()) == 45
    assert whole.frames_classified == int((overall["status"] == "ok").sum()) <= 43  # the occlusion: two frames
    assert whole.foa_rows == len(foas) and whole.removed_rows == len(run.removed)
    lengths = foas.groupby("foa_id").size()
    assert whole.tracks == lengths.size and whole.median_track_length == float(np.median(lengths))
    assert whole.max_track_length == lengths.max()
    ok = overall[overall["status"] == "ok"]
    assert whole.median_perceptibility == pytest.approx(float(np.median(ok["perceptibility"])))
    error = np.hypot(overall["error_x_px"], overall["error_y_px"])
    assert whole.median_abs_servo_error_px == pytest.approx(float(np.nanmedian(error)))
    for k, segment in run.segments.items():
        assert per_segment[k].frames_classified == int((segment.overall["status"] == "ok").sum())
    assert per_segment[2].frames_classified <= 13


def test_the_run_report_shows_figures_parameters_and_escapes_what_it_quotes(run_dir, tmp_path):
    hostile = tmp_path / "run <b>&'x"
    shutil.copytree(run_dir, hostile)
    (hostile / "figures").mkdir(exist_ok=True)
    (hostile / "figures" / "servo.png").write_bytes(b"")
    page = write_run_report(hostile).read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and "<script" not in page
    assert "run &lt;b&gt;&amp;&#x27;x" in page and "<b>&" not in page
    assert 'src="figures/servo.png"' in page
    classified = run_figures(load_run(run_dir)).frames_classified
    assert "frames classified" in page and f">{classified}<" in page
    assert "rule</th><td>paper" in page  # the parameters
    assert "No overlay" in page
    assert "http" not in page.replace('name="viewport"', "")  # nothing loaded from the network


def test_pgv_report_writes_the_page_and_prints_its_path(run_dir):
    result = runner.invoke(app, ["report", str(run_dir), "--no-figures"])
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == str(run_dir / "report.html") and result.stderr == ""
    assert "No figures yet" in (run_dir / "report.html").read_text(encoding="utf-8")


def test_pgv_report_of_a_folder_that_is_not_a_run(tmp_path):
    result = runner.invoke(app, ["report", str(tmp_path / "nope")])
    assert result.exit_code == 1 and result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith("pgv: error:")
    result = runner.invoke(app, ["report", str(tmp_path / "nope"), "--json"])
    assert result.exit_code == 1
    assert json.loads(result.stdout)["pages"][0]["status"] == "failed"


def fake_batch(root, run_dir):
    """A batch folder: one complete run and one failed video, as batch_summary.csv lists them."""
    shutil.copytree(run_dir, root / "reef" / "dive one")
    with open(root / BATCH_SUMMARY.file_name, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\r\n")
        writer.writerow(BATCH_SUMMARY.header)
        writer.writerow(["reef/dive one.mp4", "complete", "18", "1.5", "", "reef/dive one", "16", "3.0", "20",
                         "4.123", "0.8125"])
        writer.writerow(["<broken>.mp4", "failed", "0", "0.1", "cannot read <video>", "<broken>", "", "", "", "",
                         ""])
    return root


def test_the_batch_index_has_one_row_per_dive_with_links(run_dir, tmp_path):
    batch = fake_batch(tmp_path / "batch", run_dir)
    index, reports = write_batch_index(batch)
    assert reports == [batch / "reef" / "dive one" / "report.html"] and reports[0].is_file()
    page = index.read_text(encoding="utf-8")
    assert page.count("<tr") == 3  # the heading and two dives
    assert 'href="reef/dive%20one/report.html"' in page
    assert "81.2 %" in page and "4.1" in page  # on target, median |servo error|
    assert "&lt;broken&gt;.mp4" in page and "cannot read &lt;video&gt;" in page and "<broken>" not in page


def test_pgv_report_of_a_batch_folder(run_dir, tmp_path):
    batch = fake_batch(tmp_path / "batch", run_dir)
    result = runner.invoke(app, ["report", str(batch), "--no-figures", "--json"])
    assert result.exit_code == 0, result.output
    page = json.loads(result.stdout)["pages"][0]
    assert page["kind"] == "batch" and page["page"] == str(batch / "index.html") and page["runs"] == 1


def test_report_html_is_the_same_for_the_same_run(run_dir):
    run = load_run(run_dir)
    assert run_report_html(run) == run_report_html(load_run(run_dir))


# --------------------------------------------------------------------------------- batch_summary.csv results


@pytest.fixture(scope="module")
def batch_out(tmp_path_factory):
    """A batch over two tiny simulated dives, one with its truth file beside it and one without."""
    archive = tmp_path_factory.mktemp("archive")
    for name, seed in (("with_truth", 1), ("no_truth", 2)):
        result = runner.invoke(app, ["simulate", "--out", str(archive / f"{name}.mp4"), "--seed", str(seed),
                                     "--duration", "1", "--size", "160x96", "--quiet"])
        assert result.exit_code == 0, result.output
    (archive / "no_truth.truth.json").unlink()
    out = tmp_path_factory.mktemp("out")
    result = runner.invoke(app, ["batch", str(archive), "-o", str(out), "-j", "1", "-q"])
    assert result.exit_code == 0, result.output
    return archive, out


def test_batch_summary_has_the_per_dive_results(batch_out):
    archive, out = batch_out
    with open(out / BATCH_SUMMARY.file_name, encoding="utf-8", newline="") as fh:
        rows = {r["video"]: r for r in csv.DictReader(fh)}
    assert list(next(iter(rows.values()))) == BATCH_SUMMARY.header
    for name, row in rows.items():
        figures = run_figures(load_run(out / row["run_dir"]))
        assert int(row["frames_classified"]) == figures.frames_classified
        assert float(row["median_track_length"]) == pytest.approx(figures.median_track_length, abs=0.05)
        assert int(row["removed_rows"]) == figures.removed_rows
        assert float(row["median_abs_servo_error_px"]) == pytest.approx(figures.median_abs_servo_error_px, abs=5e-4)
        if name == "no_truth.mp4":
            assert row["on_target_fraction"] == ""
    report = evaluate_run(out / rows["with_truth.mp4"]["run_dir"], archive / "with_truth.truth.json")
    expected = report["overall"]["attention"]["on_target_fraction"]
    assert not math.isnan(expected)
    assert float(rows["with_truth.mp4"]["on_target_fraction"]) == pytest.approx(expected, abs=5e-5)


def test_batch_json_carries_the_results_too(batch_out):
    archive, out = batch_out
    result = runner.invoke(app, ["batch", str(archive), "-o", str(out), "-j", "1", "-q", "--json"])
    assert result.exit_code == 0, result.output
    videos = {v["video"]: v for v in json.loads(result.stdout)["videos"]}
    assert videos["no_truth.mp4"]["on_target_fraction"] is None
    assert 0 <= videos["with_truth.mp4"]["on_target_fraction"] <= 1
    assert videos["with_truth.mp4"]["status"] == "skipped" and videos["with_truth.mp4"]["frames_classified"] > 0
