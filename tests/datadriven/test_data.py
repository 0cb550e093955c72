"""Tests for the `Dataset` container."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zonoreach.datadriven.data import Dataset


def _trajectories(
    rng: np.random.Generator, lengths: list[int], n: int = 3, m: int = 2
) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(rng.normal(size=(n, T + 1)), rng.normal(size=(m, T))) for T in lengths]


def test_construction_copies_and_freezes() -> None:
    rng = np.random.default_rng(0)
    Xm, Xp, Um = rng.normal(size=(3, 5)), rng.normal(size=(3, 5)), rng.normal(size=(2, 5))
    d = Dataset(Xm, Xp, Um)
    assert (d.n_states, d.n_inputs, d.n_samples, d.n_trajectories) == (3, 2, 5, 1)
    np.testing.assert_array_equal(d.trajectory_ids, np.zeros(5))
    Xm[0, 0] = 99.0
    assert d.X_minus[0, 0] != 99.0
    for arr in (d.X_minus, d.X_plus, d.U_minus, d.trajectory_ids):
        assert not arr.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.X_minus = Xm  # type: ignore[misc]
    assert "n_samples=5" in repr(d)


def test_from_trajectories_matches_manual_split() -> None:
    rng = np.random.default_rng(1)
    trajs = _trajectories(rng, [4, 1, 6])
    d = Dataset.from_trajectories(trajs)
    assert d.n_samples == 11
    np.testing.assert_array_equal(d.trajectory_starts, [0, 4, 5])
    np.testing.assert_array_equal(d.trajectory_ids, [0] * 4 + [1] + [2] * 6)
    col = 0
    for X, U in trajs:
        for k in range(U.shape[1]):
            np.testing.assert_array_equal(d.X_minus[:, col], X[:, k])
            np.testing.assert_array_equal(d.X_plus[:, col], X[:, k + 1])
            np.testing.assert_array_equal(d.U_minus[:, col], U[:, k])
            col += 1
    # No column pairs the last state of one trajectory with the first of the next.
    firsts = {tuple(X[:, 0]) for X, _ in trajs[1:]}
    assert not any(tuple(d.X_plus[:, i]) in firsts for i in range(d.n_samples))


@settings(max_examples=40, deadline=None)
@given(lengths=st.lists(st.integers(1, 8), min_size=1, max_size=6), seed=st.integers(0, 99))
def test_from_trajectories_properties(lengths: list[int], seed: int) -> None:
    d = Dataset.from_trajectories(_trajectories(np.random.default_rng(seed), lengths))
    assert d.n_samples == sum(lengths)
    assert d.n_trajectories == len(lengths)
    np.testing.assert_array_equal(d.trajectory_starts, np.cumsum([0] + lengths[:-1]))
    same = d.trajectory_ids[1:] == d.trajectory_ids[:-1]
    np.testing.assert_array_equal(d.X_plus[:, :-1][:, same], d.X_minus[:, 1:][:, same])


def test_concat_keeps_trajectories_apart() -> None:
    rng = np.random.default_rng(2)
    a = Dataset.from_trajectories(_trajectories(rng, [3, 2]))
    b = Dataset.from_trajectories(_trajectories(rng, [4]))
    c = a.concat(b)
    assert c.n_samples == 9 and c.n_trajectories == 3
    np.testing.assert_array_equal(c.trajectory_ids, [0, 0, 0, 1, 1, 2, 2, 2, 2])
    np.testing.assert_array_equal(c.X_minus, np.hstack((a.X_minus, b.X_minus)))
    np.testing.assert_array_equal(c.U_minus, np.hstack((a.U_minus, b.U_minus)))
    # Concatenating a dataset with itself still yields distinct trajectories.
    assert a.concat(a).n_trajectories == 4
    with pytest.raises(TypeError, match="other"):
        a.concat("x")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_states"):
        a.concat(Dataset(np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1))))


def test_regressors() -> None:
    rng = np.random.default_rng(3)
    d = Dataset(rng.normal(size=(4, 6)), rng.normal(size=(4, 6)), rng.normal(size=(2, 6)))
    np.testing.assert_array_equal(d.regressors(), np.vstack((d.X_minus, d.U_minus)))
    np.testing.assert_array_equal(
        d.regressors(exclude_states=(0, 1)), np.vstack((d.X_minus[2:], d.U_minus))
    )
    with pytest.raises(ValueError, match="exclude_states"):
        d.regressors(exclude_states=(4,))
    with pytest.raises(ValueError, match="exclude_states"):
        d.regressors(exclude_states=(1, 1))


def test_validation_names_the_argument() -> None:
    z = np.zeros((3, 4))
    u = np.zeros((2, 4))
    with pytest.raises(ValueError, match="X_minus must be a matrix"):
        Dataset(np.zeros(4), z, u)
    with pytest.raises(ValueError, match="X_plus must have 3 rows"):
        Dataset(z, np.zeros((2, 4)), u)
    with pytest.raises(ValueError, match="X_plus must have 4 columns"):
        Dataset(z, np.zeros((3, 5)), u)
    with pytest.raises(ValueError, match="U_minus must have 4 columns"):
        Dataset(z, z, np.zeros((2, 3)))
    bad = z.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="X_plus must be finite"):
        Dataset(z, bad, u)
    with pytest.raises(ValueError, match="U_minus must be finite"):
        Dataset(z, z, np.full((2, 4), np.inf))
    with pytest.raises(ValueError, match="at least one column"):
        Dataset(np.zeros((3, 0)), np.zeros((3, 0)), np.zeros((2, 0)))
    with pytest.raises(ValueError, match="trajectory_ids must have shape"):
        Dataset(z, z, u, np.zeros(3, dtype=int))
    with pytest.raises(ValueError, match="non-decreasing"):
        Dataset(z, z, u, np.array([0, 1, 0, 1]))
    with pytest.raises(ValueError, match="trajectory_ids must be integers"):
        Dataset(z, z, u, np.array([0.0, 0.5, 1.0, 1.0]))
    with pytest.raises(TypeError, match="X_minus must be array-like"):
        Dataset("abc", z, u)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="at least one"):
        Dataset.from_trajectories([])
    with pytest.raises(ValueError, match=r"trajectories\[0\] X must have at least 2 columns"):
        Dataset.from_trajectories([(np.zeros((3, 1)), np.zeros((2, 0)))])
    with pytest.raises(ValueError, match=r"trajectories\[0\] U must have 2 columns"):
        Dataset.from_trajectories([(np.zeros((3, 3)), np.zeros((2, 3)))])
    with pytest.raises(ValueError, match=r"trajectories\[1\] has \(n, m\)"):
        Dataset.from_trajectories(
            [(np.zeros((3, 3)), np.zeros((2, 2))), (np.zeros((2, 3)), np.zeros((2, 2)))]
        )
    with pytest.raises(ValueError, match=r"trajectories\[0\] must be a pair"):
        Dataset.from_trajectories([np.zeros((3, 3))])  # type: ignore[list-item]
