import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from zonoreach.sets import Interval, Zonotope
from zonoreach.sets.containment import ContainmentResult, contains_zonotope


def _gauge_lp(outer, x):
    """Independent brute force: min ||xi||_inf s.t. G2 xi = x - c2 (scipy, inf if none)."""
    G = outer.generators
    n, p = G.shape
    if p == 0:
        return 0.0 if np.allclose(x, outer.center, atol=1e-12) else np.inf
    # variables [xi, t]; |xi_i| <= t
    cost = np.r_[np.zeros(p), 1.0]
    A_ub = np.block([[np.eye(p), -np.ones((p, 1))], [-np.eye(p), -np.ones((p, 1))]])
    res = linprog(
        cost,
        A_ub=A_ub,
        b_ub=np.zeros(2 * p),
        A_eq=np.c_[G, np.zeros(n)],
        b_eq=x - outer.center,
        bounds=[(None, None)] * p + [(0, None)],
        method="highs",
    )
    return float(res.fun) if res.status == 0 else np.inf


def _exact_scale(outer, inner):
    """Smallest s with inner ⊆ <c2, s G2>: the largest gauge over all 2^p1 inner corners."""
    S = np.array(list(itertools.product((-1.0, 1.0), repeat=inner.n_generators)))
    P = inner.center + (S @ inner.generators.T if inner.n_generators else 0.0)
    return max(_gauge_lp(outer, x) for x in np.atleast_2d(P))


def _random_pair(rng, n, p1, p2, spread=0.3):
    outer = Zonotope(rng.normal(size=n) * spread, rng.normal(size=(n, p2)))
    inner = Zonotope(rng.normal(size=n) * spread, rng.normal(size=(n, p1)) * 0.5)
    return outer, inner


# ---------------------------------------------------------------------------- 2-D exact


@settings(max_examples=40)
@given(p1=st.integers(0, 5), p2=st.integers(1, 5), seed=st.integers(0, 10**6))
def test_2d_vertex_method_matches_brute_force(p1, p2, seed):
    outer, inner = _random_pair(np.random.default_rng(seed), 2, p1, p2)
    s = _exact_scale(outer, inner)
    res = contains_zonotope(outer, inner)
    assert res.method == "vertices" and res.exact
    if np.isfinite(s):
        assert res.scale == pytest.approx(s, rel=1e-6, abs=1e-9)
    else:
        assert not np.isfinite(res.scale)
    if abs(s - 1.0) > 1e-6:
        assert res.contained == (s <= 1.0)


def test_2d_verdict_against_sampling(rng):
    """Exact 'not contained' verdicts are confirmed by a sampled inner point outside."""
    n_out = 0
    for _ in range(30):
        outer, inner = _random_pair(rng, 2, 3, 3)
        res = contains_zonotope(outer, inner)
        pts = inner.sample(400, rng, corners=0.5)
        inside = outer.contains(pts)
        if res.contained:
            assert np.all(inside)
        elif res.scale > 1.01:
            assert not np.all(inside)
            n_out += 1
    assert n_out >= 5


def test_2d_separating_direction_proves_non_containment(rng):
    for _ in range(20):
        outer, inner = _random_pair(rng, 2, 3, 3, spread=1.0)
        res = contains_zonotope(outer, inner)
        if not res.contained:
            d = res.direction
            assert d is not None
            assert inner.support(d) > outer.support(d)


# ---------------------------------------------------------------------------- LP


@settings(max_examples=30)
@given(
    n=st.integers(2, 4),
    p1=st.integers(1, 5),
    extra=st.integers(1, 3),
    seed=st.integers(0, 10**6),
)
def test_lp_scale_is_an_upper_bound_and_sound(n, p1, extra, seed):
    outer, inner = _random_pair(np.random.default_rng(seed), n, p1, n + extra)
    s = _exact_scale(outer, inner)
    res = contains_zonotope(outer, inner, "lp")
    assert res.method in ("lp", "parallelotope")
    assert res.scale >= s - 1e-6
    if res.contained:  # sufficient condition: must be right
        assert s <= 1.0 + 1e-6
        assert res.exact
    elif res.method == "lp":
        assert not res.exact


def test_lp_certificate_satisfies_the_encoding(rng):
    outer, inner = _random_pair(rng, 3, 4, 6)
    res = contains_zonotope(outer, inner, "lp")
    G, b = res.Gamma, res.beta
    assert G is not None and b is not None
    np.testing.assert_allclose(outer.generators @ G, inner.generators, atol=1e-7)
    np.testing.assert_allclose(outer.generators @ b, outer.center - inner.center, atol=1e-7)
    assert (np.abs(G).sum(axis=1) + np.abs(b)).max() <= res.scale + 1e-7


@pytest.mark.parametrize("n", [3, 4, 5])
def test_scaled_copies_nd(rng, n):
    """inner = s Z around c, outer = Z (plus extra generators): contained iff s <= 1."""
    Z = Zonotope(rng.normal(size=n), rng.normal(size=(n, n + 3)))
    extra = Zonotope(np.zeros(n), rng.normal(size=(n, 2)) * 0.3)
    for s in (0.5, 0.97):
        inner = Zonotope(Z.center, s * Z.generators)
        for outer in (Z, Z + extra):
            res = contains_zonotope(outer, inner)
            assert res.contained and res.exact
            r_lp = contains_zonotope(outer, inner, "lp")
            assert r_lp.contained
            if outer is Z:
                # Gamma = s I is optimal: the minimal scale is exactly s
                assert r_lp.scale == pytest.approx(s, rel=1e-7)
    for s in (1.03, 1.5):
        inner = Zonotope(Z.center, s * Z.generators)
        res = contains_zonotope(Z, inner)
        assert not res.contained and res.exact
        assert res.method in ("support", "vertices")
        # a corner of inner beyond Z exists (brute force over a shrunk check)
        assert _exact_scale(Z, inner) > 1.0


def test_lp_is_only_sufficient():
    O = Zonotope(np.zeros(3), [[1, -1, 0, -1], [1, 0, 1, 0], [0, 1, 0, -1]])
    I = Zonotope(np.zeros(3), 0.9 * np.array([[0, 0, -1], [-1, 1, 0], [1, 1, 0]]))
    assert _exact_scale(O, I) == pytest.approx(0.9)
    lp = contains_zonotope(O, I, "lp")
    assert not lp.contained and not lp.exact and lp.scale > 1.0
    auto = contains_zonotope(O, I)
    assert auto.contained and auto.exact and auto.method == "vertices"
    # too many corners for the exact fallback: the undecided LP verdict is returned
    undecided = contains_zonotope(O, I, max_vertices=4)
    assert undecided.method == "lp" and not undecided.exact


def test_parallelotope_outer_is_exact(rng):
    for _ in range(20):
        outer, inner = _random_pair(rng, 3, 4, 3)
        res = contains_zonotope(outer, inner, "lp")
        assert res.method == "parallelotope" and res.exact
        assert res.scale == pytest.approx(_exact_scale(outer, inner), rel=1e-6)


# ---------------------------------------------------------------------------- special cases


def test_point_and_flat_sets():
    seg = Zonotope([0.0, 0.0], [[1.0], [1.0]])
    assert contains_zonotope(seg, Zonotope([0.5, 0.5], [[0.2], [0.2]])).contained
    assert not contains_zonotope(seg, Zonotope([0.5, 0.5], [[0.2], [0.0]])).contained
    assert contains_zonotope(seg, Zonotope.point([0.3, 0.3])).contained
    assert not contains_zonotope(seg, Zonotope.point([0.3, 0.4])).contained
    cube = Zonotope.box(np.zeros(3), np.ones(3))
    r = contains_zonotope(cube, Zonotope.point([0.5, 0.5, 0.5]))
    assert r.contained and r.exact and r.scale == pytest.approx(0.5)
    pt = Zonotope.point(np.zeros(3))
    assert contains_zonotope(pt, pt).contained
    assert not contains_zonotope(pt, cube).contained


def test_one_dimensional_and_intervals():
    assert contains_zonotope(Interval([0.0], [2.0]), Interval([0.5], [1.5])).contained
    r = contains_zonotope(Zonotope([0.0], [[1.0, 1.0]]), Zonotope([1.5], [[0.6]]))
    assert not r.contained and r.exact and r.scale == pytest.approx(1.05)
    box = Interval([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    assert contains_zonotope(box, Zonotope.box([0.5] * 3, [0.4] * 3)).contained


def test_result_is_truthy_and_frozen():
    r = contains_zonotope(Zonotope.box([0, 0], [1, 1]), Zonotope.box([0, 0], [0.5, 0.5]))
    assert isinstance(r, ContainmentResult) and bool(r)
    with pytest.raises(AttributeError):
        r.contained = False  # type: ignore[misc]


def test_bad_arguments():
    Z2 = Zonotope.box([0, 0], [1, 1])
    Z3 = Zonotope.box([0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="dimension mismatch"):
        contains_zonotope(Z2, Z3)
    with pytest.raises(ValueError, match="method"):
        contains_zonotope(Z2, Z2, "exact")
    with pytest.raises(TypeError, match="inner"):
        contains_zonotope(Z2, np.zeros(2))
    with pytest.raises(TypeError, match="outer"):
        contains_zonotope(Z2.to_conzonotope(), Z2)
    big = Zonotope(np.zeros(3), np.ones((3, 12)))
    with pytest.raises(ValueError, match="max_vertices"):
        contains_zonotope(Z3, big, "vertices")
    with pytest.raises(ValueError, match="tol"):
        contains_zonotope(Z2, Z2, tol=-1.0)
