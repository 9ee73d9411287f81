"""Interaction matrix: design §2's L (ViSP convention), the corrected Eq. 3, and agreement with a real pinhole."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pgv.perceptibility.camera import Camera
from pgv.perceptibility.jacobian import TASKS, VELOCITY_COMPONENTS, interaction_matrix, task_dimension

SQUARE = Camera(1280, 720, 640.0)
#: Non-square pixels and an off-centre principal point, so that fx/fy and cx/cy mix-ups show.
SKEWED = Camera(640, 480, 500.0, 450.0, cx=310.0, cy=250.0)


def project(points_cam, camera):
    """Pinhole projection of camera-frame points (N, 3), metres -> pixels (N, 2)."""
    X, Y, Z = np.asarray(points_cam).T
    return np.stack([camera.fx * X / Z + camera.cx, camera.fy * Y / Z + camera.cy], axis=-1)


def test_full6_is_specs_L_for_square_pixels():
    x, y, Z = 900.0, 100.0, 4.0
    u, v = SQUARE.to_centred([x, y])
    f = SQUARE.f
    expected = np.array(
        [
            [-f / Z, 0.0, u / Z, u * v / f, -(f * f + u * u) / f, v],
            [0.0, -f / Z, v / Z, (f * f + v * v) / f, -u * v / f, -u],
        ]
    )
    np.testing.assert_allclose(interaction_matrix([[x, y]], SQUARE, "full6", depths=[Z]), expected, rtol=1e-12)


def test_rotation_tasks_are_columns_of_full6_and_need_no_depth():
    rng = np.random.default_rng(1)
    pts = rng.uniform([0, 0], [640, 480], size=(5, 2))
    full = interaction_matrix(pts, SKEWED, "full6", depths=rng.uniform(1, 5, 5))
    for task in ("rot2", "yaw"):
        keep = [VELOCITY_COMPONENTS.index(c) for c in TASKS[task]]
        np.testing.assert_allclose(interaction_matrix(pts, SKEWED, task), full[:, keep], rtol=1e-15)
    assert TASKS["rot2"] == ("wx", "wy") and TASKS["yaw"] == ("wy",)
    assert [task_dimension(t) for t in ("rot2", "yaw", "full6")] == [2, 1, 6]


def test_rot2_determinant_closed_form_square_and_skewed_pixels():
    # Corrected Eq. 3: |det J_rot| = f² + u² + v², and fx·fy·(1 + x² + y²) in normalized coordinates.
    x, y = 1000.0, 50.0
    u, v = SQUARE.to_centred([x, y])
    assert abs(np.linalg.det(interaction_matrix([[x, y]], SQUARE))) == pytest.approx(640.0**2 + u * u + v * v)
    xn, yn = SKEWED.to_normalized([x, y])
    det = abs(np.linalg.det(interaction_matrix([[x, y]], SKEWED)))
    assert det == pytest.approx(500.0 * 450.0 * (1 + xn * xn + yn * yn), rel=1e-12)


def test_rows_interleave_points():
    pts = np.array([[10.0, 20.0], [300.0, 400.0], [600.0, 5.0]])
    stacked = interaction_matrix(pts, SKEWED, "full6", depths=[1.0, 2.0, 3.0])
    for i, (p, z) in enumerate(zip(pts, [1.0, 2.0, 3.0], strict=True)):
        single = interaction_matrix([p], SKEWED, "full6", depths=[z])
        np.testing.assert_array_equal(stacked[2 * i : 2 * i + 2], single)


@pytest.mark.parametrize("camera", [SQUARE, SKEWED], ids=["square", "skewed"])
def test_matches_finite_differences_of_the_projection_all_six_columns(camera):
    """Move the camera by a small twist (v, ω) in its own frame and compare the image motion with L·(v, ω)."""
    rng = np.random.default_rng(7)
    points_cam = np.column_stack([rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6), rng.uniform(1.5, 9.0, 6)])
    L = interaction_matrix(project(points_cam, camera), camera, "full6", depths=points_cam[:, 2])
    h = 1e-6
    twists = [*np.eye(6), rng.normal(size=6)]
    for twist in twists:
        v, w = twist[:3], twist[3:]

        def after(t, v=v, w=w):
            # Camera displaced by t·v and rotated by t·ω: scene points in the new frame are Rᵀ(P - t·v).
            R = Rotation.from_rotvec(t * w).as_matrix()
            return project((points_cam - t * v) @ R, camera)

        image_velocity = (after(h) - after(-h)) / (2 * h)
        np.testing.assert_allclose(L @ twist, image_velocity.reshape(-1), rtol=1e-6, atol=1e-5)


def test_empty_points_give_an_empty_matrix_with_the_task_columns():
    assert interaction_matrix([], SQUARE).shape == (0, 2)
    assert interaction_matrix(np.zeros((0, 2)), SQUARE, "full6", depths=[]).shape == (0, 6)


@pytest.mark.parametrize(
    ("points", "task", "depths", "match"),
    [
        ([[1.0, 2.0]], "pitch", None, "task must be one of"),
        ([[1.0, 2.0]], "full6", None, "needs depths"),
        ([[1.0, 2.0]], "full6", [0.0], "positive finite"),
        ([[1.0, 2.0]], "full6", [np.inf], "positive finite"),
        ([[1.0, 2.0]], "full6", [1.0, 2.0], r"shape \(1,\)"),
        ([[1.0, 2.0]], "rot2", [-1.0], "positive finite"),
        ([1.0, 2.0], "rot2", None, r"shape \(N, 2\)"),
        ([[1.0, np.nan]], "rot2", None, "finite"),
    ],
)
def test_bad_input_raises_naming_it(points, task, depths, match):
    with pytest.raises(ValueError, match=match):
        interaction_matrix(points, SQUARE, task, depths)


def reference_interaction_matrix(points_px, camera, task, depths=None):
    """The original construction: all six columns of L, then the task's columns (what the faster build must match)."""
    columns = TASKS[task]
    points = np.asarray(points_px, dtype=float).reshape(-1, 2)
    n = len(points)
    x, y = camera.to_normalized(points).T
    L = np.zeros((6, 2, n))
    xy = x * y
    L[3] = xy, 1.0 + y * y
    L[4] = -(1.0 + x * x), -xy
    L[5] = y, -x
    if depths is not None:
        inv_z = 1.0 / np.asarray(depths, dtype=float)
        L[0, 0] = L[1, 1] = -inv_z
        L[2] = x * inv_z, y * inv_z
    L *= np.array([[camera.fx], [camera.fy]])
    keep = [VELOCITY_COMPONENTS.index(c) for c in columns]
    return L[keep].transpose(2, 1, 0).reshape(2 * n, len(columns))


def assert_same_bits(actual, expected):
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape and actual.dtype == expected.dtype
    np.testing.assert_array_equal(np.ascontiguousarray(actual).view(np.uint64), expected.view(np.uint64))


@pytest.mark.parametrize("camera", [SQUARE, SKEWED], ids=["square", "skewed"])
@pytest.mark.parametrize("task", sorted(TASKS))
@pytest.mark.parametrize("n", [0, 1, 2, 5, 13])
def test_interaction_matrix_is_the_reference_construction_bit_for_bit(camera, task, n):
    rng = np.random.default_rng(n)
    pts = rng.uniform([0, 0], [camera.width - 1, camera.height - 1], size=(n, 2))
    if n:
        pts[0] = camera.centre  # x = y = 0: the signs of the zero entries (e.g. -x = -0.0) must match too
    depths = rng.uniform(0.5, 20.0, n)
    expected = reference_interaction_matrix(pts, camera, task, depths)
    assert_same_bits(interaction_matrix(pts, camera, task, depths), expected)
    if task != "full6":
        assert_same_bits(interaction_matrix(pts, camera, task), reference_interaction_matrix(pts, camera, task))
