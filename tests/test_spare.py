"""The spare decoding process (pgv.video.forked.start_spare, pgv.cli.launch): forked at the command's start, it
runs the first prefetcher's job; a job it cannot take or load goes to a forked child; it never outlives the command.

Each case runs in a fresh interpreter: a spare is forked only by a process that runs no other thread, and the test
runner's may.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from processes import children, default_sigint, exists, processes_naming

from pgv.cli.launch import starts_spare
from pgv.video.forked import fork_available

REPO = Path(__file__).resolve().parents[1]
SAMPLE_VIDEO = REPO / "sample_data" / "reef_approach.mp4"

pytestmark = pytest.mark.skipif(not fork_available(), reason="needs os.fork")

# A producer the spare can load: defined before the spare forks, so the spare's __main__ has it too.
_HEADER = """\
import json, os, signal, sys, time
from pgv.video import forked
from pgv.video.forked import DecodingProcessLost, ForkPrefetcher, start_spare

class Producer:
    def __init__(self, n, die_after=None):
        self.n, self.die_after, self.frames = n, die_after, None
    def __call__(self):
        for i in range(self.n):
            if self.die_after is not None and i == self.die_after:
                os._exit(7)
            yield i, os.getpid(), self.frames.lead()
    def finish(self):
        return {"pid": os.getpid()}

def prefetcher(n, **kw):
    producer = Producer(n, **kw)
    frames = ForkPrefetcher(producer, finish=producer.finish, pipe_bytes=1 << 12)
    producer.frames = frames
    return frames

def run(frames):
    items = list(frames)
    assert [i for i, _, _ in items] == list(range(len(items)))
    return {"pids": sorted({p for _, p, _ in items}), "n": len(items), "lead": max(l for _, _, l in items),
            "summary": frames.summary, "from_spare": frames.from_spare}
"""


def _script(body: str, *, timeout: float = 60) -> dict:
    """Run ``_HEADER`` + ``body`` in a fresh interpreter; the JSON it prints last."""
    code = _HEADER + textwrap.dedent(body)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, cwd=REPO)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_spare_runs_the_first_job_and_a_forked_child_the_next():
    out = _script("""
        assert start_spare(())
        spare = forked._spare.pid
        first, second = run(prefetcher(300)), run(prefetcher(50))
        print(json.dumps({"spare": spare, "parent": os.getpid(), "first": first, "second": second,
                          "left": forked._spare is None}))
    """)
    first, second = out["first"], out["second"]
    assert first["pids"] == [out["spare"]] and first["summary"] == {"pid": out["spare"]} and first["from_spare"]
    assert first["n"] == 300 and 0 < first["lead"] < 300  # the shared count reaches the spare: lead() works there
    assert second["n"] == 50 and not second["from_spare"]
    assert second["pids"] != [out["spare"]] and out["parent"] not in second["pids"] and out["left"]
    assert not exists(out["spare"])


def test_a_job_that_does_not_pickle_goes_to_a_forked_child_and_the_spare_waits_for_the_next():
    out = _script("""
        start_spare(())
        spare = forked._spare.pid
        frames = ForkPrefetcher(lambda: ((i, os.getpid(), 0) for i in range(20)))
        unpicklable = run(frames)
        print(json.dumps({"spare": spare, "lambda": unpicklable, "next": run(prefetcher(20))}))
    """)
    assert out["lambda"]["n"] == 20 and out["lambda"]["pids"] != [out["spare"]] and not out["lambda"]["from_spare"]
    assert out["next"]["pids"] == [out["spare"]] and out["next"]["from_spare"]


def test_a_job_too_large_for_the_pipe_goes_to_a_forked_child():
    out = _script("""
        start_spare(())
        spare = forked._spare.pid
        frames = prefetcher(10)
        frames.produce.ballast = b"x" * (1 << 17)
        print(json.dumps({"spare": spare, "large": run(frames), "next": run(prefetcher(10))}))
    """)
    assert out["large"]["n"] == 10 and not out["large"]["from_spare"]
    assert out["next"]["pids"] == [out["spare"]] and out["next"]["from_spare"]


def test_a_job_the_spare_cannot_load_goes_to_a_forked_child():
    """A class defined after the fork is not in the spare's ``__main__``: it declines, and a child forked now runs
    the job from its first item."""
    out = _script("""
        start_spare(())
        spare = forked._spare.pid

        class Later(Producer):
            pass

        producer = Later(40)
        frames = ForkPrefetcher(producer, finish=producer.finish)
        producer.frames = frames
        print(json.dumps({"spare": spare, "later": run(frames)}))
    """)
    later = out["later"]
    assert later["n"] == 40 and later["pids"] != [out["spare"]] and not later["from_spare"]
    assert later["summary"] == {"pid": later["pids"][0]}
    assert not exists(out["spare"])


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_a_spare_that_died_before_its_job_is_replaced_by_a_forked_child():
    out = _script("""
        start_spare(())
        spare = forked._spare.pid
        os.kill(spare, signal.SIGKILL)
        deadline = time.monotonic() + 30  # until it has died (a zombie: its pipes closed), however loaded the host
        while open(f"/proc/{spare}/stat").read().rsplit(")", 1)[1].split()[0] != "Z" and time.monotonic() < deadline:
            time.sleep(0.01)
        print(json.dumps({"spare": spare, "run": run(prefetcher(30))}))
    """)
    assert out["run"]["n"] == 30 and out["run"]["pids"] != [out["spare"]] and not out["run"]["from_spare"]
    assert not exists(out["spare"])


def test_a_spare_that_dies_during_its_job_is_a_lost_decoding_process():
    out = _script("""
        start_spare(())
        spare = forked._spare.pid
        try:
            list(prefetcher(30, die_after=10))
            error = None
        except DecodingProcessLost as exc:
            error = str(exc)
        print(json.dumps({"spare": spare, "error": error}))
    """)
    assert out["error"] == "the decoding process ended unexpectedly (exit status 7)"
    assert not exists(out["spare"])


def test_an_unused_spare_is_killed_at_exit_and_does_not_hold_the_commands_output():
    """The spare imports for a while; a command that ends first (an error, another way of decoding) kills and
    reaps it, and its output (a pipe the caller reads to its end) closes with the command."""
    out = _script("""
        assert start_spare(("numpy", "cv2", "av", "pgv.run"))
        assert not start_spare(())  # one at a time
        print(json.dumps({"spare": forked._spare.pid}))
    """)
    assert not exists(out["spare"])


def test_a_spare_forked_after_opencv_runs_it_at_one_thread_and_leaves_the_commands_count():
    """OpenCV imported before the fork (as the command line does) is set to one thread for the fork only: the spare
    runs the job with that thread and never reconfigures the pool it copied; the command keeps its own count."""
    out = _script("""
        import cv2
        cv2.setNumThreads(2)

        class Threads(Producer):
            def __call__(self):
                for i in range(self.n):
                    yield i, os.getpid(), cv2.getNumThreads()

        assert start_spare(())
        spare = forked._spare.pid
        here = cv2.getNumThreads()
        producer = Threads(5)
        frames = ForkPrefetcher(producer, finish=producer.finish)
        producer.frames = frames
        items = list(frames)
        print(json.dumps({"spare": spare, "here": here, "pids": sorted({p for _, p, _ in items}),
                          "threads": sorted({t for _, _, t in items}), "from_spare": frames.from_spare}))
    """)
    assert out["from_spare"] and out["pids"] == [out["spare"]]
    assert out["threads"] == [1] and out["here"] == 2


def test_no_spare_in_a_process_that_runs_other_threads():
    out = _script("""
        import threading
        stop = threading.Event()
        worker = threading.Thread(target=stop.wait)
        worker.start()
        started = start_spare(())
        stop.set()
        worker.join()
        print(json.dumps({"started": started}))
    """)
    assert out == {"started": False}


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["analyze", "dive.mp4"], True),
        (["analyze", "missing.mp4", "dive.mp4", "-o", "runs", "--quiet"], True),
        (["analyze", "--foas", "x", "dive.mp4"], True),  # a bad value: the spare is started, then killed at exit
        (["analyze"], False),
        (["analyze", "missing.mp4"], False),  # nothing to analyze: a usage or input error, no spare
        (["analyze", "folder"], False),
        (["analyze", "--help"], False),
        (["analyze", "dive.mp4", "-h"], False),
        (["analyze", "dive.mp4", "--overlay"], False),
        (["batch", "dive.mp4"], False),
        (["plot", "dive.mp4"], False),
        ([], False),
    ],
)
def test_only_an_analysis_of_an_existing_file_gets_a_spare(argv, expected, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "dive.mp4").write_bytes(b"")
    (tmp_path / "folder").mkdir()
    assert starts_spare(argv) is expected


def test_the_command_line_analyzes_with_the_spare_and_writes_what_a_forked_child_writes(tmp_path):
    """``pgv analyze`` as a user runs it: the decoding process is the spare, and the tables are the bytes a run
    decoded by a child forked for it writes (``analyze_video`` in this process, no spare)."""
    from pgv.perceptibility.params import AnalysisParams
    from pgv.run import analyze_video

    done = subprocess.run([sys.executable, "-m", "pgv", "analyze", str(SAMPLE_VIDEO), "-o", str(tmp_path / "cli"),
                           "--end", "80", "--quiet"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    manifest = json.loads((tmp_path / "cli" / "run.json").read_text())
    assert manifest["status"] == "complete" and manifest["prefetch"]["mode"] == "process"
    assert manifest["prefetch"]["started"] == "at start-up"
    analyze_video(SAMPLE_VIDEO, tmp_path / "api", AnalysisParams(end=80), prefetch="process")
    api = json.loads((tmp_path / "api" / "run.json").read_text())
    assert api["prefetch"]["started"] == "forked"
    tables = sorted(p.relative_to(tmp_path / "api") for p in (tmp_path / "api").glob("segment_*/*.csv"))
    assert len(tables) == 9
    for table in tables:
        assert (tmp_path / "cli" / table).read_bytes() == (tmp_path / "api" / table).read_bytes(), table
    assert manifest["results"] == api["results"] and manifest["counts"] == api["counts"]


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs Linux /proc")
def test_a_failed_analysis_leaves_no_spare_behind(tmp_path):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video")
    done = subprocess.run([sys.executable, "-m", "pgv", "analyze", str(bad), "-o", str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [
        f"pgv: error: cannot read video {bad}: OpenCV could not open it "
        "(not a video, a damaged file, or an unknown codec)"
    ]
    assert not (tmp_path / "run").exists()
    assert processes_naming(str(bad)) == []  # the spare (the same command line) was killed and reaped


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("moment", ["at once", "as the spare is forked", "0.2 s after the spare is forked"])
def test_ctrl_c_at_any_point_of_the_start_leaves_no_spare_behind(tmp_path, moment):
    """Ctrl-C while the interpreter starts, while the command imports (the spare has just been forked: the entry
    point, pgv.cli.launch, holds the signal until the modules are in) or once it runs: no spare is left behind, and
    from the entry point on the command ends with one line and status 130 (or 0 if it finished first). The moments
    are observed, not timed, so that a loaded machine does not move them (a fixed delay could fall in the
    interpreter's own start-up, where no code of pgv's runs yet)."""
    import signal
    import time

    run_dir = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "pgv", "analyze", str(SAMPLE_VIDEO), "-o", str(run_dir), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    if moment == "at once":
        time.sleep(0.05)
    else:
        deadline = time.monotonic() + 30.0
        while not children(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        assert proc.poll() is not None or children(proc.pid), "no spare was forked"
        if moment.startswith("0.2 s"):
            time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if moment != "at once":
        assert "Traceback" not in err
        lines = err.strip().splitlines()
        assert proc.returncode == 0 or (proc.returncode == 130 and len(lines) == 1), (proc.returncode, err)
        assert proc.returncode == 0 or (lines[0].startswith("pgv: ") and "interrupted" in lines[0]), err
    deadline = time.monotonic() + 5.0  # a spare still importing sees the end of its job pipe when it is done
    while processes_naming(str(run_dir)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert processes_naming(str(run_dir)) == []


def test_the_spare_runs_the_compiled_loops_the_command_chose_after_it_forked(tmp_path):
    """pgv.run reads PGV_KERNELS when the command imports it, after the spare has forked: the job carries the
    choice, so the frames the spare attends are computed by the same implementation as the analysis's."""
    out = _script(f"""
        from pathlib import Path
        assert start_spare(("av", "pgv.video.ahead"))
        spare = forked._spare.pid
        from pgv.perceptibility import kernels
        from pgv.perceptibility.params import AnalysisParams
        from pgv.run import analyze_video
        kernels.select("numpy")  # what PGV_KERNELS=numpy makes pgv.run do at its import
        analyze_video(Path({str(SAMPLE_VIDEO)!r}), Path({str(tmp_path / "run")!r}), AnalysisParams(end=40),
                      prefetch="process")
        manifest = json.loads(Path({str(tmp_path / "run" / "run.json")!r}).read_text())
        print(json.dumps({{"kernels": manifest["kernels"], "started": manifest["prefetch"]["started"]}}))
    """)
    assert out == {"kernels": "numpy", "started": "at start-up"}


def test_the_command_line_with_pgv_kernels_numpy_writes_the_numpy_tables(tmp_path):
    from pgv.perceptibility import kernels
    from pgv.perceptibility.params import AnalysisParams
    from pgv.run import analyze_video

    env = {**os.environ, "PGV_KERNELS": "numpy"}
    done = subprocess.run([sys.executable, "-m", "pgv", "analyze", str(SAMPLE_VIDEO), "-o", str(tmp_path / "cli"),
                           "--end", "80", "--quiet"], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    manifest = json.loads((tmp_path / "cli" / "run.json").read_text())
    assert manifest["kernels"] == "numpy" and manifest["prefetch"]["started"] == "at start-up"
    with kernels.using("numpy"):
        analyze_video(SAMPLE_VIDEO, tmp_path / "api", AnalysisParams(end=80), prefetch="none")
    for table in sorted((tmp_path / "api").glob("segment_*/*.csv")):
        assert (tmp_path / "cli" / table.relative_to(tmp_path / "api")).read_bytes() == table.read_bytes(), table
