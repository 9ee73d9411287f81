"""Motion perceptibility: the three cases of Section III, the rank rule, and fast vs naive updates (Eq. 4)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pgv.perceptibility.camera import Camera
from pgv.perceptibility.jacobian import interaction_matrix, task_dimension
from pgv.perceptibility.measure import (
    greedy_select,
    individual_from_jacobian,
    individual_perceptibility,
    leave_one_out,
    leave_one_out_from_jacobian,
    overall_from_jacobian,
    overall_perceptibility,
    perceptibility,
)

CAM = Camera(1280, 720, 640.0)
SKEWED = Camera(1280, 720, 700.0, 560.0, cx=600.0, cy=380.0)
DETERMINISTIC = settings(derandomize=True, max_examples=40, deadline=None, database=None)
TASK_NAMES = ("rot2", "yaw", "full6")


@st.composite
def dives(draw, max_points=9):
    """(points (n, 2) px, depths (n,) m) with duplicates and edge values allowed."""
    n = draw(st.integers(1, max_points))
    x = draw(arrays(float, n, elements=st.floats(0.0, 1279.0)))
    y = draw(arrays(float, n, elements=st.floats(0.0, 719.0)))
    depths = draw(arrays(float, n, elements=st.floats(0.5, 20.0)))
    return np.column_stack([x, y]), depths


def random_dive(n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform([0, 0], [1279, 719], size=(n, 2)), rng.uniform(0.5, 20.0, n)


def points_on_a_3d_line(n, camera=CAM):
    """Image points and depths of n points on one 3-D line: rotating about that line moves none of them."""
    t = np.linspace(-1.0, 1.0, n)[:, None]
    P = np.array([0.3, -0.2, 5.0]) + t * np.array([1.0, 0.5, 2.0])
    px = np.column_stack([camera.fx * P[:, 0] / P[:, 2] + camera.cx, camera.fy * P[:, 1] / P[:, 2] + camera.cy])
    return px, P[:, 2]


# --- ω itself ------------------------------------------------------------------------------------------------------


def test_single_point_rot2_is_f2_plus_u2_plus_v2():
    pts = np.array([[639.5, 359.5], [0.0, 0.0], [1279.0, 100.0], [-300.0, 2000.0]])
    u, v = CAM.to_centred(pts).T
    np.testing.assert_allclose(individual_perceptibility(pts, CAM), 640.0**2 + u**2 + v**2, rtol=1e-12)
    for p, expected in zip(pts, 640.0**2 + u**2 + v**2, strict=True):
        assert overall_perceptibility([p], CAM) == pytest.approx(expected, rel=1e-12)


def test_single_point_rot2_with_skewed_pixels_is_fx_fy_times_one_plus_x2_plus_y2():
    pts = np.array([[600.0, 380.0], [10.0, 700.0], [1200.0, 30.0]])
    x, y = SKEWED.to_normalized(pts).T
    np.testing.assert_allclose(individual_perceptibility(pts, SKEWED), 700.0 * 560.0 * (1 + x**2 + y**2), rtol=1e-12)


@pytest.mark.parametrize(("k", "m"), [(8, 3), (3, 8), (5, 5)], ids=["k>m", "k<m", "k=m"])
def test_omega_is_the_section_iii_formula_and_the_product_of_singular_values(k, m):
    J = np.random.default_rng(k * 10 + m).normal(size=(k, m))
    if k > m:
        formula = np.sqrt(np.linalg.det(J.T @ J))
    elif k < m:
        formula = np.sqrt(np.linalg.det(J @ J.T))
    else:
        formula = abs(np.linalg.det(J))
    assert perceptibility(J) == pytest.approx(formula, rel=1e-10)
    assert perceptibility(J) == pytest.approx(np.prod(np.linalg.svd(J, compute_uv=False)), rel=1e-12)
    # A global sign (the paper's Eq. 2 vs ViSP) and a transpose change nothing.
    assert perceptibility(-J) == perceptibility(J)
    assert perceptibility(J.T) == pytest.approx(perceptibility(J), rel=1e-12)


def test_overall_is_omega_of_the_stacked_interaction_matrix():
    pts, z = random_dive(7, seed=3)
    for task in TASK_NAMES:
        J = interaction_matrix(pts, CAM, task, z)
        assert overall_perceptibility(pts, CAM, task, z) == perceptibility(J)
        np.testing.assert_array_equal(
            individual_perceptibility(pts, CAM, task, z), [perceptibility(J[2 * i : 2 * i + 2]) for i in range(7)]
        )


@pytest.mark.parametrize(
    "J",
    [
        np.zeros((4, 2)),
        np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 6.0]]),  # k > m, rank 1
        np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]]),  # k < m, rank 1
        np.array([[1.0, 2.0], [0.5, 1.0]]),  # k = m, singular
        np.outer([0.1, 0.7, 1.3, 2.9], [3.0, 0.3]) @ np.array([[1.0, 0.2], [0.0, 1.0]]),  # rank 1 up to rounding
        np.zeros((0, 2)),  # no points
    ],
    ids=["zero", "tall", "wide", "square", "rounded", "empty"],
)
def test_rank_deficient_or_empty_J_gives_zero(J):
    assert perceptibility(J) == 0.0
    assert perceptibility(J + 1e-3 * np.eye(*J.shape)) > 0.0 or J.size == 0


def test_full6_of_points_on_a_3d_line_is_rank_deficient():
    pts, z = points_on_a_3d_line(5)
    assert overall_perceptibility(pts, CAM, "full6", z) == 0.0
    assert overall_perceptibility(pts, CAM, "rot2") > 0.0
    np.testing.assert_array_equal(leave_one_out(pts, CAM, task="full6", depths=z), np.zeros(5))


def test_bad_J_raises():
    with pytest.raises(ValueError, match="2-D"):
        perceptibility(np.ones(3))
    with pytest.raises(ValueError, match="finite"):
        perceptibility([[1.0, np.nan]])


# --- leave-one-out (Section IV-A steps 1-2) ------------------------------------------------------------------------


def test_naive_leave_one_out_is_the_definition():
    pts, z = random_dive(5, seed=11)
    for task in TASK_NAMES:
        J = interaction_matrix(pts, CAM, task, z)
        expected = [perceptibility(np.delete(J, [2 * j, 2 * j + 1], axis=0)) for j in (4, 0, 2)]
        np.testing.assert_array_equal(leave_one_out(pts, CAM, [4, 0, 2], task, z, method="naive"), expected)


@pytest.mark.parametrize("task", TASK_NAMES)
@pytest.mark.parametrize("n", range(1, 8))
def test_fast_leave_one_out_equals_naive_across_the_case_transitions(task, n):
    # full6: n = 1 (nothing left), 2 and 3 (k - 2 < m: Gram form), 4 (k - 2 = m), 5+ (k - 2 > m).
    pts, z = random_dive(n, seed=n)
    fast = leave_one_out(pts, CAM, task=task, depths=z, method="fast")
    naive = leave_one_out(pts, CAM, task=task, depths=z, method="naive")
    assert fast.shape == (n,)
    np.testing.assert_allclose(fast, naive, rtol=1e-9, atol=0)
    assert n > 1 or fast[0] == 0.0


@DETERMINISTIC
@given(dive=dives(), task=st.sampled_from(TASK_NAMES), camera=st.sampled_from([CAM, SKEWED]))
def test_fast_leave_one_out_equals_naive_property(dive, task, camera):
    pts, z = dive
    fast = leave_one_out(pts, camera, task=task, depths=z, method="fast")
    naive = leave_one_out(pts, camera, task=task, depths=z, method="naive")
    np.testing.assert_allclose(fast, naive, rtol=1e-9, atol=0)
    if 2 * len(pts) - 2 >= task_dimension(task):
        # Removing a point never increases ω while k - 2 >= m rows remain (design §3 note).
        assert np.all(fast <= overall_perceptibility(pts, camera, task, z) * (1 + 1e-12))


def test_fast_leave_one_out_falls_back_where_removal_makes_the_rest_singular():
    # Three points on a 3-D line plus one off it: without the fourth, full6's J is rank-deficient.
    line, z_line = points_on_a_3d_line(3)
    pts = np.vstack([line, [[100.0, 600.0]]])
    z = np.append(z_line, 3.0)
    fast = leave_one_out(pts, CAM, task="full6", depths=z)
    assert fast[3] == 0.0 and np.all(fast[:3] > 0.0)
    np.testing.assert_allclose(fast, leave_one_out(pts, CAM, task="full6", depths=z, method="naive"), rtol=1e-9)


def test_leave_one_out_can_exceed_the_overall_once_fewer_rows_than_m_remain():
    # full6 with 2 points: ω has 4 singular values and ω₋ⱼ 2. Two nearly coincident points add two tiny singular
    # values, so each alone has a higher ω than the pair (design §3's "removing never increases ω" needs k - 2 >= m).
    pts, z = np.array([[600.0, 300.0], [600.01, 300.0]]), np.array([10.0, 10.0])
    assert np.all(leave_one_out(pts, CAM, task="full6", depths=z) > overall_perceptibility(pts, CAM, "full6", z))


@DETERMINISTIC
@given(
    others=arrays(float, st.tuples(st.integers(0, 5), st.just(2)), elements=st.floats(-200.0, 1400.0)),
    angle=st.floats(0.0, 2 * np.pi),
    r0=st.floats(0.0, 300.0),
    gaps=st.tuples(st.floats(10.0, 300.0), st.floats(10.0, 300.0)),
)
def test_rot2_leave_one_out_falls_as_the_point_is_farther_from_the_centre(others, angle, r0, gaps):
    # Three probes on one ray from the centre: JⱼᵀJⱼ = f²I + (2r² + r⁴/f²) t tᵀ (t tangential) grows with r, so the
    # set without the farther probe keeps less (design §3 note: the literal rule removes inner vertices).
    radii = r0 + np.cumsum([0.0, *gaps])
    probes = CAM.to_pixels(radii[:, None] * [np.cos(angle), np.sin(angle)])
    pts = np.vstack([probes, others])
    without = leave_one_out(pts, CAM, indices=[0, 1, 2])
    assert without[0] > without[1] > without[2]


def test_leave_one_out_index_validation():
    pts, _ = random_dive(4, seed=0)
    assert leave_one_out(pts, CAM, indices=[]).shape == (0,)
    np.testing.assert_array_equal(leave_one_out(pts, CAM, indices=[3, 1]), leave_one_out(pts, CAM)[[3, 1]])
    for bad in ([4], [-1], [0.5], [[0, 1]]):
        with pytest.raises(ValueError, match="indices"):
            leave_one_out(pts, CAM, indices=bad)
    with pytest.raises(ValueError, match="method"):
        leave_one_out(pts, CAM, method="quick")
    assert leave_one_out(np.zeros((0, 2)), CAM).shape == (0,)
    # Any integer dtype is accepted, booleans are not.
    unsigned = np.array([3, 1], np.uint8)
    np.testing.assert_array_equal(leave_one_out(pts, CAM, indices=unsigned), leave_one_out(pts, CAM)[[3, 1]])
    with pytest.raises(ValueError, match="indices"):
        leave_one_out(pts, CAM, indices=[True, False])
    with pytest.raises(ValueError, match=r"indices must lie in \[0, 4\), got 7"):
        leave_one_out(pts, CAM, indices=np.array([1, 7, 2], np.uint16))


def assert_same_bits(actual, expected):
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape and actual.dtype == expected.dtype
    np.testing.assert_array_equal(np.ascontiguousarray(actual).view(np.uint64), expected.view(np.uint64))


@DETERMINISTIC
@given(
    dive=dives(max_points=12),
    task=st.sampled_from(TASK_NAMES),
    camera=st.sampled_from([CAM, SKEWED]),
    method=st.sampled_from(["fast", "naive"]),
)
def test_measures_from_one_jacobian_are_the_public_functions_bit_for_bit(dive, task, camera, method):
    # classify_vertices builds the interaction matrix once and takes all three measures from it.
    pts, z = dive
    J = interaction_matrix(pts, camera, task, z)
    assert_same_bits(individual_from_jacobian(J), individual_perceptibility(pts, camera, task, z))
    overall = overall_from_jacobian(J)
    assert isinstance(overall, float) and overall == overall_perceptibility(pts, camera, task, z)
    idx = np.arange(len(pts))[::-2]
    assert_same_bits(leave_one_out_from_jacobian(J, idx, method), leave_one_out(pts, camera, idx, task, z, method))
    assert_same_bits(leave_one_out_from_jacobian(J, method=method), leave_one_out(pts, camera, None, task, z, method))


def test_leave_one_out_from_jacobian_validates_indices_and_method():
    pts, z = random_dive(4, seed=0)
    J = interaction_matrix(pts, CAM, "full6", z)
    with pytest.raises(ValueError, match="indices"):
        leave_one_out_from_jacobian(J, [4])
    with pytest.raises(ValueError, match="method"):
        leave_one_out_from_jacobian(J, method="quick")


# --- greedy selection (Eq. 4) --------------------------------------------------------------------------------------


@DETERMINISTIC
@given(dive=dives(max_points=10), task=st.sampled_from(TASK_NAMES), fraction=st.floats(0.0, 1.0))
def test_fast_greedy_selection_equals_naive_property(dive, task, fraction):
    pts, z = dive
    k = round(fraction * len(pts))
    fast = greedy_select(pts, CAM, k, task, z, method="fast")
    naive = greedy_select(pts, CAM, k, task, z, method="naive")
    np.testing.assert_array_equal(fast, naive)
    assert len(set(fast.tolist())) == k


@pytest.mark.parametrize("task", TASK_NAMES)
def test_fast_greedy_selection_equals_naive_through_all_stack_sizes(task):
    # Selecting all 8 points passes every case of Eq. 4: k + 1 < m, = m and > m (full6 at 1-2, 3 and 4+ points).
    pts, z = random_dive(8, seed=5)
    fast = greedy_select(pts, CAM, 8, task, z)
    np.testing.assert_array_equal(fast, greedy_select(pts, CAM, 8, task, z, method="naive"))
    assert sorted(fast.tolist()) == list(range(8))


def test_greedy_maximizes_omega_at_every_step():
    pts, z = random_dive(9, seed=8)
    chosen = greedy_select(pts, CAM, 5, "full6", z)
    J = interaction_matrix(pts, CAM, "full6", z)
    for step in range(5):
        base = list(chosen[:step])
        values = [perceptibility(J[np.ravel([[2 * i, 2 * i + 1] for i in [*base, c]])]) for c in range(9)]
        best = max(v for c, v in enumerate(values) if c not in base)
        assert values[chosen[step]] == pytest.approx(best, rel=1e-12)


def test_greedy_starts_with_the_farthest_point_under_rot2_and_breaks_ties_by_lowest_index():
    # ω of one point is f² + r²: the first pick is the farthest from the centre; 1, 2 and 3 are equally far.
    offsets = np.array([[10.0, 0.0], [0.0, 300.0], [-300.0, 0.0], [0.0, -300.0], [100.0, 100.0]])
    pts = CAM.to_pixels(offsets)
    for method in ("fast", "naive"):
        assert greedy_select(pts, CAM, 1, method=method)[0] == 1
        assert greedy_select(pts[::-1], CAM, 1, method=method)[0] == 1


def test_greedy_on_identical_points_picks_in_index_order():
    pts = np.full((4, 2), 200.0)
    for task in TASK_NAMES:
        for method in ("fast", "naive"):
            np.testing.assert_array_equal(greedy_select(pts, CAM, 4, task, np.ones(4), method), [0, 1, 2, 3])


def test_greedy_k_validation():
    pts, _ = random_dive(3, seed=1)
    assert greedy_select(pts, CAM, 0).shape == (0,)
    for bad in (-1, 4, 1.5, True):
        with pytest.raises(ValueError, match="k must be"):
            greedy_select(pts, CAM, bad)
