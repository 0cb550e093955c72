import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from zonoreach.sets import Zonotope
from zonoreach.sets.matzonotope import IntervalMatrix, MatZonotope


def _random_mz(rng, n, k, h):
    return MatZonotope(rng.normal(size=(n, k)), rng.normal(size=(h, n, k)))


def _corner_matrices(M):
    """All 2^h extreme matrices C + sum_i s_i A_i (brute force)."""
    S = np.array(list(itertools.product((-1.0, 1.0), repeat=M.n_generators)))
    if M.n_generators == 0:
        return M.center[None]
    return M.center + np.einsum("sh,hnk->snk", S, M.generators)


def _corner_points(Z):
    S = np.array(list(itertools.product((-1.0, 1.0), repeat=Z.n_generators)))
    if Z.n_generators == 0:
        return Z.center[None]
    return Z.center + S @ Z.generators.T


def _member_lp(M, X):
    """Independent membership test: feasibility of sum_i beta_i A_i = X - C, |beta| <= 1."""
    h = M.n_generators
    Aeq = M.generators.reshape(h, -1).T
    res = linprog(
        np.zeros(h),
        A_eq=Aeq,
        b_eq=(X - M.center).ravel(),
        bounds=[(-1, 1)] * h,
        method="highs",
    )
    return res.status == 0


# ---------------------------------------------------------------------------- construction


def test_construction_and_properties():
    M = MatZonotope(np.zeros((2, 3)), [np.ones((2, 3)), 2 * np.ones((2, 3))])
    assert M.shape == (2, 3) and M.n_generators == 2
    assert M.generators.shape == (2, 2, 3)
    assert not M.center.flags.writeable and not M.generators.flags.writeable
    assert MatZonotope(np.eye(2)).n_generators == 0
    assert MatZonotope(np.eye(2), []).n_generators == 0
    assert MatZonotope(np.eye(2), np.ones((2, 2))).n_generators == 1  # one matrix
    assert repr(M) == "MatZonotope(shape=(2, 3), generators=2)"
    assert M == MatZonotope(np.zeros((2, 3)), M.generators)
    assert hash(M) == hash(MatZonotope(np.zeros((2, 3)), M.generators))


@pytest.mark.parametrize(
    ("center", "gens", "match"),
    [
        (np.zeros(3), None, "center"),
        (np.zeros((2, 2)), np.zeros((1, 3, 2)), "generators"),
        (np.zeros((2, 2)), np.zeros((2, 2, 2, 2)), "generators"),
        (np.full((2, 2), np.nan), None, "center"),
        (np.zeros((2, 2)), np.full((1, 2, 2), np.inf), "generators"),
    ],
)
def test_construction_rejects_bad_input(center, gens, match):
    with pytest.raises(ValueError, match=match):
        MatZonotope(center, gens)


def test_construction_rejects_non_numeric():
    with pytest.raises(TypeError, match="center"):
        MatZonotope("abc")


# ---------------------------------------------------------------------------- interval hull


@given(n=st.integers(1, 3), k=st.integers(1, 3), h=st.integers(0, 6), seed=st.integers(0, 10**6))
def test_interval_matrix_equals_brute_force_extremes(n, k, h, seed):
    M = _random_mz(np.random.default_rng(seed), n, k, h)
    V = _corner_matrices(M)  # every entry is linear in beta: extremes are at corners
    lo, hi = M.interval_matrix()
    np.testing.assert_allclose(lo, V.min(axis=0), atol=1e-12)
    np.testing.assert_allclose(hi, V.max(axis=0), atol=1e-12)


def test_interval_matrix_result_type(rng):
    M = _random_mz(rng, 2, 2, 3)
    I = M.interval_matrix()
    assert isinstance(I, IntervalMatrix)
    np.testing.assert_allclose(I.center, M.center)
    np.testing.assert_allclose(I.radius, np.abs(M.generators).sum(axis=0))


def test_from_interval_matrix_is_exact(rng):
    lo = rng.normal(size=(2, 3))
    hi = lo + np.abs(rng.normal(size=(2, 3)))
    hi[0, 0] = lo[0, 0]  # a degenerate entry gets no generator
    M = MatZonotope.from_interval_matrix(lo, hi)
    assert M.n_generators == 5
    I = M.interval_matrix()
    np.testing.assert_allclose(I.lo, lo, atol=1e-14)
    np.testing.assert_allclose(I.hi, hi, atol=1e-14)
    # every matrix of the box is in the matrix zonotope (its generators are the box axes)
    X = rng.uniform(lo, hi, size=(20, 2, 3))
    assert np.all(M.contains(X))
    with pytest.raises(ValueError, match="lo must be <= hi"):
        MatZonotope.from_interval_matrix(hi + 1.0, lo)


# ---------------------------------------------------------------------------- products


def _true_support(M, Z, D):
    """max over the product set of d.(X z): multilinear in (beta, xi), so attained at corners."""
    P = np.einsum("snk,tk->stn", _corner_matrices(M), _corner_points(Z)).reshape(-1, M.shape[0])
    return (D @ P.T).max(axis=1)


@settings(max_examples=40)
@given(
    n=st.integers(1, 3),
    k=st.integers(1, 3),
    h=st.integers(0, 4),
    p=st.integers(0, 4),
    seed=st.integers(0, 10**6),
)
def test_product_encloses_the_true_product_set(n, k, h, p, seed):
    rng = np.random.default_rng(seed)
    M = _random_mz(rng, n, k, h)
    Z = Zonotope(rng.normal(size=k), rng.normal(size=(k, p)))
    D = rng.normal(size=(30, n))
    true = _true_support(M, Z, D)
    gen = M.multiply(Z, "generators")
    box = M.multiply(Z, "box")
    assert gen == M @ Z
    h_gen, h_box = gen.support(D), box.support(D)
    assert np.all(h_gen >= true - 1e-9)
    assert np.all(h_box >= h_gen - 1e-9)
    if h == 0 or p == 0:  # no bilinear terms: the product is exact
        np.testing.assert_allclose(h_gen, true, atol=1e-9)
    assert gen.n_generators == p + h + h * p


def test_product_contains_sampled_products(rng):
    M = _random_mz(rng, 2, 3, 3)
    Z = Zonotope(rng.normal(size=3), rng.normal(size=(3, 2)))
    X = M.sample(200, rng, corners=0.5)
    z = Z.sample(200, rng, corners=0.5)
    P = np.einsum("snk,sk->sn", X, z)
    assert np.all(M.multiply(Z).contains(P))
    assert np.all(M.multiply(Z, "box").contains(P))


def test_matrix_vector_product_is_exact(rng):
    M = _random_mz(rng, 3, 2, 4)
    v = rng.normal(size=2)
    Z = M @ v
    D = rng.normal(size=(40, 3))
    brute = (D @ (_corner_matrices(M) @ v).T).max(axis=1)
    np.testing.assert_allclose(Z.support(D), brute, atol=1e-12)


def test_matrix_products_map_each_element(rng):
    M = _random_mz(rng, 2, 3, 4)
    Y_right = rng.normal(size=(3, 4))
    Y_left = rng.normal(size=(5, 2))
    beta = rng.uniform(-1, 1, size=4)
    X = M.center + np.einsum("h,hnk->nk", beta, M.generators)
    for prod, expect in ((M @ Y_right, X @ Y_right), (Y_left @ M, Y_left @ X)):
        elem = prod.center + np.einsum("h,hnk->nk", beta, prod.generators)
        np.testing.assert_allclose(elem, expect, atol=1e-12)
    assert (M @ Y_right).shape == (2, 4)
    assert (Y_left @ M).shape == (5, 3)


def test_sum_negation_and_translation(rng):
    M = _random_mz(rng, 2, 2, 2)
    N = _random_mz(rng, 2, 2, 3)
    S = M + N
    assert S.n_generators == 5
    IM, IN, IS = M.interval_matrix(), N.interval_matrix(), S.interval_matrix()
    np.testing.assert_allclose(IS.lo, IM.lo + IN.lo)
    np.testing.assert_allclose(IS.hi, IM.hi + IN.hi)
    T = np.ones((2, 2))
    np.testing.assert_allclose((M + T).center, M.center + T)
    np.testing.assert_allclose((T + M).center, M.center + T)
    np.testing.assert_allclose((M - T).center, M.center - T)
    np.testing.assert_allclose((T - M).center, T - M.center)
    neg = -M
    np.testing.assert_allclose(neg.interval_matrix().lo, -IM.hi)
    assert (M - N).n_generators == 5
    np.testing.assert_allclose((2.0 * M).interval_matrix().hi, 2.0 * IM.hi)
    with pytest.raises(ValueError, match="shape mismatch"):
        M + _random_mz(rng, 2, 3, 1)
    with pytest.raises(ValueError, match="other"):
        M + np.ones((3, 3))


# ---------------------------------------------------------------------------- membership


def test_contains_samples_and_rejects_outside(rng):
    M = _random_mz(rng, 2, 3, 4)
    X = M.sample(30, rng, corners=0.3)
    assert np.all(M.contains(X))
    lo, hi = M.interval_matrix()
    outside = M.center.copy()
    outside[1, 2] = hi[1, 2] + 0.1
    assert not M.contains(outside)
    assert M.contains(X[0]).shape == ()


def test_contains_agrees_with_independent_lp(rng):
    M = _random_mz(rng, 2, 2, 6)  # 6 generators in a 4-dim matrix space: a real polytope
    beta = rng.uniform(-1.6, 1.6, size=(40, 6))
    X = M.center + np.einsum("sh,hnk->snk", beta, M.generators)
    # Factors beyond the box: some matrices are inside, some outside. Near-boundary ones
    # are skipped by comparing with the LP on a slightly shrunk and grown copy.
    shrunk = MatZonotope(M.center, 0.999 * M.generators)
    grown = MatZonotope(M.center, 1.001 * M.generators)
    got = M.contains(X)
    n_checked = 0
    for x, g in zip(X, got, strict=True):
        if _member_lp(shrunk, x):
            assert g
            n_checked += 1
        elif not _member_lp(grown, x):
            assert not g
            n_checked += 1
    assert n_checked >= 30
    assert 0 < got.sum() < len(got)


def test_contains_without_generators():
    M = MatZonotope(np.eye(2))
    assert M.contains(np.eye(2))
    assert not M.contains(np.eye(2) + 1e-3)


def test_contains_rejects_bad_shapes():
    M = MatZonotope(np.eye(2), [np.eye(2)])
    with pytest.raises(ValueError, match="X must have shape"):
        M.contains(np.eye(3))
    with pytest.raises(ValueError, match="finite"):
        M.contains(np.full((2, 2), np.nan))


def test_sample_shapes_and_corners(rng):
    M = _random_mz(rng, 2, 3, 2)
    S = M.sample(50, rng, corners=1.0)
    assert S.shape == (50, 2, 3)
    corners = _corner_matrices(M)
    # every corner sample is one of the 4 corner matrices
    d = np.abs(S[:, None] - corners[None]).max(axis=(2, 3)).min(axis=1)
    assert np.all(d < 1e-12)
    with pytest.raises(ValueError, match="corners"):
        M.sample(3, rng, corners=2.0)
    with pytest.raises(TypeError, match="k must be an integer"):
        M.sample(2.5, rng)


def test_to_zonotope_flattens_row_major(rng):
    M = _random_mz(rng, 2, 3, 2)
    Z = M.to_zonotope()
    I = M.interval_matrix()
    np.testing.assert_allclose(Z.interval().lo, I.lo.ravel())
    np.testing.assert_allclose(Z.interval().hi, I.hi.ravel())


def test_product_errors(rng):
    M = _random_mz(rng, 2, 3, 2)
    with pytest.raises(ValueError, match="dimension 3"):
        M @ Zonotope.box(np.zeros(2), np.ones(2))
    with pytest.raises(ValueError, match="method"):
        M.multiply(Zonotope.box(np.zeros(3), np.ones(3)), "nope")
    with pytest.raises(TypeError, match="Zonotope"):
        M.multiply(np.zeros(3))
    with pytest.raises(TypeError, match="not implemented"):
        M @ _random_mz(rng, 3, 2, 1)
    with pytest.raises(ValueError, match="other"):
        M @ np.ones((2, 2))
    with pytest.raises(ValueError, match="vector of length 3"):
        M @ np.ones(2)
    with pytest.raises(ValueError, match="other"):
        np.ones((2, 3)) @ M


def test_sample_rejects_non_numeric_corners():
    from zonoreach.sets import MatZonotope

    M = MatZonotope(np.zeros((2, 2)), [np.eye(2)])
    with pytest.raises(TypeError, match="corners"):
        M.sample(3, rng=0, corners="half")
