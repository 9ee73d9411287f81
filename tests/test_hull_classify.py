"""Convex hull (Section IV-A step 1) against brute force, and vertex classification (Section IV-A steps 2-5)."""

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial import ConvexHull

from pgv.perceptibility import hull, kernels
from pgv.perceptibility.camera import Camera
from pgv.perceptibility.classify import (
    EQUAL_RTOL,
    RULES,
    STATUS_DEGENERATE_HULL,
    STATUS_OK,
    STATUS_TIED,
    STATUS_TOO_FEW_FOAS,
    STATUSES,
    classify_vertices,
)
from pgv.perceptibility.hull import COLLINEAR_RTOL, hull_centre, hull_vertices, hull_vertices_and_centre
from pgv.perceptibility.measure import individual_perceptibility, leave_one_out, overall_perceptibility

CAM = Camera(1280, 720, 640.0)


@pytest.fixture(autouse=True, params=["compiled", "numpy"])
def implementation(request):
    """Every test runs with the compiled hull and rot2 pass (where they were built) and with the Python chain and
    the numpy SVDs."""
    if request.param == "compiled" and kernels.compiled is None:
        pytest.skip("no compiled loops in this installation")
    with kernels.using(request.param):
        yield request.param


DETERMINISTIC = settings(derandomize=True, max_examples=60, deadline=None, database=None)

#: Small integer grids: many duplicates and collinear triples, and exact arithmetic for the brute force.
grid_points = arrays(int, st.tuples(st.integers(0, 10), st.just(2)), elements=st.integers(0, 6))


def cross(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def on_segment(p, a, b):
    within = min(a[0], b[0]) <= p[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= p[1] <= max(a[1], b[1])
    return cross(a, b, p) == 0 and within


def in_triangle(p, a, b, c):
    if cross(a, b, c) == 0:
        return on_segment(p, a, b) or on_segment(p, b, c) or on_segment(p, a, c)
    signs = [cross(a, b, p), cross(b, c, p), cross(c, a, p)]
    return min(signs) >= 0 or max(signs) <= 0


def brute_force_vertices(points):
    """A distinct point (the first of its duplicates) is a vertex iff it is not in the hull of the other ones."""
    pts = [tuple(p) for p in np.asarray(points).tolist()]
    firsts = [i for i, p in enumerate(pts) if p not in pts[:i]]
    if len(firsts) < 3 or all(cross(pts[firsts[0]], pts[firsts[1]], pts[i]) == 0 for i in firsts):
        return set()
    vertices = set()
    for i in firsts:
        others = [pts[j] for j in firsts if j != i]
        inside = any(on_segment(pts[i], a, b) for a, b in itertools.combinations(others, 2)) or any(
            in_triangle(pts[i], a, b, c) for a, b, c in itertools.combinations(others, 3)
        )
        if not inside:
            vertices.add(i)
    return vertices


def signed_area(polygon):
    x, y = np.asarray(polygon, dtype=float).T
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


# --- hull ----------------------------------------------------------------------------------------------------------


@DETERMINISTIC
@given(points=grid_points)
def test_hull_vertices_match_brute_force(points):
    vertices = hull_vertices(points)
    assert vertices.dtype.kind == "i"
    assert set(vertices.tolist()) == brute_force_vertices(points)
    assert len(set(vertices.tolist())) == len(vertices)
    if len(vertices):
        # Counter-clockwise as seen on the image (y down): negative area in raw (x, y), every turn strict.
        polygon = points[vertices]
        assert signed_area(polygon) < 0
        turns = [cross(polygon[i - 2], polygon[i - 1], polygon[i]) for i in range(len(polygon))]
        assert all(t < 0 for t in turns)
        assert tuple(polygon[0]) == min(map(tuple, polygon.tolist()))


def test_hull_matches_qhull_on_points_in_general_position():
    pts = np.random.default_rng(2).uniform(0, 1000, size=(300, 2))
    assert set(hull_vertices(pts).tolist()) == set(ConvexHull(pts).vertices.tolist())


@pytest.mark.parametrize(
    "points",
    [
        np.zeros((0, 2)),
        [[5.0, 5.0]],
        [[5.0, 5.0], [9.0, 1.0]],
        [[3.0, 3.0]] * 4,
        [[0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [1.0, 1.0]],
        [[0.0, 0.0], [2.0, 2.0], [1.0, 1.0], [3.0, 3.0]],
        # Collinear only up to rounding: a slanted line sampled in floating point.
        np.array([0.1, 0.2]) + np.linspace(0.0, 7.3, 9)[:, None] * np.array([0.7, 0.3]) / 3.0,
    ],
    ids=["none", "one", "two", "identical", "two-distinct", "collinear", "rounded-collinear"],
)
def test_degenerate_hulls_have_no_vertices_and_centre_on_the_mean(points):
    assert hull_vertices(points).shape == (0,)
    if len(points):
        np.testing.assert_allclose(hull_centre(points), np.mean(points, axis=0))
    else:
        assert np.all(np.isnan(hull_centre(points)))


def test_edge_points_and_duplicated_corners():
    square = [[0, 0], [4, 0], [4, 4], [0, 4]]
    pts = np.array([*square, [2, 0], [4, 2], [2, 2], [0, 0], [4, 4]], dtype=float)
    np.testing.assert_array_equal(hull_vertices(pts), [0, 3, 2, 1])


def test_hull_centre_is_the_area_centroid_not_the_vertex_mean():
    # A trapezoid with extra vertices crowded on one side: the vertex mean moves, the area centroid does not.
    polygon = np.array([[0.0, 0.0], [6.0, 0.0], [4.0, 3.0], [2.0, 3.0], [5.0, 1.5], [5.5, 0.75]])
    fan = [(polygon[0], polygon[i], polygon[i + 1]) for i in (1, 2)]
    areas = np.array([abs(cross(a, b, c)) / 2 for a, b, c in fan])
    centroids = np.array([(a + b + c) / 3 for a, b, c in fan])
    expected = areas @ centroids / areas.sum()
    with_interior = np.vstack([polygon, [[3.0, 1.0], [1.0, 0.5]]])
    np.testing.assert_allclose(hull_centre(with_interior), expected, rtol=1e-12)
    assert not np.allclose(polygon.mean(axis=0), expected)


def test_hull_rejects_bad_shapes():
    with pytest.raises(ValueError, match="shape"):
        hull_vertices([[1.0, 2.0, 3.0]])


# --- the float monotone chain against the original one on numpy scalars ----------------------------------------


def reference_hull_vertices(points):
    """The original implementation (numpy scalars, np.hypot per turn): the float chain must decide exactly as it."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    order = np.lexsort((points[:, 1], points[:, 0]))
    ordered = points[order]
    distinct = np.ones(len(order), dtype=bool)
    distinct[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    order = order[distinct]
    if len(order) < 3:
        return np.zeros(0, dtype=np.intp)

    def chain(order):
        kept = []
        for i in order:
            while len(kept) >= 2:
                oa, ob = points[kept[-1]] - points[kept[-2]], points[i] - points[kept[-2]]
                if oa[0] * ob[1] - oa[1] * ob[0] > COLLINEAR_RTOL * np.hypot(*oa) * np.hypot(*ob):
                    break
                kept.pop()
            kept.append(int(i))
        return kept

    ring = chain(order)[:-1] + chain(order[::-1])[:-1]
    if len(ring) < 3:
        return np.zeros(0, dtype=np.intp)
    return np.array([ring[0], *ring[:0:-1]], dtype=np.intp)


def reference_hull_centre(points):
    """The original shoelace centroid on float64 arrays (np.roll, np.sum)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    vertices = reference_hull_vertices(points)
    if len(points) == 0:
        return np.full(2, np.nan)
    if len(vertices) == 0:
        return points.mean(axis=0)
    origin = points[vertices[0]]
    x, y = (points[vertices] - origin).T
    x_next, y_next = np.roll(x, -1), np.roll(y, -1)
    cross = x * y_next - x_next * y
    centroid = np.array([np.sum((x + x_next) * cross), np.sum((y + y_next) * cross)]) / (3.0 * np.sum(cross))
    return origin + centroid


def assert_same_bits(actual, expected):
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape and actual.dtype == expected.dtype
    np.testing.assert_array_equal(np.ascontiguousarray(actual).view(np.uint64), expected.view(np.uint64))


def near_collinear_sets(seed, count):
    """Points on random lines, some pushed off by about COLLINEAR_RTOL x the extent: turns at the tolerance."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(3, 14))
        start, direction = rng.uniform(0, 1000, 2), rng.normal(size=2)
        normal = np.array([-direction[1], direction[0]]) / np.hypot(*direction)
        t = rng.uniform(-400, 400, n)
        extent = np.hypot(*direction) * np.ptp(t)
        # Offsets from 0.3 to 3 times the tolerance on the sine, either side, for about half of the points.
        offset = rng.choice([0.0, 1.0], n) * rng.choice([-1.0, 1.0], n) * rng.uniform(0.3, 3.0, n)
        yield start + t[:, None] * direction + (offset * COLLINEAR_RTOL * extent)[:, None] * normal


def random_sets(seed, count):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(0, 16))
        yield rng.uniform([0, 0], [1279, 719], size=(n, 2))
        yield rng.integers(0, 6, size=(n, 2)) * 100.0  # duplicates and exactly collinear triples
        yield rng.integers(0, 3, size=(n, 2)) * np.array([0.1, 0.7])  # rounded, not exact, multiples


@pytest.mark.parametrize(
    "sets",
    [lambda: random_sets(0, 400), lambda: near_collinear_sets(1, 800)],
    ids=["random-grid-duplicates", "near-collinear"],
)
def test_hull_is_the_reference_chain_exactly(sets):
    near_vertices = 0
    for pts in sets():
        vertices = hull_vertices(pts)
        np.testing.assert_array_equal(vertices, reference_hull_vertices(pts))
        assert vertices.dtype == np.intp
        assert_same_bits(hull_centre(pts), reference_hull_centre(pts))
        near_vertices += len(vertices)
    assert near_vertices > 0


def test_near_collinear_points_fall_on_both_sides_of_the_tolerance():
    # The near-collinear sets do test the tolerance: some pushed-off points are vertices, some are not.
    outcomes = set()
    for pts in near_collinear_sets(1, 800):
        outcomes.add(len(hull_vertices(pts)) > 0)
    assert outcomes == {True, False}


def test_hull_keeps_the_lowest_index_of_duplicates_and_treats_signed_zeros_as_equal():
    pts = np.array([[0.0, 0.0], [-0.0, 1.0], [0.0, 1.0], [-0.0, -0.0], [1.0, 0.0], [1.0, 0.0]])
    np.testing.assert_array_equal(hull_vertices(pts), reference_hull_vertices(pts))
    np.testing.assert_array_equal(hull_vertices(pts), [0, 1, 4])
    assert_same_bits(hull_centre(pts), reference_hull_centre(pts))


def test_pair_lengths_are_numpys_hypot_bit_for_bit():
    # math.hypot differs from numpy's hypot in the last bit for about 0.4% of pairs: the chain uses numpy's.
    pts = np.random.default_rng(5).uniform(-1000, 1000, size=(60, 2))
    norms = hull._pair_norms(pts)
    lazy = hull._LazyNorms(pts[:, 0].tolist(), pts[:, 1].tolist())
    for o in range(len(pts)):
        for a in range(len(pts)):
            expected = np.hypot(*(pts[a] - pts[o]))
            assert norms[o][a] == expected and lazy[o][a] == expected


def test_large_sets_compute_lengths_lazily_with_the_same_hull(monkeypatch):
    rng = np.random.default_rng(9)
    angles = np.sort(rng.uniform(0, 2 * np.pi, 400))
    circle = 300.0 * np.column_stack([np.cos(angles), np.sin(angles)]) + 600.0
    cloud = rng.uniform(0, 1000, size=(400, 2))
    for pts in (circle, cloud):
        assert len(pts) > hull._PAIRWISE_MAX
        np.testing.assert_array_equal(hull_vertices(pts), reference_hull_vertices(pts))
        assert_same_bits(hull_centre(pts), reference_hull_centre(pts))
    monkeypatch.setattr(hull, "_PAIRWISE_MAX", 0)
    for pts in [*near_collinear_sets(2, 200), circle[:40]]:
        np.testing.assert_array_equal(hull_vertices(pts), reference_hull_vertices(pts))


@pytest.mark.parametrize("n", range(3, 40))
def test_centre_of_polygons_with_many_vertices_is_the_reference_bit_for_bit(n):
    # From 8 terms on, numpy's pairwise sum differs from a running sum: the centre must keep numpy's sums.
    rng = np.random.default_rng(n)
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    pts = rng.uniform(50, 400) * np.column_stack([np.cos(angles), 0.6 * np.sin(angles)]) + rng.uniform(0, 1000, 2)
    assert_same_bits(hull_centre(pts), reference_hull_centre(pts))


def test_hull_vertices_and_centre_is_both_calls():
    for pts in random_sets(3, 50):
        vertices, centre = hull_vertices_and_centre(pts)
        np.testing.assert_array_equal(vertices, hull_vertices(pts))
        assert_same_bits(centre, hull_centre(pts))


# --- classification ------------------------------------------------------------------------------------------------


@st.composite
def foas(draw):
    n = draw(st.integers(3, 12))
    x = draw(arrays(float, n, elements=st.floats(0.0, 1279.0), unique=True))
    y = draw(arrays(float, n, elements=st.floats(0.0, 719.0)))
    return np.column_stack([x, y]), draw(arrays(float, n, elements=st.floats(0.5, 20.0)))


@DETERMINISTIC
@given(dive=foas(), task=st.sampled_from(["rot2", "full6"]))
def test_paper_rule_removes_vertices_above_the_mean_and_contribution_those_below(dive, task):
    pts, z = dive
    paper = classify_vertices(pts, CAM, "paper", task, z)
    contribution = classify_vertices(pts, CAM, "contribution", task, z)
    np.testing.assert_array_equal(paper.vertices, hull_vertices(pts))
    if paper.status == STATUS_DEGENERATE_HULL:
        assert len(paper.vertices) == 0 and np.isnan(paper.threshold)
        return
    without = paper.perceptibility_without
    np.testing.assert_allclose(without, leave_one_out(pts, CAM, paper.vertices, task, z, "naive"), rtol=1e-9)
    assert paper.threshold == pytest.approx(np.mean(without), rel=1e-15)
    if paper.status == STATUS_TIED:
        assert len(paper.removed) == len(contribution.removed) == 0
        return
    assert paper.status == contribution.status == STATUS_OK
    above = {int(v) for v, w in zip(paper.vertices, without, strict=True) if w > paper.threshold * (1 + 1e-9)}
    below = {int(v) for v, w in zip(paper.vertices, without, strict=True) if w < paper.threshold * (1 - 1e-9)}
    assert set(paper.removed.tolist()) == above
    assert set(contribution.removed.tolist()) == below
    assert above and below


@DETERMINISTIC
@given(dive=foas())
def test_individual_rule_removes_vertices_with_own_perceptibility_above_the_vertices_mean(dive):
    pts, _ = dive
    result = classify_vertices(pts, CAM, "individual")
    np.testing.assert_allclose(result.individual, individual_perceptibility(pts, CAM), rtol=1e-12)
    assert result.overall == pytest.approx(overall_perceptibility(pts, CAM), rel=1e-12)
    if result.status != STATUS_OK:
        return
    own = result.individual[result.vertices]
    assert result.threshold == pytest.approx(own.mean(), rel=1e-15)
    expected = result.vertices[own > result.threshold * (1 + 1e-9)]
    np.testing.assert_array_equal(result.removed, expected)


@st.composite
def any_foas(draw):
    """Distinct or not: the random FOAs of foas(), or grid points with duplicates, collinear sets and ties."""
    if draw(st.booleans()):
        return draw(foas())
    pts = draw(grid_points) * 150.0 + 100.0
    return pts, draw(arrays(float, len(pts), elements=st.floats(0.5, 20.0)))


@DETERMINISTIC
@given(dive=any_foas(), task=st.sampled_from(["rot2", "yaw", "full6"]), rule=st.sampled_from(RULES))
def test_classification_is_the_separate_public_calls_bit_for_bit(dive, task, rule):
    # With the numpy SVDs classify_vertices builds one interaction matrix and one hull; the numbers are those of the
    # separate calls (the compiled rot2 pass is held to this path in tests/test_kernels.py).
    pts, z = dive
    with kernels.using("numpy"):
        result = classify_vertices(pts, CAM, rule, task, z)
    individual = individual_perceptibility(pts, CAM, task, z)
    assert_same_bits(result.individual, individual)
    assert result.overall == overall_perceptibility(pts, CAM, task, z)
    vertices = hull_vertices(pts)
    np.testing.assert_array_equal(result.vertices, vertices)
    assert_same_bits(result.centre, hull_centre(pts))
    if len(vertices) == 0:
        assert result.status in (STATUS_TOO_FEW_FOAS, STATUS_DEGENERATE_HULL)
        return
    without = leave_one_out(pts, CAM, vertices, task, z)
    assert_same_bits(result.perceptibility_without, without)
    compared = individual[vertices] if rule == "individual" else without
    threshold = float(np.mean(compared))
    assert result.threshold == threshold
    tolerance = EQUAL_RTOL * abs(threshold)
    if np.ptp(compared) <= tolerance:
        assert result.status == STATUS_TIED and len(result.removed) == 0
        return
    chosen = compared < threshold - tolerance if rule == "contribution" else compared > threshold + tolerance
    assert result.status == STATUS_OK
    np.testing.assert_array_equal(result.removed, vertices[chosen])


def test_the_paper_rule_removes_the_inner_vertex_and_contribution_the_outer_ones():
    # Four corners and one vertex nearer the centre (design §3 note): the paper's literal rule removes the inner one.
    pts = CAM.to_pixels([[300, 200], [-300, 200], [300, -200], [-300, -200], [0, -250], [10, 5]])
    np.testing.assert_array_equal(classify_vertices(pts, CAM, "paper").removed, [4])
    assert sorted(classify_vertices(pts, CAM, "contribution").removed.tolist()) == [0, 1, 2, 3]
    assert sorted(classify_vertices(pts, CAM, "individual").removed.tolist()) == [0, 1, 2, 3]


@pytest.mark.parametrize("rule", RULES)
def test_symmetric_vertices_are_tied_and_nothing_is_removed(rule):
    pts = CAM.to_pixels([[300, 300], [-300, 300], [300, -300], [-300, -300], [0, 0]])
    result = classify_vertices(pts, CAM, rule)
    assert result.status == STATUS_TIED and result.classified
    assert len(result.vertices) == 4 and len(result.removed) == 0
    assert np.isfinite(result.threshold)
    np.testing.assert_allclose(result.centre, CAM.centre)


@pytest.mark.parametrize(
    ("points", "status"),
    [
        (np.zeros((0, 2)), STATUS_TOO_FEW_FOAS),
        ([[100.0, 100.0]], STATUS_TOO_FEW_FOAS),
        ([[100.0, 100.0], [300.0, 200.0]], STATUS_TOO_FEW_FOAS),
        ([[100.0, 100.0], [200.0, 150.0], [300.0, 200.0]], STATUS_DEGENERATE_HULL),
        ([[100.0, 100.0]] * 3 + [[300.0, 200.0]] * 2, STATUS_DEGENERATE_HULL),
        ([[50.0, 60.0]] * 4, STATUS_DEGENERATE_HULL),
    ],
    ids=["none", "one", "two", "collinear", "two-distinct", "identical"],
)
@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("task", ["rot2", "full6"])
def test_degenerate_frames_classify_nothing_and_say_why(points, status, rule, task):
    pts = np.asarray(points, dtype=float)
    result = classify_vertices(pts, CAM, rule, task, np.full(len(pts), 2.0))
    assert result.status == status and not result.classified
    assert len(result.vertices) == len(result.perceptibility_without) == len(result.removed) == 0
    assert np.isnan(result.threshold)
    assert result.individual.shape == (len(pts),)
    if len(pts):
        np.testing.assert_allclose(result.centre, pts.mean(axis=0))
    else:
        assert result.overall == 0.0 and np.all(np.isnan(result.centre))


def test_classification_is_frozen_with_read_only_arrays_and_masks():
    pts = CAM.to_pixels([[300, 200], [-300, 200], [300, -200], [-300, -200], [0, -250], [10, 5]])
    result = classify_vertices(pts, CAM, rule="paper")
    assert result.status in STATUSES
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.threshold = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        result.removed[0] = 1
    np.testing.assert_array_equal(result.is_vertex, [True, True, True, True, True, False])
    np.testing.assert_array_equal(result.is_removed, [False, False, False, False, True, False])


def test_unknown_rule_raises():
    with pytest.raises(ValueError, match="rule must be one of"):
        classify_vertices([[1.0, 2.0]] * 3, CAM, rule="outer")
