"""The overlay's encoder (pgv.video.encode): H.264 yuv420p in MP4 with moov first, or mp4v with a warning."""

import struct

import av
import cv2
import numpy as np
import pytest

from pgv.reports.overlay import OverlayWriter
from pgv.video import encode
from pgv.video.encode import H264Writer, h264_encoder, open_video_writer
from pgv.video.source import VideoWriter


def top_level_boxes(path):
    """The four-letter types of an ISO-BMFF file's top-level boxes, in file order."""
    kinds, pos, size = [], 0, path.stat().st_size
    with open(path, "rb") as fh:
        while pos + 8 <= size:
            fh.seek(pos)
            head = fh.read(16)
            box_size, kind = struct.unpack(">I4s", head[:8])
            if box_size == 1:
                (box_size,) = struct.unpack(">Q", head[8:16])
            kinds.append(kind.decode("ascii"))
            pos += box_size
    return kinds


def stream_of(path):
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = sum(1 for _ in container.decode(stream))
        return stream.codec_context.name, stream.codec_context.pix_fmt, stream.width, stream.height, frames


def frames(n, width, height):
    return [np.full((height, width, 3), (20 * i % 256, 100, 200), np.uint8) for i in range(n)]


def test_the_installed_pyav_has_an_h264_encoder():
    assert h264_encoder() in encode.H264_ENCODERS


def test_writes_h264_yuv420p_with_moov_before_mdat(tmp_path):
    path = tmp_path / "v.mp4"
    with H264Writer(path, 20.0, 160, 96) as writer:
        for image in frames(15, 160, 96):
            writer.write(image)
    assert writer.frames_written == 15
    assert stream_of(path) == ("h264", "yuv420p", 160, 96, 15)
    boxes = top_level_boxes(path)
    assert boxes.index("moov") < boxes.index("mdat")  # faststart
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]
    capture = cv2.VideoCapture(str(path))  # the decoder pgv reads videos with opens it too
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 15 and abs(capture.get(cv2.CAP_PROP_FPS) - 20.0) < 1e-6
    capture.release()


def test_odd_sides_are_padded_to_even(tmp_path):
    path = tmp_path / "odd.mp4"
    with H264Writer(path, 10.0, 101, 75) as writer:
        for image in frames(3, 101, 75):
            writer.write(image)
    assert stream_of(path) == ("h264", "yuv420p", 102, 76, 3)


def test_a_failed_block_leaves_nothing_and_wrong_frames_are_refused(tmp_path):
    with pytest.raises(RuntimeError, match="boom"), H264Writer(tmp_path / "v.mp4", 10.0, 64, 48) as writer:
        writer.write(frames(1, 64, 48)[0])
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with H264Writer(tmp_path / "w.mp4", 10.0, 64, 48) as writer, pytest.raises(ValueError, match=r"\(48, 64, 3\)"):
        writer.write(np.zeros((48, 66, 3), np.uint8))


def test_without_an_h264_encoder_the_overlay_falls_back_to_mp4v_and_says_why(tmp_path, monkeypatch):
    monkeypatch.setattr(encode, "h264_encoder", lambda: None)
    writer, warnings = open_video_writer(tmp_path / "overlay.mp4", 10.0, 64, 48)
    assert isinstance(writer, VideoWriter) and writer.codec == "mp4v"
    assert len(warnings) == 1 and "MPEG-4 Part 2 (mp4v)" in warnings[0] and "browsers" in warnings[0]
    with OverlayWriter(tmp_path / "overlay.mp4", 10.0, 64, 48) as overlay:
        overlay.write(np.zeros((48, 64, 3), np.uint8), mask_box=(0, 0, 64, 48), foa_xy=np.empty((0, 2)),
                      foa_ids=[], is_vertex=[], removed=[], hull_centre=(np.nan, np.nan), image_centre=(32, 24))
    assert overlay.codec == "mp4v" and overlay.warnings == warnings
    assert stream_of(tmp_path / "overlay.mp4")[0] == "mpeg4"


def test_the_overlay_of_an_analyzed_run_is_h264_and_named_in_the_manifest(tmp_path):
    import json

    from pgv.perceptibility.params import AnalysisParams
    from pgv.run import analyze_video

    video = tmp_path / "clip.mp4"
    with H264Writer(video, 10.0, 160, 120) as writer:  # a small textured clip: noise drifting right
        rng = np.random.default_rng(0)
        base = rng.integers(0, 255, (120, 400, 3), np.uint8)
        base = cv2.GaussianBlur(base, (0, 0), 3)
        for i in range(12):
            writer.write(np.ascontiguousarray(base[:, 2 * i : 2 * i + 160]))
    result = analyze_video(video, tmp_path / "run", AnalysisParams(), overlay=True)
    assert result.status == "complete"
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["outputs"]["overlay_codec"] == h264_encoder()
    assert not any("mp4v" in w for w in manifest["warnings"])
    codec, pix_fmt, _, _, n = stream_of(tmp_path / "run" / "overlay.mp4")
    assert (codec, pix_fmt, n) == ("h264", "yuv420p", result.frames)
