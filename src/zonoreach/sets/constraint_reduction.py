"""Constraint reduction of constrained zonotopes (Scott et al. 2016, §4.2).

A constrained zonotope ``C = {c + G xi : xi in [-1, 1]^p, A xi = b}`` grows one equality
constraint per intersection or half-space cut. `reduce_constraints` removes constraints one
at a time by *eliminating a factor*: solve a constraint for one factor ``xi_j`` and
substitute it everywhere. The result has one constraint and one generator fewer and always
contains C; it equals C when the dropped bound ``|xi_j| <= 1`` is implied by the remaining
constraints and bounds.

Elimination of factor j with constraint row i (``A_ij != 0``), with ``a = A[i] / A_ij``
and ``beta = b_i / A_ij`` (so the row reads ``xi_j = beta - sum_{k != j} a_k xi_k``)::

    c' = c + G[:, j] beta          G' = G - G[:, j] a^T
    b' = b - A[:, j] beta          A' = A - A[:, j] a^T

then row i and column j (both now zero) are deleted. The new set is exactly
``C_j = {c + G xi : A xi = b, |xi_k| <= 1 for k != j, xi_j free}`` whichever row i is used
(row i is kept as the definition of ``xi_j``; the other rows are combinations of the
original ones), so ``C ⊆ C_j``; the largest ``|A_ij|`` is used for numerical stability.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import linprog

from zonoreach._validation import FloatArray, as_nonnegative_float, as_positive_int
from zonoreach.sets.conzonotope import ConZonotope
from zonoreach.sets.zonotope import Zonotope

__all__ = [
    "BOUND_METHODS",
    "ConstraintReduction",
    "reduce_constraints",
]

BoundMethod = Literal["propagation", "lp"]
BOUND_METHODS: tuple[str, ...] = ("propagation", "lp")
"""How factor bounds are computed: interval propagation or one LP per factor."""

# Outward padding (in factor units) of propagated bounds, so that rounding can never make a
# rescaled set smaller than the original.
_PAD = 1e-10
_SWEEPS = 8
# Pivots smaller than this (relative to the largest |A_ij|) count as zero.
_RANK_TOL = 1e-12


@dataclass(frozen=True)
class ConstraintReduction:
    """Result of `reduce_constraints`: the reduced set and how it was obtained.

    Attributes
    ----------
    set : ConZonotope
        The reduced set (contains the input).
    exact : bool
        True when every elimination was proven not to enlarge the set (each ``r_j <= tol``,
        see `reduce_constraints`), so ``set`` equals the input.
    errors : tuple of float
        For each elimination, in order, the bound excess ``r_j`` of the eliminated factor
        (0 for exact eliminations).
    dropped_rows : int
        Constraints removed as linearly dependent (exactly) before or between eliminations.

    Examples
    --------
    Removing both constraints of a cut box is not exact: the result is a zonotope that
    only encloses the input:

    >>> C = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]]) & Zonotope.box([0.5, 0.0], [1.0, 1.0])
    >>> res = reduce_constraints(C, 0)
    >>> res.set.n_constraints, res.exact, res.n_eliminated
    (0, False, 2)
    >>> bool(res.set.contains(C.vertices()).all())
    True
    """

    set: ConZonotope
    exact: bool
    errors: tuple[float, ...]
    dropped_rows: int

    @property
    def n_eliminated(self) -> int:
        """Number of factor eliminations performed."""
        return len(self.errors)


def reduce_constraints(
    C: ConZonotope | Zonotope,
    n_constraints: int | None = None,
    *,
    bounds: str = "propagation",
    tol: float = 1e-9,
) -> ConstraintReduction:
    """Return an enclosing ConZonotope of ``C`` with at most ``n_constraints`` constraints.

    The set is the result's ``set`` (`ConZonotope.reduce_constraints` returns it alone);
    the result also says whether the reduction was exact and what each elimination cost.

    The method of Scott et al. (2016, §4.2 and Appendix), step by step:

    1. *Precondition*: Gauss-Jordan elimination with partial pivoting on ``[A | b]`` (an
       invertible row operation, so the set is unchanged); rows that become zero are
       linearly dependent and dropped exactly (an inconsistent zero row ``0 = b_i != 0``
       means C is empty). The bounds below use the rows of A *and* of its echelon form.
    2. *Rescale*: bounds ``E_j ⊆ [-1, 1]`` valid for every feasible factor vector are
       computed (``bounds="propagation"``: interval constraint propagation,
       ``xi_j in (b_i - sum_{k != j} A_ik E_k) / A_ij`` iterated over rows, a few sweeps;
       ``"lp"``: the exact ranges, two LPs per factor) and the factors are rescaled to
       ``xi_j = mid(E_j) + rad(E_j) xi'_j``, ``xi' in [-1, 1]^p``. This represents the same
       set, and bakes the tighter bounds into the representation.
    3. *Bound of the relaxed factor*: for each factor j that appears in a constraint, the
       range ``R_j`` of ``xi_j`` over the relaxed factor set
       ``{A xi = b, |xi_k| <= 1 (k != j)}`` is bounded (propagation: intersection over the
       rows i with ``A_ij != 0`` of ``b_i / A_ij ± sum_{k != j} |A_ik| / |A_ij|``, which
       only uses the box of the *other* factors and so is not circular; ``"lp"``: exact by
       two LPs). ``r_j = max(0, max |R_j| - 1)``. If ``r_j = 0`` the bound ``|xi_j| <= 1``
       is implied and eliminating ``xi_j`` is exact.
    4. *Choice*: exact eliminations first. Otherwise the factor with the smallest error
       estimate ``H_j = min {||G d||^2 + ||d||^2 : A d = 0, d_j = r_j}``
       (the squared size, in state and factor space, of the smallest feasible factor step
       that moves ``xi_j`` by its excess; closed form ``r_j^2 / (N Q^-1 N^T)_jj`` with N a
       null-space basis of A and ``Q = N^T (G^T G + I) N``) is eliminated, as in Scott et
       al.'s Hausdorff-distance heuristic; infinite ``H_j`` (``xi_j`` fixed by the
       constraints) falls back to the smallest ``r_j``.
    5. *Eliminate* (module docstring) and repeat from 1 until at most ``n_constraints``
       constraints remain.

    Every step contains the previous set, so the result is an outer approximation for any
    choice; the bounds only decide which factor costs least.

    Parameters
    ----------
    C : ConZonotope or Zonotope
        Set to reduce (a Zonotope has no constraints and is returned as a ConZonotope).
    n_constraints : int or None
        Target number of constraints (``>= 0``). ``None``: remove only the constraints whose
        elimination is proven exact (the set is kept).
    bounds : {"propagation", "lp"}
        How the factor bounds of steps 2-3 are computed.
    tol : float
        ``r_j <= tol`` counts as exact.

    Returns
    -------
    ConstraintReduction
        ``set`` contains C, with at most ``n_constraints`` constraints (or fewer than C
        when ``None``) and one generator fewer per elimination (C itself when nothing is
        removed); ``exact``, whether ``set`` equals C; the error of each elimination
        (``errors``) and the number of dependent rows dropped (``dropped_rows``).

    Raises
    ------
    TypeError
        If C is not a ConZonotope/Zonotope, or ``n_constraints`` not an int or None.
    ValueError
        On a negative ``n_constraints``, an unknown ``bounds`` or a bad ``tol``.

    Examples
    --------
    >>> import numpy as np
    >>> Z = Zonotope([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
    >>> C = Z & Zonotope.box([0.0, 0.0], [3.0, 3.0])    # the box contains Z: redundant
    >>> C.n_constraints
    2
    >>> res = reduce_constraints(C)                        # exact eliminations only
    >>> R = res.set
    >>> R.n_constraints, res.exact, res.n_eliminated, round(R.area(), 9) == round(Z.area(), 9)
    (0, True, 2, True)
    >>> H = Z.intersect_halfspace([1.0, 1.0], 0.5)
    >>> reduce_constraints(H, 0).set.n_constraints
    0
    """
    if isinstance(C, Zonotope):
        C = C.to_conzonotope()
    if not isinstance(C, ConZonotope):
        raise TypeError(f"C must be a ConZonotope or Zonotope, got {type(C).__name__}")
    if n_constraints is not None:
        n_constraints = as_positive_int(n_constraints, "n_constraints", minimum=0)
    if bounds not in BOUND_METHODS:
        raise ValueError(f"bounds must be one of {BOUND_METHODS}, got {bounds!r}")
    tol = as_nonnegative_float(tol, "tol")
    target = n_constraints
    if C.n_constraints == 0 or (target is not None and C.n_constraints <= target):
        return ConstraintReduction(C, True, (), 0)

    c, G = np.array(C.center), np.array(C.generators)
    A, b = np.array(C.A), np.array(C.b)
    errors: list[float] = []
    dropped = 0
    exact = True
    rescaled = False
    while True:
        # Step 1, on the rows as they are after an elimination and again after a rescaling
        # (which changes them): every other pass rescales, the next one eliminates.
        A, b, A_r, b_r, n_dep, consistent = _precondition(A, b, tol)
        dropped += n_dep
        if not consistent:
            return _empty_result(c, G, target, errors, dropped)
        if A.shape[0] == 0 or (target is not None and A.shape[0] <= target):
            break
        if not rescaled:
            # Step 2. Propagate over the original rows and their echelon form: both are
            # valid descriptions of the same factor set and each can give the tighter
            # interval.
            E = _factor_bounds(np.vstack([A, A_r]), np.r_[b, b_r], bounds)
            if E is None:
                return _empty_result(c, G, target, errors, dropped)
            c, G, A, b = _rescale(c, G, A, b, E)
            rescaled = True
            continue
        rescaled = False
        if bounds == "lp":
            cand, r = _relaxed_excess(A, b, bounds)
        else:
            cand, r = _relaxed_excess(np.vstack([A, A_r]), np.r_[b, b_r], bounds)
        if cand.size == 0:  # pragma: no cover - a non-zero row always has a factor
            break
        exact_c = cand[r[cand] <= tol]
        if exact_c.size:
            # Prefer the factor with the largest pivot among the exact ones (stability).
            j = int(exact_c[np.argmax(np.abs(A[:, exact_c]).max(axis=0))])
        elif target is None:
            break
        else:
            H = _hausdorff_estimates(G, A, r, cand)[cand]
            finite = np.isfinite(H)
            pool = cand[finite] if np.any(finite) else cand
            score = H[finite] if np.any(finite) else r[cand]
            j = int(pool[np.argmin(score)])
        errors.append(float(r[j]) if r[j] > tol else 0.0)
        exact = exact and bool(r[j] <= tol)
        c, G, A, b = _eliminate(c, G, A, b, j)
    if len(errors) == 0 and dropped == 0:
        return ConstraintReduction(C, True, (), 0)
    return ConstraintReduction(ConZonotope(c, G, A, b), exact, tuple(errors), dropped)


# ---------------------------------------------------------------------------------------
# Steps
# ---------------------------------------------------------------------------------------


def _empty_result(
    c: FloatArray, G: FloatArray, target: int | None, errors: list[float], dropped: int
) -> ConstraintReduction:
    """C is empty: keep one inconsistent row ``0 = 1`` if allowed, else its zonotope hull."""
    p = G.shape[1]
    if target is None or target >= 1:
        S = ConZonotope(c, G, np.zeros((1, p)), [1.0])
        return ConstraintReduction(S, True, tuple(errors), dropped)
    hull = ConZonotope(c, G, np.zeros((0, p)), np.zeros(0))
    return ConstraintReduction(hull, False, tuple(errors), dropped)


def _precondition(
    A: FloatArray, b: FloatArray, tol: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int, bool]:
    """Return working rows, the reduced row echelon form of ``[A | b]``, drops, consistency.

    Row operations on ``A xi = b`` do not change the set. Rows of the echelon form whose
    coefficients all vanish (below ``_RANK_TOL`` relative to the largest entry) are
    linearly dependent up to rounding and are dropped, which can only enlarge the set. The
    working rows are ``(A, b)`` itself when no row was dropped, else the echelon rows.
    Also returns the number of rows dropped and False if a dropped row proves emptiness
    (``|b_i| > sum_k |A_ik|``, which no factor vector in the unit box can satisfy).
    """
    M = np.concatenate([A, b[:, None]], axis=1)
    nc, p = A.shape
    scale = max(float(np.abs(A).max(initial=0.0)), 1e-300)
    row = 0
    # Sequential elimination: each pivot depends on the rows reduced before it.
    for col in range(p):
        if row == nc:
            break
        piv = row + int(np.argmax(np.abs(M[row:, col])))
        if abs(M[piv, col]) <= _RANK_TOL * scale:
            continue  # no usable pivot; the small entries are left untouched
        M[[row, piv]] = M[[piv, row]]
        M[row] /= M[row, col]
        others = np.arange(nc) != row
        M[others] -= np.outer(M[others, col], M[row])
        M[others, col] = 0.0  # exactly zero by construction; removes rounding residue
        row += 1
    rest = M[row:]
    reach = np.abs(rest[:, :p]).sum(axis=1)
    consistent = bool(np.all(np.abs(rest[:, p]) <= reach * (1.0 + 1e-12) + 1e-15 * scale))
    A_r, b_r = np.ascontiguousarray(M[:row, :p]), np.ascontiguousarray(M[:row, p])
    if row == nc:
        return A, b, A_r, b_r, 0, consistent
    return A_r, b_r, A_r, b_r, nc - row, consistent


def _factor_bounds(A: FloatArray, b: FloatArray, method: str) -> FloatArray | None:
    """Return bounds (2, p) valid for every feasible factor vector, or None if infeasible."""
    nc, p = A.shape
    if method == "lp":
        lo, hi = np.empty(p), np.empty(p)
        for j in range(p):  # two LPs per factor: the exact range of xi_j over the set
            e = np.zeros(p)
            e[j] = 1.0
            r_lo = _lp_extreme(e, A, b, None)
            r_neg = _lp_extreme(-e, A, b, None)
            if r_lo is None or r_neg is None:
                return None
            lo[j], hi[j] = r_lo, -r_neg
        lo = np.maximum(lo - _PAD, -1.0)
        hi = np.minimum(hi + _PAD, 1.0)
        return np.stack([lo, np.maximum(hi, lo)])
    lo, hi = -np.ones(p), np.ones(p)
    for _ in range(_SWEEPS):
        changed = 0.0
        # Gauss-Seidel over rows: each row uses the bounds tightened by the previous ones.
        for i in range(nc):
            a = A[i]
            nz = a != 0
            t_lo = np.minimum(a * lo, a * hi)
            t_hi = np.maximum(a * lo, a * hi)
            s_lo, s_hi = float(t_lo.sum()), float(t_hi.sum())
            rest_lo = s_lo - t_lo[nz]
            rest_hi = s_hi - t_hi[nz]
            an = a[nz]
            q1 = (b[i] - rest_hi) / an
            q2 = (b[i] - rest_lo) / an
            new_lo = np.minimum(q1, q2) - _PAD
            new_hi = np.maximum(q1, q2) + _PAD
            old_lo, old_hi = lo[nz].copy(), hi[nz].copy()
            lo[nz] = np.maximum(lo[nz], new_lo)
            hi[nz] = np.minimum(hi[nz], new_hi)
            if np.any(lo[nz] > hi[nz] + _PAD):
                return None
            changed = max(changed, float(np.max(lo[nz] - old_lo)), float(np.max(old_hi - hi[nz])))
        if changed <= 1e-12:
            break
    return np.stack([lo, np.maximum(hi, lo)])


def _rescale(
    c: FloatArray, G: FloatArray, A: FloatArray, b: FloatArray, E: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Substitute ``xi = m + diag(rad) xi'``; factors with zero radius are removed."""
    m = (E[0] + E[1]) / 2.0
    rad = (E[1] - E[0]) / 2.0
    keep = rad > 0
    c = c + G @ m
    b = b - A @ m
    G = (G * rad)[:, keep]
    A = (A * rad)[:, keep]
    return c, G, A, b


def _lp_extreme(d: FloatArray, A: FloatArray, b: FloatArray, free: int | None) -> float | None:
    """Return ``min d.xi`` over ``A xi = b``, ``|xi_k| <= 1`` (k != free); None if infeasible."""
    p = A.shape[1]
    bnds: list[tuple[float | None, float | None]] = [(-1.0, 1.0)] * p
    if free is not None:
        bnds[free] = (None, None)
    res = linprog(d, A_eq=A, b_eq=b, bounds=bnds, method="highs")
    if res.status == 2:
        return None
    if res.status == 3:
        return -np.inf  # unbounded: xi_j only enters through rounding-level coefficients
    if res.status != 0:
        raise RuntimeError(f"bound LP failed (scipy/HiGHS status {res.status}: {res.message})")
    return float(res.fun)


def _relaxed_excess(A: FloatArray, b: FloatArray, method: str) -> tuple[np.ndarray, FloatArray]:
    """Return the factors that appear in a constraint and ``r_j`` (p,) for each factor."""
    nc, p = A.shape
    absA = np.abs(A)
    # A factor whose coefficients are all at rounding level cannot define a constraint.
    nz = absA > _RANK_TOL * max(float(absA.max(initial=0.0)), 1e-300)
    present = nz.any(axis=0)
    cand = np.flatnonzero(present)
    r = np.full(p, np.inf)
    if method == "lp":
        for j in cand:  # two LPs per candidate: the range of xi_j with its own bound dropped
            e = np.zeros(p)
            e[j] = 1.0
            lo = _lp_extreme(e, A, b, int(j))
            neg = _lp_extreme(-e, A, b, int(j))
            if lo is None or neg is None:
                r[j] = 0.0  # the relaxed set is already empty, so is C: dropping costs nothing
                continue
            r[j] = max(0.0, max(abs(lo), abs(neg)) - 1.0)
        return cand, r
    safe = np.where(nz, A, 1.0)
    mid = b[:, None] / safe
    rad = (absA.sum(axis=1, keepdims=True) - absA) / np.abs(safe)
    lo = np.where(nz, mid - rad, -np.inf).max(axis=0)
    hi = np.where(nz, mid + rad, np.inf).min(axis=0)
    hi = np.maximum(hi, lo)  # an empty intersection means C is empty; any choice is exact
    r[present] = np.maximum(0.0, np.maximum(np.abs(lo), np.abs(hi)) - 1.0)[present]
    return cand, r


def _hausdorff_estimates(
    G: FloatArray, A: FloatArray, r: FloatArray, cand: np.ndarray
) -> FloatArray:
    """Return ``H_j = r_j^2 / (N Q^-1 N^T)_jj`` for every factor (inf where undefined)."""
    p = A.shape[1]
    _, s, Vt = np.linalg.svd(A)
    rank = int(np.sum(s > 1e-12 * max(float(s.max(initial=0.0)), 1e-300)))
    N = Vt[rank:].T  # (p, p - rank)
    H = np.full(p, np.inf)
    if N.shape[1] == 0:
        return H
    Q = N.T @ (G.T @ G + np.eye(p)) @ N
    L = np.linalg.cholesky(Q)
    Y = np.linalg.solve(L, N.T)  # (d, p); (N Q^-1 N^T)_jj = ||Y[:, j]||^2
    w = np.sum(Y * Y, axis=0)
    ok = w > 1e-14
    sel = np.zeros(p, dtype=bool)
    sel[cand] = True
    H[sel & ok] = r[sel & ok] ** 2 / w[sel & ok]
    return H


def _eliminate(
    c: FloatArray, G: FloatArray, A: FloatArray, b: FloatArray, j: int
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Solve the row with the largest ``|A_ij|`` for ``xi_j`` and substitute it."""
    i = int(np.argmax(np.abs(A[:, j])))
    a = A[i] / A[i, j]
    beta = b[i] / A[i, j]
    c = c + G[:, j] * beta
    G = G - np.outer(G[:, j], a)
    b = b - A[:, j] * beta
    A = A - np.outer(A[:, j], a)
    keep_cols = np.arange(A.shape[1]) != j
    keep_rows = np.arange(A.shape[0]) != i
    return c, G[:, keep_cols], A[np.ix_(keep_rows, keep_cols)], b[keep_rows]
