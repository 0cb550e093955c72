import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.sets.strategies import zonotopes
from zonoreach.sets import ConZonotope, Zonotope
from zonoreach.sets.reduction import REDUCTION_METHODS


@pytest.mark.parametrize("method", REDUCTION_METHODS)
@given(
    Z=zonotopes(max_gens=12, min_gens=1),
    order=st.sampled_from([1, 1.5, 2, 3]),
    seed=st.integers(0, 999),
)
def test_reduced_zonotope_contains_original(method, Z, order, seed):
    R = Z.reduce(method, order)
    assert R.n_generators <= max(
        Z.n_generators if Z.n_generators <= order * Z.dim else 0, int(order * Z.dim)
    )
    D = np.random.default_rng(seed).normal(size=(40, Z.dim))
    assert np.all(R.support(D) >= Z.support(D) - 1e-9)
    np.testing.assert_array_equal(R.center, Z.center)


@pytest.mark.parametrize("method", REDUCTION_METHODS)
def test_reduction_keeps_small_zonotopes(method):
    Z = Zonotope([0.0, 0.0], [[1.0, 2.0], [0.5, 0.1]])
    assert Z.reduce(method, 1).n_generators <= 2
    assert Z.reduce(method, 2) == Z


def test_order_one_girard_is_box_hull():
    rng = np.random.default_rng(1)
    Z = Zonotope(rng.normal(size=3), rng.normal(size=(3, 9)))
    R = Z.reduce("girard", 1)
    np.testing.assert_allclose(R.interval().lo, Z.interval().lo, rtol=1e-12)
    np.testing.assert_allclose(R.interval().hi, Z.interval().hi, rtol=1e-12)


def test_bad_reduction_arguments():
    Z = Zonotope([0.0], [[1.0]])
    with pytest.raises(ValueError, match="method"):
        Z.reduce("nope")
    with pytest.raises(ValueError, match="order"):
        Z.reduce("girard", 0.5)


def test_conzonotope_reduction_contains_original(rng):
    for _ in range(10):
        C = Zonotope(rng.normal(size=2), rng.normal(size=(2, 8))) & Zonotope(
            rng.normal(size=2) * 0.3, rng.normal(size=(2, 8))
        )
        if C.is_empty():
            continue
        R = C.reduce("girard", 2)
        assert R.n_generators <= 2 * (2 + C.n_constraints)
        D = rng.normal(size=(10, 2))
        assert np.all(R.support(D) >= C.support(D) - 1e-7)
        assert isinstance(R, ConZonotope)


@given(Z=zonotopes(max_gens=10), seed=st.integers(0, 999), n_axis=st.integers(0, 6))
def test_merging_axis_aligned_generators_keeps_the_set(Z, seed, n_axis):
    from zonoreach.sets.reduction import merge_axis_aligned

    rng = np.random.default_rng(seed)
    # Add axis-aligned columns so that there is something to merge.
    extra = np.zeros((Z.dim, n_axis))
    extra[rng.integers(0, Z.dim, n_axis), np.arange(n_axis)] = rng.normal(size=n_axis)
    G = np.concatenate([Z.generators, extra], axis=1)
    M = merge_axis_aligned(G)
    assert M.shape[1] <= G.shape[1]
    D = rng.normal(size=(30, Z.dim))
    np.testing.assert_allclose(
        np.abs(D @ M).sum(axis=1), np.abs(D @ G).sum(axis=1), rtol=1e-12, atol=1e-12
    )
