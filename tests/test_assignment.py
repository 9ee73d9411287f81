"""The tracker's assignment (pgv.perceptibility.assignment): the same pairs and distances as SciPy's, ties included."""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment as scipy_assignment
from scipy.spatial.distance import cdist

from pgv.perceptibility import kernels
from pgv.perceptibility.assignment import euclidean_distances, linear_sum_assignment


@pytest.fixture(autouse=True, params=["compiled", "numpy"])
def implementation(request):
    """Every test runs with the compiled solver (where it was built) and with the numpy one."""
    if request.param == "compiled" and kernels.compiled is None:
        pytest.skip("no compiled loops in this installation")
    with kernels.using(request.param):
        yield request.param


def _matrices(seed: int, count: int):
    """Random cost matrices of the tracker's shapes: plain, small integers (many ties), gated as the tracker gates."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        n, m = int(rng.integers(1, 14)), int(rng.integers(1, 45))
        kind = k % 4
        if kind == 0:
            yield rng.random((n, m))
        elif kind == 1:
            yield rng.integers(0, 4, (n, m)).astype(float)
        elif kind == 2:
            cost = 3 * rng.random((n, m))
            yield np.where(cost <= 1.0, cost, 1e9)
        else:  # mostly gated, the few valid pairs all of one cost
            cost = np.full((n, m), 1e9)
            cost[rng.random((n, m)) < 0.2] = rng.random()
            yield cost


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_pairs_as_scipy(seed):
    for cost in _matrices(seed, 500):
        rows, cols = linear_sum_assignment(cost)
        expected_rows, expected_cols = scipy_assignment(cost)
        np.testing.assert_array_equal(rows, expected_rows)
        np.testing.assert_array_equal(cols, expected_cols)


def test_optimal_on_a_known_matrix():
    cost = np.array([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]])
    rows, cols = linear_sum_assignment(cost)
    assert rows.tolist() == [0, 1, 2]
    assert cols.tolist() == [1, 0, 2]
    assert cost[rows, cols].sum() == 5.0


def test_tall_matrix_assigns_every_column_rows_increasing():
    cost = np.array([[5.0, 1.0], [0.5, 9.0], [2.0, 2.0]])
    rows, cols = linear_sum_assignment(cost)
    assert rows.tolist() == [0, 1]
    assert cols.tolist() == [1, 0]


def test_constant_matrix_gives_the_identity():
    rows, cols = linear_sum_assignment(np.ones((4, 6)))
    assert rows.tolist() == cols.tolist() == [0, 1, 2, 3]


def test_empty_and_bad_input():
    rows, cols = linear_sum_assignment(np.empty((0, 3)))
    assert rows.size == cols.size == 0
    with pytest.raises(ValueError, match="NaN"):
        linear_sum_assignment(np.array([[np.nan, 1.0]]))
    with pytest.raises(ValueError, match="2-D"):
        linear_sum_assignment(np.ones(3))
    with pytest.raises(ValueError, match="infeasible"):
        linear_sum_assignment(np.array([[np.inf, np.inf], [1.0, 2.0]]))


def test_distances_bit_identical_to_cdist():
    rng = np.random.default_rng(5)
    for _ in range(300):
        n, m = int(rng.integers(1, 14)), int(rng.integers(1, 45))
        a = np.tanh(rng.normal(size=(n, 3)).astype(np.float32) * 3)
        b = np.tanh(rng.normal(size=(m, 3)).astype(np.float32) * 3)
        np.testing.assert_array_equal(euclidean_distances(a, b), cdist(a, b))
        p, q = 1000 * rng.random((n, 2)), 1000 * rng.random((m, 2))
        np.testing.assert_array_equal(euclidean_distances(p, q), cdist(p, q))
