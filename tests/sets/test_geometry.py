import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from zonoreach.sets._geometry import merge_parallel, merge_parallel_padded


def _matrix(draw, cols: int) -> np.ndarray:
    # Entries from a small grid, so exactly parallel, opposite and zero columns are common.
    vals = draw(
        st.lists(
            st.sampled_from([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0]),
            min_size=2 * cols,
            max_size=2 * cols,
        )
    )
    return np.array(vals).reshape(2, cols)


@st.composite
def matrix_lists(draw):
    k = draw(st.integers(1, 6))
    return [_matrix(draw, draw(st.integers(0, 7))) for _ in range(k)]


@given(matrix_lists())
def test_padded_merge_equals_merge_of_each_matrix(mats):
    out = merge_parallel_padded(mats)
    assert out.shape[0] == len(mats)
    for k, G in enumerate(mats):
        ref = merge_parallel(G)
        p = ref.shape[1]
        np.testing.assert_allclose(out[k, :, :p], ref, atol=1e-15)
        assert not np.any(out[k, :, p:])


def test_padded_merge_random_matrices_and_empty_cases(rng):
    mats = [rng.normal(size=(2, p)) for p in (0, 1, 5, 30)]
    mats.append(np.zeros((2, 3)))
    out = merge_parallel_padded(mats)
    assert out.shape == (5, 2, 30)
    for k, G in enumerate(mats):
        ref = merge_parallel(G)
        np.testing.assert_allclose(out[k, :, : ref.shape[1]], ref)
    assert merge_parallel_padded([]).shape == (0, 2, 0)
    assert merge_parallel_padded([np.zeros((2, 0))]).shape == (1, 2, 0)


@given(matrix_lists())
def test_axis_merge_is_the_same_set(mats):
    # Same zonotope: the same support function (sum |d . g|) in every direction.
    from zonoreach.sets._geometry import merge_axis_padded

    out = merge_axis_padded(mats)
    D = np.array([[np.cos(t), np.sin(t)] for t in np.linspace(0, np.pi, 37)])
    for k, G in enumerate(mats):
        np.testing.assert_allclose(
            np.abs(D @ out[k]).sum(axis=1), np.abs(D @ G).sum(axis=1), atol=1e-12
        )
        # No generator is lost or invented: the non-axis columns come back in order.
        keep = (G[0] != 0) & (G[1] != 0)
        np.testing.assert_array_equal(out[k][:, 2 : 2 + keep.sum()], G[:, keep])
