"""VideoSource.yuv_frames (PyAV, planes as decoded) against VideoSource.__iter__ (OpenCV, BGR): the same frames,
numbers, times, counters and warnings, and pictures that agree, on whole, damaged and unusual files."""

import cv2
import numpy as np
import pytest
from corpus import corrupt_samples, faststart, reef_frames, write_video

from pgv.perceptibility.planes import YuvFrame
from pgv.video.source import VideoSource

FRAMES = 20


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    folder = tmp_path_factory.mktemp("yuv")
    clip = write_video(folder / "clip.mp4", reef_frames(FRAMES, 160, 96, noise=6.0))
    recorded = clip.read_bytes()
    files = {"clip": clip}
    files["corrupt"] = folder / "corrupt.mp4"
    files["corrupt"].write_bytes(corrupt_samples(recorded, [5, 12]))
    files["cut"] = folder / "cut.mp4"
    indexed_first = faststart(recorded)
    files["cut"].write_bytes(indexed_first[: len(indexed_first) // 2])
    files["odd"] = write_video(folder / "odd.mp4", reef_frames(6, 33, 21))
    grey = [f.mean(axis=2).astype(np.uint8) for f in reef_frames(6, 64, 48)]
    files["grayscale"] = write_video(folder / "grayscale.mp4", grey)
    return files


def _encode(path, codec, pix_fmt, frames):
    """Write ``frames`` (BGR) with PyAV's ``codec`` in ``pix_fmt``."""
    import av

    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=10)
        stream.width, stream.height, stream.pix_fmt = frames[0].shape[1], frames[0].shape[0], pix_fmt
        for image in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(image, format="bgr24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


def _both(source):
    bgr = [(f.index, f.time_s, f.image) for f in source]
    bgr_state = (source.decode_failures, source.frames_decoded, source.warnings())
    yuv = [(f.index, f.time_s, f.image) for f in source.yuv_frames()]
    yuv_state = (source.decode_failures, source.frames_decoded, source.warnings())
    return bgr, bgr_state, yuv, yuv_state


@pytest.mark.parametrize("name", ["clip", "corrupt", "cut", "odd", "grayscale"])
def test_same_frames_times_and_counters_as_opencv(videos, name):
    bgr, bgr_state, yuv, yuv_state = _both(VideoSource(videos[name]))
    assert [(i, t) for i, t, _ in yuv] == [(i, t) for i, t, _ in bgr]
    assert yuv_state == bgr_state
    assert all(isinstance(image, YuvFrame) for _, _, image in yuv)
    for (_, _, planes), (_, _, image) in zip(yuv, bgr, strict=True):
        # kept after the iteration moved on: the planes keep their decoder buffers alive
        assert planes.shape == image.shape[:2]
        difference = np.abs(planes.to_bgr().astype(int) - image)
        assert difference.mean() < 2.0, name


def test_corrupt_frames_keep_their_numbers(videos):
    source = VideoSource(videos["corrupt"])
    frames = list(source.yuv_frames())
    assert source.decode_failures == 2 and len(frames) == FRAMES - 2
    assert [f.index for f in frames] == [round(f.time_s * source.fps) for f in frames]


@pytest.mark.parametrize(("start", "end", "stride"), [(0, None, 3), (4, 11, 2), (7, None, 1), (0, 1, 1)])
def test_range_and_stride(videos, start, end, stride):
    source = VideoSource(videos["clip"], start=start, end=end, stride=stride)
    assert [(f.index, f.time_s) for f in source.yuv_frames()] == [(f.index, f.time_s) for f in source]


@pytest.mark.parametrize(("codec", "pix_fmt", "suffix", "full_range"), [
    ("mjpeg", "yuvj420p", ".avi", True),  # JPEG range
    ("ffv1", "yuv444p", ".mkv", False),  # converted to 4:2:0
    ("ffv1", "gray", ".mkv", False),
    ("ffv1", "yuv420p10le", ".mkv", False),  # converted to 8 bits
])
def test_other_pixel_formats(tmp_path, codec, pix_fmt, suffix, full_range):
    frames = reef_frames(4, 64, 48, seed=3)
    if pix_fmt == "gray":
        frames = [cv2.cvtColor(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR) for f in frames]
    source = VideoSource(_encode(tmp_path / f"v{suffix}", codec, pix_fmt, frames))
    bgr, _, yuv, _ = _both(source)
    assert len(yuv) == len(bgr) == 4
    for (_, _, planes), (_, _, image) in zip(yuv, bgr, strict=True):
        assert planes.full_range is full_range
        # 2-px colour texture: the 4:4:4 chroma subsampled here, and each side's own chroma interpolation
        assert np.abs(planes.to_bgr().astype(int) - image).mean() < 5.0


def test_a_file_pyav_cannot_open_comes_from_opencv(videos, monkeypatch):
    import av

    def refuse(*args, **kwargs):
        raise av.error.InvalidDataError(1094995529, "Invalid data found when processing input")

    source = VideoSource(videos["clip"])
    monkeypatch.setattr(av, "open", refuse)
    frames = list(source.yuv_frames())
    assert len(frames) == FRAMES and all(isinstance(f.image, np.ndarray) for f in frames)


def test_frames_of_another_size_than_opencvs_come_from_opencv(videos):
    """OpenCV turns frames by the container's rotation; PyAV does not: then the frames are OpenCV's, as BGR."""
    source = VideoSource(videos["clip"])
    source.width, source.height = source.height, source.width  # as OpenCV reports a clip stored turned by 90°
    frames = list(source.yuv_frames())
    assert len(frames) == FRAMES and all(isinstance(f.image, np.ndarray) for f in frames)
