"""Tests for the Lipschitz and covering-radius estimators against independent computations."""

from __future__ import annotations

import time
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import cdist, pdist, squareform

from tests.datadriven.strategies import Samples, residual_samples
from zonoreach.datadriven.estimates import (
    NN_FRACTION,
    NOISE_SHARE,
    LipschitzEstimate,
    covering_radius,
    lipschitz_constants,
    nearest_sample_distance,
)


def _brute_lipschitz(Z: np.ndarray, R: np.ndarray, min_dist: float) -> tuple[np.ndarray, int]:
    """Full pairwise ratios with scipy's pdist (all T(T-1)/2 pairs in memory)."""
    dz = pdist(Z.T)
    keep = (dz > 0) & (dz >= min_dist)
    L = np.array([np.max(pdist(r[:, None], "cityblock")[keep] / dz[keep]) for r in R])
    return L, int(keep.sum())


def _ratio(Z: np.ndarray, R: np.ndarray, i: int, a: int, b: int) -> float:
    return float(abs(R[i, a] - R[i, b]) / np.linalg.norm(Z[:, a] - Z[:, b]))


@settings(max_examples=40, deadline=None)
@given(case=residual_samples(70, 4), quantile=st.sampled_from([0.0, 0.1, 0.5]))
def test_blocked_equals_brute_force(case: Samples, quantile: float) -> None:
    Z, R, block, _ = case
    T = Z.shape[1]
    # Half-way between two pair distances, so rounding cannot decide a tie.
    dists = np.sort(pdist(Z.T))
    k = int(quantile * (len(dists) - 2)) if len(dists) > 1 else 0
    upper = dists[k + 1] if k + 1 < len(dists) else 0.0  # one pair: keep it
    min_dist = float(0.5 * (dists[k] + upper)) if quantile else 0.0
    est = lipschitz_constants(Z, R, block=block, min_dist=min_dist)
    L, count = _brute_lipschitz(Z, R, min_dist)
    np.testing.assert_allclose(est.L, L, rtol=1e-12)
    assert est.n_pairs == count
    assert est.min_dist == min_dist
    for i, (a, b) in enumerate(est.pairs):
        assert 0 <= a < b < T
        assert np.linalg.norm(Z[:, a] - Z[:, b]) >= min_dist
        assert _ratio(Z, R, i, a, b) == pytest.approx(est.L[i], rel=1e-12)


def test_default_rule_is_brute_force_with_documented_min_dist() -> None:
    rng = np.random.default_rng(1)
    Z = rng.uniform(size=(3, 150))
    R = rng.normal(size=(2, 150))
    est = lipschitz_constants(Z, R)
    D = squareform(pdist(Z.T))
    np.fill_diagonal(D, np.inf)
    assert est.min_dist == pytest.approx(NN_FRACTION * np.median(D.min(axis=1)), rel=1e-12)
    np.testing.assert_allclose(est.L, _brute_lipschitz(Z, R, est.min_dist)[0], rtol=1e-12)
    assert isinstance(est, LipschitzEstimate) and est.noise is None


def test_linear_map_closed_form() -> None:
    rng = np.random.default_rng(2)
    A = np.array([[3.0, 0.0, 4.0], [-1.0, 2.0, 2.0]])
    Z = rng.uniform(-1, 1, size=(3, 300))
    # Two pairs aligned with the rows of A attain the bound |a.dz| / ||dz|| = ||a||.
    Z[:, 1] = Z[:, 0] + 0.3 * A[0] / 5.0
    Z[:, 3] = Z[:, 2] + 0.2 * A[1] / 3.0
    est = lipschitz_constants(Z, A @ Z, min_dist=0.0)
    np.testing.assert_allclose(est.L, [5.0, 3.0], rtol=1e-12)
    np.testing.assert_array_equal(est.pairs, [[0, 1], [2, 3]])
    # Cauchy-Schwarz: random samples never exceed ||a||.
    est = lipschitz_constants(Z[:, 4:], A @ Z[:, 4:])
    assert np.all(est.L <= np.linalg.norm(A, axis=1) * (1 + 1e-12))
    assert np.all(est.L >= 0.95 * np.linalg.norm(A, axis=1))


def test_smooth_function_approaches_max_slope() -> None:
    z = np.linspace(0.0, 2 * np.pi, 400)[None, :]
    est = lipschitz_constants(z, np.sin(z), min_dist=0.0)
    assert est.L[0] == pytest.approx(1.0, abs=2e-4)  # max |cos| = 1
    assert est.L[0] <= 1.0


def test_near_duplicates_excluded_by_default() -> None:
    rng = np.random.default_rng(3)
    Z = rng.uniform(size=(2, 300))
    a = np.array([[2.0, -1.0]])
    eta = 1e-3
    R = a @ Z + rng.uniform(-eta, eta, size=(1, 300))
    # A near-duplicate regressor with a different noise draw: the ratio explodes.
    Z[:, 1] = Z[:, 0] + 1e-7
    R[0, 1] = R[0, 0] + 2 * eta
    naive = lipschitz_constants(Z, R, min_dist=0.0)
    assert naive.L[0] > 1e3
    est = lipschitz_constants(Z, R)
    assert est.min_dist > 1e-7
    assert est.L[0] == pytest.approx(np.sqrt(5.0), rel=0.05)
    # With the noise bound, the chosen min_dist caps the noise share at NOISE_SHARE.
    noisy = lipschitz_constants(Z, R, noise=eta)
    assert noisy.min_dist >= 2 * eta / (NOISE_SHARE * est.L[0]) * (1 - 1e-12)
    np.testing.assert_array_equal(noisy.noise, [eta])
    assert noisy.L[0] <= np.sqrt(5.0) * (1 + NOISE_SHARE)
    np.testing.assert_allclose(noisy.L, _brute_lipschitz(Z, R, noisy.min_dist)[0], rtol=1e-12)


def test_exact_duplicates_always_excluded() -> None:
    Z = np.array([[0.0, 0.0, 1.0]])
    R = np.array([[0.0, 5.0, 2.0]])
    est = lipschitz_constants(Z, R, min_dist=0.0)
    assert est.n_pairs == 2
    assert est.L[0] == pytest.approx(3.0)  # pair (1, 2): |5 - 2| / 1


def test_constant_values_give_zero() -> None:
    Z = np.random.default_rng(4).normal(size=(2, 30))
    est = lipschitz_constants(Z, np.ones((2, 30)))
    np.testing.assert_array_equal(est.L, [0.0, 0.0])
    assert np.all(est.pairs[:, 0] < est.pairs[:, 1])
    dz = np.linalg.norm(Z[:, est.pairs[:, 0]] - Z[:, est.pairs[:, 1]], axis=0)
    assert np.all(dz >= est.min_dist)


def test_ten_thousand_samples_fast_and_memory_bounded() -> None:
    rng = np.random.default_rng(5)
    T = 10_000
    Z = rng.uniform(size=(4, T))
    R = np.vstack((0.5 * Z[0] - Z[2], np.sin(3 * Z[1]))) + rng.uniform(-1e-4, 1e-4, (2, T))
    tracemalloc.start()
    try:
        t0 = time.perf_counter()
        est = lipschitz_constants(Z, R, block=64, min_dist=0.01)
        elapsed = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # A T x T float matrix alone would be 800 MB; the blocks stay near 2.3 * 8 * 64 * T.
    assert peak < 20e6
    assert elapsed < 10.0
    assert est.n_pairs == pytest.approx(T * (T - 1) / 2, rel=0.01)
    assert 1.0 < est.L[0] <= np.hypot(0.5, 1.0) + 0.03
    assert 2.5 < est.L[1] <= 3.03
    # The pair attaining the max is a real pair with that ratio.
    i, (a, b) = 1, est.pairs[1]
    assert _ratio(Z, R, i, a, b) == pytest.approx(est.L[1], rel=1e-12)


def test_block_size_bounds_memory() -> None:
    rng = np.random.default_rng(6)
    Z, R = rng.normal(size=(3, 4000)), rng.normal(size=(1, 4000))
    peaks = []
    for block in (16, 256):
        tracemalloc.start()
        try:
            est = lipschitz_constants(Z, R, block=block, min_dist=0.0)
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        assert est.n_pairs == 4000 * 3999 // 2
    assert peaks[0] < 3e6 < peaks[1] < 30e6


def test_lipschitz_validation() -> None:
    Z = np.zeros((2, 5))
    Z[0] = np.arange(5)
    with pytest.raises(ValueError, match="R must have 5 columns"):
        lipschitz_constants(Z, np.zeros((1, 4)))
    with pytest.raises(ValueError, match="Z must be finite"):
        lipschitz_constants(np.full((2, 5), np.nan), np.zeros((1, 5)))
    with pytest.raises(ValueError, match="at least 2 columns"):
        lipschitz_constants(Z[:, :1], np.zeros((1, 1)))
    with pytest.raises(ValueError, match="min_dist"):
        lipschitz_constants(Z, np.zeros((1, 5)), min_dist=-1.0)
    with pytest.raises(TypeError, match="block"):
        lipschitz_constants(Z, np.zeros((1, 5)), block=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="noise"):
        lipschitz_constants(Z, np.zeros((1, 5)), noise=[1.0, 2.0])
    with pytest.raises(ValueError, match="no sample pair"):
        lipschitz_constants(Z, np.zeros((1, 5)), min_dist=10.0)


@settings(max_examples=30, deadline=None)
@given(T=st.integers(2, 60), d=st.integers(1, 5), seed=st.integers(0, 10_000))
def test_covering_radius_equals_brute_force(T: int, d: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    Z = rng.normal(size=(d, T))
    D = squareform(pdist(Z.T))
    np.fill_diagonal(D, np.inf)
    assert covering_radius(Z) == pytest.approx(D.min(axis=1).max(), rel=1e-12)
    Q = rng.normal(size=(d, 7))
    C = cdist(Q.T, Z.T)
    np.testing.assert_allclose(nearest_sample_distance(Z, Q), C.min(axis=1), rtol=1e-12)
    assert covering_radius(Z, query=Q) == pytest.approx(C.min(axis=1).max(), rel=1e-12)


def test_covering_radius_grid_closed_form() -> None:
    # A regular grid of spacing h: nearest neighbours are h apart, and the cell centres
    # are h * sqrt(d) / 2 from the nearest grid point.
    h = 0.25
    g = np.arange(0.0, 1.0 + 1e-12, h)
    Z = np.array(np.meshgrid(g, g, g)).reshape(3, -1)
    assert covering_radius(Z) == pytest.approx(h)
    centres = np.array(np.meshgrid(g[:-1], g[:-1], g[:-1])).reshape(3, -1) + h / 2
    assert covering_radius(Z, query=centres) == pytest.approx(h * np.sqrt(3) / 2)
    assert covering_radius(np.array([[0.0, 0.0]])) == 0.0  # duplicates are 0 apart
    assert covering_radius(Z, query=np.zeros((3, 0))) == 0.0


def test_covering_radius_validation() -> None:
    with pytest.raises(ValueError, match="at least 2 columns"):
        covering_radius(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="query must have 2 rows"):
        covering_radius(np.zeros((2, 3)), query=np.zeros((3, 1)))
    with pytest.raises(ValueError, match="Z must be finite"):
        covering_radius(np.array([[0.0, np.inf]]))
    with pytest.raises(ValueError, match="query must be finite"):
        nearest_sample_distance(np.zeros((1, 3)), np.array([[np.nan]]))
    with pytest.raises(ValueError, match="at least one column"):
        nearest_sample_distance(np.zeros((1, 0)), np.zeros((1, 2)))
