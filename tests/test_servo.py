"""PD servo on the hull-centre error (design §7): the law, and a sign that turns the camera towards the target."""

import math

import numpy as np
import pytest

from pgv.perceptibility.camera import Camera
from pgv.perceptibility.jacobian import interaction_matrix
from pgv.perceptibility.servo import PDServo, PitchServo, YawServo, servo_error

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
