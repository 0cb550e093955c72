import itertools

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from matplotlib.path import Path
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from tests.sets.strategies import directions, zonotopes
from zonoreach.sets import ConZonotope, Interval, Zonotope


def corners(Z: Zonotope) -> np.ndarray:
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=Z.n_generators)))
    return Z.center + signs @ Z.generators.T


def brute_support(Z: Zonotope, d: np.ndarray) -> float:
    return float(np.max(corners(Z) @ d))


@given(zonotopes(max_gens=5), st.data())
def test_support_matches_corner_enumeration(Z, data):
    d = data.draw(directions(Z.dim))
    assert Z.support(d) == pytest.approx(brute_support(Z, d), abs=1e-9)
    x = Z.support_point(d)
    assert x @ d == pytest.approx(Z.support(d), abs=1e-9)


@given(zonotopes(dim=3, max_gens=4), zonotopes(dim=3, max_gens=4), st.data())
def test_support_of_minkowski_sum_is_sum_of_supports(Z, W, data):
    d = data.draw(directions(3))
    assert (Z + W).support(d) == pytest.approx(Z.support(d) + W.support(d), abs=1e-9)


@given(zonotopes(dim=3, max_gens=4), st.data())
def test_support_of_linear_map(Z, data):
    M = np.array(data.draw(st.lists(st.floats(-2, 2), min_size=6, max_size=6))).reshape(2, 3)
    d = data.draw(directions(2))
    assert (M @ Z).support(d) == pytest.approx(Z.support(M.T @ d), abs=1e-9)


@given(zonotopes(max_gens=6), st.integers(0, 2**32 - 1))
def test_sampled_points_are_contained(Z, seed):
    # A sample is c + G xi rounded to float64. Where a row of G lies below the rounding of
    # c_i (e.g. G ~ 1e-298 beside c = 1), that rounding erases the offset, and the rounded
    # point leaves Z by far more than contains' tolerance, which is relative to G and to
    # p - c. Such rows hold no representable point but c itself; they are not samples.
    row = np.abs(Z.generators).sum(axis=1)
    assume(np.all((row == 0.0) | (row > 1e-9 * np.abs(Z.center))))
    pts = Z.sample(20, np.random.default_rng(seed), corners=0.3)
    assert np.all(Z.contains(pts, tol=1e-7))


@given(zonotopes(dim=2, min_gens=1, max_gens=6), st.integers(0, 2**32 - 1))
def test_vertices_equal_convex_hull_of_corners(Z, seed):
    C = corners(Z)
    V = Z.vertices()
    # Same support as the corner set in every direction: V spans exactly the hull.
    D = np.random.default_rng(seed).normal(size=(50, 2))
    scale = 1.0 + np.abs(C).max()
    np.testing.assert_allclose((V @ D.T).max(axis=0), (C @ D.T).max(axis=0), atol=1e-9 * scale)
    # Every returned vertex is a corner of the zonotope.
    dist = np.linalg.norm(V[:, None, :] - C[None, :, :], axis=2).min(axis=1)
    assert np.all(dist <= 1e-9 * scale)
    try:
        hull = ConvexHull(C)
    except Exception:  # flat: qhull refuses, the polygon has (numerically) no area
        assert Z.area() <= 1e-9 * scale**2
        return
    if V.shape[0] >= 3:
        x, y = V[:, 0], V[:, 1]
        shoelace = 0.5 * (x @ np.roll(y, -1) - y @ np.roll(x, -1))
        assert shoelace >= -1e-12  # counter-clockwise
        assert shoelace == pytest.approx(hull.volume, rel=1e-7, abs=1e-9 * scale**2)
    assert Z.area() == pytest.approx(hull.volume, rel=1e-7, abs=1e-9 * scale**2)
    if V.shape[0] >= 3:
        # No corner of the zonotope lies outside the returned polygon (edge half-planes,
        # computed here from V directly): V drops no vertex of the hull.  Counting qhull
        # vertices instead is fragile: qhull keeps corners 1e-14 off an edge.
        E = np.roll(V, -1, axis=0) - V
        N = np.stack([E[:, 1], -E[:, 0]], axis=1)
        N /= np.linalg.norm(N, axis=1, keepdims=True)
        excess = (C @ N.T - np.sum(N * V, axis=1)).max()
        assert excess <= 1e-9 * scale


def test_contains_2d_matches_point_in_polygon(rng):
    for _ in range(100):
        p = rng.integers(2, 7)
        Z = Zonotope(rng.normal(size=2), rng.normal(size=(2, p)))
        poly = Path(ConvexHull(corners(Z)).points[ConvexHull(corners(Z)).vertices])
        P = Z.center + 2.5 * rng.normal(size=(200, 2))
        assert np.array_equal(Z.contains(P, tol=0.0), poly.contains_points(P))


def test_contains_nd_matches_feasibility_lp(rng):
    for _ in range(20):
        Z = Zonotope(rng.normal(size=3), rng.normal(size=(3, 5)))
        P = Z.center + 2.0 * rng.normal(size=(10, 3))
        for x, got in zip(P, Z.contains(P), strict=True):
            res = linprog(np.zeros(5), A_eq=Z.generators, b_eq=x - Z.center, bounds=[(-1, 1)] * 5)
            assert got == (res.status == 0)


def test_interval_hull_is_tight():
    Z = Zonotope([1.0, 2.0], [[1.0, -2.0, 0.0], [0.5, 0.0, 3.0]])
    box = Z.interval()
    np.testing.assert_allclose(box.lo, [-2.0, -1.5])
    np.testing.assert_allclose(box.hi, [4.0, 5.5])


def test_negation_cartesian_projection():
    Z = Zonotope([1.0, 2.0], [[1.0, 0.0], [0.0, 3.0]])
    W = Zonotope([5.0], [[2.0]])
    P = Z.cartesian(W)
    assert P.dim == 3 and P.n_generators == 3
    assert P.project([2]).interval() == Interval([3.0], [7.0])
    assert P.project([0, 1]).interval() == Z.interval()
    assert (-Z).interval() == Interval([-2.0, -5.0], [0.0, 1.0])
    assert (Z - [1.0, 2.0]).center.tolist() == [0.0, 0.0]


def test_immutability():
    Z = Zonotope([0.0, 0.0], np.eye(2))
    with pytest.raises(ValueError):
        Z.center[0] = 1.0
    with pytest.raises(ValueError):
        Z.generators[0, 0] = 1.0


def test_box_and_point_constructors():
    B = Zonotope.box([1.0, 1.0], [0.5, 0.0])
    assert B.n_generators == 1
    assert Zonotope.point([1.0, 2.0]).n_generators == 0
    assert Zonotope.from_interval([0, 0], [2, 4]).interval() == Interval([0, 0], [2, 4])
    assert bool(Zonotope.point([1.0, 2.0]).contains([1.0, 2.0]))
    assert Zonotope([0, 0, 0], []).n_generators == 0


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (([0.0, np.nan], np.eye(2)), "center"),
        (([0.0, 0.0], [[1.0, np.inf], [0.0, 1.0]]), "generators"),
        (([0.0, 0.0], np.eye(3)), "generators"),
        (([[0.0, 0.0]], np.eye(2)), "center"),
        (("ab", np.eye(2)), "center"),
    ],
)
def test_bad_input_names_the_argument(args, name):
    with pytest.raises((ValueError, TypeError), match=name):
        Zonotope(*args)


def test_operation_errors_name_arguments():
    Z = Zonotope([0.0, 0.0], np.eye(2))
    with pytest.raises(ValueError, match="dimension"):
        Z + Zonotope([0.0], [[1.0]])
    with pytest.raises(ValueError, match="M"):
        np.ones((2, 3)) @ Z
    with pytest.raises(ValueError, match="points"):
        Z.contains(np.ones((3, 3)))
    with pytest.raises(ValueError, match="dims"):
        Z.project([2])
    with pytest.raises(ValueError, match="2-D"):
        Zonotope([0.0, 0.0, 0.0], np.eye(3)).vertices()


def test_plot_and_svg_repr():
    import matplotlib.pyplot as plt

    Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
    fig, ax = plt.subplots()
    artist = Z.plot(ax, color="C1")
    assert artist.get_xy().shape[0] >= 4
    plt.close(fig)
    assert Z._repr_svg_().startswith("<svg")
    assert "dim=2" in repr(Z) and "generators=2" in repr(Z)


def test_intersection_is_conzonotope():
    Z1 = Zonotope([0.0, 0.0], np.eye(2))
    Z2 = Zonotope([1.5, 0.0], np.eye(2))
    C = Z1 & Z2
    assert isinstance(C, ConZonotope)
    np.testing.assert_allclose(C.interval().lo, [0.5, -1.0], atol=1e-7)
    np.testing.assert_allclose(C.interval().hi, [1.0, 1.0], atol=1e-7)
