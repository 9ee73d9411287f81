"""Decoding ahead in a forked process (pgv.video.forked, pgv.run's prefetch): order, summary, errors, stopping,
a child that dies, the work balance, and the same run either way."""

import contextlib
import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from processes import exists

from pgv.errors import InputError
from pgv.perceptibility.params import AnalysisParams
from pgv.perceptibility.pipeline import Analyzer
from pgv.run import analyze_video
from pgv.video.forked import DecodingProcessLost, ForkPrefetcher, fork_available

SAMPLE_VIDEO = Path(__file__).resolve().parents[1] / "sample_data" / "reef_approach.mp4"

pytestmark = pytest.mark.skipif(not fork_available(), reason="needs os.fork")


def test_items_arrive_in_order_with_the_childs_summary_and_the_child_is_reaped():
    state = {"pid": None}

    def produce():
        state["pid"] = os.getpid()
        return ((i, os.getpid(), np.full(1000, i)) for i in range(200))

    prefetcher = ForkPrefetcher(produce, finish=lambda: {"pid": os.getpid(), "n": 200})
    got = list(prefetcher)
    assert [i for i, _, _ in got] == list(range(200))
    assert all(np.array_equal(a, np.full(1000, i)) for i, _, a in got)
    child = got[0][1]
    assert child != os.getpid() and {pid for _, pid, _ in got} == {child}
    assert prefetcher.summary == {"pid": child, "n": 200}
    assert state["pid"] is None  # produce ran in the child only
    assert not exists(child)
    assert prefetcher.child_pid is None and prefetcher.wait_s >= 0


def test_it_can_be_iterated_again():
    prefetcher = ForkPrefetcher(lambda: range(5), finish=lambda: "done")
    assert list(prefetcher) == list(prefetcher) == [0, 1, 2, 3, 4]
    assert prefetcher.summary == "done"


def test_an_error_in_the_child_reaches_the_consumer_after_the_good_items_with_the_childs_traceback():
    def produce():
        for i in range(10):
            if i == 6:
                raise InputError("frame 6 is corrupt")
            yield i

    got = []
    with pytest.raises(InputError, match="frame 6 is corrupt") as caught:
        for i in ForkPrefetcher(produce):
            got.append(i)
    assert got == list(range(6))
    notes = "\n".join(getattr(caught.value, "__notes__", []))
    assert "in the decoding process" in notes and "produce" in notes


def test_an_exception_that_does_not_pickle_arrives_as_a_runtime_error():
    class Local(Exception):  # defined in a function: pickle cannot find it by name
        pass

    def produce():
        yield 1
        raise Local("no pickle for me")

    with pytest.raises(RuntimeError, match="Local: no pickle for me"):
        list(ForkPrefetcher(produce))


def test_a_child_that_dies_is_an_error_not_a_hang():
    def produce():
        yield 1
        os._exit(3)

    got = []
    with pytest.raises(DecodingProcessLost, match=r"ended unexpectedly.*exit status 3"):
        for i in ForkPrefetcher(produce):
            got.append(i)
    assert got == [1]


def test_a_child_killed_by_a_signal_is_reported_as_such():
    def produce():
        yield 1
        os.kill(os.getpid(), signal.SIGKILL)
        yield 2

    with pytest.raises(DecodingProcessLost, match="signal 9"):
        list(ForkPrefetcher(produce))


def test_a_child_that_sends_nothing_for_too_long_is_stopped():
    state = {}

    def produce():
        yield os.getpid()
        time.sleep(30)
        yield 2

    prefetcher = ForkPrefetcher(produce, stall_s=0.3)
    t0 = time.monotonic()
    with pytest.raises(DecodingProcessLost, match=r"sent nothing for 0\.3 s"):
        for pid in prefetcher:
            state["pid"] = pid
    assert time.monotonic() - t0 < 10
    assert not exists(state["pid"])


@pytest.mark.parametrize("how", ["break", "exception"])
def test_stopping_early_kills_and_reaps_the_child(how):
    prefetcher = ForkPrefetcher(lambda: iter(range(10**9)))
    pid = None
    with pytest.raises(KeyboardInterrupt) if how == "exception" else contextlib.nullcontext():
        for i in prefetcher:
            pid = prefetcher.child_pid
            if i == 5:
                if how == "exception":
                    raise KeyboardInterrupt
                break
    assert pid is not None and not exists(pid)


def test_the_child_ignores_ctrl_c_which_the_parent_handles():
    def produce():
        os.kill(os.getpid(), signal.SIGINT)  # as a terminal's Ctrl-C reaches the whole process group
        time.sleep(0.05)
        yield from range(3)

    assert list(ForkPrefetcher(produce)) == [0, 1, 2]


def test_the_pipe_bounds_how_far_ahead_the_child_runs_and_lead_tells_it():
    item = np.zeros(50_000, np.uint8)  # 50 kB items, a 128 kB pipe: at most a few ahead
    prefetcher = ForkPrefetcher(lambda: ((prefetcher.lead(), item) for _ in range(40)), pipe_bytes=1 << 17)
    leads = []
    for lead, _ in prefetcher:
        time.sleep(0.005)  # a slow consumer: the child fills the pipe meanwhile
        leads.append(lead)
    assert prefetcher.lead() == 0  # outside the child
    assert max(leads) >= 1  # the child saw the consumer lagging
    assert max(leads) <= 4  # and could not run further ahead than the pipe holds


@pytest.mark.parametrize("pipe_bytes", [0, -1, 2.5, True])
def test_pipe_bytes_must_be_a_positive_integer(pipe_bytes):
    with pytest.raises(ValueError, match="pipe_bytes"):
        ForkPrefetcher(lambda: range(3), pipe_bytes=pipe_bytes)


def test_a_run_decoded_in_a_child_process_writes_the_same_files_as_one_decoded_in_a_thread(tmp_path):
    params = AnalysisParams(end=120)
    runs = {}
    for mode in ("process", "thread"):
        run_dir = tmp_path / mode
        result = analyze_video(SAMPLE_VIDEO, run_dir, params, prefetch=mode)
        assert result.status == "complete" and result.frames == 120
        runs[mode] = run_dir
    tables = sorted(p.relative_to(runs["process"]) for p in runs["process"].glob("segment_*/*.csv"))
    assert len(tables) == 9
    for table in tables:
        assert (runs["process"] / table).read_bytes() == (runs["thread"] / table).read_bytes(), table
    manifests = {mode: json.loads((d / "run.json").read_text()) for mode, d in runs.items()}
    assert manifests["process"]["input"] == manifests["thread"]["input"]
    assert manifests["process"]["input"]["frames_decoded"] == 120
    assert manifests["process"]["counts"] == manifests["thread"]["counts"]
    assert manifests["process"]["warnings"] == manifests["thread"]["warnings"]
    assert manifests["process"]["prefetch"]["mode"] == "process"
    assert manifests["thread"]["prefetch"] == {"mode": "thread", "frames_attended_ahead": 0}
    timings = manifests["process"]["timings"]
    assert timings["decode_s"] > 0 and timings["prepare_s"] > 0 and timings["attention_s"] > 0


def test_every_way_of_decoding_writes_the_same_tables(tmp_path):
    params = AnalysisParams(end=40)
    runs = {mode: tmp_path / mode for mode in ("auto", "process", "thread", "none")}
    alone = threading.active_count() == 1  # "auto" forks only a process without other threads
    for mode, run_dir in runs.items():
        analyze_video(SAMPLE_VIDEO, run_dir, params, prefetch=mode)
    manifests = {mode: json.loads((d / "run.json").read_text()) for mode, d in runs.items()}
    assert {mode: m["prefetch"]["mode"] for mode, m in manifests.items()} == {
        "auto": "process" if alone else "thread", "process": "process", "thread": "thread", "none": "none"
    }
    assert "decode_wait_s" not in manifests["none"]["timings"] and "decode_wait_s" in manifests["thread"]["timings"]
    tables = sorted(p.relative_to(runs["none"]) for p in runs["none"].glob("segment_*/*.csv"))
    assert len(tables) == 9
    for table in tables:
        assert len({(d / table).read_bytes() for d in runs.values()}) == 1, table


def test_auto_decodes_in_a_thread_while_the_process_runs_other_threads(tmp_path):
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        analyze_video(SAMPLE_VIDEO, tmp_path / "run", AnalysisParams(end=10))
    finally:
        stop.set()
        other.join()
    assert json.loads((tmp_path / "run" / "run.json").read_text())["prefetch"]["mode"] == "thread"


def test_an_unknown_prefetch_mode_is_refused_before_the_run_folder_is_touched(tmp_path):
    with pytest.raises(ValueError, match="prefetch"):
        analyze_video(SAMPLE_VIDEO, tmp_path / "run", AnalysisParams(end=5), prefetch="gpu")
    assert not (tmp_path / "run").exists()


def test_a_run_whose_decoding_process_dies_is_redone_in_a_thread_with_a_warning(tmp_path, monkeypatch):
    parent = os.getpid()
    prepare = Analyzer.prepare

    def dies_in_the_child(self, frame_bgr, position):
        if os.getpid() != parent and position == 30:
            os._exit(7)
        return prepare(self, frame_bgr, position)

    params = AnalysisParams(end=60)
    reference = analyze_video(SAMPLE_VIDEO, tmp_path / "reference", params, prefetch="thread")
    monkeypatch.setattr(Analyzer, "prepare", dies_in_the_child)
    result = analyze_video(SAMPLE_VIDEO, tmp_path / "run", params, prefetch="process")
    assert result.status == "complete" and result.frames == reference.frames == 60
    assert any("decoding process ended unexpectedly (exit status 7)" in w and "redone" in w for w in result.warnings)
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["status"] == "complete" and manifest["prefetch"]["mode"] == "thread"
    assert manifest["warnings"] == result.warnings
    for table in sorted((tmp_path / "reference").glob("segment_*/*.csv")):
        assert (tmp_path / "run" / table.relative_to(tmp_path / "reference")).read_bytes() == table.read_bytes()


def test_a_decoding_process_that_cannot_start_is_an_error_and_a_run_then_decodes_in_a_thread(tmp_path, monkeypatch):
    def no_fork():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    with pytest.raises(DecodingProcessLost, match="cannot start the decoding process"):
        list(ForkPrefetcher(lambda: range(3)))
    result = analyze_video(SAMPLE_VIDEO, tmp_path / "run", AnalysisParams(end=10), prefetch="process")
    assert result.status == "complete" and result.frames == 10
    assert any("cannot start the decoding process" in w for w in result.warnings)
    assert json.loads((tmp_path / "run" / "run.json").read_text())["prefetch"]["mode"] == "thread"


def _run_with_probe(tmp_path, name, monkeypatch, *, ahead, video=SAMPLE_VIDEO, params=None, min_rest=0):
    """``analyze_video`` in a decoding process whose thread probe needs ``ahead`` frames attended ahead (0: it always
    comes back to fewer threads; more than the probe's frames: never) and ``min_rest`` frames after it, on a machine
    that has 2 CPUs."""
    import pgv.video.ahead as ahead_module

    monkeypatch.setattr(ahead_module, "cpus", lambda: 2)
    monkeypatch.setattr(ahead_module, "THREAD_PROBE_AHEAD", ahead)
    monkeypatch.setattr(ahead_module, "THREAD_PROBE_MIN_REST", min_rest)
    run_dir = tmp_path / name
    analyze_video(video, run_dir, params or AnalysisParams(end=60), prefetch="process")
    return run_dir, json.loads((run_dir / "run.json").read_text())


def _same_runs(first, second):
    (a, ma), (b, mb) = first, second
    tables = sorted(p.relative_to(a) for p in a.glob("segment_*/*.csv"))
    assert len(tables) == 9
    for table in tables:
        assert (a / table).read_bytes() == (b / table).read_bytes(), table
    for key in ("input", "counts", "warnings", "results"):
        assert ma[key] == mb[key], key


def test_the_decoding_process_comes_back_to_fewer_threads_and_the_run_is_the_same(tmp_path, monkeypatch):
    """Starting again with one thread after the probe's 20 frames (those sent are skipped, not sent twice) writes
    the run that decoding with two threads throughout writes."""
    from pgv.video.ahead import THREAD_PROBE_FRAMES

    switched = _run_with_probe(tmp_path, "switched", monkeypatch, ahead=0)
    kept = _run_with_probe(tmp_path, "kept", monkeypatch, ahead=THREAD_PROBE_FRAMES + 1)
    assert (switched[1]["prefetch"]["decoder_threads_at_start"], switched[1]["prefetch"]["decoder_threads"]) == (2, 1)
    assert (kept[1]["prefetch"]["decoder_threads_at_start"], kept[1]["prefetch"]["decoder_threads"]) == (2, 2)
    assert switched[1]["input"]["frames_decoded"] == 60 and switched[1]["counts"]["frames_analyzed"] == 60
    _same_runs(switched, kept)


def test_a_video_too_short_to_repay_the_switch_keeps_its_threads(tmp_path, monkeypatch):
    """60 frames, 40 after the probe: decoding the probe's 20 again would cost more than one thread saves."""
    from pgv.video.ahead import THREAD_PROBE_FRAMES

    short = _run_with_probe(tmp_path, "short", monkeypatch, ahead=0, min_rest=60 - THREAD_PROBE_FRAMES + 1)
    assert (short[1]["prefetch"]["decoder_threads_at_start"], short[1]["prefetch"]["decoder_threads"]) == (2, 2)
    just = _run_with_probe(tmp_path, "just", monkeypatch, ahead=0, min_rest=60 - THREAD_PROBE_FRAMES)
    assert (just[1]["prefetch"]["decoder_threads_at_start"], just[1]["prefetch"]["decoder_threads"]) == (2, 1)
    _same_runs(short, just)


def test_the_thread_probe_keeps_the_numbering_of_a_damaged_video_and_of_a_stride(tmp_path, monkeypatch):
    """Frames lost to damage before and after the switch keep their numbers and counts; --start/--stride too."""
    from corpus import corrupt_samples

    damaged = tmp_path / "damaged.mp4"
    damaged.write_bytes(corrupt_samples(SAMPLE_VIDEO.read_bytes(), [7, 33, 34], seed=3))
    for params in (AnalysisParams(end=60), AnalysisParams(start=3, stride=2, end=90)):
        tag = f"{params.start}_{params.stride}"
        switched = _run_with_probe(tmp_path, f"s{tag}", monkeypatch, ahead=0, video=damaged, params=params)
        kept = _run_with_probe(tmp_path, f"k{tag}", monkeypatch, ahead=10**6, video=damaged, params=params)
        assert switched[1]["prefetch"]["decoder_threads"] == 1 and kept[1]["prefetch"]["decoder_threads"] == 2
        assert switched[1]["input"]["decode_failures"] > 0  # the damage is seen, once
        _same_runs(switched, kept)


def test_a_started_child_makes_items_before_the_iteration_and_cancel_stops_it():
    prefetcher = ForkPrefetcher(lambda: ((i, os.getpid()) for i in range(50)), finish=lambda: "done")
    prefetcher.start()
    child = prefetcher.child_pid
    assert child is not None and exists(child)
    prefetcher.start()  # already started: the same child
    assert prefetcher.child_pid == child
    got = list(prefetcher)
    assert [i for i, _ in got] == list(range(50)) and {p for _, p in got} == {child}
    assert prefetcher.summary == "done" and not exists(child)
    prefetcher.cancel()  # nothing started: a no-op
    prefetcher.start()
    child = prefetcher.child_pid
    prefetcher.cancel()
    assert prefetcher.child_pid is None and not exists(child)
    assert [i for i, _ in prefetcher] == list(range(50))  # iterable again after a cancel


def test_a_run_refused_after_its_decoding_process_started_leaves_no_process(tmp_path, monkeypatch):
    """The decoding process starts before the run folder is claimed; when the claim refuses (a complete run and no
    --force), the child is stopped and reaped, and the complete run is left as it was."""
    children = []
    start = ForkPrefetcher.start

    def recorded(self):
        start(self)
        children.append(self.child_pid)

    monkeypatch.setattr(ForkPrefetcher, "start", recorded)
    params = AnalysisParams(end=10)
    analyze_video(SAMPLE_VIDEO, tmp_path / "run", params, prefetch="process")
    before = {p.name: p.read_bytes() for p in (tmp_path / "run").rglob("*.csv")}
    with pytest.raises(InputError, match="already holds a run"):
        analyze_video(SAMPLE_VIDEO, tmp_path / "run", params, prefetch="process")
    assert len(children) == 2 and not any(exists(pid) for pid in children)
    assert {p.name: p.read_bytes() for p in (tmp_path / "run").rglob("*.csv")} == before
