"""``pgv batch``: an archive of generated dives analyzed in parallel; a corrupt video fails alone (exit 1); a rerun
skips the complete runs; Ctrl-C keeps the finished runs and the same command resumes; a worker that dies fails only
its video; the same jobs run on a local Dask cluster; bad options are one line with exit 2."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from processes import children, default_sigint
from typer.testing import CliRunner

import pgv.batch.plan as batch_module
from pgv.batch.job import run_video
from pgv.batch.plan import BatchVideo, completed_run, find_videos
from pgv.cli.app import app
from pgv.perceptibility.params import AnalysisParams
from pgv.reports.manifest import file_sha256, read_manifest
from pgv.reports.tables import BATCH_SUMMARY

runner = CliRunner()
TINY = ["--duration", "1", "--size", "160x96"]  # 20 frames, analyzed in a fraction of a second
LONGER = ["--duration", "4", "--size", "320x180"]  # 80 frames: long enough to interrupt between two videos
NOT_A_VIDEO = b"this is not a video\n"
#: The archive of most tests: three good dives (one named .MOV), a corrupt one, and files that are not searched.
ARCHIVE = {
    "2024/reefA/dive1.mp4": "a",
    "2024/reefB/dive2.mp4": "a",
    "dive3.MOV": "a",
    "2024/broken.mp4": NOT_A_VIDEO,
    "notes.txt": b"field notes\n",
    "2024/._dive1.mp4": NOT_A_VIDEO,  # macOS metadata file: hidden, never searched
    ".trash/old.mp4": NOT_A_VIDEO,
}
GOOD = ["2024/reefA/dive1.mp4", "2024/reefB/dive2.mp4", "dive3.MOV"]


@pytest.fixture(scope="module")
def dives(tmp_path_factory):
    """Two different tiny dives ``a`` and ``b`` and a longer one, ``longer``."""
    folder = tmp_path_factory.mktemp("dives")
    made = {}
    for name, seed, size in (("a", 1, TINY), ("b", 2, TINY), ("longer", 3, LONGER)):
        made[name] = folder / f"{name}.mp4"
        result = runner.invoke(app, ["simulate", "--out", str(made[name]), "--seed", str(seed), *size, "--quiet"])
        assert result.exit_code == 0, result.output
    return made


def make_archive(root, dives, layout):
    """Files of ``layout`` (relative path -> a dive's name, or bytes) under ``root``."""
    for rel, source in layout.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(source, bytes):
            path.write_bytes(source)
        else:
            shutil.copyfile(dives[source], path)
    return root


def batch(*args):
    return runner.invoke(app, ["batch", *map(str, args)])


def summary(out):
    """``DIR/batch_summary.csv`` as {video: row}, after checking its header and RFC-4180 line ends."""
    raw = (out / BATCH_SUMMARY.file_name).read_bytes()
    assert raw.count(b"\r\n") == raw.count(b"\n")
    rows = list(csv.DictReader(raw.decode("utf-8").splitlines()))
    assert list(rows[0]) == BATCH_SUMMARY.header
    return {row["video"]: row for row in rows}


def statuses(out):
    return {video: row["status"] for video, row in summary(out).items()}


def manifest_times(out):
    return {p: p.stat().st_mtime_ns for p in out.rglob("run.json")}


def one_error_line(result, code):
    assert result.exit_code == code, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pgv: "), result.stderr
    return lines[0]


@pytest.fixture(scope="module")
def first(dives, tmp_path_factory):
    """The archive, analyzed once with two workers: (archive, out, CLI result)."""
    root = tmp_path_factory.mktemp("first")
    archive = make_archive(root / "archive", dives, ARCHIVE)
    result = batch(archive, "--out", root / "out", "--jobs", "2")
    return archive, root / "out", result


@pytest.fixture
def rerun(first, tmp_path):
    """Copies of the first batch's archive and output folder, to change and run again: (archive, out)."""
    archive, out, _ = first
    shutil.copytree(archive, tmp_path / "archive")
    shutil.copytree(out, tmp_path / "out")
    return tmp_path / "archive", tmp_path / "out"


def test_good_dives_complete_and_the_corrupt_one_fails_alone(first):
    archive, out, result = first
    assert result.exit_code == 1, result.output
    assert statuses(out) == {**dict.fromkeys(GOOD, "complete"), "2024/broken.mp4": "failed"}
    rows = summary(out)
    assert "broken.mp4" in rows["2024/broken.mp4"]["error"] and "could not open" in rows["2024/broken.mp4"]["error"]
    assert all(rows[v]["frames"] == "20" and rows[v]["error"] == "" for v in GOOD)
    for video, run_dir in zip(GOOD, ["2024/reefA/dive1", "2024/reefB/dive2", "dive3"], strict=True):
        assert rows[video]["run_dir"] == run_dir
        manifest = read_manifest(out / run_dir)
        assert manifest["status"] == "complete" and manifest["input"]["path"] == str(archive / video)
        assert manifest["prefetch"]["mode"] == "none"  # the workers use the cores: no decoding thread or process
        assert (out / run_dir / "segment_1" / "foas.csv").is_file()
    assert sorted(p.parent.relative_to(out).as_posix() for p in out.rglob("run.json")) == sorted(
        ["2024/reefA/dive1", "2024/reefB/dive2", "dive3"]
    )
    table = result.stderr.splitlines()
    assert any(line.startswith("2024/broken.mp4") and "failed" in line and "could not open" in line for line in table)
    assert table[-1].startswith("4 videos in") and "3 complete, 1 failed" in table[-1]
    assert "Traceback" not in result.stderr


def test_a_rerun_redoes_the_failed_video_and_skips_complete_runs_quickly(rerun, monkeypatch):
    archive, out = rerun
    before = manifest_times(out)
    result = batch(archive, "--out", out)
    assert result.exit_code == 1, result.output
    assert statuses(out) == {**dict.fromkeys(GOOD, "skipped"), "2024/broken.mp4": "failed"}
    assert manifest_times(out) == before

    (archive / "2024" / "broken.mp4").unlink()

    def no_worker(*args, **kwargs):
        raise AssertionError("a worker was started for a batch with nothing to do")

    monkeypatch.setattr("pgv.batch.local._Worker", no_worker)  # skipping is reading manifests and hashing videos
    result = batch(archive, "--out", out, "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["counts"] == {"complete": 0, "skipped": 3, "failed": 0, "interrupted": 0}
    assert [v["video"] for v in report["videos"]] == GOOD and report["summary"] == str(out / "batch_summary.csv")
    assert manifest_times(out) == before


def test_force_redoes_every_video(rerun):
    archive, out = rerun
    (archive / "2024" / "broken.mp4").unlink()
    before = manifest_times(out)
    result = batch(archive, "--out", out, "--force", "--quiet")
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    assert statuses(out) == dict.fromkeys(GOOD, "complete")
    after = manifest_times(out)
    assert after.keys() == before.keys() and all(after[p] > before[p] for p in before)


def test_a_changed_video_is_redone(rerun, dives):
    archive, out = rerun
    (archive / "2024" / "broken.mp4").unlink()
    shutil.copyfile(dives["b"], archive / "2024" / "reefA" / "dive1.mp4")
    result = batch(archive, "--out", out)
    assert result.exit_code == 0, result.output
    assert statuses(out) == {"2024/reefA/dive1.mp4": "complete", "2024/reefB/dive2.mp4": "skipped",
                             "dive3.MOV": "skipped"}  # fmt: skip
    assert read_manifest(out / "2024" / "reefA" / "dive1")["input"]["sha256"] == file_sha256(dives["b"])


def test_a_run_is_complete_only_for_the_same_file_status_parameters_and_overlay(first, tmp_path):
    archive, out, _ = first
    video = BatchVideo("dive3.MOV", archive / "dive3.MOV", out / "dive3")
    params = AnalysisParams()
    skipped = completed_run(video, params)
    assert skipped is not None and skipped.status == "skipped" and skipped.frames == 20
    assert completed_run(video, AnalysisParams.from_options(foas=params.tracking.n_foas + 1)) is None
    assert completed_run(video, params, overlay=True) is None
    assert completed_run(BatchVideo("x", tmp_path / "missing.mp4", video.run_dir), params) is None
    assert completed_run(BatchVideo("x", video.path, tmp_path / "no-run"), params) is None


def test_a_rerun_trusts_an_unchanged_modification_time_and_hashes_a_touched_file(first, tmp_path, monkeypatch):
    archive, out, _ = first
    shutil.copytree(out / "dive3", tmp_path / "run")
    video = tmp_path / "dive3.MOV"
    shutil.copy2(archive / "dive3.MOV", video)  # the same bytes and modification time
    job = BatchVideo("dive3.MOV", video, tmp_path / "run")
    params = AnalysisParams()
    hashed = []
    monkeypatch.setattr(batch_module, "file_sha256", lambda path: hashed.append(path) or file_sha256(path))
    assert completed_run(job, params) is not None and hashed == []  # size and time as recorded: not read
    stat = video.stat()
    os.utime(video, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))  # touched: same bytes, another time
    assert completed_run(job, params) is not None and hashed == [video]
    data = bytearray(video.read_bytes())
    data[len(data) // 2] ^= 0xFF  # the same size, other bytes, another time
    video.write_bytes(bytes(data))
    assert completed_run(job, params) is None


def test_run_video_returns_failures_instead_of_raising(tmp_path):
    (tmp_path / "text.mp4").write_bytes(NOT_A_VIDEO)
    for name, message in (("text.mp4", "could not open"), ("missing.mp4", "missing.mp4")):
        record = run_video(str(tmp_path / name), str(tmp_path / "run"), AnalysisParams())
        assert record["status"] == "failed" and message in record["error"], record


def test_mirroring_prefixes_and_list_files(tmp_path, tmp_path_factory, dives):
    one = make_archive(tmp_path / "one", dives, {"x/dive.mp4": "a", "runs/old/overlay.mp4": "a"})
    out = one / "runs"  # inside the archive: never searched
    assert [(v.name, v.run_dir) for v in find_videos([one], out)] == [("x/dive.mp4", out / "x" / "dive")]
    far = make_archive(tmp_path_factory.mktemp("elsewhere"), dives, {"far.mp4": "a"}) / "far.mp4"
    far_name = far.relative_to("/").as_posix()
    listing = one / "videos.txt"  # entries relative to its folder, like the archive's own paths
    listing.write_text(f"# dives of June\n\n  x/dive.mp4  \n{far}\n", encoding="utf-8")
    found = find_videos([], out, list_file=listing)
    assert [(v.name, v.path) for v in found] == [("x/dive.mp4", one / "x" / "dive.mp4"), (far_name, far)]
    assert [v.run_dir for v in found] == [out / "x" / "dive", out / far.with_suffix("").relative_to("/")]
    two = make_archive(tmp_path / "two", dives, {"dive.mkv": "a"})
    found = find_videos([one, two], out, list_file=listing)  # several sources: each named by its folder
    assert [v.name for v in found] == ["one/x/dive.mp4", "two/dive.mkv", f"one/{far_name}"]  # x/dive.mp4 once
    assert found[1].run_dir == out / "two" / "dive"


def test_a_list_file_with_a_missing_entry_and_plots(tmp_path, dives):
    make_archive(tmp_path, dives, {"cam/dive.mp4": "a"})
    (tmp_path / "videos.txt").write_text("cam/dive.mp4\n# gone:\ncam/missing.mp4\n", encoding="utf-8")
    # one segment: --plot draws its 5 figures and the 2 whole-run ones (not 3 segments' 15 + 2)
    result = batch("--list", tmp_path / "videos.txt", "--out", tmp_path / "out", "--plot", "--jobs", "1",
                   "--segments", "0", "--scales", "1")
    assert result.exit_code == 1, result.output
    rows = summary(tmp_path / "out")
    assert rows["cam/dive.mp4"]["status"] == "complete" and rows["cam/missing.mp4"]["status"] == "failed"
    assert "missing.mp4" in rows["cam/missing.mp4"]["error"]
    figures = sorted(p.name for p in (tmp_path / "out" / "cam" / "dive" / "figures").iterdir())
    assert len(figures) == 7 and {"servo.png", "fig9_removed_vertices_perceptibility_segment_1.png"} <= set(figures)


def test_the_config_file_batch_table_applies(rerun):
    archive, out = rerun
    config = archive.parent / "pgv.toml"
    config.write_text('[batch]\npattern = ["*.mov"]\njobs = 1\n', encoding="utf-8")
    result = batch(archive, "--out", out, "--config", config, "--json", "--quiet")
    assert result.exit_code == 0, result.output
    assert [(v["video"], v["status"]) for v in json.loads(result.stdout)["videos"]] == [("dive3.MOV", "skipped")]


def wait_for(predicate, proc, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def run_statuses(out):
    found = {}
    for path in out.rglob("run.json"):
        try:
            found[path.parent.name] = json.loads(path.read_text(encoding="utf-8"))["status"]
        except (OSError, ValueError):  # being replaced right now
            continue
    return found


def start_batch(archive, out, *args):
    command = [sys.executable, "-m", "pgv", "batch", str(archive), "--out", str(out), "--jobs", "1", *args]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)  # it is stopped by SIGINT


def test_an_interrupted_batch_keeps_finished_runs_and_resumes(tmp_path, dives):
    names = [f"dive{i}.mp4" for i in range(6)]
    archive = make_archive(tmp_path / "archive", dives, dict.fromkeys(names, "longer"))
    out = tmp_path / "out"
    proc = start_batch(archive, out)
    wait_for(lambda: "complete" in run_statuses(out).values(), proc)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1].startswith("pgv: error: batch interrupted")
    runs = run_statuses(out)
    done = {f"{name}.mp4" for name, status in runs.items() if status == "complete"}
    assert set(runs.values()) <= {"complete", "interrupted"}, runs  # never complete when it is not
    assert 1 <= len(done) < len(names)
    after_interrupt = statuses(out)
    assert {v for v, s in after_interrupt.items() if s == "complete"} == done
    assert set(after_interrupt.values()) == {"complete", "interrupted"}

    result = batch(archive, "--out", out, "--jobs", "2")
    assert result.exit_code == 0, result.output
    assert statuses(out) == {name: "skipped" if name in done else "complete" for name in names}


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_a_worker_that_dies_fails_only_its_video(tmp_path, dives):
    archive = make_archive(tmp_path / "archive", dives, dict.fromkeys(["d1.mp4", "d2.mp4", "d3.mp4"], "longer"))
    out = tmp_path / "out"
    proc = start_batch(archive, out)
    wait_for(lambda: "running" in run_statuses(out).values(), proc)
    (worker,) = [c for c in children(proc.pid) if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]
    os.kill(worker, signal.SIGKILL)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1, stderr
    rows = summary(out)
    (killed,) = [v for v, row in rows.items() if row["status"] == "failed"]
    assert "worker process died (killed by signal 9" in rows[killed]["error"]
    assert sorted(v for v, row in rows.items() if row["status"] == "complete") == sorted(set(rows) - {killed})
    killed_run = out / Path(killed).stem  # killed outright: left running, never complete
    assert not (killed_run / "run.json").exists() or read_manifest(killed_run)["status"] == "running"


def test_the_same_jobs_run_on_a_local_dask_cluster(tmp_path, dives):
    archive = make_archive(tmp_path / "archive", dives, {"a.mp4": "a", "deep/b.mp4": "b", "bad.mp4": NOT_A_VIDEO})
    out = tmp_path / "out"
    result = batch(archive, "--out", out, "--scheduler", "local", "--jobs", "2")
    assert result.exit_code == 1, result.output
    assert statuses(out) == {"a.mp4": "complete", "bad.mp4": "failed", "deep/b.mp4": "complete"}
    assert read_manifest(out / "deep" / "b")["status"] == "complete"
    result = batch(archive, "--out", out, "--scheduler", "local", "--jobs", "1", "--quiet")
    assert result.exit_code == 1 and statuses(out)["deep/b.mp4"] == "skipped"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--jobs", "0"], "--jobs must be a positive integer"),
        (["--scheduler", "nowhere"], "--scheduler must be 'local' or a Dask scheduler address"),
        (["--pattern", " "], "--pattern must be a file-name pattern"),
        (["--foas", "0"], "n_foas"),
    ],
)
def test_bad_options_are_one_line_usage_errors(first, args, message):
    archive, _, _ = first
    assert message in one_error_line(batch(archive, "--out", archive.parent / "unused", *args), 2)


def test_command_line_mistakes_are_one_line_errors(first, tmp_path, dives):
    archive, _, _ = first
    out = tmp_path / "out"
    assert "give at least one ARCHIVE" in one_error_line(batch("--out", out), 2)
    assert "is not a folder" in one_error_line(batch(archive / "dive3.MOV", "--out", out), 2)
    assert "does not exist" in one_error_line(batch(tmp_path / "nowhere", "--out", out), 1)
    (tmp_path / "empty").mkdir()
    assert "no videos found" in one_error_line(batch(tmp_path / "empty", "--out", out), 1)
    clash = make_archive(tmp_path / "clash", dives, {"dive.mp4": "a", "dive.mov": "a"})
    assert "would share the run folder" in one_error_line(batch(clash, "--out", out), 2)
    config = tmp_path / "pgv.toml"
    config.write_text('[batch]\njobs = "two"\n', encoding="utf-8")
    line = one_error_line(batch(archive, "--out", out, "--config", config), 2)
    assert f"config file {config}" in line and 'jobs = "two" must be an integer' in line
    config.write_text("[batch]\nworkers = 2\n", encoding="utf-8")
    assert "unknown option(s) workers" in one_error_line(batch(archive, "--out", out, "--config", config), 2)
    assert not out.exists()


def test_planning_and_running_a_batch_import_nothing_heavy():
    """A rerun of a finished batch only reads manifests: the plan, the pool and the summary import no numpy, no OpenCV
    and not the analysis (the workers import those when they analyze)."""
    code = (
        "import sys\n"
        "import pgv.batch.plan, pgv.batch.run, pgv.batch.local, pgv.batch.job\n"
        "heavy = sorted(m for m in ('numpy', 'cv2', 'scipy', 'pandas', 'matplotlib', 'pgv.run',\n"
        "               'pgv.perceptibility.pipeline') if m in sys.modules)\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == ""
