"""Mask schedule (design §6): segments, scales, boxes."""

import pytest

from pgv.perceptibility.mask import MaskSchedule, mask_box
from pgv.perceptibility.params import MaskParams, parse_boundaries, parse_scales


def test_default_three_equal_segments_with_paper_scales():
    s = MaskSchedule(300, 30.0, MaskParams())
    assert [(g.first_frame, g.last_frame) for g in s.segments] == [(0, 99), (100, 199), (200, 299)]
    assert [g.scale_start for g in s.segments] == pytest.approx([1 / 3, 1 / 2, 1.0])
    assert s.segment_of(0).index == 1 and s.segment_of(150).index == 2 and s.segment_of(299).index == 3
    assert s.scale_at(250) == 1.0


def test_uneven_split_covers_every_frame_once():
    s = MaskSchedule(10, 30.0, MaskParams())
    covered = [f for g in s.segments for f in range(g.first_frame, g.last_frame + 1)]
    assert covered == list(range(10))


def test_explicit_boundaries_in_seconds():
    p = MaskParams(boundaries=(0.0, 2.0, 5.0), boundaries_in_seconds=True)
    s = MaskSchedule(300, 20.0, p)
    assert [g.first_frame for g in s.segments] == [0, 40, 100]


def test_boundary_past_the_end_is_an_error():
    with pytest.raises(ValueError, match="past the end"):
        MaskSchedule(50, 20.0, MaskParams(boundaries=(0, 20, 60)))


def test_linear_growth_goes_from_first_to_last_scale():
    s = MaskSchedule(101, 25.0, MaskParams(growth="linear"))
    assert s.scale_at(0) == pytest.approx(1 / 3)
    assert s.scale_at(100) == pytest.approx(1.0)
    assert s.scale_at(50) == pytest.approx((1 / 3 + 1) / 2)
    scales = [s.scale_at(f) for f in range(101)]
    assert scales == sorted(scales)


@pytest.mark.parametrize(("w", "h", "scale"), [(640, 360, 1 / 3), (640, 360, 0.5), (1280, 720, 1.0), (17, 9, 0.5)])
def test_mask_box_is_centred_and_scaled(w, h, scale):
    x0, y0, x1, y1 = mask_box(w, h, scale)
    assert abs((x1 - x0) - scale * w) <= 1 and abs((y1 - y0) - scale * h) <= 1
    assert abs((x0 + x1 - 1) / 2 - (w - 1) / 2) <= 0.5 and abs((y0 + y1 - 1) / 2 - (h - 1) / 2) <= 0.5
    assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h


def test_full_scale_is_the_whole_image():
    assert mask_box(640, 360, 1.0) == (0, 0, 640, 360)


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5])
def test_bad_scale_is_rejected(bad):
    with pytest.raises(ValueError, match="mask scale"):
        MaskParams(scales=(bad, 1.0, 1.0))


def test_parsers():
    assert parse_scales("1/3, 1/2, 1") == pytest.approx((1 / 3, 0.5, 1.0))
    assert parse_boundaries("0,80,160") == ((0.0, 80.0, 160.0), False)
    assert parse_boundaries("0s,4.5s,8s") == ((0.0, 4.5, 8.0), True)
    with pytest.raises(ValueError, match="mix"):
        parse_boundaries("0,4s")
    with pytest.raises(ValueError, match="mask scale"):
        parse_scales("a,b")


def test_boundaries_are_video_frames_mapped_through_start_and_stride():
    # analyzed video frames 10, 12, 14, ...: video frame 30 is position 10, video frame 51 -> first at/after: 21
    s = MaskSchedule(40, 25.0, MaskParams(boundaries=(0, 30, 51)), start=10, stride=2)
    assert [g.first_frame for g in s.segments] == [0, 10, 21]


def test_a_box_centred_on_a_point_keeps_its_size_and_stays_inside_the_image():
    from pgv.perceptibility.mask import mask_box

    assert mask_box(300, 150, 1 / 3, (150, 75)) == mask_box(300, 150, 1 / 3)
    assert mask_box(300, 150, 1 / 3, (200.2, 60.2)) == (151, 36, 251, 86)
    assert mask_box(300, 150, 1 / 3, (5.0, 149.0)) == (0, 100, 100, 150)  # clamped to the image
    assert mask_box(300, 150, 1 / 3, (float("nan"), 3.0)) == mask_box(300, 150, 1 / 3)
    assert mask_box(300, 150, 1.0, (10.0, 10.0)) == (0, 0, 300, 150)
