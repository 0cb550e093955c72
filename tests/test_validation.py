"""Tests of the boundary helpers of `zonoreach._validation` that the layers share."""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
import pytest

from zonoreach._validation import all_finite, as_matrix, as_vector, readonly


class _Wrapper:
    """An array-like that hands out the very array it keeps (as a pandas Series may)."""

    def __init__(self, values: np.ndarray) -> None:
        self.values = values

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        if dtype is None or np.dtype(dtype) == self.values.dtype:
            return self.values
        return self.values.astype(dtype)


def _own_dtype_array() -> np.ndarray:
    """A float64 array whose dtype object is not NumPy's own (as numba's cached kernels
    return: their dtype is unpickled), so that ``ascontiguousarray(a, dtype=float)``
    answers a new view of it."""
    dtype = pickle.loads(pickle.dumps(np.dtype(np.float64)))
    assert dtype is not np.dtype(np.float64)
    return np.arange(12.0).astype(dtype)


def _inputs() -> dict[str, Any]:
    base = np.arange(12.0).reshape(3, 4)
    frozen_owner = np.arange(5.0)
    frozen_owner.setflags(write=False)
    frozen_view = base[1]
    frozen_view = frozen_view.view()
    frozen_view.setflags(write=False)  # read-only, but its base is writable
    own = _own_dtype_array()
    return {
        "float64": np.arange(6.0),
        "read-only owner": frozen_owner,
        "read-only view of a writable array": frozen_view,
        "row view": base[1],
        "strided": base[:, ::2],
        "transposed": base.T,
        "fortran": np.asfortranarray(base),
        "int64": np.arange(6),
        "int32": np.arange(6, dtype=np.int32),
        "float32": np.arange(6, dtype=np.float32),
        "big-endian": np.arange(6.0).astype(">f8"),
        "kernel dtype": own,
        "kernel dtype view": own[2:8],
        "kernel dtype strided": own[::3],
        "0-d": np.array(2.5),
        "scalar": np.float64(2.5),
        "list": [1.0, 2.0, 3.0],
        "nested list": [[1, 2], [3, 4]],
        "tuple": (1.0, 2.0),
        "list of arrays": [base[0], base[2]],
        "array-like keeping its array": _Wrapper(np.arange(4.0)),
    }


def _arrays_inside(x: Any) -> list[np.ndarray]:
    """The ndarrays whose memory ``x`` exposes (itself, its base, what it wraps)."""
    if isinstance(x, _Wrapper):
        return [x.values]
    if isinstance(x, np.ndarray):
        return [x] if x.base is None else [x, x.base]
    if isinstance(x, (list, tuple)):
        return [a for e in x for a in _arrays_inside(e)]
    return []


@pytest.mark.parametrize("name", list(_inputs()))
def test_readonly_never_aliases_its_input(name: str) -> None:
    x = _inputs()[name]
    expected = np.array(np.asarray(x, dtype=float), ndmin=1)  # an independent copy
    inside = _arrays_inside(x)
    writable = [a.flags.writeable for a in inside]
    out = readonly(x)
    assert type(out) is np.ndarray and out.dtype is np.dtype(np.float64)  # NumPy's own
    assert out.flags.c_contiguous and not out.flags.writeable
    assert out.shape == expected.shape and np.array_equal(out, expected)
    for a, was in zip(inside, writable, strict=True):
        assert not np.shares_memory(out, a)  # the exact test, not the bounds one
        assert a.flags.writeable == was  # the input is left as it was
    for a in inside:  # writing into the input leaves the result as it was
        if a.flags.writeable:
            a[...] = -7
    assert np.array_equal(out, expected)


def test_readonly_copies_once() -> None:
    # A float64 array is copied, and the copy is not copied again: it owns its data.
    out = readonly(_own_dtype_array()[::2])
    assert out.base is None and out.flags.owndata
    assert readonly(np.arange(3)).flags.owndata


@pytest.mark.parametrize("size", [1, 5, 31, 32, 33, 200])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_every_non_finite_value_is_refused_at_any_size(size: int, bad: float) -> None:
    # Both ways of the check (Python floats for few values, NumPy for many), against
    # np.isfinite: each position of a bad value is found, as a vector and as a matrix.
    good = np.full(size, 1e308)  # finite extremes: their sum would overflow
    good[::2] = -1e308
    assert np.isfinite(good).all()
    assert as_vector(good, "x") is good and as_matrix(good[None], "M").shape == (1, size)
    for i in range(size):
        x = good.copy()
        x[i] = bad
        with pytest.raises(ValueError, match="^x must be finite"):
            as_vector(x, "x")
        with pytest.raises(ValueError, match="^M must be finite"):
            as_matrix(x.reshape(1, size).T, "M")  # a transposed view of x


def test_all_finite_is_numpys_isfinite():
    """`all_finite` (the filter's check of its state and plan, and of every validated
    array) is ``numpy.isfinite(a).all()``: NaN, either infinity, the largest and smallest
    floats, no entry, any shape, sizes on both sides of its Python-float threshold."""
    rng = np.random.default_rng(6)
    special = [np.nan, np.inf, -np.inf, np.finfo(float).max, -np.finfo(float).max, 5e-324, -0.0]
    for _ in range(400):
        shape = tuple(int(d) for d in rng.integers(0, 9, size=int(rng.integers(1, 3))))
        a = rng.normal(size=shape)
        flat = a.reshape(-1)
        if flat.size and rng.random() < 0.6:
            flat[int(rng.integers(flat.size))] = special[int(rng.integers(len(special)))]
        for view in (a, a.T, a[::2]):
            assert all_finite(view) == bool(np.isfinite(view).all())
