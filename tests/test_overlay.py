"""Annotated frames (draw_analysis) and the overlay video (OverlayWriter): marks where the data says, every frame."""

from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from run_fixture import FixtureSpec, build_run

from pgv.reports.annotate import CENTRE_BGR, REMOVED_BGR, VERTEX_BGR, draw_analysis, foa_colour_bgr
from pgv.reports.figures import frame_annotation, load_run
from pgv.reports.overlay import OverlayWriter, result_annotation

W, H = 200, 160
SQUARE = np.array([[60.0, 40.0], [140.0, 40.0], [140.0, 120.0], [60.0, 120.0], [100.0, 70.0]])
HULL_CENTRE = (100.0, 80.0)
IMAGE_CENTRE = ((W - 1) / 2, (H - 1) / 2)


def annotation(**overrides):
    kwargs = {
        "mask_box": (20.0, 10.0, 180.0, 150.0),
        "foa_xy": SQUARE,
        "foa_ids": [3, 4, 5, 6, 7],
        "is_vertex": [True, True, True, True, False],
        "removed": [False, False, False, True, False],
        "hull_centre": HULL_CENTRE,
        "image_centre": IMAGE_CENTRE,
    }
    return kwargs | overrides


def near(image, xy, colour, radius=9, tol=60):
    """How many pixels within ``radius`` of ``xy`` are within ``tol`` of ``colour`` (BGR) in every channel."""
    x, y = round(xy[0]), round(xy[1])
    window = image[y - radius : y + radius + 1, x - radius : x + radius + 1].astype(int)
    return int((np.abs(window - np.array(colour)) <= tol).all(axis=2).sum())


def decoded_frames(path):
    capture = cv2.VideoCapture(str(path))
    n = 0
    while capture.read()[0]:
        n += 1
    capture.release()
    return n


def test_vertices_are_blue_rings_and_the_hull_centre_red():
    frame = np.zeros((H, W, 3), np.uint8)
    out = draw_analysis(frame, **annotation())
    assert not frame.any()  # the input is not modified
    for xy in SQUARE[:3]:
        assert near(out, xy, VERTEX_BGR) > 10
    assert near(out, SQUARE[3], REMOVED_BGR) > 10
    assert near(out, SQUARE[4], VERTEX_BGR) == 0  # not a vertex: no ring
    assert near(out, HULL_CENTRE, CENTRE_BGR) > 10
    assert near(out, (100, 25), CENTRE_BGR) == 0


def test_foa_dots_have_their_id_colour():
    out = draw_analysis(np.zeros((H, W, 3), np.uint8), **annotation(removed=[False] * 5))
    for xy, foa_id in zip(SQUARE, [3, 4, 5, 6, 7], strict=True):
        x, y = round(xy[0]), round(xy[1])
        assert np.abs(out[y, x].astype(int) - foa_colour_bgr(foa_id)).max() <= 2


def test_degenerate_frames_draw_without_error():
    frame = np.zeros((H, W, 3), np.uint8)
    out = draw_analysis(
        frame, **annotation(foa_xy=np.empty((0, 2)), foa_ids=[], is_vertex=[], removed=[], hull_centre=(np.nan, np.nan))
    )
    assert near(out, HULL_CENTRE, CENTRE_BGR) == 0
    with pytest.raises(ValueError, match="one entry per FOA"):
        draw_analysis(frame, **annotation(foa_ids=[1, 2]))


def test_writer_writes_every_frame_atomically(tmp_path):
    path = tmp_path / "overlay.mp4"
    with OverlayWriter(path, 10.0, W, H) as overlay:
        for i in range(12):
            overlay.write(np.full((H, W, 3), 10 * i, np.uint8), **annotation(text_lines=(f"frame {i}",)))
            assert not path.exists()
    assert overlay.frames_written == 12
    assert decoded_frames(path) == 12
    assert [p.name for p in tmp_path.iterdir()] == ["overlay.mp4"]


def test_writer_leaves_nothing_when_the_run_fails(tmp_path):
    path = tmp_path / "overlay.mp4"
    with pytest.raises(RuntimeError, match="boom"), OverlayWriter(path, 10.0, W, H) as overlay:
        overlay.write(np.zeros((H, W, 3), np.uint8), **annotation())
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_writer_rejects_a_frame_of_the_wrong_size(tmp_path):
    with OverlayWriter(tmp_path / "o.mp4", 10.0, W, H) as overlay, pytest.raises(ValueError, match="200x160"):
        overlay.write(np.zeros((H + 2, W, 3), np.uint8), **annotation())


def test_result_annotation_writes_frame_time_and_perceptibility():
    result = SimpleNamespace(
        frame=41, time_s=4.1, segment=2, mask_box=(50, 40, 150, 120), xy=SQUARE, ids=np.arange(5),
        is_vertex=np.array([1, 1, 1, 1, 0], bool), removed=np.zeros(5, bool), hull_centre=np.array(HULL_CENTRE),
        overall=2.5e5, status="ok", error_px=np.array([0.5, 0.5]), yaw_rate=0.001,
    )  # fmt: skip
    kwargs = result_annotation(result, IMAGE_CENTRE, unit="px^2")
    assert kwargs["text_lines"][0].startswith("frame 41  t = 4.10 s")
    assert "omega = 2.5e+05 px^2" in kwargs["text_lines"][1]
    out = draw_analysis(np.zeros((H, W, 3), np.uint8), **kwargs)
    assert (out[:30, :120] == 255).any()  # white text top-left


def test_an_overlay_of_the_fixture_run_has_one_frame_per_analyzed_frame(tmp_path):
    run_dir = build_run(tmp_path / "run", spec=FixtureSpec(frames_per_segment=5))
    run = load_run(run_dir)
    capture = cv2.VideoCapture(run.manifest["input"]["path"])
    width, height = run.image_size
    with OverlayWriter(run_dir / "overlay.mp4", run.manifest["input"]["fps"], width, height) as overlay:
        for k, segment in run.segments.items():
            for frame in segment.overall["frame"]:
                ok, image = capture.read()
                assert ok
                overlay.write(image, **frame_annotation(run, k, int(frame)), text_lines=(f"frame {frame}",))
    capture.release()
    assert decoded_frames(run_dir / "overlay.mp4") == run.manifest["input"]["frames"] == 15
