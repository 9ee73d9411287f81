"""Interrupting ``pgv analyze`` (design §8, §13): nothing half-written, never a run marked complete that is not.

``python -m pgv analyze`` runs as a child process on a simulated dive long enough to be caught mid-run: the test
waits until the manifest says ``running`` and rows have reached a temporary table, then signals it. SIGINT and
SIGTERM must end it with exit 130, one line on stderr, the manifest ``interrupted`` and no table under a final
name nor any temporary file; SIGKILL cannot be handled, so its manifest stays ``running`` (never ``complete``) and a
plain rerun is refused. Rerunning with ``--force`` must then give byte for byte the tables of an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from corpus import check_run_folder
from processes import default_sigint
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.reports.manifest import MANIFEST_NAME, STATUS_INTERRUPTED, STATUS_RUNNING
from pgv.synthetic.render import DiveSimulator, SimulationParams
from pgv.synthetic.trajectory import TrajectoryParams
from pgv.synthetic.truth import record_dive

runner = CliRunner()

#: Long enough (300 frames) that the run is still going when the test has seen its first rows.
DIVE = SimulationParams(seed=4, width=160, height=96, fps=20.0,
                        trajectory=dataclasses.replace(TrajectoryParams(), duration_s=15.0))
#: Seconds to wait for the child to start writing rows, or to exit once signalled (a loaded 2-core machine).
PATIENCE_S = 60.0


@pytest.fixture(scope="module")
def dive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The simulated dive every test interrupts."""
    video = tmp_path_factory.mktemp("dive") / "dive.mp4"
    record_dive(DiveSimulator(DIVE), video)
    return video


@pytest.fixture(scope="module")
def reference(dive: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The tables of an uninterrupted run, by path relative to the run folder."""
    run = tmp_path_factory.mktemp("reference") / "run"
    result = runner.invoke(app, ["analyze", str(dive), "--out", str(run), "--quiet"])
    assert result.exit_code == 0, result.stderr
    return tables_of(run)


def tables_of(run: Path) -> dict[str, bytes]:
    """Contents of every table under its final name, by path relative to ``run``."""
    return {p.relative_to(run).as_posix(): p.read_bytes() for p in sorted(run.glob("segment_*/*.csv"))}


def start_and_catch_mid_run(video: Path, run: Path, *flags: str) -> subprocess.Popen[str]:
    """Start ``python -m pgv analyze VIDEO --out RUN FLAGS``; return once it is running and has written rows."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "pgv", "analyze", str(video), "--out", str(run), *flags],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint,
    )
    deadline = time.monotonic() + PATIENCE_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"the run ended (exit {proc.returncode}) before it could be interrupted: {proc.stderr.read()}")
        try:
            running = json.loads((run / MANIFEST_NAME).read_text(encoding="utf-8"))["status"] == STATUS_RUNNING
        except (OSError, ValueError):
            running = False
        if running and any(p.stat().st_size > 0 for p in run.glob("segment_*/.foas.csv.*.tmp")):
            return proc
        time.sleep(0.01)
    proc.kill()
    proc.communicate()
    pytest.fail(f"no rows written within {PATIENCE_S} s")


@pytest.mark.parametrize(
    ("sig", "flags"), [(signal.SIGINT, ("--quiet",)), (signal.SIGTERM, ())], ids=["SIGINT --quiet", "SIGTERM"]
)
def test_sigint_and_sigterm_mark_the_run_interrupted(dive, reference, tmp_path, sig, flags):
    run = tmp_path / "run"
    proc = start_and_catch_mid_run(dive, run, *flags)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=PATIENCE_S)
    assert proc.returncode == 130
    assert "Traceback" not in err
    lines = err.splitlines()
    assert lines[-1] == f"pgv: error: {dive}: interrupted; {run} is marked interrupted"
    if flags:
        assert lines == lines[-1:]
    else:  # progress lines before it, nothing else
        assert all(re.fullmatch(r"analyze dive\.mp4  \d+/300 frames  .+", line) for line in lines[:-1]), lines
    manifest = check_run_folder(run)
    assert manifest is not None and manifest["status"] == STATUS_INTERRUPTED
    assert 0 < manifest["counts"]["frames_analyzed"] < 300

    result = runner.invoke(app, ["analyze", str(dive), "--out", str(run), "--quiet", "--force"])
    assert result.exit_code == 0, result.stderr
    assert check_run_folder(run)["status"] == "complete"
    assert tables_of(run) == reference


def test_sigkill_leaves_the_run_marked_running_and_force_redoes_it(dive, reference, tmp_path):
    run = tmp_path / "run"
    proc = start_and_catch_mid_run(dive, run, "--quiet")
    proc.kill()
    proc.communicate(timeout=PATIENCE_S)
    manifest = check_run_folder(run)
    assert manifest is not None and manifest["status"] == STATUS_RUNNING

    result = runner.invoke(app, ["analyze", str(dive), "--out", str(run), "--quiet"])
    assert result.exit_code == 1
    assert result.stderr == f"pgv: error: {run} already holds a run (status running); use --force to redo it\n"

    result = runner.invoke(app, ["analyze", str(dive), "--out", str(run), "--quiet", "--force"])
    assert result.exit_code == 0, result.stderr
    assert check_run_folder(run)["status"] == "complete"
    assert tables_of(run) == reference
    assert not list(run.glob("segment_*/.*"))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_run_finishes_leaves_it_complete(tmp_path, monkeypatch, signum):
    """An interrupt after the tables have their final names and before the manifest says so is held until then."""
    from pgv.errors import Interrupted
    from pgv.perceptibility.params import AnalysisParams
    from pgv.run import analyze_video
    from pgv.video.source import VideoSource

    sample = Path(__file__).resolve().parents[1] / "sample_data" / "reef_approach.mp4"
    warnings = VideoSource.warnings
    sent = []

    def warnings_and_signal(self):  # called once the tables are in place, before the manifest is complete
        if not sent:
            sent.append(signum)
            signal.raise_signal(signum)
        return warnings(self)

    previous = signal.getsignal(signum)
    monkeypatch.setattr(VideoSource, "warnings", warnings_and_signal)
    with pytest.raises(Interrupted, match="interrupted as the run completed"):
        analyze_video(sample, tmp_path / "run", AnalysisParams(end=30))
    assert sent == [signum]
    manifest = json.loads((tmp_path / "run" / MANIFEST_NAME).read_text())
    assert manifest["status"] == "complete" and manifest["counts"]["frames_analyzed"] == 30
    assert check_run_folder(tmp_path / "run") is not None
    assert signal.getsignal(signum) == previous  # the handlers are restored
