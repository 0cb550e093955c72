"""Emptiness of constrained zonotopes: the LP, its dual, and solver-free certificates.

A constrained zonotope ``<c, G, A, b> = {c + G z : ||z||_inf <= 1, A z = b}`` is non-empty
if and only if the optimal value of

    v* = min { v : A z = b, |z_i| <= v  for all i }                          (P)

satisfies ``v* <= 1`` (Scott et al. 2016).  Its LP dual is

    v* = max { b^T lam : ||A^T lam||_1 <= 1 },                                (D)

so any ``lam`` proves ``v* >= b^T lam / ||A^T lam||_1`` (weak duality); with ``b^T lam >
||A^T lam||_1`` it proves emptiness without trusting the solver.  At an optimum with a
unique dual, ``lam = dv*/db``; every backend is normalised to this sign.  When ``A z = b``
has no solution at all, ``v* = inf`` and the least-squares residual ``r = b - A z_ls``
(which satisfies ``A^T r = 0`` and ``b^T r = ||r||^2 > 0``) is a Farkas certificate.

(P) is solved with variables ``[z (p), v]``, rows ``A z = b``, ``z - v <= 0`` and
``-z - v <= 0``: ``nc + 2 p`` rows and ``p + 1`` columns (HiGHS gets the equivalent bounded
form ``z = v 1 - 2 u``, ``0 <= u <= v``, with ``nc + p`` rows).  Backends:

- ``"highs"`` (default): highspy, model built once, warm-started dual simplex when only
  ``b`` changes; exact vertex solutions and vertex duals.  Median times, 2-D zonotope with
  10/40/120 generators vs a box (``benchmarks/test_sets.py``, 2 shared cores under load):
  one-shot 0.42/0.60/1.04 ms; re-solve after a small move of ``b`` 90/107/148 us; after a
  jump 158/325/853 us.
- ``"clarabel"``: interior point with ``update(b=...)`` (no warm start; ``A z = b`` is
  checked by least squares first, as interior points stall on inconsistent equalities);
  one-shot 0.29/0.52/1.07 ms, re-solve 132/250/522 us (small move), 135/252/577 us (jump);
  v* accurate to ~1e-8 only, so near-touching cases stay undecided.
- ``"cvxpy"``: a ``Parameter`` right-hand side, solved by Clarabel; 1.0-1.7 ms per
  re-solve, 4-5 ms one-shot.
- ``"scipy"``: ``scipy.optimize.linprog`` (HiGHS), rebuilt per call; 1.8-3.6 ms.

Before solving, rows of ``(A, b)`` are scaled by powers of two (exact) to unit max-norm;
entries below 1e-12 of their row, and rows below 1e-12 of the largest row, are hidden from
the solvers, and such rows are judged on their own.

The solver is never trusted for "empty": a dual or Farkas certificate must verify in
plain NumPy (`EmptinessCertificate.verify`, with a margin that also rules out every
approximate witness, ``|A_i z - b_i| <= tol (||A_i||_1 + |b_i|)`` for every row ``i``),
and values of v* within the backend's accuracy of 1 are reported as touching, not empty.
Every tolerance is relative (to a row, or to v* = 1), so verdicts do not depend on the
units: a pair of sets at 1e-9 m decides as the same pair at 1 m or 1e9 m.

`nearest_point` computes the Euclidean projection onto a constrained zonotope (a QP).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from zonoreach._validation import readonly

__all__ = [
    "BACKENDS",
    "DEFAULT_BACKEND",
    "EmptinessCertificate",
    "EmptinessLP",
    "EmptinessResult",
    "SolverError",
    "nearest_point",
    "solve_emptiness",
]

BACKENDS: tuple[str, ...] = ("highs", "clarabel", "cvxpy", "scipy")
"""Names accepted by the ``backend`` argument."""

DEFAULT_BACKEND: str = "highs"
"""Backend used when ``backend=None``: exact simplex, and the fastest for warm re-solves
(`EmptinessLP` with a slowly moving ``b``) in ``benchmarks/test_sets.py``."""

# Accuracy of v* that each backend reaches on this LP.  Simplex (HiGHS) returns a vertex,
# accurate to rounding (measured <1e-13 at v* = 1); the interior-point solvers stop at a
# relative gap of ~1e-8 (measured up to 2e-8 at v* = 1, 5e-7 seen on harder instances), so a
# smaller distance of v* to 1 counts as touching and is never reported empty.
_BACKEND_ACCURACY: dict[str, float] = {
    "highs": 1e-9,
    "scipy": 1e-9,
    "clarabel": 1e-6,
    "cvxpy": 1e-6,
}

_EPS = float(np.finfo(np.float64).eps)
# Rows of A are scaled by powers of two to max-norm in [0.5, 1) before solving; scaled
# right-hand sides beyond _MAX_SCALED_RHS are never passed to a solver (HiGHS reads |b| >=
# 1e20 as an infinite bound).
_MAX_SCALED_RHS = 1e12
_SNAP = 1e-12


class SolverError(RuntimeError):
    """Raised when an LP/QP backend stops without an optimal or infeasible verdict.

    Parameters
    ----------
    backend : str
        Name of the backend, one of `BACKENDS` (or ``"clarabel"`` for `nearest_point`).
    status : str
        The backend's own status string.
    detail : str, optional
        Extra text appended to the message.

    Examples
    --------
    >>> err = SolverError("highs", "Time limit reached", "after 1.0 s")
    >>> str(err), isinstance(err, RuntimeError)
    ("highs backend failed with status 'Time limit reached': after 1.0 s", True)
    """

    def __init__(self, backend: str, status: str, detail: str = "") -> None:
        self.backend = backend
        self.status = status
        msg = f"{backend} backend failed with status {status!r}"
        super().__init__(f"{msg}: {detail}" if detail else msg)


class _HasConstraints(Protocol):
    @property
    def center(self) -> NDArray[np.float64]: ...

    @property
    def generators(self) -> NDArray[np.float64]: ...

    @property
    def A(self) -> NDArray[np.float64]: ...

    @property
    def b(self) -> NDArray[np.float64]: ...


# ---------------------------------------------------------------------------------------
# Certificates
# ---------------------------------------------------------------------------------------


def _inf_norm(x: NDArray[np.float64]) -> float:
    return float(np.max(np.abs(x))) if x.size else 0.0


@dataclass(frozen=True)
class EmptinessCertificate:
    """Proof that a constrained zonotope is empty (dual, Farkas) or non-empty (witness).

    A certificate is checked by `verify` with plain NumPy, without any solver.

    Attributes
    ----------
    kind : {"dual", "farkas", "witness"}
        ``"dual"``: ``lam`` with ``b^T lam > ||A^T lam||_1`` proves ``v* > 1`` (empty) by weak
        duality.  ``"farkas"``: ``lam`` with ``A^T lam = 0`` and ``b^T lam > 0`` proves that
        ``A z = b`` has no solution (empty).  ``"witness"``: factors ``z`` with
        ``||z||_inf <= 1`` and ``A z = b`` prove non-emptiness; ``c + G z`` is in the set.
    lam : ndarray, shape (nc,), or None
        Dual or Farkas vector (``None`` for a witness).  Dual certificates are normalised so
        that ``||A^T lam||_1 = 1``; Farkas certificates so that ``b^T lam = 1``.
    z : ndarray, shape (p,), or None
        Witness factors (``None`` for dual/Farkas certificates).

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> C = SimpleNamespace(center=np.zeros(1), generators=np.ones((1, 1)),
    ...                     A=np.array([[1.0]]), b=np.array([2.0]))
    >>> EmptinessCertificate("dual", np.array([1.0]), None).verify(C)
    True
    >>> EmptinessCertificate("witness", None, np.array([2.0])).verify(C)
    False
    """

    kind: Literal["dual", "farkas", "witness"]
    lam: NDArray[np.float64] | None
    z: NDArray[np.float64] | None

    def __post_init__(self) -> None:
        if self.kind not in ("dual", "farkas", "witness"):
            raise ValueError(f"kind must be 'dual', 'farkas' or 'witness', got {self.kind!r}")
        for name in ("lam", "z"):
            val = getattr(self, name)
            if val is not None:
                arr = np.array(_real_or_raise(val, name), dtype=np.float64)
                if arr.ndim != 1:
                    raise ValueError(f"{name} must be a vector (1-D), got shape {arr.shape}")
                if not np.isfinite(arr).all():
                    raise ValueError(f"{name} must be finite (no NaN or inf)")
                arr.setflags(write=False)
                object.__setattr__(self, name, arr)
        needed = "z" if self.kind == "witness" else "lam"
        if getattr(self, needed) is None:
            raise ValueError(f"a {self.kind!r} certificate needs {needed}")

    def verify(self, C: _HasConstraints, tol: float = 1e-9) -> bool:
        """Return whether the certificate proves its claim about ``C`` (no solver used).

        Parameters
        ----------
        C : object
            Anything with attributes ``center`` (n,), ``generators`` (n, p), ``A`` (nc, p)
            and ``b`` (nc,), e.g. a `ConZonotope`.
        tol : float, optional
            Relative tolerance, see `verify_constraints`.

        Returns
        -------
        bool
            ``True`` if the certificate is valid for ``C``; ``False`` otherwise (including a
            certificate of the wrong shape).
        """
        return self.verify_constraints(C.A, C.b, tol=tol)

    def verify_constraints(self, A: ArrayLike, b: ArrayLike, tol: float = 1e-9) -> bool:
        """Return whether the certificate is valid for the constraints ``A z = b``.

        Tolerances are relative to each row, so that the verdict does not change when the
        whole problem, or one row of ``(A, b)``, is rescaled (the LP's value ``v*`` does
        not).  With the witness residual tolerance of row ``i``,
        ``eps_i = tol (||A_i||_1 + |b_i|)`` (the size of the terms of ``A_i z - b_i`` for
        ``||z||_inf <= 1``), the checks are (norms evaluated in float64; "exceeds" means by
        more than a bound on the rounding error of the sums):

        - witness: ``||z||_inf <= 1 + tol`` and ``|A_i z - b_i| <= eps_i`` for every row.
        - dual: ``b.lam - (1 + tol) ||A^T lam||_1 - sum_i |lam_i| eps_i`` exceeds 0.  For
          every ``z`` with ``|A_i z - b_i| <= eps_i``, ``||A^T lam||_1 ||z||_inf >= lam.A z
          >= b.lam - sum_i |lam_i| eps_i``, so this proves ``||z||_inf > 1 + tol``: the set
          is empty and no witness can verify at the same ``tol``.  The test is invariant
          to rescaling ``lam`` by a positive factor, so a rescaled vector is judged on its
          merits.
        - farkas: the dual inequality, and ``||A^T lam||_1 <= tol sum_i |lam_i| ||A_i||_1``
          (an approximate ray, ``A^T lam = 0``, relative to the size of its terms), which
          then proves that no ``z`` meets every row within ``eps_i``: ``A z = b`` is
          inconsistent, by more than the witness tolerance.

        Parameters
        ----------
        A : array_like, shape (nc, p)
            Constraint matrix.
        b : array_like, shape (nc,)
            Constraint right-hand side.
        tol : float, optional
            Relative tolerance (finite, ``>= 0``).

        Returns
        -------
        bool
            Whether the certificate holds.

        Raises
        ------
        ValueError
            If ``tol`` is not a finite number ``>= 0``.

        Examples
        --------
        >>> import numpy as np
        >>> A = np.array([[1.0, 1.0], [1.0, 1.0]]); b = np.array([0.0, 1.0])
        >>> EmptinessCertificate("farkas", np.array([-1.0, 1.0]), None).verify_constraints(A, b)
        True

        The verdict does not depend on the units (here nanometres):

        >>> cert = EmptinessCertificate("dual", np.array([1.0, 0.0]), None)
        >>> [cert.verify_constraints(s * np.eye(2), s * np.array([1.5, 0.0])) for s in (1e-9, 1e9)]
        [True, True]
        """
        tol = _check_tol(tol, "tol", upper=math.inf)
        return self._holds(_real_or_raise(A, "A"), _real_or_raise(b, "b"), tol)

    def _holds(self, A_: NDArray[np.float64], b_: NDArray[np.float64], tol: float) -> bool:
        """`verify_constraints` on float64 arrays and a checked ``tol`` (no validation)."""
        if A_.ndim != 2 or b_.ndim != 1 or A_.shape[0] != b_.shape[0]:
            return False
        # Overflow (huge lam, z or A) makes a term inf/nan and the comparison False.
        with np.errstate(over="ignore", invalid="ignore"):
            abs_A = np.abs(A_)
            row_1 = abs_A.sum(axis=1)
            abs_b = np.abs(b_)
            eps = tol * (row_1 + abs_b)
            if self.kind == "witness":
                z = self.z
                if z is None or z.shape != (A_.shape[1],) or not np.isfinite(z).all():
                    return False
                resid = np.abs(A_ @ z - b_)
                z_max = float(np.abs(z).max()) if z.size else 0.0
                return bool(z_max <= 1.0 + tol and np.all(resid <= eps))
            lam = self.lam
            if lam is None or lam.shape != (A_.shape[0],) or not np.isfinite(lam).all():
                return False
            abs_lam = np.abs(lam)
            s = float(np.abs(A_.T @ lam).sum())
            margin = float(b_ @ lam) - (1.0 + tol) * s - float(abs_lam @ eps)
            # Rounding of the sums: each of k terms errs by <= k eps_mach sum|terms|
            # (Higham, Thm 3.1, generously); a margin below that is not trusted.
            k = A_.shape[0] + A_.shape[1] + 1
            guard = 2.0 * k * _EPS * float(abs_b @ abs_lam + abs_lam @ row_1)
            margin_ok = margin > guard
            if self.kind == "dual":
                return bool(margin_ok)
            ray_ok = s <= tol * float(abs_lam @ row_1)
            return bool(margin_ok and ray_ok)

    def point(self, C: _HasConstraints) -> NDArray[np.float64] | None:
        """Return the witness point ``c + G z`` (shape (n,)), or ``None`` if not a witness.

        Parameters
        ----------
        C : object
            Anything with ``center`` (n,) and ``generators`` (n, p).

        Returns
        -------
        ndarray, shape (n,), or None
            The point of ``C`` that the witness certifies.

        Raises
        ------
        ValueError
            If ``z`` does not match the number of generators of ``C``.

        Examples
        --------
        >>> from zonoreach.sets import Zonotope
        >>> C = Zonotope([1.0, 0.0], [[1.0, 0.0], [0.0, 2.0]]).to_conzonotope()
        >>> EmptinessCertificate("witness", None, np.array([0.5, -0.5])).point(C)
        array([ 1.5, -1. ])
        >>> EmptinessCertificate("dual", np.array([1.0]), None).point(C) is None
        True
        """
        if self.kind != "witness" or self.z is None:
            return None
        G = np.asarray(C.generators, dtype=np.float64)
        c = np.asarray(C.center, dtype=np.float64)
        if G.ndim != 2 or G.shape[1] != self.z.shape[0]:
            raise ValueError(
                f"C: generators of shape {G.shape} do not match witness z of shape {self.z.shape}"
            )
        return np.asarray(c + G @ self.z, dtype=np.float64)


# ---------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EmptinessResult:
    """Return value of `solve_emptiness` / `EmptinessLP.solve`.

    Attributes
    ----------
    v : float
        ``v*`` of (P); ``0.0`` when nc = 0; ``math.inf`` when ``A z = b`` is inconsistent
        by more than the witness tolerance ``tol (||A_i||_1 + |b_i|)`` (a system consistent
        to within it is solved at the least-squares projection ``A z_ls`` of ``b``).  When
        a single row proves emptiness before any LP (``|b_i|`` beyond ``1e12`` times row
        ``i`` of ``A``; status ``"row certificate"``), ``v`` is that row's lower bound
        ``|b_i| / ||A_i||_1``.
    empty : bool
        ``True`` only if `certificate` is a dual or Farkas certificate that
        `EmptinessCertificate.verify_constraints` accepts at ``tol`` and ``v`` is not
        within ``touch_tol`` of 1.  ``False`` means non-empty or touching (undecidable
        at the solver's accuracy); callers that need safety should treat ``False`` as
        "possibly intersecting".
    z : ndarray, shape (p,), or None
        The minimiser ``z`` of (P) (``||z||_inf = v``); ``None`` when infeasible.
    lam : ndarray, shape (nc,)
        Dual vector of ``A z = b`` with the sign convention ``lam = dv*/db``; when
        infeasible, the Farkas ray (``b^T lam = 1``).
    certificate : EmptinessCertificate
        Dual/Farkas certificate when ``empty``; otherwise a witness.  A witness verifies at
        ``tol`` when ``v <= 1`` is clear; for touching results only at a tolerance of the
        order of ``|v - 1|``.
    backend : str
        Backend that solved the LP.
    status : str
        The backend's status string (``"trivial"`` when no solver was needed).
    touch_tol : float
        Tolerance on ``|v - 1|`` below which the result counts as touching.

    Examples
    --------
    >>> r = solve_emptiness(np.array([[1.0, 1.0]]), np.array([1.5]))  # z1 + z2 = 1.5
    >>> r.empty, round(r.v, 6), r.touching, r.certificate.kind
    (False, 0.75, False, 'witness')
    >>> r = solve_emptiness(np.array([[1.0, 1.0]]), np.array([3.0]))
    >>> r.empty, r.certificate.kind, r.certificate.verify_constraints([[1.0, 1.0]], [3.0])
    (True, 'dual', True)
    """

    v: float
    empty: bool
    z: NDArray[np.float64] | None
    lam: NDArray[np.float64]
    certificate: EmptinessCertificate
    backend: str
    status: str
    touch_tol: float = field(default=1e-9)

    @property
    def touching(self) -> bool:
        """Return whether ``|v* - 1| <= touch_tol`` (the sets touch, to solver accuracy)."""
        return bool(abs(self.v - 1.0) <= self.touch_tol)

    def point(self, C: _HasConstraints) -> NDArray[np.float64] | None:
        """Return the witness point ``c + G z`` of ``C`` when non-empty, else ``None``.

        Parameters
        ----------
        C : object
            Anything with ``center`` (n,) and ``generators`` (n, p), e.g. the
            `ConZonotope` whose constraints were solved.

        Returns
        -------
        ndarray, shape (n,), or None
            A point of ``C``; None when the result is empty.

        Examples
        --------
        >>> from zonoreach.sets import ConZonotope
        >>> C = ConZonotope([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]], [[1.0, 1.0]], [1.0])
        >>> x = C.emptiness().point(C)
        >>> x.shape, bool(C.contains(x)), round(float(x.sum()), 6)
        ((2,), True, 1.0)
        """
        return None if self.empty else self.certificate.point(C)


# ---------------------------------------------------------------------------------------
# Input validation
# ---------------------------------------------------------------------------------------


def _as_real_array(x: ArrayLike, name: str, ndim: int) -> NDArray[np.float64]:
    """Return a finite float64 copy of ``x`` with ``ndim`` dimensions, naming ``name``."""
    arr = np.array(_real_or_raise(x, name))  # a copy, never a view of the caller's array
    if arr.ndim != ndim:
        shape = "(nc, p)" if ndim == 2 else "(nc,)"
        raise ValueError(f"{name} must be {ndim}-D of shape {shape}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite (no NaN/inf)")
    return arr


def _real_or_raise(x: ArrayLike, name: str) -> NDArray[np.float64]:
    """Return ``x`` as a float64 array (any shape), raising `TypeError` unless it is real."""
    if isinstance(x, (str, bytes)):
        raise TypeError(f"{name} must be a real array, got {type(x).__name__}")
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real array: {exc}") from None
    if raw.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real array, got dtype {raw.dtype}")
    return np.asarray(raw, dtype=np.float64)


def _check_tol(tol: float, name: str, upper: float = 1.0) -> float:
    """Return ``tol`` as a float in ``[0, upper)``, raising naming ``name`` otherwise."""
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(tol).__name__}")
    t = float(tol)
    if not (math.isfinite(t) and 0.0 <= t < upper):
        bound = f"in [0, {upper:g})" if math.isfinite(upper) else ">= 0"
        raise ValueError(f"{name} must be finite and {bound}, got {tol!r}")
    return t


def _check_backend(backend: str | None) -> str:
    name = DEFAULT_BACKEND if backend is None else backend
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS} (or None), got {backend!r}")
    return name


# ---------------------------------------------------------------------------------------
# Backends: each returns the raw optimum with lam normalised to +dv*/db
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Raw:
    feasible: bool
    v: float
    z: NDArray[np.float64] | None
    lam: NDArray[np.float64] | None
    status: str
    lam_scaled: NDArray[np.float64] | None = None  # dual of the row-scaled model


class _Model(Protocol):
    def solve(self, b: NDArray[np.float64]) -> _Raw: ...


def _dense_over_diagonals_csc(
    top: NDArray[np.float64],
    diagonals: tuple[tuple[int, float], ...],
    last_rows: NDArray[np.int32],
    last_values: NDArray[np.float64],
) -> tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.float64]]:
    """Return CSC arrays (indptr, indices, data) of a matrix of p + 1 columns.

    Column j < p is ``top[:, j]`` (rows 0..nc-1, kept dense) over one entry ``value`` at
    row ``nc + offset + j`` for each ``(offset, value)`` of ``diagonals``, that is
    ``[[top], [value_1 I], [value_2 I], ...]`` with the identities at those row offsets;
    the last column holds ``last_values`` at rows ``last_rows``. Both LP forms of (P)
    below have this layout.
    """
    # Built directly with NumPy: scipy.sparse stacking costs ~1 ms, more than the LP.
    nc, p = top.shape
    per_col = nc + len(diagonals)
    idx = np.empty((p, per_col), dtype=np.int32)
    val = np.empty((p, per_col))
    idx[:, :nc] = np.arange(nc, dtype=np.int32)
    val[:, :nc] = top.T
    for i, (offset, value) in enumerate(diagonals):
        idx[:, nc + i] = nc + offset + np.arange(p, dtype=np.int32)
        val[:, nc + i] = value
    indices = np.concatenate([idx.ravel(), last_rows])
    data = np.concatenate([val.ravel(), last_values])
    indptr = np.empty(p + 2, dtype=np.int32)
    indptr[: p + 1] = np.arange(p + 1, dtype=np.int32) * per_col
    indptr[p + 1] = indices.size
    return indptr, indices, data


def _stacked_csc(
    A: NDArray[np.float64],
) -> tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.float64]]:
    """Return CSC arrays (indptr, indices, data) of [[A, 0], [I, -1], [-I, -1]] of (P)."""
    nc, p = A.shape
    rows_v = nc + np.arange(2 * p, dtype=np.int32)
    return _dense_over_diagonals_csc(A, ((0, 1.0), (p, -1.0)), rows_v, np.full(2 * p, -1.0))


def _stacked_rows(A: NDArray[np.float64]) -> sp.csc_matrix:
    """Return the constraint matrix [[A, 0], [I, -1], [-I, -1]] of (P) as a CSC matrix."""
    nc, p = A.shape
    indptr, indices, data = _stacked_csc(A)
    return sp.csc_matrix((data, indices, indptr), shape=(nc + 2 * p, p + 1))


_HIGHS_BANNER_LOCK = threading.Lock()
_HIGHS_BANNER_SHOWN = False


def _new_highs() -> Any:
    """Return a silent ``highspy.Highs`` instance."""
    import highspy

    global _HIGHS_BANNER_SHOWN
    with _HIGHS_BANNER_LOCK:
        if _HIGHS_BANNER_SHOWN:
            h = highspy.Highs()
        else:
            # The C++ constructor prints a copyright banner to fd 1 once per process,
            # before any option can be set; a library must not write to stdout.
            _HIGHS_BANNER_SHOWN = True
            try:
                sys.stdout.flush()
                saved = os.dup(1)
            except (OSError, ValueError, AttributeError):
                saved = -1
            if saved < 0:
                h = highspy.Highs()
            else:
                devnull = os.open(os.devnull, os.O_WRONLY)
                try:
                    os.dup2(devnull, 1)
                    h = highspy.Highs()
                finally:
                    os.dup2(saved, 1)
                    os.close(saved)
                    os.close(devnull)
    h.setOptionValue("output_flag", False)
    return h


def _bounded_form_csc(
    A: NDArray[np.float64],
) -> tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.float64]]:
    """Return CSC arrays of [[-2A, A 1], [I, -1]], the bounded form of (P) used with HiGHS."""
    nc, p = A.shape
    rows_v = np.arange(nc + p, dtype=np.int32)
    values_v = np.concatenate([A.sum(axis=1), np.full(p, -1.0)])
    return _dense_over_diagonals_csc(-2.0 * A, ((0, 1.0),), rows_v, values_v)


class _HighsModel:
    """HiGHS model of (P) built once; `solve` changes only the rows of ``A z = b``.

    Uses the bounded form ``z = v 1 - 2 u`` with ``0 <= u <= v``: rows
    ``(A 1) v - 2 A u = b`` and ``u - v <= 0`` (nc + p rows instead of nc + 2 p), which the
    dual simplex solves ~1.5x faster.  The rows of ``A z = b`` keep the right-hand side
    ``b``, so their duals are still ``dv*/db``.
    """

    def __init__(self, A: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        import highspy

        self._hs = highspy
        nc, p = A.shape
        self._nc, self._p = nc, p
        inf = highspy.kHighsInf
        indptr, indices, data = _bounded_form_csc(A)
        lp = highspy.HighsLp()
        lp.num_col_ = p + 1
        lp.num_row_ = nc + p
        lp.col_cost_ = np.r_[np.zeros(p), 1.0]
        lp.col_lower_ = np.zeros(p + 1)
        lp.col_upper_ = np.full(p + 1, inf)
        lp.row_lower_ = np.r_[np.zeros(nc), np.full(p, -inf)]
        lp.row_upper_ = np.zeros(nc + p)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = indptr
        lp.a_matrix_.index_ = indices
        lp.a_matrix_.value_ = data
        lp.a_matrix_.num_col_ = p + 1
        lp.a_matrix_.num_row_ = nc + p
        self._h = _new_highs()
        # Presolve only costs time on this small, already reduced LP (~25% of a cold solve).
        self._h.setOptionValue("presolve", "off")
        self._h.setOptionValue("small_matrix_value", _SNAP)
        for key, val in options.items():
            if self._h.setOptionValue(key, val) != highspy.HighsStatus.kOk:
                raise ValueError(f"solver_options: HiGHS rejected option {key!r} = {val!r}")
        status = self._h.passModel(lp)
        # kWarning would mean entries below small_matrix_value were dropped (EmptinessLP has
        # already zeroed them); certificates are checked against the exact A regardless.
        if status not in (highspy.HighsStatus.kOk, highspy.HighsStatus.kWarning):
            raise SolverError("highs", str(status), "passModel rejected the LP")
        self._rows = np.arange(nc, dtype=np.int32)

    def solve(self, b: NDArray[np.float64]) -> _Raw:
        hs, h = self._hs, self._h
        h.changeRowsBounds(self._nc, self._rows, b, b)
        h.run()
        ms = h.getModelStatus()
        done = (
            hs.HighsModelStatus.kOptimal,
            hs.HighsModelStatus.kInfeasible,
            hs.HighsModelStatus.kUnboundedOrInfeasible,
        )
        if ms not in done:
            # A warm start can (rarely) end in an unknown status; solve once more cold.
            h.clearSolver()
            h.run()
            ms = h.getModelStatus()
        status = h.modelStatusToString(ms)
        if ms == hs.HighsModelStatus.kOptimal:
            sol = h.getSolution()
            x = np.asarray(sol.col_value, dtype=np.float64)
            lam = np.asarray(sol.row_dual, dtype=np.float64)[: self._nc]
            v = float(x[self._p])
            return _Raw(True, v, v - 2.0 * x[: self._p], lam, status)
        # v >= 0 is a column bound, so (P) is never unbounded: "unbounded or infeasible"
        # can only mean infeasible.
        if ms in (hs.HighsModelStatus.kInfeasible, hs.HighsModelStatus.kUnboundedOrInfeasible):
            return _Raw(False, math.inf, None, None, status)
        raise SolverError("highs", status)


class _ClarabelModel:
    """Clarabel model of (P); `solve` updates the right-hand side in place."""

    def __init__(self, A: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        import clarabel

        self._cl = clarabel
        nc, p = A.shape
        self._nc, self._p = nc, p
        M = _stacked_rows(A)
        P = sp.csc_matrix((p + 1, p + 1))
        q = np.r_[np.zeros(p), 1.0]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        # Presolve may drop rows, after which update(b=...) is refused.
        settings.presolve_enable = False
        for key, val in options.items():
            if not hasattr(settings, key):
                raise ValueError(f"solver_options: Clarabel has no setting {key!r}")
            setattr(settings, key, val)
        self._rhs = np.zeros(nc + 2 * p)
        self._cones = [clarabel.ZeroConeT(nc), clarabel.NonnegativeConeT(2 * p)]
        if nc == 0:
            self._cones = self._cones[1:]
        self._solver = clarabel.DefaultSolver(P, q, M, self._rhs, self._cones, settings)

    def solve(self, b: NDArray[np.float64]) -> _Raw:
        cl = self._cl
        self._rhs[: self._nc] = b
        self._solver.update(b=self._rhs)
        sol = self._solver.solve()
        st = sol.status
        status = str(st)
        if st in (cl.SolverStatus.Solved, cl.SolverStatus.AlmostSolved):
            x = np.asarray(sol.x, dtype=np.float64)
            # Clarabel's Lagrangian is c'x + y'(Ax + s - b) with s in K: y = -dv*/db.
            lam = -np.asarray(sol.z, dtype=np.float64)[: self._nc]
            return _Raw(True, float(sol.obj_val), x[: self._p], lam, status)
        if st in (cl.SolverStatus.PrimalInfeasible, cl.SolverStatus.AlmostPrimalInfeasible):
            return _Raw(False, math.inf, None, None, status)
        raise SolverError("clarabel", status)


class _CvxpyModel:
    """cvxpy problem of (P) with ``b`` as a `cvxpy.Parameter` (canonicalised once)."""

    def __init__(self, A: NDArray[np.float64], solver: str, options: Mapping[str, Any]) -> None:
        import cvxpy as cp

        self._cp = cp
        self._options = dict(options)
        nc, p = A.shape
        self._solver_name = solver
        self._z = cp.Variable(p)
        self._v = cp.Variable(nonneg=True)
        self._b = cp.Parameter(nc)
        self._eq = A @ self._z == self._b
        cons = [self._eq, self._z <= self._v, -self._z <= self._v]
        self._prob = cp.Problem(cp.Minimize(self._v), cons)

    def solve(self, b: NDArray[np.float64]) -> _Raw:
        cp = self._cp
        self._b.value = b
        try:
            with warnings.catch_warnings():
                # "optimal_inaccurate" is reported in the status; the certificate decides.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                self._prob.solve(solver=self._solver_name, **self._options)
        except cp.error.SolverError as exc:
            raise SolverError("cvxpy", "solver_error", str(exc)) from exc
        status = str(self._prob.status)
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            z = np.asarray(self._z.value, dtype=np.float64).reshape(-1)
            # cvxpy reports the multiplier of "A z - b == 0" in c'x + y'(A z - b): -dv*/db.
            lam = -np.asarray(self._eq.dual_value, dtype=np.float64).reshape(-1)
            return _Raw(True, float(self._prob.value), z, lam, status)
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return _Raw(False, math.inf, None, None, status)
        raise SolverError("cvxpy", status)


class _ScipyModel:
    """`scipy.optimize.linprog` (HiGHS) on (P); the model is rebuilt by scipy per call."""

    def __init__(self, A: NDArray[np.float64], options: Mapping[str, Any]) -> None:
        nc, p = A.shape
        self._p = p
        self._options = dict(options)
        self._c = np.r_[np.zeros(p), 1.0]
        M = _stacked_rows(A)
        self._A_eq = M[:nc]
        self._A_ub = M[nc:]
        self._b_ub = np.zeros(2 * p)
        self._bounds = [(None, None)] * p + [(0.0, None)]

    def solve(self, b: NDArray[np.float64]) -> _Raw:
        from scipy.optimize import linprog

        kw: dict[str, Any] = {}
        if b.size:
            kw = {"A_eq": self._A_eq, "b_eq": b}
        res = linprog(
            self._c,
            A_ub=self._A_ub,
            b_ub=self._b_ub,
            bounds=self._bounds,
            method="highs",
            options=self._options,
            **kw,
        )
        status = str(res.message)
        if res.status == 0:
            lam = np.asarray(res.eqlin.marginals, dtype=np.float64) if b.size else np.zeros(0)
            return _Raw(True, float(res.fun), np.asarray(res.x[: self._p]), lam, status)
        if res.status == 2:
            return _Raw(False, math.inf, None, None, status)
        raise SolverError("scipy", status)


# ---------------------------------------------------------------------------------------
# Post-processing shared by all backends
# ---------------------------------------------------------------------------------------


def _least_squares(
    A: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the minimum-norm least-squares solution of ``A z = b`` and its residual."""
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    z = np.asarray(sol, dtype=np.float64)
    return z, b - A @ z


def _farkas_certificate(r: NDArray[np.float64], b: NDArray[np.float64]) -> EmptinessCertificate:
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        br = float(b @ r)
        lam = r / br if br > 0.0 else r
    if not np.all(np.isfinite(lam)):
        # An overflowing ray proves nothing in float64; zeros never verify.
        lam = r if np.all(np.isfinite(r)) else np.zeros_like(r)
    return EmptinessCertificate("farkas", lam, None)


def _witness(
    A: NDArray[np.float64], b: NDArray[np.float64], z: NDArray[np.float64], tol: float
) -> EmptinessCertificate:
    """Return a witness certificate from ``z``, repaired if solver tolerances show."""
    vmax = _inf_norm(z)
    # Scaling into the box costs an equality residual of (1 - 1/vmax) ||b||, negligible
    # when vmax exceeds 1 only by solver noise.
    zw = z / vmax if vmax > 1.0 else z
    cert = EmptinessCertificate("witness", None, zw)
    if cert._holds(A, b, tol):
        return cert
    # Interior-point / feasibility-tolerance residuals: one least-squares correction step.
    with np.errstate(over="ignore", invalid="ignore"):
        dz, _ = _least_squares(A, b - A @ zw)
        z2 = zw + dz
    if not np.all(np.isfinite(z2)):
        return cert
    cand = EmptinessCertificate("witness", None, z2)
    if cand._holds(A, b, tol):
        return cand
    res1 = _inf_norm(A @ zw - b) + max(_inf_norm(zw) - 1.0, 0.0)
    res2 = _inf_norm(A @ z2 - b) + max(_inf_norm(z2) - 1.0, 0.0)
    return cand if res2 < res1 else cert


class EmptinessLP:
    """Emptiness LP (P) for a fixed ``A``, re-solvable for many right-hand sides ``b``.

    The backend model is built once in the constructor; `solve` changes only ``b``
    (HiGHS warm-starts the dual simplex from the previous basis).  Not thread-safe: use one
    instance per thread.

    Parameters
    ----------
    A : array_like, shape (nc, p)
        Constraint matrix of the constrained zonotope (nc may be 0; p may be 0).
    backend : str, optional
        One of `BACKENDS`; ``None`` means `DEFAULT_BACKEND`.
    tol : float, optional
        Relative tolerance used to verify certificates (see
        `EmptinessCertificate.verify_constraints`).
    touch_tol : float, optional
        ``|v* - 1|`` at or below which the sets count as touching (never empty).  Default
        ``max(tol, accuracy of the backend)`` (1e-9 for HiGHS/scipy, 1e-6 for the
        interior-point backends).
    cvxpy_solver : str, optional
        Solver that the ``"cvxpy"`` backend asks cvxpy for (default ``"CLARABEL"``).
    solver_options : mapping, optional
        Backend options: HiGHS option names (``setOptionValue``), Clarabel settings
        attributes, keyword arguments of ``cvxpy.Problem.solve``, or ``linprog``
        ``options``.  Defaults are tuned for this LP; use e.g. ``{"time_limit": 1.0}``.

    Raises
    ------
    ValueError
        If ``A`` is not a finite 2-D array, or ``backend`` / ``tol`` / ``solver_options``
        is invalid.

    Examples
    --------
    >>> import numpy as np
    >>> lp = EmptinessLP(np.array([[1.0, 1.0]]))      # {z1 + z2 = b, |z| <= 1}
    >>> lp.solve(np.array([1.0])).empty, lp.solve(np.array([3.0])).empty
    (False, True)
    >>> round(lp.solve(np.array([3.0])).v, 6)
    1.5
    """

    def __init__(
        self,
        A: ArrayLike,
        *,
        backend: str | None = None,
        tol: float = 1e-9,
        touch_tol: float | None = None,
        cvxpy_solver: str = "CLARABEL",
        solver_options: Mapping[str, Any] | None = None,
    ) -> None:
        A_ = _as_real_array(A, "A", 2)
        A_.setflags(write=False)
        self._A = A_
        self._backend = _check_backend(backend)
        self._tol = _check_tol(tol, "tol")
        if touch_tol is None:
            self._touch_tol = max(self._tol, _BACKEND_ACCURACY[self._backend])
        else:
            self._touch_tol = _check_tol(touch_tol, "touch_tol")
        if solver_options is None:
            solver_options = {}
        elif not isinstance(solver_options, Mapping):
            raise TypeError("solver_options must be a mapping of option names to values")
        nc, p = A_.shape
        # Each row of (A, b) may be scaled freely without changing v*; scaling rows to unit
        # max-norm keeps the solvers' absolute tolerances meaningful for tiny or huge A.
        # Powers of two keep the scaling exact (no rounding), even for subnormal rows.
        row_max = np.max(np.abs(A_), axis=1) if p else np.zeros(nc)
        self._row_exp = -np.frexp(row_max)[1]
        A_s = np.ldexp(A_, self._row_exp[:, None])
        self._A_s = A_s
        # What the solvers see (all backends the same): entries below _SNAP of their row's
        # max zeroed (HiGHS would drop them itself), and rows below _SNAP of the largest row
        # ("negligible": zero rows, or rows that scaling would blow up from rounding noise)
        # removed as 0 = 0.  Certificates are still checked against the exact A and b, and
        # negligible rows are checked on their own in `solve`.
        global_max = float(np.max(row_max)) if nc else 0.0
        self._negligible = row_max <= _SNAP * global_max
        A_m = np.where(np.abs(A_s) < _SNAP, 0.0, A_s)
        A_m[self._negligible] = 0.0
        self._A_m = A_m
        self._model: _Model | None = None
        if nc > 0 and p > 0:
            if self._backend == "highs":
                self._model = _HighsModel(A_m, solver_options)
            elif self._backend == "clarabel":
                self._model = _ClarabelModel(A_m, solver_options)
            elif self._backend == "cvxpy":
                self._model = _CvxpyModel(A_m, cvxpy_solver, solver_options)
            else:
                self._model = _ScipyModel(A_m, solver_options)

    @property
    def A(self) -> NDArray[np.float64]:
        """Return the constraint matrix, shape (nc, p) (read-only)."""
        return self._A

    @property
    def backend(self) -> str:
        """Return the backend name."""
        return self._backend

    @property
    def tol(self) -> float:
        """Return the certificate tolerance."""
        return self._tol

    @property
    def touch_tol(self) -> float:
        """Return the tolerance on ``|v* - 1|`` for touching."""
        return self._touch_tol

    def solve(self, b: ArrayLike) -> EmptinessResult:
        """Return the emptiness verdict, ``v*``, dual and certificate for ``A z = b``.

        Cost: one LP with ``p + 1`` columns and ``nc + 2 p`` rows (warm-started for HiGHS),
        plus an ``nc x p`` least-squares solve when ``A z = b`` is inconsistent.

        Parameters
        ----------
        b : array_like, shape (nc,)
            Right-hand side.

        Returns
        -------
        EmptinessResult
            ``empty`` is ``True`` only with a certificate that verifies at ``tol``.

        Raises
        ------
        ValueError
            If ``b`` is not finite 1-D of length nc.
        SolverError
            If the backend ends neither optimal nor infeasible.

        Examples
        --------
        >>> lp = EmptinessLP(np.array([[1.0, 1.0]]))         # model built once
        >>> [round(lp.solve(np.array([b])).v, 6) for b in (0.0, 1.0, 3.0)]
        [0.0, 0.5, 1.5]
        """
        b_ = _as_real_array(b, "b", 1)
        A = self._A
        nc, p = A.shape
        if b_.shape[0] != nc:
            raise ValueError(f"b must have length nc = {nc} (rows of A), got {b_.shape[0]}")
        if nc == 0:
            z0 = np.zeros(p)
            cert = EmptinessCertificate("witness", None, z0)
            return self._result(0.0, False, z0, np.zeros(0), cert, "trivial")
        if p == 0:
            # No factors: A z = b reads 0 = b, judged with the witness tolerance.
            if not np.any(b_):  # the witness tolerance tol |b_i| admits only b = 0
                z0 = np.zeros(0)
                cert = EmptinessCertificate("witness", None, z0)
                return self._result(0.0, False, z0, np.zeros(nc), cert, "trivial")
            cert = _farkas_certificate(b_, b_)
            assert cert.lam is not None
            return self._result(math.inf, True, None, np.array(cert.lam), cert, "trivial")
        with np.errstate(over="ignore"):
            b_s = np.ldexp(b_, self._row_exp)
        # Rows the solvers cannot see: negligible rows, and rows whose |b_i| dwarfs A_i
        # (solvers read right-hand sides beyond ~1e20 as infinite bounds).  Each either
        # proves emptiness alone, or is within the witness tolerance for every z in the box
        # and is solved as 0 = 0.
        hidden = self._negligible | (np.abs(b_s) > _MAX_SCALED_RHS)
        if hidden.any():
            for i in np.flatnonzero(hidden & (b_ != 0.0)):  # only rows the LP cannot judge
                cert = self._row_certificate(b_, int(i))
                if cert._holds(A, b_, self._tol):
                    assert cert.lam is not None
                    s_row = float(np.abs(A[i]).sum())
                    with np.errstate(over="ignore"):
                        v_low = math.inf if s_row == 0.0 else abs(float(b_[i])) / s_row
                    lam_r = np.array(cert.lam)
                    return self._result(v_low, True, None, lam_r, cert, "row certificate")
            b_s[hidden] = 0.0
        # Interior-point solvers detect infeasible equalities poorly (they stall when A is
        # rank-deficient), so for them consistency is settled by least squares first.
        check_first = self._backend in ("clarabel", "cvxpy")
        raw = None if check_first else self._solve_scaled(b_s)
        if raw is None or not raw.feasible:
            # Farkas ray from least squares on the scaled rows: with D = diag(2**row_exp),
            # r_s = b_s - A_s z has A_s^T r_s = 0, so lam = D r_s has A^T lam = 0 and
            # b.lam = ||r_s||^2 > 0.
            z_ls, r_s = _least_squares(self._A_m, b_s)
            with np.errstate(over="ignore", invalid="ignore"):
                cert = _farkas_certificate(np.ldexp(r_s, self._row_exp), b_)
            if cert._holds(A, b_, self._tol):
                assert cert.lam is not None
                status = "least-squares Farkas" if raw is None else raw.status
                return self._result(math.inf, True, None, np.array(cert.lam), cert, status)
            # Consistent to within the witness tolerance (or to rounding): solve the
            # projected right-hand side A z_ls instead and judge every certificate against
            # the original b.
            raw = self._solve_scaled(self._A_m @ z_ls)
            if not raw.feasible:
                raise SolverError(
                    self._backend, raw.status, "infeasible, but no Farkas certificate verifies"
                )
        assert raw.z is not None and raw.lam is not None
        return self._from_optimum(b_, raw)

    def _row_certificate(self, b: NDArray[np.float64], i: int) -> EmptinessCertificate:
        """Return the certificate lam = sign(b_i) e_i that row i alone offers."""
        lam = np.zeros(b.shape[0])
        lam[i] = np.sign(b[i])
        s_row = float(np.sum(np.abs(self._A[i])))
        kind: Literal["dual", "farkas"] = "farkas" if s_row == 0.0 else "dual"
        # Normalise (b.lam = 1, resp. ||A^T lam||_1 = 1) unless that overflows; verify is
        # scale-free either way.
        scale = abs(float(b[i])) if s_row == 0.0 else s_row
        with np.errstate(over="ignore", divide="ignore"):
            lam_n = lam / scale
        return EmptinessCertificate(kind, lam_n if np.all(np.isfinite(lam_n)) else lam, None)

    def _solve_scaled(self, b_s: NDArray[np.float64]) -> _Raw:
        """Solve the row-scaled model; map its dual back: dv*/db = D dv*/d(D b)."""
        assert self._model is not None
        raw = self._model.solve(b_s)
        if raw.lam is None:
            return raw
        with np.errstate(over="ignore"):
            lam = np.ldexp(raw.lam, self._row_exp)
        return _Raw(raw.feasible, raw.v, raw.z, lam, raw.status, lam_scaled=raw.lam)

    def _from_optimum(self, b: NDArray[np.float64], raw: _Raw) -> EmptinessResult:
        A = self._A
        assert raw.z is not None and raw.lam is not None
        v, z, lam = raw.v, raw.z, raw.lam
        if v > 1.0 + self._touch_tol:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                base = lam
                if not np.isfinite(lam).all() and raw.lam_scaled is not None:
                    # dv*/db overflows for subnormal rows; a positive multiple of it does not.
                    shift = self._row_exp - int(self._row_exp.max())
                    base = np.ldexp(raw.lam_scaled, shift)
                s = float(np.abs(A.T @ base).sum())
                cand = base / s if s > 0.0 else base
            if np.isfinite(cand).all():
                cert = EmptinessCertificate("dual", cand, None)
                if cert._holds(A, b, self._tol):
                    return self._result(v, True, z, lam, cert, raw.status)
        # Non-empty, or touching, or a dual that does not verify: never report empty.
        return self._result(v, False, z, lam, _witness(A, b, z, self._tol), raw.status)

    def _result(
        self,
        v: float,
        empty: bool,
        z: NDArray[np.float64] | None,
        lam: NDArray[np.float64],
        cert: EmptinessCertificate,
        status: str,
    ) -> EmptinessResult:
        return EmptinessResult(
            v=float(v),
            empty=bool(empty),
            z=None if z is None else readonly(z),  # read-only copies, never the solver's
            lam=readonly(lam),
            certificate=cert,
            backend=self._backend,
            status=status,
            touch_tol=self._touch_tol,
        )


def solve_emptiness(
    A: ArrayLike,
    b: ArrayLike,
    *,
    backend: str | None = None,
    tol: float = 1e-9,
    touch_tol: float | None = None,
    solver_options: Mapping[str, Any] | None = None,
) -> EmptinessResult:
    """Return whether ``{z : ||z||_inf <= 1, A z = b}`` is empty, with ``v*``, dual and proof.

    Solves ``v* = min { v : A z = b, |z_i| <= v }`` (set non-empty iff ``v* <= 1``).  For a
    single right-hand side; use `EmptinessLP` to re-solve for many ``b`` with the same ``A``.

    Parameters
    ----------
    A : array_like, shape (nc, p)
        Constraint matrix of the constrained zonotope (nc may be 0).
    b : array_like, shape (nc,)
        Right-hand side.
    backend : str, optional
        One of `BACKENDS`; ``None`` means `DEFAULT_BACKEND`.
    tol : float, optional
        Relative tolerance for verifying certificates.
    touch_tol, solver_options : optional
        See `EmptinessLP`.

    Returns
    -------
    EmptinessResult
        ``empty`` is ``True`` only with a dual/Farkas certificate that verifies.

    Raises
    ------
    ValueError
        If ``A``/``b`` are not finite arrays of matching shapes, or ``backend`` is unknown.
    SolverError
        If the backend ends neither optimal nor infeasible.

    Examples
    --------
    Two unit intervals centred 1.5 apart overlap; 2.5 apart they do not (A = [G1, -G2],
    b = c2 - c1):

    >>> import numpy as np
    >>> A = np.array([[1.0, -1.0]])
    >>> r = solve_emptiness(A, [1.5]); r.empty, round(r.v, 6)
    (False, 0.75)
    >>> r = solve_emptiness(A, [2.5]); r.empty, r.certificate.kind, r.lam.round(6)
    (True, 'dual', array([0.5]))
    >>> solve_emptiness([[1.0], [1.0]], [0.0, 1.0]).certificate.kind   # z = 0 and z = 1
    'farkas'
    """
    lp = EmptinessLP(
        A, backend=backend, tol=tol, touch_tol=touch_tol, solver_options=solver_options
    )
    return lp.solve(b)


# ---------------------------------------------------------------------------------------
# Projection
# ---------------------------------------------------------------------------------------


def nearest_point(
    center: ArrayLike,
    generators: ArrayLike,
    A: ArrayLike,
    b: ArrayLike,
    x: ArrayLike,
) -> NDArray[np.float64]:
    """Return the Euclidean projection of ``x`` onto the constrained zonotope ``<c, G, A, b>``.

    Solves the QP ``min ||c + G z - x||_2^2  s.t.  A z = b, ||z||_inf <= 1`` with Clarabel,
    using an auxiliary ``y = G z`` so the Hessian is the n x n identity (accuracy ~1e-8).

    Parameters
    ----------
    center : array_like, shape (n,)
        Center ``c``.
    generators : array_like, shape (n, p)
        Generator matrix ``G`` (p may be 0).
    A : array_like, shape (nc, p)
        Constraint matrix (nc may be 0).
    b : array_like, shape (nc,)
        Constraint right-hand side.
    x : array_like, shape (n,)
        Point to project.

    Returns
    -------
    ndarray, shape (n,)
        The point of the set closest to ``x``.

    Raises
    ------
    ValueError
        If an argument has the wrong shape or is not finite, or the set is empty.
    SolverError
        If Clarabel fails.

    Examples
    --------
    >>> import numpy as np
    >>> nearest_point(np.zeros(2), np.eye(2), np.zeros((0, 2)), np.zeros(0), [3.0, 0.5])
    array([1. , 0.5])
    """
    c = _as_real_array(center, "center", 1)
    G = _as_real_array(generators, "generators", 2)
    A_ = _as_real_array(A, "A", 2)
    b_ = _as_real_array(b, "b", 1)
    x_ = _as_real_array(x, "x", 1)
    n, p = G.shape
    if c.shape[0] != n:
        raise ValueError(f"center must have length {n} (rows of generators), got {c.shape[0]}")
    if x_.shape[0] != n:
        raise ValueError(f"x must have length {n} (the set dimension), got {x_.shape[0]}")
    if A_.shape[1] != p:
        raise ValueError(f"A must have p = {p} columns (generators), got shape {A_.shape}")
    if b_.shape[0] != A_.shape[0]:
        raise ValueError(f"b must have length nc = {A_.shape[0]} (rows of A), got {b_.shape[0]}")
    if p == 0:
        if np.any(b_):
            raise ValueError("A, b: the constrained zonotope is empty (0 = b with b != 0)")
        return c.copy()
    import clarabel

    nc = A_.shape[0]
    # Variables [z (p), y (n)]: minimise 1/2 ||y||^2 - (x - c).y, i.e. 1/2 ||c + y - x||^2.
    P = sp.block_diag([sp.csc_matrix((p, p)), sp.identity(n)], format="csc")
    q = np.r_[np.zeros(p), c - x_]
    eye_p = sp.identity(p, format="csc")
    zeros_pn = sp.csc_matrix((p, n))
    M = sp.vstack(
        [
            sp.hstack([sp.csc_matrix(G), -sp.identity(n)]),
            sp.hstack([sp.csc_matrix(A_), sp.csc_matrix((nc, n))]),
            sp.hstack([eye_p, zeros_pn]),
            sp.hstack([-eye_p, zeros_pn]),
        ],
        format="csc",
    )
    rhs = np.r_[np.zeros(n), b_, np.ones(2 * p)]
    cones = [clarabel.ZeroConeT(n + nc), clarabel.NonnegativeConeT(2 * p)]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    sol = clarabel.DefaultSolver(P, q, M, rhs, cones, settings).solve()
    st = sol.status
    if st in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
        y = np.asarray(sol.x, dtype=np.float64)[p:]
        return np.asarray(c + y, dtype=np.float64)
    if st in (clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible):
        raise ValueError("A, b: the constrained zonotope is empty")
    raise SolverError("clarabel", str(st), "nearest_point QP")
