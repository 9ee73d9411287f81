"""Closed-loop dives: the vehicle integrates the commanded yaw rate and its yaw drift, a target to the right makes
the servo turn right and shrinks the offset, under a drift the open loop loses the target while the closed loop keeps
it centred, the truth holds the flown poses, and ``pgv simulate --closed-loop`` records them."""

import itertools
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.evaluation.centring import centring_summary
from pgv.evaluation.labels import target_offsets
from pgv.perceptibility.mask import MaskSchedule
from pgv.perceptibility.params import AnalysisParams, ServoParams
from pgv.perceptibility.pipeline import Analyzer
from pgv.perceptibility.servo import YawServo, matched_motion_rate, salient_centre, servo_error
from pgv.synthetic import DiveSimulator, SimulationParams, TrajectoryParams
from pgv.synthetic.closed_loop import (
    CLOSED_LOOP_AIM,
    VehicleParams,
    YawVehicle,
    fly_closed_loop,
    open_loop_truths,
    open_loop_yaw,
    yaw_disturbance,
)
from pgv.synthetic.truth import read_truth, truth_path_for
from pgv.video.source import VideoSource

runner = CliRunner()
SMALL = SimulationParams(seed=2, width=320, height=180, fps=10.0, trajectory=TrajectoryParams(duration_s=4.0))
#: A vehicle in still water that starts 10° left of the target, so the target is right of the image centre.
HEADING_ERROR = VehicleParams(initial_yaw_deg=-10.0).still
#: A vehicle on the scripted heading that a current turns right by 5°/s (20° over the 4 s dive, 3× the 32 px bound
#: at f = 160 px), with the default slowly varying part.
DRIFTING = VehicleParams(drift_deg_s=5.0)
#: Gains for f = 160 px: a loop time constant 1 / (f·kp) of 0.6 s, short enough for a 4 s dive.
FAST = AnalysisParams(servo=ServoParams(yaw_kp=0.01, yaw_kd=0.0))


@pytest.fixture(scope="module")
def small_dive():
    """The SMALL dive's simulator, made once (its reef takes about a second to generate): it renders the same pixels
    and truth for the same pose and time whatever was rendered before, so the tests can share it."""
    return DiveSimulator(SMALL)


def reference_step(vehicle, command, dt, steps=1000):
    """Reference: classical Runge–Kutta on ``(yaw, rate)`` over one step; returns (turned degrees, rate)."""
    limit = math.radians(vehicle.params.max_yaw_rate_deg_s)
    c = min(max(command, -limit), limit)
    tau = vehicle.params.yaw_time_constant_s
    state, h = np.array([0.0, vehicle.rate_rad_s]), dt / steps

    def derivative(s):
        return np.array([s[1], (c - s[1]) / tau])

    for _ in range(steps):
        k1 = derivative(state)
        k2 = derivative(state + h / 2 * k1)
        k3 = derivative(state + h / 2 * k2)
        k4 = derivative(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return math.degrees(state[0]), state[1]


def test_vehicle_follows_the_command_with_its_lag_exactly():
    vehicle = YawVehicle(VehicleParams(yaw_time_constant_s=0.3, max_yaw_rate_deg_s=45.0, initial_yaw_deg=2.0))
    vehicle.rate_rad_s = -0.1
    turned, rate = reference_step(vehicle, 0.4, 0.05)
    vehicle.step(0.4, 0.05)
    assert vehicle.yaw_deg == pytest.approx(2.0 + turned, abs=1e-9)
    assert vehicle.rate_rad_s == pytest.approx(rate, abs=1e-9)
    for _ in range(200):  # 10 s = 33 time constants
        vehicle.step(0.4, 0.05)
    assert vehicle.rate_rad_s == pytest.approx(0.4, rel=1e-9)


def test_vehicle_without_lag_integrates_the_saturated_command():
    vehicle = YawVehicle(VehicleParams(yaw_time_constant_s=0.0, max_yaw_rate_deg_s=10.0))
    vehicle.step(math.radians(4.0), 0.5)
    assert vehicle.yaw_deg == pytest.approx(2.0)
    vehicle.step(-1.0, 0.5)  # -57 deg/s, clipped to -10
    assert vehicle.yaw_deg == pytest.approx(-3.0)
    assert vehicle.rate_rad_s == pytest.approx(-math.radians(10.0))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"yaw_time_constant_s": -1.0}, "yaw_time_constant_s"), ({"max_yaw_rate_deg_s": 0.0}, "max_yaw_rate"),
     ({"initial_yaw_deg": math.nan}, "initial_yaw_deg"), ({"drift_deg_s": math.inf}, "drift_deg_s"),
     ({"drift_noise_deg_s": -0.1}, "drift_noise_deg_s"), ({"drift_tau_s": 0.0}, "drift_tau_s")],
)
def test_bad_vehicle_parameters_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        VehicleParams(**kwargs)


def test_bad_steps_are_refused():
    vehicle = YawVehicle(VehicleParams())
    with pytest.raises(ValueError, match="dt"):
        vehicle.step(0.1, 0.0)
    with pytest.raises(ValueError, match="command"):
        vehicle.step(math.nan, 0.1)
    with pytest.raises(ValueError, match="disturbance"):
        vehicle.step(0.1, 0.1, math.nan)


def test_the_disturbance_adds_to_the_yaw_rate():
    vehicle = YawVehicle(VehicleParams(yaw_time_constant_s=0.0))
    vehicle.step(math.radians(4.0), 0.5, disturbance_deg_s=-1.0)
    assert vehicle.yaw_deg == pytest.approx(1.5)
    assert vehicle.rate_rad_s == pytest.approx(math.radians(4.0))  # the thrusters' rate, without the drift


def test_the_disturbance_is_a_drift_plus_a_stationary_ou_process_fixed_by_the_seed():
    params = VehicleParams(drift_deg_s=1.0, drift_noise_deg_s=0.5, drift_tau_s=3.0)
    d = yaw_disturbance(params, 7, 200_000, 0.05)
    np.testing.assert_array_equal(d, yaw_disturbance(params, 7, 200_000, 0.05))
    assert not np.array_equal(d[:100], yaw_disturbance(params, 8, 100, 0.05))
    noise = d - 1.0
    assert noise.mean() == pytest.approx(0.0, abs=0.05)
    assert noise.std() == pytest.approx(0.5, rel=0.05)
    lag = round(3.0 / 0.05)  # one correlation time: correlation exp(-1)
    assert np.corrcoef(noise[:-lag], noise[lag:])[0, 1] == pytest.approx(math.exp(-1.0), abs=0.05)
    np.testing.assert_array_equal(yaw_disturbance(params.still, 7, 50, 0.05), np.zeros(50))
    assert yaw_disturbance(params, 7, 0, 0.05).shape == (0,)
    with pytest.raises(ValueError, match="steps"):
        yaw_disturbance(params, 7, -1, 0.05)


def test_a_target_to_the_right_makes_the_servo_turn_right_and_the_offset_shrink(small_dive):
    """The sign chain: target right -> positive error -> positive yaw rate -> positive yaw -> target moves left."""
    simulator = small_dive
    cam = simulator.camera
    vehicle = YawVehicle(HEADING_ERROR)
    servo = YawServo(kp=0.01)
    offsets = []
    for k in range(30):
        pose = simulator.trajectory.pose_at(k / SMALL.fps, yaw_offset_deg=vehicle.yaw_deg)
        offset = target_offsets([simulator.truth(k, pose).target_polygon_px], cam)[0]
        offsets.append(offset[0])
        command = servo.step(servo_error(cam.to_pixels(offset), cam).px[0], 1.0 / SMALL.fps)
        if k == 0:
            assert offset[0] > 10.0 and command > 0.0
        vehicle.step(command, 1.0 / SMALL.fps)
    assert vehicle.yaw_deg > HEADING_ERROR.initial_yaw_deg
    assert abs(offsets[-1]) < 0.2 * offsets[0]


@pytest.fixture(scope="module")
def flight(small_dive):
    simulator = small_dive
    return simulator, list(fly_closed_loop(simulator, FAST, HEADING_ERROR))


def test_the_pipeline_steers_towards_the_target_and_beats_the_open_loop(flight):
    simulator, frames = flight
    assert len(frames) == SMALL.frame_count
    assert frames[0].result.yaw_rate > 0.0  # the target starts to the right
    assert frames[10].turned_yaw_deg > HEADING_ERROR.initial_yaw_deg + 3.0
    closed = centring_summary([f.frame.truth.target_polygon_px for f in frames], simulator.camera)
    held = open_loop_truths(simulator, HEADING_ERROR)
    open_loop = centring_summary([t.target_polygon_px for t in held], simulator.camera)
    assert closed.in_view == 1.0
    assert closed.median_abs_dx_px < 0.5 * open_loop.median_abs_dx_px


def test_the_truth_of_a_closed_loop_frame_is_the_truth_of_the_flown_pose(flight):
    simulator, frames = flight
    for k, f in enumerate(frames[::7]):
        index = 7 * k
        sway_only = simulator.trajectory.pose_at(index / SMALL.fps)
        pose = f.frame.truth.pose
        assert pose.yaw_deg == pytest.approx(sway_only.yaw_deg + f.turned_yaw_deg)
        assert pose.position_m == sway_only.position_m
        np.testing.assert_allclose(f.frame.truth.H, simulator.renderer.homography(pose))
        np.testing.assert_array_equal(f.frame.image, simulator.renderer.render(pose, index / SMALL.fps))


def test_open_loop_truths_are_those_of_the_open_loop_dive(small_dive):
    simulator = small_dive
    for expected, got in zip(simulator.frames(), open_loop_truths(simulator), strict=True):
        np.testing.assert_array_equal(expected.truth.H, got.H)
    still = open_loop_truths(simulator, VehicleParams().still)  # no heading error, no drift
    for expected, got in zip(simulator.frames(), still, strict=True):
        np.testing.assert_array_equal(expected.truth.H, got.H)


def test_without_visual_feedback_the_heading_error_accumulates(small_dive):
    simulator = small_dive
    turned = open_loop_yaw(simulator, DRIFTING)
    dt = 1.0 / SMALL.fps
    expected = np.concatenate([[0.0], np.cumsum(yaw_disturbance(DRIFTING, SMALL.seed, SMALL.frame_count, dt))[:-1]])
    np.testing.assert_allclose(turned, expected * dt, atol=1e-9)
    assert turned[-1] == pytest.approx(5.0 * 3.9, abs=4.0)  # the drift over 39 steps, give or take the noise
    np.testing.assert_array_equal(open_loop_yaw(simulator, DRIFTING.still), np.zeros(SMALL.frame_count))


@pytest.fixture(scope="module")
def drifting_flight(small_dive):
    simulator = small_dive
    return simulator, list(fly_closed_loop(simulator, FAST, DRIFTING))


def test_under_a_drift_the_closed_loop_keeps_the_target_centred_and_the_open_loop_loses_it(drifting_flight):
    simulator, frames = drifting_flight
    closed = centring_summary([f.frame.truth.target_polygon_px for f in frames], simulator.camera)
    open_loop = centring_summary([t.target_polygon_px for t in open_loop_truths(simulator, DRIFTING)],
                                 simulator.camera)
    assert open_loop.within_horizontal <= 0.6  # the open loop drifts off
    assert closed.in_view == 1.0
    assert closed.within_horizontal >= open_loop.within_horizontal + 0.2
    assert closed.p90_abs_dx_px < 0.7 * open_loop.p90_abs_dx_px
    # the same disturbance as the open loop, and the servo turning against it (to the left, once it has settled)
    dt = 1.0 / SMALL.fps
    np.testing.assert_array_equal([f.disturbance_deg_s for f in frames],
                                  yaw_disturbance(DRIFTING, SMALL.seed, SMALL.frame_count, dt))
    assert np.median([f.yaw_rate_rad_s for f in frames[10:]]) < 0.0


def square(cx, cy, half=5.0):
    return np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half], [cx - half, cy + half]])


def test_centring_summary_counts_horizontal_and_euclidean_offsets():
    cam = SMALL.camera  # 320 wide: 10% is 32 px; principal point (159.5, 89.5)
    polygons = [square(159.5 + 10, 89.5), square(159.5 + 30, 89.5 + 20), square(159.5 - 40, 89.5), np.empty((0, 2))]
    s = centring_summary(polygons, cam)
    assert s.tolerance_px == pytest.approx(32.0)
    assert (s.frames, s.in_view) == (4, 0.75)
    assert s.within_horizontal == pytest.approx(0.5)  # 10 and 30 px; 40 px and out of view are not
    assert s.within_distance == pytest.approx(0.25)  # hypot(30, 20) = 36 px
    assert s.median_abs_dx_px == pytest.approx(30.0)
    never = centring_summary([np.empty((0, 2))], cam)
    assert never.within_horizontal == 0.0 and math.isnan(never.median_abs_dx_px)
    with pytest.raises(ValueError, match="at least one frame"):
        centring_summary([], cam)
    with pytest.raises(ValueError, match="fraction"):
        centring_summary(polygons, cam, fraction=0.0)


CLI = ["simulate", "--seed", "2", "--duration", "1", "--fps", "10", "--size", "320x180", "--quiet"]


def test_simulate_closed_loop_writes_the_flown_dive_and_compares_it_with_the_open_loop(tmp_path):
    video = tmp_path / "dive.mp4"
    result = runner.invoke(app, [*CLI, "--closed-loop", "--initial-yaw", "-10", "--kp", "0.01", "--drift", "0",
                                 "--drift-noise", "0", "--json", "--out", str(video)])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["closed_loop"] is True and set(summary["centring"]) == {"closed_loop", "open_loop"}
    truth = read_truth(truth_path_for(video))
    assert len(list(VideoSource(video))) == len(truth) == 10
    loop = truth.parameters["closed_loop"]
    assert loop["vehicle"]["initial_yaw_deg"] == -10.0 and loop["analysis"]["servo"]["yaw_kp"] == 0.01
    assert loop["analysis"]["servo"]["aim"] == CLOSED_LOOP_AIM == "salient"
    assert (loop["vehicle"]["drift_deg_s"], loop["vehicle"]["drift_noise_deg_s"]) == (0.0, 0.0)
    simulator = DiveSimulator(SimulationParams(seed=2, width=320, height=180, fps=10.0,
                                               trajectory=TrajectoryParams(duration_s=1.0)))
    sway = np.array([simulator.trajectory.pose_at(t).yaw_deg for t in truth.time_s])
    turned = truth.yaw_deg - sway
    assert turned[0] == pytest.approx(-10.0) and np.all(np.diff(turned) > 0)  # turning right, towards the target
    expected = centring_summary(list(truth.target_polygon_px), truth.camera)
    assert summary["centring"]["closed_loop"]["within_horizontal"] == expected.within_horizontal


@pytest.mark.parametrize("option", ["--kp", "--aim", "--drift", "--drift-noise", "--drift-tau"])
def test_closed_loop_options_need_closed_loop(tmp_path, option):
    result = runner.invoke(app, [*CLI, option, "0.5", "--out", str(tmp_path / "d.mp4")])
    assert result.exit_code == 2 and "--closed-loop" in result.stderr and option in result.stderr
    assert not list(tmp_path.iterdir())


def test_the_drift_options_reach_the_vehicle_and_the_open_loop_comparison(tmp_path):
    video = tmp_path / "dive.mp4"
    result = runner.invoke(app, [*CLI, "--closed-loop", "--drift", "-8", "--drift-noise", "0.2", "--drift-tau", "2",
                                 "--json", "--out", str(video)])
    assert result.exit_code == 0, result.output
    vehicle = read_truth(truth_path_for(video)).parameters["closed_loop"]["vehicle"]
    assert (vehicle["drift_deg_s"], vehicle["drift_noise_deg_s"], vehicle["drift_tau_s"]) == (-8.0, 0.2, 2.0)
    simulator = DiveSimulator(SimulationParams(seed=2, width=320, height=180, fps=10.0,
                                               trajectory=TrajectoryParams(duration_s=1.0)))
    drifting = VehicleParams(drift_deg_s=-8.0, drift_noise_deg_s=0.2, drift_tau_s=2.0)
    expected = centring_summary([t.target_polygon_px for t in open_loop_truths(simulator, drifting)],
                                simulator.camera)
    assert json.loads(result.stdout)["centring"]["open_loop"]["median_abs_dx_px"] == pytest.approx(
        expected.median_abs_dx_px)
    bad = runner.invoke(app, [*CLI, "--closed-loop", "--drift-tau", "0", "--out", str(tmp_path / "e.mp4")])
    assert bad.exit_code == 2 and "drift_tau_s" in bad.stderr


def test_the_closed_loop_table_script_loads():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "closed_loop_table.py"
    done = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, check=False)
    assert done.returncode == 0 and "--seeds" in done.stdout, done.stderr


def analyzed(simulator, params, frames=3):
    """Analyze the first ``frames`` frames of the SMALL dive (``simulator``); returns (prepared frames, results)."""
    analyzer = Analyzer(simulator.camera, params, MaskSchedule(SMALL.frame_count, SMALL.fps, params.mask))
    prepared, results = [], []
    for k, f in zip(range(frames), simulator.frames(), strict=False):
        p = analyzer.attend(analyzer.prepare(f.image, k))
        prepared.append(p)
        results.append(analyzer.process(None, k, k / SMALL.fps, prepared=p))
    return simulator, prepared, results


def test_a_salient_aim_servos_on_the_centroid_of_the_frames_salient_superpixels(small_dive):
    params = AnalysisParams.from_options(aim="salient", kp=0.01, kd=0.001)
    simulator, prepared, results = analyzed(small_dive, params)
    for p, r in zip(prepared, results, strict=True):
        c = p.candidates
        np.testing.assert_allclose(r.hull_centre, salient_centre(c.xy, c.saliency, c.area, 0.5))
        np.testing.assert_allclose(r.error_px, simulator.camera.to_centred(r.hull_centre))
    dt = 1.0 / SMALL.fps
    expected = 0.01 * results[1].error_px[0] + 0.001 * (results[1].error_px[0] - results[0].error_px[0]) / dt
    assert results[1].yaw_rate == pytest.approx(expected)


def test_a_foa_derivative_is_the_mean_image_velocity_of_the_matched_foas(small_dive):
    params = AnalysisParams.from_options(derivative="foas", kp=0.01, kd=0.001)
    _, _, results = analyzed(small_dive, params)
    assert results[0].yaw_rate == pytest.approx(0.01 * results[0].error_px[0])  # no previous frame
    dt = 1.0 / SMALL.fps
    for before, now in itertools.pairwise(results):
        rate = matched_motion_rate(before.ids, before.xy, now.ids, now.xy, dt)
        assert rate is not None
        assert now.yaw_rate == pytest.approx(0.01 * now.error_px[0] + 0.001 * rate[0])
