"""PD servo on the hull-centre error (design §7): the law, and a sign that turns the camera towards the target."""

import math

import numpy as np
import pytest

from pgv.perceptibility.camera import Camera
from pgv.perceptibility.jacobian import interaction_matrix
from pgv.perceptibility.params import AnalysisParams, ServoParams
from pgv.perceptibility.servo import (
    PDServo,
    PitchServo,
    YawServo,
    matched_motion_rate,
    salient_centre,
    servo_error,
)

CAM = Camera(1280, 720, 640.0, 600.0, cx=630.0, cy=350.0)


def image_motion(point_px, rates, dt):
    """Where a point moves in the image when the camera turns at ``rates = (ωx, ωy)`` rad/s for ``dt`` s."""
    return point_px + interaction_matrix([point_px], CAM, "rot2") @ np.asarray(rates) * dt


def test_servo_error_is_offset_from_the_principal_point_in_pixels_and_radians():
    error = servo_error([1270.0, 950.0], CAM)
    np.testing.assert_array_equal(error.px, [640.0, 600.0])
    np.testing.assert_allclose(error.rad, [math.atan(640.0 / 640.0), math.atan(600.0 / 600.0)])
    assert np.all(np.isnan(servo_error([np.nan, np.nan], CAM).px))
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        servo_error([1.0, 2.0, 3.0], CAM)


@pytest.mark.parametrize("ex", [250.0, -250.0, 3.0])
def test_yaw_turns_towards_a_hull_centre_off_to_one_side(ex):
    target = CAM.to_pixels([ex, -40.0])
    rate = YawServo(kp=0.002, kd=0.0005).step(servo_error(target, CAM).px[0], dt=0.1)
    assert np.sign(rate) == np.sign(ex)  # right of centre -> positive yaw rate (turn right)
    moved = image_motion(target, [0.0, rate], dt=0.1)
    assert abs(CAM.to_centred(moved)[0]) < abs(ex)


@pytest.mark.parametrize("ey", [200.0, -200.0])
def test_pitch_turns_towards_a_hull_centre_above_or_below(ey):
    target = CAM.to_pixels([30.0, ey])
    rate = PitchServo(kp=0.002).step(servo_error(target, CAM).px[1], dt=0.1)
    assert np.sign(rate) == -np.sign(ey)  # below centre (ey > 0) -> negative ωx (turn down)
    moved = image_motion(target, [rate, 0.0], dt=0.1)
    assert abs(CAM.to_centred(moved)[1]) < abs(ey)


def test_closed_loop_yaw_and_pitch_centre_the_target():
    point = CAM.to_pixels([400.0, -250.0])
    yaw, pitch = YawServo(kp=0.004, kd=0.0002), PitchServo(kp=0.004, kd=0.0002)
    for _ in range(200):
        ex, ey = servo_error(point, CAM).px
        point = image_motion(point, [pitch.step(ey, 0.05), yaw.step(ex, 0.05)], dt=0.05)
    assert np.all(np.abs(CAM.to_centred(point)) < 1.0)


def test_pd_law_derivative_is_zero_on_the_first_step_and_after_reset():
    servo = PDServo(kp=2.0, kd=0.5)
    assert servo.step(10.0, dt=0.1) == pytest.approx(20.0)
    assert servo.step(12.0, dt=0.1) == pytest.approx(2.0 * 12.0 + 0.5 * 2.0 / 0.1)
    servo.reset()
    assert servo.step(4.0, dt=0.1) == pytest.approx(8.0)
    pitch = PitchServo(2.0, 0.5)
    assert [pitch.step(10.0, 0.1), pitch.step(12.0, 0.1)] == pytest.approx([-20.0, -34.0])
    assert (servo.kp, servo.kd) == (2.0, 0.5)
    assert repr(YawServo(kp=1.0)) == "YawServo(kp=1.0, kd=0.0)"


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_dt_must_be_positive(dt):
    with pytest.raises(ValueError, match="dt must be"):
        YawServo(kp=1.0).step(1.0, dt)


def test_non_finite_error_raises():
    with pytest.raises(ValueError, match="error_px must be finite"):
        YawServo(kp=1.0).step(math.nan, 0.1)


@pytest.mark.parametrize(
    ("kp", "kd", "name"),
    [(math.nan, 0.0, "kp"), (-1.0, 0.0, "kp"), (1.0, math.inf, "kd"), (True, 0.0, "kp"), (1.0, "0.1", "kd")],
)
def test_gains_must_be_finite_and_non_negative(kp, kd, name):
    with pytest.raises(ValueError, match=f"{name} must be"):
        YawServo(kp=kp, kd=kd)


def test_a_measured_rate_replaces_the_difference_but_the_error_is_still_remembered():
    servo = PDServo(kp=2.0, kd=0.5)
    assert servo.step(10.0, dt=0.1, rate_px_s=30.0) == pytest.approx(2.0 * 10.0 + 0.5 * 30.0)  # even on step 1
    assert servo.step(12.0, dt=0.1, rate_px_s=-4.0) == pytest.approx(24.0 - 2.0)
    assert servo.step(13.0, dt=0.1) == pytest.approx(26.0 + 0.5 * 1.0 / 0.1)  # differences from the 12 px step
    assert PitchServo(2.0, 0.5).step(10.0, 0.1, rate_px_s=30.0) == pytest.approx(-35.0)
    with pytest.raises(ValueError, match="rate_px_s must be finite"):
        servo.step(1.0, 0.1, rate_px_s=math.nan)


def test_matched_motion_rate_is_the_mean_displacement_of_the_foas_in_both_frames():
    previous_xy = np.array([[100.0, 50.0], [200.0, 80.0], [300.0, 90.0], [10.0, 10.0]])
    shift = np.array([3.0, -2.0])
    jitter = np.array([[0.5, 0.0], [-0.5, 1.0], [0.0, -1.0]])  # zero mean
    # FOA 4 is lost, FOA 9 is new (far away, it would move a hull centre by tens of pixels) and the order changes
    ids = np.array([3, 9, 1, 2])
    xy = np.vstack([previous_xy[2] + shift + jitter[2], [600.0, 300.0], previous_xy[0] + shift + jitter[0],
                    previous_xy[1] + shift + jitter[1]])
    rate = matched_motion_rate([1, 2, 3, 4], previous_xy, ids, xy, dt=0.05)
    np.testing.assert_allclose(rate, shift / 0.05)
    assert matched_motion_rate([1, 2], previous_xy[:2], [7, 8], xy[:2], dt=0.05) is None
    with_nan = matched_motion_rate([1, 2], [[0.0, 0.0], [np.nan, 0.0]], [1, 2], [[1.0, 2.0], [5.0, 5.0]], dt=0.5)
    np.testing.assert_allclose(with_nan, [2.0, 4.0])
    with pytest.raises(ValueError, match="dt must be"):
        matched_motion_rate([1], [[0.0, 0.0]], [1], [[1.0, 1.0]], dt=0.0)
    with pytest.raises(ValueError, match="shape"):
        matched_motion_rate([1, 2], [[0.0, 0.0]], [1], [[1.0, 1.0]], dt=0.1)


def test_salient_centre_is_the_saliency_and_area_weighted_centroid_of_the_salient_superpixels():
    xy = np.array([[100.0, 100.0], [200.0, 100.0], [150.0, 300.0], [600.0, 50.0]])
    saliency = np.array([1.0, 0.8, 0.5, 0.2])
    area = np.array([100.0, 50.0, 200.0, 1000.0])
    # fraction 0.5: the first three count (0.2 < 0.5), weights 100, 40, 100
    expected = (100.0 * xy[0] + 40.0 * xy[1] + 100.0 * xy[2]) / 240.0
    np.testing.assert_allclose(salient_centre(xy, saliency, area, 0.5), expected)
    np.testing.assert_allclose(salient_centre(xy, saliency, area, 0.9), xy[0])  # only the most salient
    everything = (saliency * area) @ xy / (saliency * area).sum()
    np.testing.assert_allclose(salient_centre(xy, saliency, area, 0.0), everything)
    assert np.all(np.isnan(salient_centre(np.empty((0, 2)), [], [], 0.5)))
    assert np.all(np.isnan(salient_centre(xy, np.zeros(4), area, 0.5)))  # a flat frame: nothing is salient
    with pytest.raises(ValueError, match="fraction"):
        salient_centre(xy, saliency, area, 1.5)
    with pytest.raises(ValueError, match="shape"):
        salient_centre(xy, saliency[:3], area, 0.5)


def test_servo_params_aim_and_derivative_options():
    assert (ServoParams().aim, ServoParams().derivative) == ("hull", "hull")  # the paper's, pgv analyze's default
    servo = AnalysisParams.from_options(aim="salient", derivative="foas").servo
    assert (servo.aim, servo.derivative, servo.aim_saliency) == ("salient", "foas", 0.5)
    with pytest.raises(ValueError, match="aim must be one of"):
        ServoParams(aim="target")
    with pytest.raises(ValueError, match="derivative must be one of"):
        ServoParams(derivative="kalman")
    with pytest.raises(ValueError, match="aim_saliency"):
        ServoParams(aim_saliency=-0.1)
