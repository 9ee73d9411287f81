"""Camera: intrinsics, and the one conversion between pixel, centred and normalized coordinates (design §2)."""

import math

import numpy as np
import pytest

from pgv.perceptibility.camera import DEFAULT_HFOV_DEG, Camera


def test_default_principal_point_is_the_image_centre_between_pixel_centres():
    cam = Camera(1280, 720, 640.0)
    np.testing.assert_array_equal(cam.centre, [639.5, 359.5])
    np.testing.assert_array_equal(cam.K, [[640.0, 0.0, 639.5], [0.0, 640.0, 359.5], [0.0, 0.0, 1.0]])
    assert cam.fy == cam.fx == cam.f == 640.0


def test_from_hfov_gives_half_width_over_tan_half_angle():
    cam = Camera.from_hfov(1280, 720)
    assert DEFAULT_HFOV_DEG == 90.0
    assert cam.fx == pytest.approx(640.0)
    assert cam.hfov_deg == pytest.approx(90.0)
    assert Camera.from_hfov(1000, 500, 60.0).fx == pytest.approx(500.0 / math.tan(math.radians(30.0)))


def test_centred_and_pixel_coordinates_are_inverse_and_relative_to_the_principal_point():
    cam = Camera(640, 480, 500.0, 400.0, cx=300.0, cy=200.0)
    pts = np.array([[300.0, 200.0], [0.0, 0.0], [639.0, 479.0]])
    uv = cam.to_centred(pts)
    np.testing.assert_array_equal(uv, [[0.0, 0.0], [-300.0, -200.0], [339.0, 279.0]])
    np.testing.assert_array_equal(cam.to_pixels(uv), pts)
    np.testing.assert_allclose(cam.to_normalized(pts), uv / [500.0, 400.0])
    assert cam.f == pytest.approx(math.sqrt(500.0 * 400.0))


def test_angle_of_uses_each_axis_focal_length():
    cam = Camera(640, 480, 500.0, 400.0)
    np.testing.assert_allclose(cam.angle_of([500.0, -400.0]), [math.pi / 4, -math.pi / 4])


def test_contains_spans_pixel_edges_and_honours_the_margin():
    cam = Camera(10, 8, 5.0)
    pts = [[-0.5, -0.5], [9.5, 7.5], [-0.6, 3.0], [4.0, 7.6], [1.0, 1.0]]
    np.testing.assert_array_equal(cam.contains(pts), [True, True, False, False, True])
    np.testing.assert_array_equal(cam.contains(pts, margin=1.5), [False, False, False, False, True])


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((0, 10, 5.0), {}, "image size"),
        ((10.5, 10, 5.0), {}, "image size"),
        ((10, 10, 0.0), {}, "fx"),
        ((10, 10, float("nan")), {}, "fx"),
        ((10, 10, 5.0), {"fy": -1.0}, "fy"),
    ],
)
def test_bad_intrinsics_raise_naming_the_value(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        Camera(*args, **kwargs)


def test_bad_field_of_view_raises():
    with pytest.raises(ValueError, match="hfov_deg"):
        Camera.from_hfov(640, 480, 180.0)


def test_to_dict_round_trips():
    cam = Camera(640, 480, 500.0, 400.0, cx=300.0, cy=200.0)
    assert Camera(**cam.to_dict()) == cam
