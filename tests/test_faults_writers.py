"""Two writers, one folder (design §8, §11): a run folder, and a batch's output folder, belongs to one process.

The writers are real processes. The first is stopped (SIGSTOP) while it holds its folder, at the point chosen (still
hashing the video, or writing rows), so that the second one always meets it there; the second must be refused with
one line and exit 1, and must not have changed a byte of the folder. The first then completes exactly as if alone.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import os
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from corpus import check_run_folder, reef_frames, write_video
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.errors import InputError
from pgv.lock import LOCK_NAME, hold_folder
from pgv.reports.manifest import MANIFEST_NAME, STATUS_COMPLETE, read_manifest

runner = CliRunner()
PATIENCE_S = 120.0


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_video(tmp_path_factory.mktemp("clip") / "clip.mp4", reef_frames(120, 160, 96, noise=6.0))


@pytest.fixture(scope="module")
def big(clip: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The clip with a 128 MiB ``free`` box at its end (ignored by decoders): hashing it takes a while."""
    path = tmp_path_factory.mktemp("big") / "big.mp4"
    size = 128 << 20
    with open(path, "wb") as fh:
        fh.write(clip.read_bytes())
        fh.write(struct.pack(">I4s", size, b"free"))
        fh.truncate(fh.tell() + size - 8)
    return path


@pytest.fixture(scope="module")
def reference(clip: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    run = tmp_path_factory.mktemp("reference") / "run"
    result = runner.invoke(app, ["analyze", str(clip), "--out", str(run), "--quiet"])
    assert result.exit_code == 0, result.stderr
    return tables_of(run)


def tables_of(run: Path) -> dict[str, bytes]:
    return {p.relative_to(run).as_posix(): p.read_bytes() for p in sorted(run.glob("segment_*/*.csv"))}


def snapshot(folder: Path) -> dict[str, tuple[int, int, bytes]]:
    """Every file under ``folder``: size, modification time and content."""
    return {p.relative_to(folder).as_posix(): (p.stat().st_size, p.stat().st_mtime_ns, p.read_bytes())
            for p in sorted(folder.rglob("*")) if p.is_file()}


def locked(folder: Path) -> bool:
    """Whether some process holds ``folder``'s lock."""
    try:
        fd = os.open(folder / LOCK_NAME, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def wait_for(predicate: Callable[[], bool], proc: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + PATIENCE_S
    while not predicate():
        if proc.poll() is not None:
            pytest.fail(f"the first writer ended (exit {proc.returncode}) too early: {proc.communicate()[1]}")
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def pgv(*args: object, **kw: object) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "pgv", *map(str, args)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)


@contextlib.contextmanager
def stopped(proc: subprocess.Popen[str]) -> Iterator[None]:
    """``proc`` and its children stopped within the block."""
    os.killpg(proc.pid, signal.SIGSTOP)
    try:
        yield
    finally:
        os.killpg(proc.pid, signal.SIGCONT)


def rows_written(run: Path) -> bool:
    return any(p.stat().st_size > 200 for p in run.glob("segment_*/.foas.csv.*.tmp"))


@pytest.mark.parametrize(
    ("moment", "second"),
    [("hashing", ("--foas", "5")), ("writing", ("--force",)), ("writing", ("--foas", "5", "--force", "--overlay"))],
    ids=["hashing-other-parameters", "writing-force", "writing-force-overlay"],
)
def test_a_second_analyze_on_a_run_folder_being_written_is_refused_and_touches_nothing(
    clip, big, reference, tmp_path, second, moment
):
    run = tmp_path / "run"
    video = big if moment == "hashing" else clip
    first = pgv("analyze", video, "--out", run, "--quiet")
    wait_for((lambda: locked(run)) if moment == "hashing" else (lambda: rows_written(run)), first)
    with stopped(first):
        before = snapshot(run)
        if moment == "hashing":  # the lock is taken before the video is hashed: no manifest yet
            assert MANIFEST_NAME not in before
        done = subprocess.run([sys.executable, "-m", "pgv", "analyze", str(video), "--out", str(run), "--quiet",
                               *second], capture_output=True, text=True, timeout=PATIENCE_S, check=False)
        assert done.returncode == 1
        assert done.stderr.splitlines() == [
            f"pgv: error: output folder {run} is being written by another pgv process; wait for it to finish, "
            "or choose another folder"
        ]
        assert snapshot(run) == before
    _, err = first.communicate(timeout=PATIENCE_S)
    assert first.returncode == 0, err
    assert check_run_folder(run)["status"] == STATUS_COMPLETE
    assert tables_of(run) == reference


def test_a_killed_writer_leaves_no_lock_behind(clip, reference, tmp_path):
    """The lock dies with its process: after SIGKILL the folder (marked ``running``) is redone with --force."""
    run = tmp_path / "run"
    first = pgv("analyze", clip, "--out", run, "--quiet")
    wait_for(lambda: rows_written(run), first)
    first.kill()
    first.communicate(timeout=PATIENCE_S)
    assert not locked(run)
    assert read_manifest(run)["status"] == "running"
    debris = [run / ".overlay.mp4.k2j4x_9a.tmp.mp4", run / ".run.json.0123abcd.tmp", run / "figures" /
              ".servo.png.zz99yy88.tmp.png"]  # what a writer killed while renaming would leave
    for path in debris:
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(b"partial")
    result = runner.invoke(app, ["analyze", str(clip), "--out", str(run), "--quiet", "--force"])
    assert result.exit_code == 0, result.stderr
    assert tables_of(run) == reference
    assert not any(p.exists() for p in debris)
    assert sorted(p.name for p in run.iterdir() if p.name.startswith(".")) == [LOCK_NAME]


def test_two_batches_on_one_output_folder(clip, tmp_path):
    """The second batch is refused with one line before it reads a manifest; the first completes every video."""
    archive = tmp_path / "archive"
    archive.mkdir()
    for name in ("dive1.mp4", "dive2.mp4", "dive3.mp4"):
        (archive / name).write_bytes(clip.read_bytes())
    out = tmp_path / "out"
    first = pgv("batch", archive, "--out", out, "--jobs", "1", "--quiet")
    wait_for(lambda: rows_written(out / "dive1"), first)
    with stopped(first):
        before = snapshot(out)
        done = subprocess.run([sys.executable, "-m", "pgv", "batch", str(archive), "--out", str(out), "--quiet",
                               "--force"], capture_output=True, text=True, timeout=PATIENCE_S, check=False)
        assert done.returncode == 1
        assert done.stderr.splitlines() == [
            f"pgv: error: output folder {out} is being written by another pgv process; wait for it to finish, "
            "or choose another folder"
        ]
        assert snapshot(out) == before
    _, err = first.communicate(timeout=PATIENCE_S)
    assert first.returncode == 0, err
    with open(out / "batch_summary.csv", encoding="utf-8", newline="") as fh:
        assert [(r["video"], r["status"]) for r in csv.DictReader(fh)] == [
            ("dive1.mp4", "complete"), ("dive2.mp4", "complete"), ("dive3.mp4", "complete")]
    for name in ("dive1", "dive2", "dive3"):
        assert check_run_folder(out / name)["status"] == STATUS_COMPLETE


def test_one_process_holding_a_folder_twice_is_refused_too(tmp_path):
    """The lock belongs to the open file, not the process: two holders in one process (threads, an embedding
    application) exclude each other as well."""
    with hold_folder(tmp_path / "out"), pytest.raises(InputError, match="being written by another pgv process"):
        with hold_folder(tmp_path / "out"):
            pass
    with hold_folder(tmp_path / "out"):  # released
        pass


def test_a_lock_that_wrote_nothing_leaves_no_folder(tmp_path):
    with pytest.raises(InputError, match="no videos found"):
        with hold_folder(tmp_path / "new" / "out"):
            raise InputError("no videos found")
    assert not (tmp_path / "new").exists()
    (tmp_path / "kept").mkdir()
    with hold_folder(tmp_path / "kept"):
        pass
    assert sorted(p.name for p in (tmp_path / "kept").iterdir()) == [LOCK_NAME]  # not made by the lock: kept


def test_plot_is_refused_while_a_run_folder_is_written(tmp_path):
    """``pgv plot`` writes into the run folder too: refused while another process holds it."""
    from run_fixture import FixtureSpec, build_run

    run = build_run(tmp_path / "run", spec=FixtureSpec(frames_per_segment=6, width=160, height=120, n_blobs=300))
    with hold_folder(run):
        result = runner.invoke(app, ["plot", str(run)])
    assert result.exit_code == 1
    assert "is being written by another pgv process" in result.stderr
    assert not (run / "figures").exists()


def test_a_temporary_file_is_removed_when_an_interrupt_lands_as_it_is_made(tmp_path, monkeypatch):
    """An interrupt (SIGINT, SIGTERM: KeyboardInterrupt) acted on inside temporary_beside after its mkstemp, or in
    atomic_path's first call after it, leaves no hidden temporary file (the user's folder of a simulated dive is
    not cleaned by a later run)."""
    import pgv.atomic as atomic

    def interrupted(*args):
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(atomic.os, "fchmod", interrupted)
        with pytest.raises(KeyboardInterrupt):
            atomic.temporary_beside(tmp_path / "foas.csv")
    assert list(tmp_path.iterdir()) == []

    real_close = os.close
    closed = []

    def close_then_interrupted(fd):
        real_close(fd)
        closed.append(fd)
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(atomic.os, "close", close_then_interrupted)
        with pytest.raises(KeyboardInterrupt), atomic.atomic_path(tmp_path / "dive.mp4", ".mp4"):
            pass
    assert len(closed) == 1 and list(tmp_path.iterdir()) == []
