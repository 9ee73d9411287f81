"""``pgv analyze`` on bad, broken and degenerate input (design §13): the exit code, one line on stderr, the run folder.

Every input is made here (see :mod:`corpus`). A failure exits 1 (2 for a usage error) with exactly one line on
stderr under ``--quiet``, checked at the file-descriptor level, so FFmpeg and OpenCV must not add lines of their
own; it leaves no run folder, or leaves the one that was there untouched. A video that is valid but poor (black,
flat grey, one frame, 16 × 16, grayscale, cut off but partly decodable, corrupt frames mid-stream) exits 0 and
says what was wrong in the manifest's ``warnings``, and each frame that could not be classified says why in
``status``. Every case ends with :func:`corpus.check_run_folder`: no run is ever marked complete that is not.
"""

from __future__ import annotations

import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from corpus import check_run_folder, corrupt_samples, faststart, reef_frames, write_video
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.perceptibility.classify import STATUS_TOO_FEW_FOAS
from pgv.reports.manifest import STATUS_FAILED
from pgv.reports.tables import SCHEMAS, segment_dir_name

runner = CliRunner()

#: Frames of the clip that the truncated and corrupt videos are made from.
CLIP_FRAMES = 20


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every input of the corpus, by name (file stems are unique, so they can go in one ``pgv analyze`` call)."""
    folder = tmp_path_factory.mktemp("corpus")
    rng = np.random.default_rng(9)
    clip = write_video(folder / "clip.mp4", reef_frames(CLIP_FRAMES, 160, 96, noise=6.0))
    recorded, indexed_first = clip.read_bytes(), faststart(clip.read_bytes())
    files = {"clip": clip}
    (folder / "a folder.mp4").mkdir()
    files["directory"] = folder / "a folder.mp4"
    files["empty"] = folder / "empty.mp4"
    files["empty"].write_bytes(b"")
    files["text"] = folder / "notes.mp4"
    files["text"].write_text("dive log: 14 m, 23 C, turtle at the wreck\n", encoding="utf-8")
    files["random"] = folder / "random.mp4"
    files["random"].write_bytes(rng.bytes(20_000))
    for percent in (10, 50, 90):
        files[f"cut_{percent}"] = folder / f"cut_{percent}.mp4"
        files[f"cut_{percent}"].write_bytes(recorded[: len(recorded) * percent // 100])
        files[f"cut_indexed_{percent}"] = folder / f"cut_indexed_{percent}.mp4"
        files[f"cut_indexed_{percent}"].write_bytes(indexed_first[: len(indexed_first) * percent // 100])
    files["corrupt"] = folder / "corrupt.mp4"
    files["corrupt"].write_bytes(corrupt_samples(recorded, [5, 12]))
    files["all_corrupt"] = folder / "all_corrupt.mp4"
    files["all_corrupt"].write_bytes(corrupt_samples(recorded, range(CLIP_FRAMES)))
    files["one_frame"] = write_video(folder / "one_frame.mp4", reef_frames(1, 160, 96))
    files["black"] = write_video(folder / "black.mp4", [np.zeros((96, 160, 3), np.uint8)] * 10)
    files["grey"] = write_video(folder / "grey.mp4", [np.full((96, 160, 3), 128, np.uint8)] * 10)
    files["tiny"] = write_video(folder / "tiny.mp4", reef_frames(10, 16, 16))
    files["4k"] = write_video(folder / "clip_4k.mp4", reef_frames(3, 3840, 2160))
    grey_levels = [cv_frame.mean(axis=2).astype(np.uint8) for cv_frame in reef_frames(10, 160, 96)]
    files["grayscale"] = write_video(folder / "grayscale.mp4", grey_levels)
    return files


def analyze(capfd: pytest.CaptureFixture[str], *args: object) -> tuple[int, list[str]]:
    """Run ``pgv analyze ARGS --quiet`` in process; its exit code and every stderr line, pgv's and native."""
    capfd.readouterr()
    result = runner.invoke(app, ["analyze", *map(str, args), "--quiet"])
    err = result.stderr + capfd.readouterr().err
    assert "Traceback" not in err
    return result.exit_code, err.splitlines()


def overall_rows(run_dir: Path) -> list[dict[str, str]]:
    """Every ``overall.csv`` row of a run, segment after segment."""
    rows: list[dict[str, str]] = []
    for folder in sorted(run_dir.glob("segment_*")):
        with open(folder / "overall.csv", encoding="utf-8", newline="") as fh:
            rows += list(csv.DictReader(fh))
    return rows


def foa_xy(run_dir: Path) -> np.ndarray:
    """FOA positions ``(n, 2)`` of every ``foas.csv`` row of a run, px."""
    xy = []
    for folder in sorted(run_dir.glob("segment_*")):
        with open(folder / "foas.csv", encoding="utf-8", newline="") as fh:
            xy += [(float(r["x_px"]), float(r["y_px"])) for r in csv.DictReader(fh)]
    return np.array(xy, dtype=float).reshape(-1, 2)


# --- inputs that fail: exit 1, one line, no run folder ---------------------------------------------------------


def test_missing_file(tmp_path, capfd):
    video = tmp_path / "nope.mp4"
    assert analyze(capfd, video, "--out", tmp_path / "run") == (1, [f"pgv: error: video not found: {video}"])
    assert not (tmp_path / "run").exists()


def test_directory(corpus, tmp_path, capfd):
    video = corpus["directory"]
    code, err = analyze(capfd, video, "--out", tmp_path / "run")
    assert (code, err) == (1, [f"pgv: error: {video} is a directory, not a video file"])
    assert not (tmp_path / "run").exists()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_named_pipe(tmp_path, capfd):
    """A named pipe called like a video is refused at once (it would be read once at most, and never hashed)."""
    video = tmp_path / "stream.mp4"
    os.mkfifo(video)
    code, err = analyze(capfd, video, "--out", tmp_path / "run")
    message = f"pgv: error: {video} is not a regular file (a pipe, socket or device), not a video file"
    assert (code, err) == (1, [message])
    assert not (tmp_path / "run").exists()


def test_empty_file(corpus, tmp_path, capfd):
    video = corpus["empty"]
    assert analyze(capfd, video, "--out", tmp_path / "run") == (1, [f"pgv: error: video {video} is an empty file"])
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("name", ["text", "random"])
def test_not_a_video(corpus, tmp_path, capfd, name):
    video = corpus[name]
    code, err = analyze(capfd, video, "--out", tmp_path / "run")
    assert (code, err) == (1, [
        f"pgv: error: cannot read video {video}: OpenCV could not open it (not a video, a damaged file, "
        "or an unknown codec)"
    ])
    assert not (tmp_path / "run").exists()


def test_no_frame_decodes(corpus, tmp_path, capfd):
    video = corpus["all_corrupt"]
    code, err = analyze(capfd, video, "--out", tmp_path / "run")
    assert (code, err) == (1, [f"pgv: error: video {video} has no decodable frames"])
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("percent", [10, 50, 90])
def test_cut_off_recording_has_no_index(corpus, tmp_path, capfd, percent):
    """Cameras (and OpenCV) write the index last, so a recording cut off at any point cannot be decoded at all."""
    video = corpus[f"cut_{percent}"]
    code, err = analyze(capfd, video, "--out", tmp_path / "run")
    assert code == 1 and len(err) == 1
    assert re.fullmatch(rf"pgv: error: cannot read video {re.escape(str(video))}: the file is truncated "
                        r"\(at least \d+ bytes missing\)", err[0])
    assert not (tmp_path / "run").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file whatever its permissions")
def test_unreadable_file(corpus, tmp_path, capfd):
    video = tmp_path / "locked.mp4"
    video.write_bytes(corpus["clip"].read_bytes())
    video.chmod(0)
    code, err = analyze(capfd, video, "--out", tmp_path / "run")
    assert (code, err) == (1, [f"pgv: error: cannot read video {video}: permission denied"])
    assert not (tmp_path / "run").exists()


# --- output folders that cannot be used -----------------------------------------------------------------------


def test_output_under_a_file(corpus, tmp_path, capfd):
    """Unwritable for anyone, root included (root ignores permission bits, so a read-only folder would not do)."""
    blocker = tmp_path / "notes.txt"
    blocker.write_text("not a folder\n", encoding="utf-8")
    out = blocker / "run"
    code, err = analyze(capfd, corpus["clip"], "--out", out)
    assert (code, err) == (1, [f"pgv: error: cannot write to output folder {out}: Not a directory"])
    assert blocker.read_text(encoding="utf-8") == "not a folder\n"


def test_output_is_a_file(corpus, tmp_path, capfd):
    out = tmp_path / "run"
    out.write_bytes(b"x")
    code, err = analyze(capfd, corpus["clip"], "--out", out)
    assert (code, err) == (1, [f"pgv: error: output {out} exists and is not a folder"])
    assert out.read_bytes() == b"x"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full to simulate a full disk")
def test_disk_full_while_writing_tables(corpus, tmp_path, capfd, monkeypatch):
    """A full disk when the last segment's tables are flushed: the run fails and no table is left under its name.

    The fault is injected by making segment 3's temporary ``foas.csv`` a link to ``/dev/full``, where every write
    fails with ENOSPC. (tests/test_faults_disk.py fills a real file system.)
    """
    import pgv.reports.tables as tables

    real = tables.temporary_beside

    def full_for_segment_3(path: Path, suffix: str = "") -> tuple[int, Path]:
        if path.parent.name != segment_dir_name(3) or path.name != "foas.csv":
            return real(path, suffix)
        link = path.parent / ".foas.csv.full.tmp"
        link.symlink_to("/dev/full")
        return os.open(link, os.O_WRONLY), link

    monkeypatch.setattr(tables, "temporary_beside", full_for_segment_3)
    run = tmp_path / "run"
    code, err = analyze(capfd, corpus["clip"], "--out", run)
    assert (code, err) == (1, [f"pgv: error: cannot write to output folder {run}: No space left on device"])
    manifest = check_run_folder(run)
    assert manifest is not None and manifest["status"] == STATUS_FAILED
    assert "No space left on device" in manifest["error"]


# --- usage errors: exit 2 -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "line"),
    [
        ([], "pgv: usage error: Missing argument 'VIDEO...'. (see 'pgv analyze --help')"),
        (["{clip}", "--stride", "0"], "pgv: error: stride must be >= 1, got 0"),
        (["{clip}", "--scales", "0.5,2"], "pgv: error: mask scale must be in (0, 1], got 2.0"),
    ],
)
def test_usage_error(corpus, tmp_path, capfd, args, line):
    code, err = analyze(capfd, *(a.format(clip=corpus["clip"]) for a in args), "--out", tmp_path / "run")
    assert (code, err) == (2, [line])
    assert not (tmp_path / "run").exists()


# --- valid but poor input: exit 0, warnings in the manifest, status per frame -----------------------------------


@pytest.mark.parametrize("percent", [10, 50, 90])
def test_cut_off_with_index_first_is_analyzed_up_to_the_cut(corpus, tmp_path, capfd, percent):
    video, run = corpus[f"cut_indexed_{percent}"], tmp_path / "run"
    assert analyze(capfd, video, "--out", run) == (0, [])
    manifest = check_run_folder(run)
    assert manifest is not None
    decoded = manifest["input"]["frames_decoded"]
    assert 0 < decoded < CLIP_FRAMES
    assert manifest["counts"]["frames_analyzed"] == decoded
    warnings = manifest["warnings"]
    assert any(re.fullmatch(rf"{re.escape(str(video))}: the file is truncated \(at least \d+ bytes missing\); "
                            "frames near the end may be missing or damaged", w) for w in warnings), warnings
    assert f"{video}: the container reports {CLIP_FRAMES} frames, {decoded} decoded" in warnings


def test_corrupt_frames_mid_stream_are_skipped_and_counted(corpus, tmp_path, capfd):
    video, run = corpus["corrupt"], tmp_path / "run"
    assert analyze(capfd, video, "--out", run) == (0, [])
    manifest = check_run_folder(run)
    assert manifest is not None
    assert manifest["input"]["decode_failures"] == 2
    assert manifest["input"]["frames_decoded"] == manifest["counts"]["frames_analyzed"] == CLIP_FRAMES - 2
    assert f"{video}: 2 frame(s) failed to decode and were skipped" in manifest["warnings"]
    assert f"{video}: the container reports {CLIP_FRAMES} frames, {CLIP_FRAMES - 2} decoded" in manifest["warnings"]
    times = [float(r["time_s"]) for r in overall_rows(run)]
    assert times == sorted(times) and len(set(times)) == len(times)
    # A skipped frame keeps its number: the frames after it are numbered as their timestamps say.
    fps = manifest["input"]["fps"]
    frames = [int(r["frame"]) for r in overall_rows(run)]
    assert frames == [round(t * fps) for t in times]
    assert len(set(range(CLIP_FRAMES)) - set(frames)) == 2


def test_one_frame(corpus, tmp_path, capfd):
    run = tmp_path / "run"
    assert analyze(capfd, corpus["one_frame"], "--out", run) == (0, [])
    manifest = check_run_folder(run)
    assert manifest is not None
    assert [s["frames"] for s in manifest["segments"]] == [0, 0, 1]
    assert "segment 1 has no analyzed frame" in manifest["warnings"]
    assert "segment 2 has no analyzed frame" in manifest["warnings"]


@pytest.mark.parametrize("name", ["black", "grey"])
def test_flat_video_has_no_salient_point(corpus, tmp_path, capfd, name):
    run = tmp_path / "run"
    assert analyze(capfd, corpus[name], "--out", run) == (0, [])
    manifest = check_run_folder(run)
    assert manifest is not None
    rows = overall_rows(run)
    assert len(rows) == 10
    assert {(r["n_foas"], r["status"]) for r in rows} == {("0", STATUS_TOO_FEW_FOAS)}
    assert manifest["warnings"] == [
        "10 frame(s) had no salient candidate point",
        "10 frame(s) could not be classified (see the status column)",
    ]


@pytest.mark.parametrize(("name", "size"), [("tiny", (16, 16)), ("4k", (3840, 2160)), ("grayscale", (160, 96))])
def test_unusual_frames_are_analyzed(corpus, tmp_path, capfd, name, size):
    """16 × 16, 4K and grayscale frames: analyzed at their own size, FOAs inside the image."""
    run = tmp_path / "run"
    assert analyze(capfd, corpus[name], "--out", run) == (0, [])
    manifest = check_run_folder(run)
    assert manifest is not None
    assert (manifest["input"]["width"], manifest["input"]["height"]) == size
    assert (manifest["camera"]["width"], manifest["camera"]["height"]) == size
    xy = foa_xy(run)
    assert np.all((xy >= -0.5) & (xy <= np.array(size) - 0.5))
    unclassified = sum(r["status"] not in ("ok", "tied") for r in overall_rows(run))
    if unclassified:
        assert f"{unclassified} frame(s) could not be classified (see the status column)" in manifest["warnings"]


def test_path_with_spaces_and_non_ascii(corpus, tmp_path, capfd, monkeypatch):
    folder = tmp_path / "été 2024"
    folder.mkdir()
    video = folder / "plongée 3 – récif.mp4"
    video.write_bytes(corpus["clip"].read_bytes())
    monkeypatch.chdir(tmp_path)
    assert analyze(capfd, video) == (0, [])
    manifest = check_run_folder(tmp_path / "pgv-runs" / "plongée 3 – récif")
    assert manifest is not None
    assert manifest["input"]["path"] == str(video.resolve()) and manifest["input"]["name"] == video.name


def test_existing_complete_run_is_refused_then_redone_with_force(corpus, tmp_path, capfd):
    run = tmp_path / "run"
    assert analyze(capfd, corpus["clip"], "--out", run) == (0, [])
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in run.rglob("*") if p.is_file()}
    code, err = analyze(capfd, corpus["clip"], "--out", run)
    assert (code, err) == (1, [f"pgv: error: {run} already holds a run (status complete); use --force to redo it"])
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in run.rglob("*") if p.is_file()} == before
    assert analyze(capfd, corpus["clip"], "--out", run, "--force") == (0, [])
    check_run_folder(run)
    tables = [run / segment_dir_name(k) / s.file_name for k in (1, 2, 3) for s in SCHEMAS]
    assert all(t.read_bytes() == before[t][0] for t in tables)


# --- the whole corpus through the real command line --------------------------------------------------------------


def test_whole_corpus_in_one_command_speaks_only_pgv(corpus, tmp_path):
    """``python -m pgv analyze`` over every input, without ``--quiet``: progress, summaries, warnings and one error
    line per failed input, all pgv's own (no FFmpeg or OpenCV log line, no traceback); the other videos complete."""
    out = tmp_path / "runs"
    proc = subprocess.run([sys.executable, "-m", "pgv", "analyze", *map(str, corpus.values()), "--out", str(out)],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    names = "|".join(re.escape(video.name) for video in corpus.values())
    pgv_line = re.compile(
        rf"pgv: error: .+|analyze ({names})  \d+(/\d+)? frames  .+|({names}): (warning: .+|\d+ frames in .+)"
    )
    assert [line for line in lines if not pgv_line.fullmatch(line)] == []
    failed = {"directory", "empty", "text", "random", "cut_10", "cut_50", "cut_90", "all_corrupt"}
    errors = [line for line in lines if line.startswith("pgv: error: ")]
    assert len(errors) == len(failed)
    assert all(sum(str(corpus[name]) in line for line in errors) == 1 for name in failed)
    for name, video in corpus.items():
        manifest = check_run_folder(out / video.stem)
        assert (manifest is None) if name in failed else (manifest["status"] == "complete")
