"""Parameters that cannot give right numbers (design §6, §11): usage errors (exit 2) before any folder is made, in
``pgv analyze`` and ``pgv batch`` alike; frame times that never go back; a signal during ``pgv plot``."""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from corpus import check_run_folder, reef_frames, write_video
from run_fixture import FixtureSpec, build_run
from typer.testing import CliRunner

import pgv.video.source as source_module
from pgv.cli.app import app
from pgv.reports.manifest import read_manifest
from pgv.video.source import VideoSource

runner = CliRunner()
FRAMES = 40


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_video(tmp_path_factory.mktemp("clip") / "clip.mp4", reef_frames(FRAMES, 160, 96, noise=6.0))


USAGE = {
    "first-boundary-after-the-start": (["--segments", "10,20,30"], "the first segment boundary (10) must be the "
                                       "first analyzed frame (0): the frames before it would be in no segment"),
    "boundaries-not-increasing": (["--segments", "0,30,10"], "segment boundaries must increase, got [0.0, 30.0, 10.0]"),
    "equal-boundaries": (["--segments", "0,10,10"], "segment boundaries must increase"),
    "seconds-after-the-start": (["--segments", "1s,2s,3s"], "the first segment boundary (1s) must be the first "
                                "analyzed frame (0)"),
    "boundary-past-the-end": (["--segments", "0,10,1000"], "segment boundary 1000 is past the end of the analyzed "
                              "range"),
    "boundary-past-end-option": (["--segments", "0,10,30", "--end", "20"], "segment boundary 30 is past the end of "
                                 "the analyzed range (--end 20)"),
    "stride-longer-than-the-video": (["--stride", "1000000"], "--stride 1000000 leaves 1 analyzed frame(s) of the 40 "
                                     "in range, fewer than the 3 segments"),
    "range-shorter-than-the-segments": (["--end", "4", "--stride", "2"], "frames 0-3 with stride 2 give 2 analyzed "
                                        "frame(s), fewer than the 3 segments"),
    "boundaries-collapse-under-the-stride": (["--segments", "0,1,2", "--stride", "5"], "segment boundaries must "
                                             "increase (in analyzed frames)"),
}


@pytest.mark.parametrize(("args", "message"), USAGE.values(), ids=USAGE.keys())
def test_analyze_usage_errors_create_nothing(clip, tmp_path, args, message):
    run = tmp_path / "deep" / "run"
    result = runner.invoke(app, ["analyze", str(clip), "--out", str(run), "--quiet", *args])
    assert result.exit_code == 2, result.stderr
    [line] = result.stderr.splitlines()
    assert line.startswith("pgv: error: ") and message in line, line
    assert not (tmp_path / "deep").exists()


@pytest.mark.parametrize("args", [["--segments", "0,30,10"], ["--segments", "10,20,30"]], ids=["order", "first"])
def test_batch_usage_errors_stop_before_any_video(clip, tmp_path, args):
    """Checked once, before the batch: not one failure per video."""
    archive = tmp_path / "A"
    archive.mkdir()
    for name in ("dive1.mp4", "dive2.mp4"):
        (archive / name).write_bytes(clip.read_bytes())
    result = runner.invoke(app, ["batch", str(archive), "--out", str(tmp_path / "out"), "--quiet", *args])
    assert result.exit_code == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_batch_with_a_stride_too_long_for_a_video_fails_it_without_a_run_folder(clip, tmp_path):
    archive = tmp_path / "A"
    archive.mkdir()
    (archive / "dive1.mp4").write_bytes(clip.read_bytes())
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(archive), "--out", str(out), "--quiet", "--jobs", "1",
                                 "--stride", "1000000"])
    assert result.exit_code == 1
    assert (out / "batch_summary.csv").is_file()
    assert "fewer than the 3 segments" in (out / "batch_summary.csv").read_text(encoding="utf-8")
    assert not (out / "dive1").exists()


def test_a_short_video_keeps_its_empty_segments_without_false_frame_numbers(tmp_path):
    """A video with fewer frames than segments is not a parameter error: the empty segments say they are empty
    (``first_frame``/``last_frame`` null; it was ``last_frame: -1``, or ``-1000000`` with a long stride)."""
    video = write_video(tmp_path / "two.mp4", reef_frames(2, 160, 96))
    run = tmp_path / "run"
    result = runner.invoke(app, ["analyze", str(video), "--out", str(run), "--quiet"])
    assert result.exit_code == 0, result.stderr
    check_run_folder(run)
    segments = read_manifest(run)["segments"]
    assert [(s["first_frame"], s["last_frame"], s["frames"]) for s in segments] == [(None, None, 0), (0, 0, 1),
                                                                                   (1, 1, 1)]


class _Scripted:
    """A capture whose ``CAP_PROP_POS_MSEC`` follows a script (duplicated and backward container timestamps)."""

    def __init__(self, cap, times_ms):
        self.cap, self.times_ms, self.n = cap, list(times_ms), -1

    def grab(self):
        ok = self.cap.grab()
        self.n += ok
        return ok

    def get(self, prop):
        if prop == source_module.cv2.CAP_PROP_POS_MSEC:
            return self.times_ms[self.n] if self.n < len(self.times_ms) else math.nan
        return self.cap.get(prop)

    def __getattr__(self, name):
        return getattr(self.cap, name)


def test_frame_times_never_go_back(clip, monkeypatch):
    """Duplicated container timestamps (0.500, 0.500, then 0.481) gave 0.500 -> 0.481: now each frame without a
    timestamp after the previous one steps on from it at the frame rate (10 fps here)."""
    script = [0, 100, 200, 300, 400, 500, 500, 481, 800, math.nan, 1000]
    real = source_module._open_capture
    monkeypatch.setattr(source_module, "_open_capture", lambda path, threads=None: _Scripted(real(path, threads),
                                                                                            script))
    source = VideoSource(clip, end=len(script))
    times = [f.time_s for f in source]
    assert times == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    assert all(b > a for a, b in itertools.pairwise(times))
    assert any("no usable timestamp" in w for w in source.warnings())


def test_sigterm_during_plot_exits_130_and_leaves_no_temporary_file(tmp_path):
    """It exited 143 with no message and left a hidden ``.fig8_....tmp.png``."""
    run = build_run(tmp_path / "run", spec=FixtureSpec(frames_per_segment=30))
    proc = subprocess.Popen([sys.executable, "-m", "pgv", "plot", str(run)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PGV_DEBUG": "1"})
    figures = run / "figures"
    deadline = time.monotonic() + 120
    while not (figures.is_dir() and any(".tmp" in p.name for p in figures.iterdir())):
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert (proc.returncode, err.splitlines()) == (130, ["pgv: interrupted"]), err
    assert list(figures.iterdir()) == []  # every figure is drawn before any is put in place


def test_an_interrupt_just_after_a_temporary_figure_is_made_leaves_no_temporary_file(tmp_path, monkeypatch):
    """The SIGTERM test's race, made certain: the interrupt lands as the temporary file has just been created,
    before the plot has recorded its name (under load a real signal did, and left ``.fig..._segment_1.png...tmp.png``).
    """
    import pgv.reports.figures as figures_module
    from pgv.reports.figures import plot_run

    run = build_run(tmp_path / "run", spec=FixtureSpec(frames_per_segment=10))
    real = figures_module.temporary_beside
    made = []

    def then_interrupted(path, suffix=""):
        fd, tmp = real(path, suffix)
        made.append(tmp)
        if len(made) == 3:
            os.close(fd)
            raise KeyboardInterrupt
        return fd, tmp

    monkeypatch.setattr(figures_module, "temporary_beside", then_interrupted)
    with pytest.raises(KeyboardInterrupt):
        plot_run(run)
    assert len(made) == 3 and not made[-1].exists()
    assert list((run / "figures").iterdir()) == []
