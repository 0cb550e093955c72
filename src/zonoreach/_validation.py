"""Boundary validation shared by every layer: shapes, dtypes and finiteness.

Each helper raises `ValueError` or `TypeError` with a message that names the argument, so
that a user never sees a NumPy traceback from deep inside the library.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def as_float_array(x: Any, name: str) -> FloatArray:
    """Return ``x`` as a float64 array, raising `TypeError` naming ``name`` if impossible.

    Only real numbers are accepted: complex input would lose its imaginary part (NumPy
    merely warns), and booleans or strings would silently become 0/1 or parsed numbers.
    The result may share memory with ``x``; constructors that keep it copy it (`readonly`).
    """
    if isinstance(x, (str, bytes, bool, np.bool_)) or x is None:
        raise TypeError(f"{name} must be array-like of real numbers, got {type(x).__name__}")
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be array-like of real numbers: {exc}") from None
    kind = raw.dtype.kind
    if kind == "f" and raw.dtype == np.float64:
        return raw
    if kind not in "iufO":
        what = {"c": "complex", "b": "boolean", "U": "string", "S": "bytes"}.get(kind, "")
        raise TypeError(
            f"{name} must be array-like of real numbers, got {what or raw.dtype} values"
            f" (dtype {raw.dtype})"
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", np.exceptions.ComplexWarning)
            arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError, np.exceptions.ComplexWarning) as exc:
        raise TypeError(f"{name} must be array-like of real numbers: {exc}") from None
    if kind == "O" and any(isinstance(e, (bool, np.bool_, complex, str)) for e in raw.flat):
        raise TypeError(f"{name} must be array-like of real numbers, got mixed values")
    return arr


#: Up to this many values, `all_finite` tests Python floats: NumPy's reduction alone
#: costs more than ``math.isfinite`` on each of them (a state, a plan: the hot paths;
#: a compiled loop costs more too, in its call).
_FEW = 32


def all_finite(arr: FloatArray) -> bool:
    """Return whether every value of the float array ``arr`` (any shape) is finite:
    ``numpy.isfinite(arr).all()``, as Python floats up to `_FEW` values."""
    if arr.size <= _FEW:
        return all(map(math.isfinite, arr.ravel().tolist()))
    return bool(np.isfinite(arr).all())  # (the method: half np.all's cost)


def _check_finite(arr: FloatArray, name: str) -> None:
    """Raise ValueError naming ``name`` unless every value of the float ``arr`` is finite."""
    if not all_finite(arr):
        raise ValueError(f"{name} must be finite (no NaN or inf)")


def _sized(arr: FloatArray, name: str, finite: bool, *sizes: tuple[int | None, str]) -> FloatArray:
    """Return ``arr`` after checking ``arr.shape[axis]`` against ``sizes[axis]`` (skipped
    where None; the message names the size by its template) and, if ``finite``, its values.
    """
    for axis, (size, unit) in enumerate(sizes):
        if size is not None and arr.shape[axis] != size:
            raise ValueError(f"{name} must have {unit.format(size)}, got {arr.shape[axis]}")
    if finite:
        _check_finite(arr, name)
    return arr


def as_vector(x: Any, name: str, dim: int | None = None, *, finite: bool = True) -> FloatArray:
    """Return ``x`` as a 1-D float array of length ``dim`` (if given).

    Scalars are accepted only when ``dim`` is 1 or None (they become shape (1,)).
    """
    arr = as_float_array(x, name)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a vector (1-D), got shape {arr.shape}")
    return _sized(arr, name, finite, (dim, "length {}"))


def as_matrix(
    x: Any,
    name: str,
    rows: int | None = None,
    cols: int | None = None,
    *,
    finite: bool = True,
) -> FloatArray:
    """Return ``x`` as a 2-D float array with the given number of rows / columns (if given)."""
    arr = as_float_array(x, name)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a matrix (2-D), got shape {arr.shape}")
    return _sized(arr, name, finite, (rows, "{} rows"), (cols, "{} columns"))


def as_points(x: Any, name: str, dim: int) -> tuple[FloatArray, bool]:
    """Return points as a (k, dim) array and whether a single (dim,) point was given."""
    arr = as_float_array(x, name)
    single = arr.ndim == 1
    if single:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(f"{name} must have shape ({dim},) or (k, {dim}), got {np.shape(x)}")
    _check_finite(arr, name)
    return arr, single


def as_positive_int(x: Any, name: str, *, minimum: int = 1) -> int:
    """Return ``x`` as an int >= ``minimum``, raising `TypeError`/`ValueError` naming ``name``."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(x).__name__}")
    if int(x) < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {x}")
    return int(x)


def as_real_scalar(x: Any, name: str) -> float:
    """Return ``x`` as a finite float, raising `TypeError`/`ValueError` naming ``name``.

    Accepts Python and NumPy real numbers (and 0-d real arrays); rejects bool, complex,
    strings, NaN and inf.
    """
    if isinstance(x, np.ndarray) and x.ndim == 0 and x.dtype.kind in "iuf":
        x = x[()]
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(x).__name__}")
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {x}")
    return v


def as_nonnegative_float(x: Any, name: str) -> float:
    """Return ``x`` as a finite float >= 0."""
    v = as_real_scalar(x, name)
    if v < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {x}")
    return v


def as_bool(x: Any, name: str) -> bool:
    """Return ``x`` as a bool; TypeError naming ``name`` unless it is a bool or ``np.bool_``."""
    if not isinstance(x, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool, got {type(x).__name__}")
    return bool(x)


def as_tolerance(x: Any, name: str = "tol") -> float:
    """Return a tolerance: a finite float >= 0 (NaN would make every comparison False)."""
    return as_nonnegative_float(x, name)


_F64 = np.dtype(np.float64)


def readonly(arr: Any) -> FloatArray:
    """Return a read-only, C-contiguous float64 array of the values of ``arr``.

    The result never shares memory with ``arr``, so no one can change it by writing into
    ``arr`` (or into the array ``arr`` wraps): a float64 ndarray is copied once (C
    order); anything else is converted by `numpy.ascontiguousarray`, and the conversion
    copied in turn unless it is a new array (``np.may_share_memory``: a bounds test that
    may report overlap where there is none, which costs only a copy). Cost: one copy of
    ``arr``, O(size). A scalar or 0-d array becomes shape (1,), as in ``ascontiguousarray``.

    The first case tests the dtype by equality, not identity: arrays made by numba's
    kernels carry a float64 dtype object of their own, which ``ascontiguousarray(a,
    dtype=float)`` answers with a new view rather than ``a`` itself.
    """
    if type(arr) is np.ndarray and arr.dtype == _F64 and arr.ndim:
        out = arr.astype(_F64, order="C")  # a copy, with NumPy's own dtype object
    else:
        out = np.ascontiguousarray(arr, dtype=float)
        if out is arr or np.may_share_memory(out, arr):
            out = out.copy()
    out.setflags(write=False)
    return out


_T = TypeVar("_T")


def trusted_instance(cls: type[_T], **fields: Any) -> _T:
    """Return an instance of the (frozen) dataclass ``cls`` with ``fields`` as given.

    No ``__init__``, ``__post_init__`` or checks run: the fields go straight into the
    instance dict (a frozen dataclass has no ``__setattr__``), for hot paths whose values
    are already validated and derived (e.g. `zonoreach.adjust.adjustment.PlanProblem`).
    """
    out = object.__new__(cls)
    out.__dict__.update(fields)
    return out  # type: ignore[no-any-return]


def frozen(arr: NDArray[Any]) -> NDArray[Any]:
    """Return a read-only copy of ``arr`` (any dtype)."""
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out


def as_rng(rng: Any, name: str = "rng", *, allow_none: bool = True) -> np.random.Generator:
    """Return a ``numpy.random.Generator`` from ``rng``: a Generator, an int seed or None.

    A Generator is returned as it is (shared state, so draws advance it); an int (not a
    bool) seeds a new one; ``None`` gives a fresh unseeded one when ``allow_none``.

    Raises
    ------
    TypeError
        If ``rng`` is anything else, naming the argument ``name``.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if (rng is None and allow_none) or (
        isinstance(rng, (int, np.integer)) and not isinstance(rng, bool)
    ):
        return np.random.default_rng(rng)
    expected = "a numpy.random.Generator, an int seed" + (" or None" if allow_none else "")
    raise TypeError(f"{name} must be {expected}, got {type(rng).__name__}")
