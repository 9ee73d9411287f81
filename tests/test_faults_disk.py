"""Full disks, for real (design §8): a run is either complete with every output verified, or not complete with no
table under a final name.

The disk is a small tmpfs that the test mounts (root only; elsewhere the tests skip and say why), filled up to a
chosen number of free pages. The faults that a real disk cannot time (the last manifest write failing, an encoder
dropping frames without saying so) are injected in process.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from corpus import check_run_folder, reef_frames, write_video
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.errors import InputError
from pgv.reports.layout import OVERLAY_NAME
from pgv.reports.manifest import STATUS_COMPLETE, STATUS_FAILED, read_manifest
from pgv.video.verify import verify_video

runner = CliRunner()
PAGE = 4096


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_video(tmp_path_factory.mktemp("clip") / "clip.mp4", reef_frames(24, 160, 96, noise=6.0))


@pytest.fixture(scope="module")
def big_clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A clip whose overlay takes some hundreds of kB: two of them do not fit in the small disk."""
    rng = np.random.default_rng(3)
    frames = [np.clip(f.astype(int) + rng.integers(-40, 40, f.shape), 0, 255).astype(np.uint8)
              for f in reef_frames(60, 320, 192, noise=12.0)]
    return write_video(tmp_path_factory.mktemp("big") / "big.mp4", frames, fps=20.0)


def _can_mount() -> str | None:
    if sys.platform != "linux":
        return "tmpfs mounts need Linux"
    if os.geteuid() != 0:
        return "mounting a tmpfs needs root"
    if shutil.which("mount") is None or shutil.which("umount") is None:
        return "needs mount and umount"
    return None


@contextlib.contextmanager
def small_disk(where: Path, size: int, free_pages: int) -> Iterator[Path]:
    """A tmpfs of ``size`` bytes mounted at ``where``, filled so that ``free_pages`` pages of 4 KiB stay free."""
    where.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip() or done.returncode}")
    try:
        with open(where / "filler", "wb") as fh:
            fh.write(b"\0" * (size - free_pages * PAGE))
        stat = os.statvfs(where)
        assert stat.f_bavail * stat.f_frsize == free_pages * PAGE
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def check_verified(run: Path) -> str | None:
    """check_run_folder, and for a complete run with an overlay, the overlay decodes into every frame analyzed."""
    manifest = check_run_folder(run)
    if manifest is None:
        return None
    if manifest["status"] == STATUS_COMPLETE and manifest["outputs"]["overlay"]:
        verify_video(run / OVERLAY_NAME, manifest["counts"]["frames_analyzed"])
    if manifest["status"] != STATUS_COMPLETE:
        assert not (run / OVERLAY_NAME).exists(), "an overlay beside a run that is not complete"
    return manifest["status"]


skip_reason = _can_mount()
needs_mount = pytest.mark.skipif(skip_reason is not None, reason=skip_reason or "")


@needs_mount
@pytest.mark.parametrize("overlay", [False, True], ids=["tables", "tables+overlay"])
def test_every_amount_of_free_space_gives_a_complete_run_or_a_failed_one(clip, tmp_path, overlay):
    """From no free page to enough, in steps: each run is complete and verified, or failed (exit 1, one line) with
    no final table, whichever write the disk ran out at (the first manifest, a table, the overlay, the last manifest).
    """
    flags = ["--overlay"] if overlay else []
    outcomes = []
    for free in [*range(0, 40 if overlay else 16, 3 if overlay else 1), 64]:  # the last: room for everything
        with small_disk(tmp_path / f"disk{free}", 1 << 20, free) as disk:
            run = disk / "run"
            result = runner.invoke(app, ["analyze", str(clip), "--out", str(run), "--quiet", *flags])
            lines = result.stderr.splitlines()
            assert "Traceback" not in result.stderr
            if result.exit_code == 0:
                assert lines == []
            else:
                assert result.exit_code == 1 and len(lines) == 1 and lines[0].startswith("pgv: error: "), lines
                assert "No space left on device" in lines[0] or "is the disk full" in lines[0], lines
            status = check_verified(run)
            assert (status == STATUS_COMPLETE) == (result.exit_code == 0)
            outcomes.append(status)
    assert outcomes[0] != STATUS_COMPLETE and outcomes[-1] == STATUS_COMPLETE, outcomes
    assert STATUS_FAILED in outcomes  # the space ran out after the run had started, at least once


@needs_mount
def test_two_overlay_runs_sharing_a_nearly_full_disk(big_clip, tmp_path):
    """The reproduction: two ``pgv analyze --overlay`` processes on a tmpfs with room for one and a half runs (the
    issue's 3 MiB with 450 pages free held one mp4v run; the H.264 overlay is smaller, so the room is measured).
    Whatever each one's exit, a complete run has an overlay that decodes into every frame; the others are failed
    with no final table (so ``pgv batch --overlay`` redoes them rather than skipping them)."""
    probe = tmp_path / "probe"
    subprocess.run([sys.executable, "-m", "pgv", "analyze", str(big_clip), "--out", str(probe), "--overlay",
                    "--quiet"], check=True, timeout=300)
    pages = sum(-(-f.stat().st_size // 4096) for f in probe.rglob("*") if f.is_file())
    free = pages + pages // 2
    with small_disk(tmp_path / "disk", max(3 << 20, (free + 256) * 4096), free) as disk:
        runs = [disk / "a", disk / "b"]
        procs = [subprocess.Popen([sys.executable, "-m", "pgv", "analyze", str(big_clip), "--out", str(r),
                                   "--overlay", "--quiet"], stderr=subprocess.PIPE, text=True) for r in runs]
        errs = [p.communicate(timeout=300)[1] for p in procs]
        statuses = []
        for proc, err, run in zip(procs, errs, runs, strict=True):
            assert "Traceback" not in err
            assert proc.returncode in (0, 1), err
            assert (proc.returncode == 0) == (err == ""), err
            status = check_verified(run)
            assert (status == STATUS_COMPLETE) == (proc.returncode == 0), (status, err)
            statuses.append(status)
        assert any(s != STATUS_COMPLETE for s in statuses), "both overlays fit: the disk is not small enough"


def test_the_last_manifest_failing_takes_the_tables_back(clip, tmp_path, monkeypatch):
    """The ``complete`` manifest cannot be written (the disk filled just then): no table stays final, and the
    manifest is not ``complete`` (here ``failed``, written once the tables' space was given back)."""
    import pgv.run as run_module

    real = run_module.write_manifest
    calls = []

    def full_when_complete(run_dir, manifest):
        calls.append(manifest["status"])
        if manifest["status"] == STATUS_COMPLETE:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(run_dir, manifest)

    monkeypatch.setattr(run_module, "write_manifest", full_when_complete)
    run = tmp_path / "run"
    result = runner.invoke(app, ["analyze", str(clip), "--out", str(run), "--quiet", "--overlay"])
    assert result.exit_code == 1
    assert result.stderr.splitlines() == [f"pgv: error: cannot write to output folder {run}: No space left on device"]
    assert calls == ["running", STATUS_COMPLETE, STATUS_FAILED]
    assert check_verified(run) == STATUS_FAILED
    assert not list(run.rglob("*.csv")) and not (run / OVERLAY_NAME).exists()


def test_an_encoder_that_drops_frames_silently_fails_the_run(clip, tmp_path, monkeypatch):
    """OpenCV's writer ignores its write errors; the overlay is read back, so frames that never reached the file
    fail the run instead of a ``complete`` manifest over a broken overlay."""
    from pgv.video import encode, source

    def dropping(writer):
        real = writer.write

        def drop_every_third(self, image):
            if self.frames_written % 3 == 2:
                self.frames_written += 1  # counted as written, never handed to the encoder
                return
            real(self, image)

        return drop_every_third

    for writer in (source.VideoWriter, encode.H264Writer):  # the H.264 writer, and the mp4v fallback
        monkeypatch.setattr(writer, "write", dropping(writer))
    run = tmp_path / "run"
    result = runner.invoke(app, ["analyze", str(clip), "--out", str(run), "--quiet", "--overlay"])
    assert result.exit_code == 1
    [line] = result.stderr.splitlines()
    assert line.startswith(f"pgv: error: {run / OVERLAY_NAME}: 16 frames decode of 24 written"), line
    assert check_verified(run) == STATUS_FAILED
    assert "frames decode" in read_manifest(run)["error"]


def test_verify_video_refuses_what_is_not_the_video_written(clip, tmp_path):
    verify_video(clip, 24, width=160, height=96)
    with pytest.raises(InputError, match=r"24 frames decode of 23 written"):
        verify_video(clip, 23)
    with pytest.raises(InputError, match="is 160x96, 320x96 were written"):
        verify_video(clip, 24, width=320, height=96)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(clip.read_bytes()[: clip.stat().st_size // 2])  # no moov box: opens as nothing
    with pytest.raises(InputError, match=r"does not open as a video|frames decode"):
        verify_video(cut, 24)
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="is empty after writing 24 frames"):
        verify_video(empty, 24)
    with pytest.raises(InputError, match="was not written"):
        verify_video(tmp_path / "missing.mp4", 24)


def test_a_simulated_dive_whose_video_lost_frames_has_no_truth(tmp_path, monkeypatch):
    """The same silent encoder on ``pgv simulate``: no video and no truth, rather than a truth for a short video."""
    from dives import make_dive

    from pgv.synthetic.truth import truth_path_for
    from pgv.video import source

    real = source.VideoWriter.write

    def drop_the_last(self, image):
        if self.frames_written == 9:
            self.frames_written += 1
            return
        real(self, image)

    monkeypatch.setattr(source.VideoWriter, "write", drop_the_last)
    with pytest.raises(InputError, match="9 frames decode of 10 written"):
        make_dive(tmp_path, seed=1, duration_s=1.0, width=160, height=96, fps=10.0)
    assert not list(tmp_path.iterdir())
    assert not truth_path_for(tmp_path / "x.mp4").exists()


def test_batch_redoes_a_complete_run_whose_overlay_is_gone(clip, tmp_path):
    """``outputs.overlay: true`` with no ``overlay.mp4`` (deleted, or lost): analyzed again, not skipped forever."""
    archive = tmp_path / "A"
    archive.mkdir()
    (archive / "dive1.mp4").write_bytes(clip.read_bytes())
    out = tmp_path / "out"
    args = ["batch", str(archive), "--out", str(out), "--overlay", "--jobs", "1", "--quiet", "--json"]
    assert runner.invoke(app, args).exit_code == 0
    (out / "dive1" / OVERLAY_NAME).unlink()
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.stderr
    assert '"status": "complete"' in result.stdout and '"status": "skipped"' not in result.stdout
    verify_video(out / "dive1" / OVERLAY_NAME, read_manifest(out / "dive1")["counts"]["frames_analyzed"])
