"""``pgv simulate`` writes a decodable video and a truth entry per decoded frame, deterministically; bad options
are one line on stderr with exit 2."""

import numpy as np
import pytest
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.errors import InputError
from pgv.synthetic.truth import read_truth, truth_path_for
from pgv.video.source import VideoSource

runner = CliRunner()
ARGS = ["simulate", "--seed", "3", "--duration", "1", "--fps", "10", "--size", "320x180", "--quiet"]


@pytest.fixture(scope="module")
def dives(tmp_path_factory):
    """The same small dive simulated twice into two folders."""
    out = []
    for name in ("a", "b"):
        video = tmp_path_factory.mktemp(name) / "dive.mp4"
        result = runner.invoke(app, [*ARGS, "--out", str(video)])
        assert result.exit_code == 0, result.output
        out.append(video)
    return out


def decoded(video):
    return list(VideoSource(video))


def test_writes_a_video_and_one_truth_entry_per_decoded_frame(dives):
    video = dives[0]
    source = VideoSource(video)
    assert (source.width, source.height, source.fps) == (320, 180, 10.0)
    frames = decoded(video)
    truth = read_truth(truth_path_for(video))
    assert len(frames) == len(truth) == 10
    assert [f.index for f in frames] == truth.frame.tolist()
    np.testing.assert_allclose([f.time_s for f in frames], truth.time_s, atol=1e-6)
    assert truth.video == "dive.mp4" and truth.seed == 3
    assert (truth.camera.width, truth.camera.height) == (320, 180) and truth.hfov_deg == pytest.approx(90.0)
    assert truth.H.shape == (10, 3, 3) and truth.position_m.shape == (10, 3)
    assert truth.depth_at_centre_m[0] == pytest.approx(8.0, abs=0.05)
    assert all(len(p) >= 3 for p in truth.target_polygon_px)
    centre = truth.project(0, [[0.0, 0.0]])[0]
    np.testing.assert_allclose(truth.backproject(0, [centre])[0], [0.0, 0.0], atol=1e-9)


def test_same_seed_gives_the_same_truth_and_frames(dives):
    first, second = dives
    assert truth_path_for(first).read_bytes() == truth_path_for(second).read_bytes()
    for a, b in zip(decoded(first), decoded(second), strict=True):
        np.testing.assert_array_equal(a.image, b.image)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--size", "321x180"], "width"),
        (["--size", "big"], "--size"),
        (["--duration", "0"], "duration_s"),
        (["--start-distance", "0.5", "--end-distance", "1"], "start_distance_m"),
        (["--turbidity", "-1"], "turbidity"),
        (["--fps", "abc"], "fps"),
    ],
)
def test_bad_options_are_one_line_usage_errors(tmp_path, options, message):
    result = runner.invoke(app, ["simulate", "--out", str(tmp_path / "d.mp4"), *options])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pgv: ") and message in lines[0]
    assert not list(tmp_path.iterdir())


def test_output_must_be_an_mp4(tmp_path):
    result = runner.invoke(app, ["simulate", "--out", str(tmp_path / "d.avi")])
    assert result.exit_code == 2 and ".mp4" in result.stderr


def test_unwritable_output_is_one_line_input_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = runner.invoke(app, [*ARGS, "--duration", "0.2", "--out", str(blocker / "d.mp4")])
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pgv: error:")


def test_video_source_start_end_and_stride(dives):
    frames = list(VideoSource(dives[0], start=2, end=9, stride=3))
    assert [f.index for f in frames] == [2, 5, 8]
    np.testing.assert_allclose([f.time_s for f in frames], [0.2, 0.5, 0.8], atol=1e-6)
    source = VideoSource(dives[0], stride=4)
    assert source.expected_frames == len(list(source)) == 3
    assert source.frames_decoded == 10 and source.decode_failures == 0 and source.warnings() == []


@pytest.mark.parametrize("kind", ["missing", "directory", "empty", "text"])
def test_video_source_rejects_what_is_not_a_video_in_one_sentence(tmp_path, kind):
    path = tmp_path / "clip.mp4"
    if kind == "directory":
        path.mkdir()
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("this is not a video\n")
    with pytest.raises(InputError) as info:
        VideoSource(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
