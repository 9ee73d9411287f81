"""Pose -> homography agrees with direct pinhole projection; pixel <-> plane round trips; depth and footprint."""

import math

import numpy as np
import pytest

from pgv.perceptibility.camera import Camera
from pgv.synthetic import (
    CameraPose,
    Trajectory,
    TrajectoryParams,
    backproject_pixels,
    clip_plane_polygon,
    depth_at_centre,
    depth_at_pixels,
    pixel_footprint,
    plane_range_map,
    plane_to_image_homography,
    project_plane_points,
)

CAMERA = Camera.from_hfov(640, 360, 90.0)


def random_poses(rng, n):
    for _ in range(n):
        yield CameraPose(
            (rng.uniform(-1, 1), rng.uniform(-1, 1), -rng.uniform(1, 8)),
            yaw_deg=rng.uniform(-10, 10),
            pitch_deg=rng.uniform(-5, 5),
            roll_deg=rng.uniform(-5, 5),
        )


def pinhole(camera, pose, xy_m):
    """Direct projection: camera-frame point Rᵀ (P - C), then u = fx X/Z + cx, v = fy Y/Z + cy."""
    world = np.column_stack([xy_m, np.zeros(len(xy_m))])
    cam = (world - np.asarray(pose.position_m)) @ pose.rotation
    return np.column_stack(
        [camera.fx * cam[:, 0] / cam[:, 2] + camera.cx, camera.fy * cam[:, 1] / cam[:, 2] + camera.cy]
    ), cam[:, 2]


def test_homography_matches_direct_pinhole_projection_and_its_w_is_depth():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-2, 2, (50, 2))
    for pose in random_poses(rng, 20):
        H = plane_to_image_homography(CAMERA, pose)
        expected, depth = pinhole(CAMERA, pose, xy)
        np.testing.assert_allclose(project_plane_points(H, xy), expected, atol=1e-9)
        np.testing.assert_allclose((np.column_stack([xy, np.ones(len(xy))]) @ H.T)[:, 2], depth, rtol=1e-12)
        np.testing.assert_allclose(depth_at_pixels(H, expected), depth, rtol=1e-9)


def test_project_backproject_round_trip():
    rng = np.random.default_rng(1)
    xy_m = rng.uniform(-3, 3, (100, 2))
    pixels = rng.uniform([0, 0], [639, 359], (100, 2))
    for pose in random_poses(rng, 20):
        H = plane_to_image_homography(CAMERA, pose)
        np.testing.assert_allclose(backproject_pixels(H, project_plane_points(H, xy_m)), xy_m, atol=1e-9)
        np.testing.assert_allclose(project_plane_points(H, backproject_pixels(H, pixels)), pixels, atol=1e-7)


def test_depth_at_centre_is_the_optical_axis_hit():
    assert depth_at_centre(plane_to_image_homography(CAMERA, CameraPose((0.3, -0.2, -5.0))), CAMERA) == pytest.approx(
        5.0
    )
    pose = CameraPose((0.0, 0.0, -4.0), yaw_deg=20.0, pitch_deg=10.0, roll_deg=30.0)
    axis = pose.rotation[:, 2]  # roll does not move the optical axis
    assert depth_at_centre(plane_to_image_homography(CAMERA, pose), CAMERA) == pytest.approx(4.0 / axis[2])
    assert axis[2] == pytest.approx(math.cos(math.radians(20)) * math.cos(math.radians(10)))


def test_sign_conventions_yaw_right_pitch_up():
    """Turning right moves the scene left in the image; pitching up moves it down."""
    centre = np.zeros((1, 2))
    right = project_plane_points(plane_to_image_homography(CAMERA, CameraPose((0, 0, -5), yaw_deg=5.0)), centre)
    up = project_plane_points(plane_to_image_homography(CAMERA, CameraPose((0, 0, -5), pitch_deg=5.0)), centre)
    assert right[0, 0] < CAMERA.cx and right[0, 1] == pytest.approx(CAMERA.cy)
    assert up[0, 1] > CAMERA.cy and up[0, 0] == pytest.approx(CAMERA.cx)
    assert right[0, 0] == pytest.approx(CAMERA.cx - CAMERA.fx * math.tan(math.radians(5.0)))


def test_points_behind_the_camera_and_rays_missing_the_plane_are_nan():
    H = plane_to_image_homography(CAMERA, CameraPose((0, 0, -1), yaw_deg=80.0))
    assert np.isnan(project_plane_points(H, [[-20.0, 0.0]])).all()  # far left: behind the turned camera
    assert np.isnan(backproject_pixels(H, [[639.0, 180.0]])).all()  # right edge looks along the reef, past it


def test_footprint_and_range_of_a_fronto_parallel_view():
    H = plane_to_image_homography(CAMERA, CameraPose((0, 0, -2.0)))
    assert pixel_footprint(H, [[CAMERA.cx, CAMERA.cy], [0.0, 0.0]]) == pytest.approx([2.0 / CAMERA.fx] * 2)
    ranges = plane_range_map(H, CAMERA)
    assert ranges.shape == (360, 640)
    u, v = (0 - CAMERA.cx) / CAMERA.fx, (0 - CAMERA.cy) / CAMERA.fy
    assert ranges[0, 0] == pytest.approx(2.0 * math.sqrt(1 + u * u + v * v), rel=1e-6)
    assert ranges.min() == pytest.approx(2.0 * math.sqrt(1 + (0.5 / 320) ** 2 * 2), rel=1e-6)


def test_clip_plane_polygon():
    H = plane_to_image_homography(CAMERA, CameraPose((0, 0, -4.0)))
    small = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    np.testing.assert_allclose(clip_plane_polygon(H, small, 640, 360), project_plane_points(H, small))
    huge = 100 * small
    clipped = clip_plane_polygon(H, huge, 640, 360)
    x, y = clipped[:, 0], clipped[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
    assert area == pytest.approx(640 * 360)
    assert clip_plane_polygon(H, small + 10.0, 640, 360).shape == (0, 2)
    # A polygon reaching behind a camera turned along the reef is cut at the near limit, not folded over.
    H_turned = plane_to_image_homography(CAMERA, CameraPose((0, 0, -1), yaw_deg=80.0))
    visible = clip_plane_polygon(H_turned, huge, 640, 360)
    assert (
        np.all(np.isfinite(visible)) and np.all(visible[:, 0] >= -0.5 - 1e-9) and np.all(visible[:, 0] <= 639.5 + 1e-9)
    )


def test_bad_inputs_name_the_bad_value():
    with pytest.raises(ValueError, match="position_m"):
        CameraPose((0.0, math.nan, -1.0))
    with pytest.raises(ValueError, match="xy_m"):
        project_plane_points(np.eye(3), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="start_distance_m"):
        TrajectoryParams(start_distance_m=0.5, end_distance_m=1.0)


def test_trajectory_approaches_along_the_normal_with_bounded_sway():
    params = TrajectoryParams(duration_s=10.0, start_distance_m=8.0, end_distance_m=1.0, sway_deg=3.0)
    trajectory = Trajectory(params, np.random.default_rng(0))
    times = np.linspace(0, 10, 201)
    poses = [trajectory.pose_at(t) for t in times]
    distances = np.array([-p.position_m[2] for p in poses])
    assert distances[0] == pytest.approx(8.0) and distances[-1] == pytest.approx(1.0)
    assert np.all(np.diff(distances) < 0)
    yaw = np.array([p.yaw_deg for p in poses])
    assert np.abs(yaw).max() <= 3.0 and np.abs(yaw).max() > 0.5 and np.abs(np.diff(yaw)).max() < 0.2
    assert np.abs([p.pitch_deg for p in poses]).max() <= params.pitch_deg
    assert np.abs([p.position_m[1] for p in poses]).max() <= params.heave_m
    steered = trajectory.pose_at(4.0, yaw_offset_deg=10.0)
    assert steered.yaw_deg == pytest.approx(trajectory.pose_at(4.0).yaw_deg + 10.0)
    assert steered.position_m == trajectory.pose_at(4.0).position_m
