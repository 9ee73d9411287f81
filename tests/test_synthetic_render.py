"""Rendered frames agree with their truth: texture points land where H puts them, the target grows and stands
out, the water makes distance blue-green, and the same seed gives the same frames."""

import itertools
import math

import cv2
import numpy as np
import pytest

from pgv.synthetic import (
    CameraPose,
    ClipmapTexture,
    DiveRenderer,
    DiveSimulator,
    ReefScene,
    SceneParams,
    SensorParams,
    SimulationParams,
    SnowParams,
    TrajectoryParams,
    WaterParams,
    backproject_pixels,
    project_plane_points,
)
from pgv.synthetic.scene import ALBEDO_LUT

#: Everything between the reef and the pixels that is not geometry switched off.
CLEAN = {
    "water": WaterParams(
        turbidity=0.0, absorption_rgb_per_m=(0.0, 0.0, 0.0), caustic_strength=0.0, flicker_strength=0.0
    ),
    "snow": SnowParams(density_per_m3=0.0),
    "sensor": SensorParams(read_noise=0.0, shot_noise=0.0, vignetting=0.0, auto_exposure=0.0),
}
SMALL = SimulationParams(seed=5, width=320, height=180, fps=10.0, trajectory=TrajectoryParams(duration_s=12.0))


@pytest.fixture(scope="module")
def simulator():
    return DiveSimulator(SMALL)


def dot_texture(dots_m, colours, *, size=512, texel_m=0.0025, levels=5, radius_m=0.03):
    """A clipmap of coloured discs on a grey floor, drawn at every level with sub-texel precision."""
    images = []
    for k in range(levels):
        t = texel_m * 2**k
        image = np.full((size, size, 3), 90, np.uint8)
        for (x, y), colour in zip(dots_m, colours, strict=True):
            j, i = x / t + size / 2 - 0.5, y / t + size / 2 - 0.5
            if max(abs(x), abs(y)) + radius_m < size * t / 2:
                cv2.circle(image, (round(j * 16), round(i * 16)), round(radius_m / t * 16), colour, -1, cv2.LINE_AA, 4)
        images.append(image)
    return ClipmapTexture(tuple(images), texel_m)


def test_texture_points_land_on_their_colour_where_H_projects_them(simulator):
    rng = np.random.default_rng(3)
    dots = np.array([(x, y) for x in np.arange(-1.5, 1.6, 0.3) for y in np.arange(-0.9, 1.0, 0.3)])
    dots += rng.uniform(-0.05, 0.05, dots.shape)
    colours = [(40, 40, 230) if i % 2 else (230, 60, 40) for i in range(len(dots))]  # BGR: red, blue
    scene = ReefScene(dot_texture(dots, colours), np.zeros((3, 2)), SMALL.scene)
    renderer = DiveRenderer(scene, simulator.camera, **CLEAN)
    pose = CameraPose((0.1, -0.05, -2.0), yaw_deg=4.0, pitch_deg=-2.0, roll_deg=3.0)
    frame = renderer.render(pose, 1.0)
    H = renderer.homography(pose)
    expected = project_plane_points(H, dots)

    # Each disc's centroid in the frame is within a fraction of a pixel of its projection.
    chroma = np.abs(frame[..., 2].astype(int) - frame[..., 0].astype(int))
    _, _, _, centroids = cv2.connectedComponentsWithStats((chroma > 60).astype(np.uint8))
    inside = simulator.camera.contains(expected, margin=4.0)
    assert inside.sum() > 40
    for p in expected[inside]:
        assert np.linalg.norm(centroids[1:] - p, axis=1).min() < 0.3
    # ... and the pixel under each projection has the disc's colour.
    for p, colour in zip(expected[inside], np.array(colours)[inside], strict=True):
        b, _, r = frame[round(p[1]), round(p[0])].astype(int)
        assert (r > b + 100) if colour[2] > colour[0] else (b > r + 100)


def test_reef_frame_is_aligned_with_its_homography(simulator):
    """Sample the texture independently (back-project every pixel, bilinear lookup): it matches the frame best at
    zero shift, so the rendering and H agree to well under a pixel."""
    renderer = DiveRenderer(simulator.scene, simulator.camera, **CLEAN)
    pose = CameraPose((0.0, 0.02, -1.6), yaw_deg=3.0, pitch_deg=1.0, roll_deg=-2.0)
    frame = renderer.render(pose, 0.0)
    H = renderer.homography(pose)
    cam = simulator.camera
    texture = simulator.scene.texture
    level = math.floor(texture.level_of_detail(H, cam.width, cam.height))
    y, x = np.mgrid[0 : cam.height, 0 : cam.width]
    xy = backproject_pixels(H, np.column_stack([x.ravel(), y.ravel()]))
    expected = ALBEDO_LUT[0][np.round(texture.sample(level, xy)).astype(int)][:, 1].reshape(cam.height, cam.width)
    green = frame[..., 1].astype(float)
    m = 4

    def corr(dy, dx):
        a = green[m + dy : cam.height - m + dy, m + dx : cam.width - m + dx].ravel()
        b = expected[m:-m, m:-m].ravel()
        return np.corrcoef(a, b)[0, 1]

    scores = {(dy, dx): corr(dy, dx) for dy in (-2, -1, 0, 1, 2) for dx in (-2, -1, 0, 1, 2)}
    assert max(scores, key=scores.get) == (0, 0)
    assert scores[(0, 0)] > 0.9


def polygon_area(polygon):
    if len(polygon) < 3:
        return 0.0
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))


def test_target_region_grows_as_the_camera_closes_in(simulator):
    times = np.arange(0.0, 12.0, 0.5)
    truths = [simulator.truth(i, simulator.trajectory.pose_at(t)) for i, t in enumerate(times)]
    areas = np.array([polygon_area(t.target_polygon_px) for t in truths])
    depths = np.array([t.depth_at_centre_m for t in truths])
    image = simulator.camera.width * simulator.camera.height
    planned = np.array([simulator.trajectory.distance_at(t) for t in times])
    np.testing.assert_allclose(depths, planned, rtol=0.01)  # sway and pitch tilt the axis by a few degrees
    assert np.all(np.diff(areas) >= 0)
    assert areas[0] < 0.05 * image and areas[-1] > 0.6 * image
    # The target stays in view, around the image centre.
    assert all(simulator.camera.contains([truth.H[:2, 2] / truth.H[2, 2]])[0] for truth in truths)


def test_same_seed_same_frames_and_truth_other_seed_other_reef(simulator):
    again = DiveSimulator(SMALL)
    for ours, theirs, _ in zip(simulator.frames(), again.frames(), range(3), strict=False):
        np.testing.assert_array_equal(ours.image, theirs.image)
        np.testing.assert_array_equal(ours.truth.H, theirs.truth.H)
        np.testing.assert_array_equal(ours.truth.target_polygon_px, theirs.truth.target_polygon_px)
    other = DiveSimulator(SimulationParams(seed=6, width=320, height=180, fps=10.0))
    assert not np.array_equal(next(other.frames()).image, next(simulator.frames()).image)


def test_render_is_a_pure_function_of_pose_and_time(simulator):
    pose_a, pose_b = simulator.trajectory.pose_at(3.0), simulator.trajectory.pose_at(7.0)
    first = simulator.renderer.render(pose_a, 3.0)
    simulator.renderer.render(pose_b, 7.0)
    np.testing.assert_array_equal(simulator.renderer.render(pose_a, 3.0), first)


def test_distance_turns_the_reef_blue_green_and_hazy(simulator):
    frames = [simulator.renderer.render(CameraPose((0, 0, -d)), 0.0).reshape(-1, 3).astype(float) for d in (8, 1)]
    far, close = (f.mean(axis=0) for f in frames)  # BGR
    assert far[0] / far[2] > 1.5 * close[0] / close[2]  # bluer relative to red
    assert far[1] / far[2] > close[1] / close[2]  # and greener
    assert frames[0].std(axis=0).mean() < frames[1].std(axis=0).mean()  # less contrast: haze


def test_target_stands_out_in_warm_colour(simulator):
    cam = simulator.camera
    for distance in (4.5, 2.5):
        pose = CameraPose((0, 0, -distance))
        frame = simulator.renderer.render(pose, 0.0).astype(float)
        truth = simulator.truth(0, pose)
        mask = np.zeros((cam.height, cam.width), np.uint8)
        cv2.fillPoly(mask, [np.round(truth.target_polygon_px).astype(np.int32)], 1)
        warmth = frame[..., 2] - frame[..., 0]  # red minus blue
        assert warmth[mask == 1].mean() > warmth[mask == 0].mean() + 10


def test_clipmap_levels_agree_with_each_other(simulator):
    levels = simulator.scene.texture.levels
    n = levels[0].shape[0]
    for fine, coarse in itertools.pairwise(levels):
        reduced = cv2.LUT(cv2.resize(fine, (n // 2, n // 2), interpolation=cv2.INTER_AREA), ALBEDO_LUT)
        centre = cv2.LUT(coarse[n // 4 : 3 * n // 4, n // 4 : 3 * n // 4], ALBEDO_LUT)
        assert np.abs(reduced - centre).mean() < 0.06


def test_close_ups_keep_their_detail(simulator):
    """The texture is as sharp at 1 m as at 4 m: no blurred magnification of a coarse texture."""
    renderer = DiveRenderer(simulator.scene, simulator.camera, **CLEAN)

    def sharpness(distance):
        gray = cv2.cvtColor(renderer.render(CameraPose((0, 0, -distance)), 0.0), cv2.COLOR_BGR2GRAY)
        return np.abs(cv2.Laplacian(gray.astype(float), cv2.CV_64F)).mean()

    assert sharpness(1.0) > 0.7 * sharpness(4.0)


def test_marine_snow_adds_specks_not_a_veil(simulator):
    pose = CameraPose((0, 0, -2.0))
    water = WaterParams(caustic_strength=0.0, flicker_strength=0.0)
    renderers = [
        DiveRenderer(simulator.scene, simulator.camera, water=water, snow=snow, sensor=CLEAN["sensor"])
        for snow in (CLEAN["snow"], SnowParams())
    ]
    clear, snowy = (r.render(pose, 0.0).astype(float) for r in renderers)
    difference = np.abs(snowy - clear).max(axis=2)
    changed = difference > 20
    assert 0.0005 < changed.mean() < 0.2  # specks, not a veil
    assert np.median(difference) < 2


def test_bad_parameters_name_the_value():
    with pytest.raises(ValueError, match="width"):
        SimulationParams(width=321)
    with pytest.raises(ValueError, match="turbidity"):
        WaterParams(turbidity=-1.0)
    with pytest.raises(ValueError, match="level_size_px"):
        SceneParams(level_size_px=100)
    with pytest.raises(ValueError, match="no frames"):
        SimulationParams(fps=10.0, trajectory=TrajectoryParams(duration_s=0.01))
