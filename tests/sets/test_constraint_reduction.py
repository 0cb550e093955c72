import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoreach.sets import ConZonotope, Zonotope
from zonoreach.sets.constraint_reduction import ConstraintReduction, reduce_constraints

from .lp import support_lp


def _cut_zonotope(rng, n, p, n_cuts, depth=0.3):
    """A zonotope cut by half-spaces through its inner part (non-empty by construction)."""
    Z = Zonotope(rng.normal(size=n) * 0.2, rng.normal(size=(n, p)))
    C = Z.to_conzonotope()
    for _ in range(n_cuts):
        h = rng.normal(size=n)
        f = float(h @ Z.center) + depth * rng.uniform(0.2, 1.0) * np.abs(Z.generators.T @ h).sum()
        C = C.intersect_halfspace(h, f)
    return Z, C


def _intersection(rng, n):
    Z1 = Zonotope(rng.normal(size=n) * 0.2, rng.normal(size=(n, n + 2)))
    Z2 = Zonotope(rng.normal(size=n) * 0.2, rng.normal(size=(n, n + 2)))
    return Z1 & Z2


# ---------------------------------------------------------------------------- outer approx.


@settings(max_examples=15)
@given(
    n=st.integers(2, 3),
    n_cuts=st.integers(1, 4),
    keep=st.integers(0, 3),
    bounds=st.sampled_from(["propagation", "lp"]),
    seed=st.integers(0, 10**6),
)
def test_reduced_set_contains_original(n, n_cuts, keep, bounds, seed):
    rng = np.random.default_rng(seed)
    _, C = _cut_zonotope(rng, n, n + 2, n_cuts)
    res = reduce_constraints(C, keep, bounds=bounds)
    R = res.set
    assert isinstance(res, ConstraintReduction)
    assert R.n_constraints <= keep or R.n_constraints <= C.n_constraints <= keep
    assert R.n_generators == C.n_generators - res.n_eliminated
    D = rng.normal(size=(25, n))
    assert np.all(support_lp(R, D) >= support_lp(C, D) - 1e-9)
    pts = C.sample(30, rng)
    assert np.all(R.contains(pts, tol=1e-7))


@pytest.mark.parametrize("bounds", ["propagation", "lp"])
def test_intersections_reduce_soundly(rng, bounds):
    for n in (2, 3):
        for _ in range(2):
            C = _intersection(rng, n)
            if C.is_empty():
                continue
            D = rng.normal(size=(20, n))
            h = support_lp(C, D)
            for keep in range(C.n_constraints):
                R = C.reduce_constraints(keep, bounds=bounds)  # the set alone
                assert R.n_constraints <= keep
                assert np.all(support_lp(R, D) >= h - 1e-9)


def test_2d_area_never_shrinks(rng):
    for _ in range(8):
        _, C = _cut_zonotope(rng, 2, 5, 3)
        a0 = C.area()
        for keep in (2, 1, 0):
            assert reduce_constraints(C, keep).set.area() >= a0 * (1 - 1e-7)


def test_elimination_beats_dropping_the_constraints(rng):
    """Eliminating factors keeps much of the cut: far smaller than the zonotope hull."""
    ratios = []
    for _ in range(6):
        Z, C = _cut_zonotope(rng, 2, 5, 4)
        ratios.append(reduce_constraints(C, 1, bounds="lp").set.area() / Z.area())
    assert np.median(ratios) < 0.5


# ---------------------------------------------------------------------------- exactness


def _assert_same_set(R, C, rng, n_dir=40):
    D = rng.normal(size=(n_dir, C.dim))
    np.testing.assert_allclose(support_lp(R, D), support_lp(C, D), atol=1e-7)


@pytest.mark.parametrize("bounds", ["propagation", "lp"])
def test_intersection_with_enclosing_box_is_removed_exactly(rng, bounds):
    for n in (2, 3):
        Z = Zonotope(rng.normal(size=n), rng.normal(size=(n, n + 2)))
        box = Z.interval()
        big = Zonotope.box(box.center + 0.1, box.radius + 0.5)
        C = Z & big
        res = reduce_constraints(C, bounds=bounds)  # exact eliminations only
        assert res.set.n_constraints == 0 and res.exact
        _assert_same_set(res.set, Z.to_conzonotope(), rng)
        res0 = reduce_constraints(C, 0, bounds=bounds)
        assert res0.exact and res0.errors == (0.0,) * n


@pytest.mark.parametrize("bounds", ["propagation", "lp"])
def test_redundant_parallel_cut_is_removed_exactly(rng, bounds):
    Z = Zonotope(np.zeros(2), rng.normal(size=(2, 4)))
    h = np.array([1.0, 0.3])
    top = float(Z.support(h))
    C1 = Z.intersect_halfspace(h, 0.2 * top)
    C2 = C1.intersect_halfspace(h, 0.6 * top)  # implied by the first cut
    assert C2.n_constraints == 2
    res = reduce_constraints(C2, bounds=bounds)
    assert res.exact and res.set.n_constraints == 1
    _assert_same_set(res.set, C1, rng)
    # the target 1 gives the same set
    _assert_same_set(reduce_constraints(C2, 1, bounds=bounds).set, C1, rng)


def test_redundant_cut_in_3d_found_by_lp(rng):
    Z = Zonotope(np.zeros(3), rng.normal(size=(3, 5)))
    h1, h2 = rng.normal(size=3), rng.normal(size=3)
    C = Z.intersect_halfspace(h1, 0.0).intersect_halfspace(h2, 0.0)
    # a third cut implied by the first two (h3 = h1 + h2, f3 = 0): needs the LP bounds
    h3 = h1 + h2
    C3 = C.intersect_halfspace(h3, 0.5 * float(Z.support(h3)))
    res = reduce_constraints(C3, 2, bounds="lp")
    assert res.exact
    _assert_same_set(res.set, C, rng)


def test_duplicate_constraints_are_dropped_exactly(rng):
    C = _intersection(rng, 2)
    D = ConZonotope(C.center, C.generators, np.vstack([C.A, 2.0 * C.A]), np.r_[C.b, 2.0 * C.b])
    res = reduce_constraints(D)
    assert res.dropped_rows == C.n_constraints
    assert res.set.n_constraints <= C.n_constraints
    _assert_same_set(res.set, C, rng)


def test_nothing_to_do_returns_input(rng):
    _, C = _cut_zonotope(rng, 2, 4, 2)
    assert reduce_constraints(C, 2).set is C
    assert C.reduce_constraints(5) is C
    Z = Zonotope(np.zeros(2), np.eye(2))
    R = reduce_constraints(Z, 0).set
    assert isinstance(R, ConZonotope) and R.n_constraints == 0


def test_no_exact_elimination_keeps_the_set(rng):
    Z = Zonotope(np.zeros(2), rng.normal(size=(2, 4)))
    C = Z.intersect_halfspace([1.0, 0.0], 0.0)  # a real cut
    res = reduce_constraints(C)
    assert res.set.n_constraints == 1
    _assert_same_set(res.set, C, rng)


def test_empty_sets_stay_empty():
    Z = Zonotope(np.zeros(2), np.eye(2))
    far = Zonotope(np.array([5.0, 0.0]), np.eye(2))
    C = Z & far
    assert C.is_empty()
    R = reduce_constraints(C, 1).set
    assert R.n_constraints <= 1 and R.is_empty()
    assert C.reduce_constraints(0).n_constraints == 0  # any set encloses the empty set


def test_bad_arguments(rng):
    _, C = _cut_zonotope(rng, 2, 4, 2)
    with pytest.raises(ValueError, match="n_constraints"):
        reduce_constraints(C, -1)
    with pytest.raises(TypeError, match="n_constraints"):
        reduce_constraints(C, 1.5)
    with pytest.raises(ValueError, match="bounds"):
        reduce_constraints(C, 1, bounds="exact")
    with pytest.raises(TypeError, match="ConZonotope"):
        reduce_constraints(np.zeros(3), 1)
    with pytest.raises(ValueError, match="tol"):
        reduce_constraints(C, 1, tol=-1.0)
