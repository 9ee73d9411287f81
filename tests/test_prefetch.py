"""Decoding ahead in a background thread (pgv.video.prefetch; Analyzer.prepare): order, bounded lead, errors, stop."""

import threading

import cv2
import numpy as np
import pytest

from pgv.perceptibility.camera import Camera
from pgv.perceptibility.mask import MaskSchedule
from pgv.perceptibility.params import AnalysisParams
from pgv.perceptibility.pipeline import Analyzer
from pgv.video.prefetch import Prefetcher
from pgv.video.source import VideoSource


class _Source:
    """Yields 0..n-1, records how far ahead of the consumer it got and in which thread it was closed."""

    def __init__(self, n, fail_at=None):
        self.n, self.fail_at = n, fail_at
        self.produced = 0
        self.closed_in = None

    def __iter__(self):
        try:
            for i in range(self.n):
                if i == self.fail_at:
                    raise OSError(f"frame {i} is corrupt")
                self.produced = i + 1
                yield i
        finally:
            self.closed_in = threading.current_thread().name


def _alive_prefetchers():
    return [t for t in threading.enumerate() if t.name == "pgv-prefetch"]


def test_items_arrive_in_order_and_the_thread_ends():
    source = _Source(50)
    assert list(Prefetcher(source, depth=2)) == list(range(50))
    assert source.closed_in == "pgv-prefetch"
    assert not _alive_prefetchers()


def test_the_source_runs_at_most_depth_items_ahead():
    source = _Source(40)
    lead = []
    for i in Prefetcher(source, depth=3):
        threading.Event().wait(0.002)  # a slow consumer: the producer fills the queue meanwhile
        lead.append(source.produced - (i + 1))
    # queued items plus the one the producer holds while waiting for room
    assert max(lead) <= 3 + 1


def test_an_error_of_the_source_reaches_the_consumer_after_the_good_items():
    got = []
    with pytest.raises(OSError, match="frame 7 is corrupt"):
        for i in Prefetcher(_Source(20, fail_at=7)):
            got.append(i)
    assert got == list(range(7))
    assert not _alive_prefetchers()


def test_stopping_early_closes_the_source_in_its_thread():
    source = _Source(10_000)
    for i in Prefetcher(source, depth=2):
        if i == 5:
            break
    assert source.closed_in == "pgv-prefetch"
    assert source.produced < 20
    assert not _alive_prefetchers()


def test_an_exception_in_the_consumer_stops_the_producer():
    source = _Source(10_000)
    with pytest.raises(KeyboardInterrupt):
        for i in Prefetcher(source):
            if i == 3:
                raise KeyboardInterrupt
    assert source.closed_in == "pgv-prefetch"
    assert not _alive_prefetchers()


def test_it_can_be_iterated_again_and_counts_the_wait():
    prefetcher = Prefetcher(range(5))
    assert list(prefetcher) == list(prefetcher) == [0, 1, 2, 3, 4]
    assert prefetcher.wait_s >= 0.0


@pytest.mark.parametrize("depth", [0, -1, 2.5, True])
def test_depth_must_be_a_positive_integer(depth):
    with pytest.raises(ValueError, match="depth"):
        Prefetcher(range(3), depth=depth)


def test_a_video_decoded_ahead_gives_the_same_frames_and_final_counters(tmp_path):
    video = tmp_path / "clip.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (64, 48))
    for k in range(12):
        writer.write(np.full((48, 64, 3), 20 * k, np.uint8))
    writer.release()
    source = VideoSource(video, stride=2)
    direct = [(f.index, f.time_s, f.image) for f in source]
    ahead = [(f.index, f.time_s, f.image) for f in Prefetcher(source)]
    assert [(i, t) for i, t, _ in ahead] == [(i, t) for i, t, _ in direct]
    assert all(np.array_equal(a, b) for (_, _, a), (_, _, b) in zip(ahead, direct, strict=True))
    assert source.frames_decoded == 12 and source.decode_s > 0


def _reef_clip(n, width=320, height=180, seed=0):
    """Frames of a drifting textured scene with a warm blob: enough for FOAs, LK and classification."""
    rng = np.random.default_rng(seed)
    texture = cv2.GaussianBlur(rng.normal(0, 1, (height + n, width + n)).astype(np.float32), (0, 0), 3.0)
    canvas = np.array([150, 135, 70], np.float32) + 300 * texture[..., None] * np.array([1, 0.9, 0.6], np.float32)
    for _ in range(12):
        x, y = rng.integers((width // 3, height // 3), (2 * width // 3 + n, 2 * height // 3 + n))
        cv2.circle(canvas, (int(x), int(y)), 6, (60, 110, 230), -1)
    canvas = np.clip(canvas, 0, 255).astype(np.uint8)
    return [np.ascontiguousarray(canvas[k : k + height, k : k + width]) for k in range(n)]


def test_frames_prepared_ahead_in_the_thread_give_the_same_analysis():
    frames = _reef_clip(30)
    params = AnalysisParams()
    camera = Camera.from_hfov(320, 180, params.hfov_deg)
    schedule = MaskSchedule(len(frames), 20.0, params.mask)
    alone, ahead = Analyzer(camera, params, schedule), Analyzer(camera, params, schedule)
    expected = [alone.process(f, k, k / 20) for k, f in enumerate(frames)]
    prepared = Prefetcher((f, ahead.prepare(f, k)) for k, f in enumerate(frames))
    got = [ahead.process(f, p.position, p.position / 20, prepared=p) for f, p in prepared]
    assert sum(r.n_foas for r in expected) > 100
    for a, b in zip(expected, got, strict=True):
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.xy, b.xy)
        np.testing.assert_array_equal(a.removed, b.removed)
        assert a.mask_box == b.mask_box and a.yaw_rate == b.yaw_rate
    assert ahead.timings["prepare"] > 0


def test_a_frame_prepared_for_another_position_is_refused():
    frames = _reef_clip(2)
    params = AnalysisParams()
    analyzer = Analyzer(Camera.from_hfov(320, 180, params.hfov_deg), params, MaskSchedule(2, 20.0, params.mask))
    with pytest.raises(ValueError, match="position 1, not 0"):
        analyzer.process(frames[0], 0, 0.0, prepared=analyzer.prepare(frames[1], 1))
