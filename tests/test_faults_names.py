"""Hostile names and pgv's own outputs as inputs (design §11): names that are not UTF-8, cells that a spreadsheet
would run, list files with a byte-order mark, an output folder inside the archive."""

from __future__ import annotations

import csv
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest
from corpus import check_run_folder, reef_frames, write_video
from typer.testing import CliRunner

from pgv.batch.plan import find_videos
from pgv.cli.app import app
from pgv.reports.manifest import STATUS_COMPLETE, read_manifest
from pgv.reports.tables import BATCH_SUMMARY, text_cell

runner = CliRunner()
#: ``café.mp4`` as a Latin-1 file system spells it: not valid UTF-8, so Python holds it with a lone surrogate.
LATIN1 = os.fsdecode(b"caf\xe9.mp4")


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_video(tmp_path_factory.mktemp("clip") / "clip.mp4", reef_frames(12, 160, 96, noise=6.0))


def copy(clip: Path, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(clip.read_bytes())
    return path


def summary_rows(out: Path) -> list[dict[str, str]]:
    raw = (out / BATCH_SUMMARY.file_name).read_bytes()
    text = raw.decode("utf-8")  # valid UTF-8 whatever the names
    return list(csv.DictReader(io.StringIO(text, newline="")))


@pytest.mark.skipif(sys.platform != "linux", reason="needs a file system that takes any bytes as a name (Linux)")
def test_a_name_that_is_not_utf8_is_analyzed_and_plotted(clip, tmp_path):
    """Was a segfault (exit 139, nothing on stderr): OpenCV given a name with lone surrogates."""
    video = copy(clip, tmp_path / LATIN1)
    run = tmp_path / os.fsdecode(b"r\xe9sultat")  # the overlay's folder too: the encoder opens it by name
    done = subprocess.run([sys.executable, "-m", "pgv", "analyze", str(video), "--out", str(run), "--quiet",
                           "--overlay"], capture_output=True, text=True, timeout=120, check=False)
    assert (done.returncode, done.stderr) == (0, "")
    assert check_run_folder(run)["status"] == STATUS_COMPLETE
    assert read_manifest(run)["input"]["name"] == LATIN1
    done = subprocess.run([sys.executable, "-m", "pgv", "plot", str(run), "--quiet", "--segments", "1"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert (done.returncode, done.stderr) == (0, "")
    assert (run / "figures" / "fig5_frames_segment_1.png").is_file()


@pytest.mark.skipif(sys.platform != "linux", reason="needs a file system that takes any bytes as a name (Linux)")
def test_a_batch_with_hostile_names_writes_its_summary(clip, tmp_path):
    """A name that is not UTF-8 (it was a UnicodeEncodeError: no summary) and names that a spreadsheet would run
    as formulas: every video analyzed, the summary valid UTF-8, no cell starting a formula."""
    archive = tmp_path / "archive"
    names = [LATIN1, "=HYPERLINK(1).mp4", "+1.mp4", "-2.mp4", "@SUM(A1).mp4", "line\nbreak.mp4", "good.mp4"]
    for name in names:
        copy(clip, archive / name)
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(archive), "--out", str(out), "--jobs", "1"])
    assert result.exit_code == 0, result.stderr
    table = result.stderr.splitlines()  # the summary table on stderr: one line per video
    assert any(line.startswith("line\\nbreak.mp4 ") for line in table) and any(
        line.startswith("caf\\xe9.mp4 ") for line in table), table
    rows = summary_rows(out)
    assert sorted(r["video"] for r in rows) == sorted(text_cell(n) for n in names)
    assert {r["status"] for r in rows} == {STATUS_COMPLETE}
    for row in rows:
        assert not any(cell.startswith(("=", "+", "-", "@")) for cell in row.values()), row
    assert "caf\\xe9.mp4" in {r["video"] for r in rows}
    assert {r["video"] for r in rows} >= {"'=HYPERLINK(1).mp4", "'+1.mp4", "'-2.mp4", "'@SUM(A1).mp4"}


def test_text_cell():
    assert text_cell("dive1.mp4") == "dive1.mp4"
    assert text_cell("=1+1") == "'=1+1"
    assert text_cell("\tcmd") == "'\tcmd"
    assert text_cell(os.fsdecode(b"caf\xe9")) == "caf\\xe9"
    assert text_cell("\ud800x") == "\\ud800x"  # a surrogate that is not an escaped byte
    assert text_cell("café") == "café"


def test_a_list_file_with_a_byte_order_mark_crlf_and_latin1_bytes(clip, tmp_path):
    """The BOM is not part of the first name (it was: the first video 'did not exist'); CRLF line ends and a name
    in Latin-1 bytes name their files."""
    copy(clip, tmp_path / "dive1.mp4")
    copy(clip, tmp_path / "sub" / "dive2.mp4")
    listed = ["dive1.mp4", "sub/dive2.mp4"]
    if sys.platform == "linux":
        copy(clip, tmp_path / LATIN1)
    data = b"\xef\xbb\xbf" + b"\r\n".join(n.encode() for n in listed) + b"\r\n# a comment\r\n"
    if sys.platform == "linux":
        data += b"caf\xe9.mp4\r\n"
    (tmp_path / "videos.txt").write_bytes(data)
    videos = find_videos([], tmp_path / "out", list_file=tmp_path / "videos.txt")
    expected = ["dive1.mp4", "sub/dive2.mp4", *([LATIN1] if sys.platform == "linux" else [])]
    assert [v.name for v in videos] == expected
    assert all(v.path.is_file() for v in videos)


def test_a_utf16_list_is_refused_with_one_line(tmp_path):
    (tmp_path / "videos.txt").write_bytes("dive1.mp4\n".encode("utf-16"))
    result = runner.invoke(app, ["batch", "--list", str(tmp_path / "videos.txt"), "--out", str(tmp_path / "out")])
    assert result.exit_code == 1
    assert result.stderr.splitlines() == [f"pgv: error: video list {tmp_path / 'videos.txt'} is UTF-16; save it "
                                          "as UTF-8 (one path per line)"]
    assert not (tmp_path / "out").exists()


def test_pgv_outputs_are_never_inputs(clip, tmp_path):
    """``pgv batch A --out A --overlay`` again: the overlays it wrote are never analyzed (it was
    ``dive1/overlay/overlay/overlay.mp4`` after three runs)."""
    archive = tmp_path / "A"
    copy(clip, archive / "dive1.mp4")
    copy(clip, archive / "reef" / "dive2.mp4")
    for _ in range(2):
        result = runner.invoke(app, ["batch", str(archive), "--out", str(archive), "--overlay", "--jobs", "1",
                                     "--quiet", "--force"])
        assert result.exit_code == 0, result.stderr
        assert sorted(r["video"] for r in summary_rows(archive)) == ["dive1.mp4", "reef/dive2.mp4"]
    assert (archive / "dive1" / "overlay.mp4").is_file()
    assert not (archive / "dive1" / "overlay").exists()


def test_a_run_folder_is_never_searched_nor_listed(clip, tmp_path):
    """Any folder holding a run manifest is pgv's output, wherever it is (an old batch's output folder moved into
    the archive, a run made with ``pgv analyze --out``); a listed video inside one is left out too."""
    archive = tmp_path / "A"
    copy(clip, archive / "dive1.mp4")
    for run in (archive / "old-batch" / "dive1", archive / "by-hand"):
        copy(clip, run / "overlay.mp4")
        (run / "run.json").write_text("{}", encoding="utf-8")
        copy(clip, run / "segment_1" / "stray.mp4")
    assert [v.name for v in find_videos([archive], tmp_path / "out")] == ["dive1.mp4"]
    (tmp_path / "list.txt").write_text("A/dive1.mp4\nA/by-hand/overlay.mp4\n", encoding="utf-8")
    assert [v.name for v in find_videos([], tmp_path / "out", list_file=tmp_path / "list.txt")] == ["A/dive1.mp4"]


def test_analyze_refuses_an_overlay_as_its_input(clip, tmp_path):
    """``pgv analyze RUN/overlay.mp4``: an output of pgv; with ``--out RUN --force`` it would replace its own input."""
    run = tmp_path / "run"
    assert runner.invoke(app, ["analyze", str(clip), "--out", str(run), "--overlay", "--quiet"]).exit_code == 0
    overlay = run / "overlay.mp4"
    for out in (tmp_path / "other", run):
        result = runner.invoke(app, ["analyze", str(overlay), "--out", str(out), "--force", "--quiet"])
        assert result.exit_code == 1
        assert len(result.stderr.splitlines()) == 1 and "overlay" in result.stderr
    assert not (tmp_path / "other").exists()
    assert check_run_folder(run)["status"] == STATUS_COMPLETE
