"""Projected-gradient plan adjustment on the emptiness LP's duals (paper Alg. 3, corrected).

The loss ``J(p) = sum_{k,o} max(0, 1 + margin - v*_{k,o}(p))`` is zero exactly when every
(tube set, obstacle) pair is disjoint with the margin. With the affine reach model the plan
only translates the sets, ``c_k(p) = c_k(0) + sum_h J_kh p_h`` (SPEC.md §3.5), so
``dJ/dp_h = -sum_{active} (dv*/dc_k) J_kh`` is exact wherever ``v*`` is differentiable.
The step is Polyak's, ``gamma = J / ||grad J||^2`` (the optimal value 0 is known), followed by
the projection onto the per-step input boxes; the iteration stops at ``J = 0`` or when its
iteration or time budget is spent.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import FloatArray, trusted_instance
from zonoreach.adjust import _kernels
from zonoreach.adjust.collision import CERT_TOL, PairEvaluator
from zonoreach.datadriven.reach import _flat_jacobians

__all__ = [
    "AdjustResult",
    "PlanProblem",
    "adjust_plan",
    "closest_safe_plan",
    "linearized_plan",
    "intervention_weights",
    "plan_distance",
]


_FLAT: dict[tuple[int, tuple[int, ...]], tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = {}


_add = np.add.reduce
# The reductions of ``ndarray.min`` and ``ndarray.all`` without their Python wrappers.
_min = np.minimum.reduce
_all = np.logical_and.reduce
try:  # ``numpy.count_nonzero`` without its Python wrapper (the same C function)
    from numpy._core.multiarray import count_nonzero as _count
except ImportError:  # pragma: no cover - another NumPy layout: the public function
    _count = np.count_nonzero  # (``not _count(a != b)``: every entry equal, NaN never)


def _same(a: FloatArray, b: FloatArray) -> bool:
    """Return ``numpy.array_equal(a, b)`` of two arrays (same shape, every entry equal;
    NaN never equal) without its wrapper's cost: the search compares small plans often."""
    return a.shape == b.shape and not _count(a != b)


#: An identity memo's miss (`_recall`): a memoised value may be None.
_MISS = object()
#: Entries an identity memo keeps before it starts afresh (`_keep`).
_MEMO_SIZE = 32


def _holds(last: FloatArray, plan: FloatArray) -> bool:
    """Return whether a memo of the plan ``last`` answers for ``plan``: the very bits (its
    dtype and shape too) give the very values, NaN or not; else `_same` decides."""
    return (
        last.shape == plan.shape and last.dtype == plan.dtype and last.tobytes() == plan.tobytes()
    ) or _same(last, plan)


def _frozen(a: Any) -> bool:
    """Whether ``a`` is an array no one writes: read-only and owning its data (a
    read-only view of a writable array may still change)."""
    return isinstance(a, np.ndarray) and not a.flags.writeable and a.base is None


def _recall(cache: dict[Any, Any], key: Any, arrays: tuple[Any, ...]) -> Any:
    """Return what `_keep` memoised under ``key`` for these very ``arrays`` while they
    are still `_frozen`, else `_MISS`.

    The search's caches of what a filter's boxes and scale give (the same read-only
    arrays step after step) are such memos, keyed by the arrays' identities (and what
    else the value depends on); an entry keeps its arrays alive, so their ids are
    theirs while it stands.
    """
    hit = cache.get(key)
    if hit is None:
        return _MISS
    for kept, a in zip(hit[0], arrays, strict=True):
        if kept is not a or a.flags.writeable:
            return _MISS
    return hit[1]


def _keep(cache: dict[Any, Any], key: Any, arrays: tuple[Any, ...], value: Any) -> Any:
    """Memoise ``value`` under ``key`` when every array of ``arrays`` is `_frozen`
    (`_recall`); return ``value``."""
    if all(_frozen(a) for a in arrays):
        if len(cache) > _MEMO_SIZE:
            cache.clear()
        cache[key] = (arrays, value)
    return value


def flat_jacobians(J: FloatArray, dims: Sequence[int]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return ``J`` (R, N, n, m) as matrices: all rows, checked position rows, and ``|J|``.

    ``full`` (R n, N m) maps a flattened plan to all flattened centres, ``pos``
    ((R - 1) len(dims), N m) to the position centres of rows 1..R-1, and ``abs_full`` is
    ``|full|``: every evaluation is then one matrix-vector product. Affine models hand out
    the same read-only J for every plan, so the result is cached by J's identity (the
    entry keeps J alive, so an identity never repeats).
    """
    key = (id(J), tuple(int(i) for i in dims))
    hit = _FLAT.get(key)
    if hit is not None and hit[0] is J:
        return hit[1], hit[2], hit[3]
    full = _flat_jacobians(J)
    pos = _flat_jacobians(J[1:, :, list(dims), :])
    abs_full = np.abs(full)
    if not J.flags.writeable:  # only read-only arrays are safe to key by identity
        if len(_FLAT) > 32:
            _FLAT.clear()
        _FLAT[key] = (J, full, pos, abs_full)
    return full, pos, abs_full


@dataclass(frozen=True, eq=False)
class PlanProblem:
    """Everything about one filter step that does not depend on the plan.

    Attributes
    ----------
    C0 : ndarray, shape (K + 1, n)
        Tube centres for the all-zero plan.
    J : ndarray, shape (K + 1, K, n, m)
        Centre Jacobians ``dc_k/du_h``.
    lo, hi : ndarray, shape (K, m)
        Per-step input boxes (equal on the fixed braking tail).
    evaluator : PairEvaluator
        Gauge/LP evaluation of the checked sets ``R_1 .. R_K``.
    dims : tuple of int
        Position-plane coordinates.
    obstacle_index : ndarray of int, optional
        Indices, in the caller's obstacle list, of the evaluator's obstacles, when the
        caller left out obstacles it proved apart (None: the evaluator has them all).

    Examples
    --------
    A single integrator ``x_+ = x + 0.1 u`` heading for a wall 0.4 m ahead:

    >>> from zonoreach.adjust.collision import PairEvaluator
    >>> model = integrator_model  # x+ = x + 0.1 u, and a wall 0.4 m ahead (src/conftest.py)
    >>> zero = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), np.zeros((5, 2)))
    >>> ev = PairEvaluator([G[:2] for G in zero.generators[1:]], wall)
    >>> problem = PlanProblem(C0=zero.centers, J=zero.jacobians, lo=np.full((5, 2), -1.0),
    ...     hi=np.full((5, 2), 1.0), evaluator=ev, dims=(0, 1))
    >>> straight = np.tile([1.0, 0.0], (5, 1))
    >>> v, _ = problem.evaluate(straight)
    >>> (v.ravel() > 1).tolist()
    [True, True, True, False, False]
    """

    C0: FloatArray
    J: FloatArray
    lo: FloatArray
    hi: FloatArray
    evaluator: PairEvaluator
    dims: tuple[int, ...]
    obstacle_index: NDArray[np.intp] | None = None
    _flat: tuple[FloatArray, FloatArray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        full, pos, _ = flat_jacobians(self.J, self.dims)
        object.__setattr__(self, "_flat", (full, pos))

    @classmethod
    def _trusted(
        cls,
        C0: FloatArray,
        J: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        evaluator: PairEvaluator,
        dims: tuple[int, ...],
        obstacle_index: NDArray[np.intp] | None,
        flat: tuple[FloatArray, FloatArray],
    ) -> PlanProblem:
        """Return the problem with its flattened Jacobians ``flat`` already computed."""
        return trusted_instance(
            cls,
            C0=C0,
            J=J,
            lo=lo,
            hi=hi,
            evaluator=evaluator,
            dims=dims,
            obstacle_index=obstacle_index,
            _flat=flat,
        )

    @classmethod
    def _evaluated(
        cls,
        parts: tuple[Any, ...],
        fast: tuple[Any, ...],
        plan: FloatArray,
        v: FloatArray,
        grad: FloatArray,
        low: float,
    ) -> PlanProblem:
        """Return `_trusted` of ``parts`` (its arguments, in order) with `_set_fast`'s
        ``fast`` and `_remember`'s memo of ``plan`` (``v``, ``grad`` and their smallest
        ``v*`` ``low``, `_lowest_at`) set: the three in one instance dict
        (`zonoreach.adjust._checker.Checker`'s compiled problems)."""
        v.setflags(write=False)
        grad.setflags(write=False)
        out = cls._trusted(*parts)
        memo = (np.array(plan, dtype=float), v, grad, low)
        out.__dict__.update(_fast_arrays=(out.evaluator.skip, fast), _memo=memo)
        return out

    def centers(self, plan: FloatArray) -> FloatArray:
        """Return the tube centres (K + 1, n) of ``plan`` (K, m).

        Parameters
        ----------
        plan : ndarray, shape (K, m)
            Inputs.

        Returns
        -------
        ndarray, shape (K + 1, n)
            ``C0 + sum_h J[:, h] plan[h]`` (exact for the affine model).

        Examples
        --------
        >>> problem = wall_problem()  # PlanProblem's example: the integrator and the wall
        >>> straight = np.tile([1.0, 0.0], (5, 1))
        >>> bool(np.allclose(problem.centers(straight),
        ...     integrator_model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), straight).centers))
        True
        """
        return np.asarray(self.C0 + (self._flat[0] @ plan.ravel()).reshape(self.C0.shape))

    def evaluate(self, plan: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``v`` (K, O) and ``dv/dc`` (K, O, 2) of the checked sets for ``plan``.

        ``plan`` (K, m) as in `centers`. ``v`` is ``v*`` of sets ``R_1 .. R_K`` against
        each obstacle (disjoint iff ``> 1``), ``grad`` its gradient ``dv*/dc`` with
        respect to the position-plane centres.

        Examples
        --------
        >>> problem = wall_problem()  # PlanProblem's example: the integrator and the wall
        >>> straight = np.tile([1.0, 0.0], (5, 1))
        >>> v, grad = problem.evaluate(straight)
        >>> v.shape, grad.shape, bool(v[-1, 0] < 1)
        ((5, 1), (5, 1, 2), True)
        """
        memo = self.__dict__.get("_memo")
        if memo is not None and _holds(memo[0], plan):
            return memo[1], memo[2]
        v, grad = self._values(plan)
        self._remember(plan, v, grad)
        return v, grad

    def _lowest_at(self, plan: FloatArray) -> float:
        """Return the smallest ``v*`` of ``plan`` (`_lowest` of `evaluate`'s ``v``): the
        memo's when it holds ``plan`` and that number (a compiled problem at its own plan,
        whose kernel computed it with ``v``: `zonoreach.adjust._kernels.lowest`, as
        `_lowest` calls it)."""
        memo = self.__dict__.get("_memo")
        if memo is not None and memo[3] is not None and _holds(memo[0], plan):
            return float(memo[3])
        return _lowest(self.evaluate(plan)[0])

    def _remember(
        self, plan: FloatArray, v: FloatArray, grad: FloatArray, low: float | None = None
    ) -> None:
        """Keep ``v``, ``grad`` of ``plan`` (and their smallest ``v*`` ``low``, when known)
        as the memo of `evaluate` and `_lowest_at` (the search evaluates the same plan
        more than once), read-only so that no caller can change them."""
        v.setflags(write=False)
        grad.setflags(write=False)
        object.__setattr__(self, "_memo", (np.array(plan, dtype=float), v, grad, low))

    def _values(
        self, plan: FloatArray, compiled: bool | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """`evaluate` without the memo: compiled (`_kernels.plan_values`) when it can be."""
        fast = self._fast() if compiled is None or compiled else None
        if fast is not None:
            flat = np.ascontiguousarray(plan, dtype=float).reshape(-1)
            return _kernels.plan_values(fast[0], fast[1], flat, *fast[2:])  # type: ignore[no-any-return]
        C = self.centers(plan)[1:, list(self.dims)]
        return self.evaluator.values(C)

    def _fast(self) -> tuple[Any, ...] | None:
        """Return the arrays of the compiled evaluation (None: the NumPy route).

        Gauge evaluators only; the pairs are those the box
        pre-filter (``evaluator.skip``) leaves, so the entry is rebuilt if it changes.
        """
        ev = self.evaluator
        hit = self.__dict__.get("_fast_arrays")
        if hit is not None and hit[0] is ev.skip:
            return hit[1]  # type: ignore[no-any-return]
        gauge = ev.gauge
        if (
            ev.lp is None
            and gauge is not None
            and gauge.K == self.C0.shape[0] - 1
            and len(self.dims) == 2
            and _kernels.available()
        ):
            J = gauge._inv_den.shape[2]
            c = np.ascontiguousarray
            out = (
                c(self.C0[1:, list(self.dims)].reshape(-1)),
                c(self._flat[1]),
                np.flatnonzero(~ev.skip.ravel()),
                c(gauge.obstacle_centers, dtype=float),
                _kernels.plain(gauge._side.NR),
                _kernels.plain(gauge._NO),
                c(gauge._inv_den).reshape(-1, J),
                c(gauge._den0).reshape(-1, J),
                bool(gauge._any_den0),
            )
            return self._set_fast(out)
        object.__setattr__(self, "_fast_arrays", (ev.skip, None))
        return None

    def _set_fast(self, arrays: tuple[Any, ...]) -> tuple[Any, ...]:
        """Store and return ``arrays`` as those of `_fast` for the evaluator's pre-filter
        (the caller built them: C-contiguous, in `_fast`'s order)."""
        object.__setattr__(self, "_fast_arrays", (self.evaluator.skip, arrays))
        return arrays

    def loss_and_grad(
        self, plan: FloatArray, margin: float
    ) -> tuple[float, FloatArray, FloatArray]:
        """Return ``J(plan)``, ``dJ/dplan`` (K, m) and ``v`` (K, O).

        Parameters
        ----------
        plan : ndarray, shape (K, m)
            Inputs.
        margin : float
            ``kappa >= 0``: pairs with ``v* < 1 + margin`` add to the loss.

        Returns
        -------
        loss : float
            ``sum max(0, 1 + margin - v*)``, 0 when every pair clears the margin.
        grad : ndarray, shape (K, m)
            ``dJ/dplan``.
        v : ndarray, shape (K, O)
            ``v*`` per pair.

        Examples
        --------
        >>> problem = wall_problem()  # PlanProblem's example: the integrator and the wall
        >>> straight = np.tile([1.0, 0.0], (5, 1))
        >>> loss, g, v = problem.loss_and_grad(straight, 0.02)
        >>> bool(loss > 0), g.shape, problem.loss_and_grad(np.zeros((5, 2)), 0.02)[0]
        (True, (5, 2), 0.0)
        """
        v, grad = self.evaluate(plan)
        pos = self._flat[1]
        if _kernels.available() and pos.flags.c_contiguous:
            loss_c, g_flat = _kernels.loss_grad(v, grad, pos, float(margin))
            return float(loss_c), g_flat.reshape(plan.shape), v
        viol = 1.0 + margin - v
        active = viol > 0
        loss = float(viol[active].sum())
        # dJ/dc_k = -sum_o dv_ko/dc_k over active pairs; chain through dc_k/du_h.
        g_c = -(grad * active[..., None]).sum(axis=1)  # (K, 2)
        g = (g_c.ravel() @ self._flat[1]).reshape(plan.shape)
        return loss, g, v


@dataclass(frozen=True, eq=False)
class AdjustResult:
    """Outcome of `adjust_plan`.

    Attributes
    ----------
    plan : ndarray, shape (K, m)
        Best plan found (the one with the smallest loss).
    success : bool
        True when every pair of ``plan`` has ``v* > 1`` (the loss, with its margin, may
        still be positive).
    iterations : int
    loss : float
        Loss of ``plan``.
    min_v : float
        Smallest ``v*`` of ``plan``.
    elapsed : float
        Time spent (s): the wall time less numba's compiling (`_kernels.budget_clock`).

    Examples
    --------
    >>> r = AdjustResult(np.zeros((2, 1)), True, 3, 0.0, 1.2, 0.001)
    >>> r.success, r.min_v > 1
    (True, True)
    """

    plan: FloatArray
    success: bool
    iterations: int
    loss: float
    min_v: float
    elapsed: float


def adjust_plan(
    problem: PlanProblem,
    plan: FloatArray,
    *,
    margin: float = 0.02,
    max_iter: int = 50,
    time_budget: float = 0.05,
    overshoot: float = 2.0,
    adjustable: Sequence[bool] | None = None,
    compiled_loop: bool = True,
) -> AdjustResult:
    """Return a plan moved by projected Polyak steps until its tube clears every obstacle.

    Parameters
    ----------
    problem : PlanProblem
    plan : ndarray, shape (K, m)
        Starting plan (already inside the boxes).
    margin : float
        ``kappa >= 0``: the target is ``v* > 1 + margin`` for every pair.
    max_iter : int
        Iteration budget.
    time_budget : float
        Time budget (s): wall time, with numba's compiling or loading of a kernel left
        out (`zonoreach.adjust._kernels.budget_clock`), so that a cold cache never spends it.
    overshoot : float, default 2.0
        Polyak step multiplier (>1 steps past the linearised boundary, which converges in
        fewer iterations on these piecewise-linear losses). 2.0 took one iteration on every
        Table I cell (1.5 took two on four of them) with the same adjustment recall.
    adjustable : sequence of bool, shape (K,), optional
        Steps that may change (the braking tail may not); default: all with ``lo < hi``.
    compiled_loop : bool, default True
        Run the whole iteration compiled (`zonoreach.adjust._kernels.polyak_run`, the
        time budget checked every few iterations) where the problem has a compiled
        evaluation; False runs the loop in Python (the reference; its steps are compiled
        when they can be).

    Returns
    -------
    AdjustResult
        The best plan found (shape (K, m), inside the boxes), whether all its pairs have
        ``v* > 1``, the iterations spent, its loss, its smallest ``v*`` and the wall time.

    Examples
    --------
    Steer the plan of `PlanProblem`'s example around the wall:

    >>> problem = wall_problem()  # PlanProblem's example: the integrator and the wall
    >>> straight = np.tile([1.0, 0.0], (5, 1))
    >>> res = adjust_plan(problem, straight, time_budget=1.0)
    >>> res.success, bool(res.min_v > 1), res.plan.shape
    (True, True, (5, 2))
    >>> bool(np.all(problem.evaluate(res.plan)[0] > 1))
    True
    """
    # The budget's clock stops while numba compiles or loads a kernel (`budget_clock`);
    # `available` first: its first call imports numba, which that clock cannot see.
    kernels = _kernels.available()
    t0 = _kernels.budget_clock()
    p = np.minimum(np.maximum(np.asarray(plan, dtype=float), problem.lo), problem.hi)
    mask = _free_rows(problem.lo, problem.hi) if adjustable is None else None
    if mask is None:
        mask = np.asarray(adjustable, dtype=bool)
    best_p, best_loss, best_v = p, np.inf, -np.inf
    c = np.ascontiguousarray
    lo, hi = c(problem.lo, dtype=float), c(problem.hi, dtype=float)
    compiled = kernels and p.shape == lo.shape and mask.shape == lo.shape[:1]
    if compiled:
        p, mask = c(p), c(mask, dtype=np.bool_)
        fast = problem._fast()
        if fast is not None and compiled_loop:
            return _adjust_compiled(problem, fast, p, lo, hi, mask, margin, max_iter, t0,
                                    time_budget, overshoot)  # fmt: skip
    it = 0
    for it in range(max_iter + 1):  # noqa: B007 - the count of steps taken is reported
        loss, g, v = problem.loss_and_grad(p, margin)
        vmin = float(v.min()) if v.size else np.inf
        if (vmin > 1.0 + CERT_TOL) > (best_v > 1.0 + CERT_TOL) or (
            (vmin > 1.0 + CERT_TOL) == (best_v > 1.0 + CERT_TOL) and loss < best_loss
        ):
            best_p, best_loss, best_v = p, loss, vmin
        if loss == 0.0 or it == max_iter:
            break
        if compiled:
            p_new, gn = _kernels.polyak_step(p, g, lo, hi, mask, loss, overshoot)
            if gn == 0.0 or _kernels.budget_clock() - t0 > time_budget:
                break
            p = p_new
            continue
        g = g * mask[:, None]
        # Components pushing against an active bound cannot move: leave them out of the
        # step length so the free components take the whole Polyak step.
        g = np.where(((p <= problem.lo) & (g > 0)) | ((p >= problem.hi) & (g < 0)), 0.0, g)
        gn = float(np.sum(g * g))
        if gn == 0.0 or _kernels.budget_clock() - t0 > time_budget:
            break
        p = np.clip(p - overshoot * (loss / gn) * g, problem.lo, problem.hi)
    return _result(best_p, best_loss, best_v, it, t0)


#: `_free_rows` of a filter's boxes, by their identities (`_recall`).
_FREE: dict[Any, Any] = {}


def _free_rows(lo: FloatArray, hi: FloatArray) -> NDArray[np.bool_]:
    """Return the rows of the boxes ``lo``, ``hi`` (K, m) with some ``lo < hi``
    (`adjust_plan`'s default ``adjustable``), C-contiguous; one array per pair of
    read-only boxes (a filter's, the same arrays step after step). Left writable (the
    array type the compiled loop is loaded for) and never written: `adjust_plan` only
    reads it."""
    key, arrays = (id(lo), id(hi)), (lo, hi)
    mask = _recall(_FREE, key, arrays)
    if mask is _MISS:
        mask = np.ascontiguousarray(np.any(lo < hi, axis=1), dtype=np.bool_)
        _keep(_FREE, key, arrays, mask)
    return mask  # type: ignore[no-any-return]


def _lowest(v: FloatArray) -> float:
    """Return the smallest ``v*`` of the pairs ``v`` (inf with no pair; NaN if one is).

    One compiled call (`_kernels.lowest`, the same number) for the search's own arrays
    (C-contiguous float (K, O), the types `_kernels.warm_filter` loads): a NumPy
    reduction costs several times more on these small arrays.
    """
    if v.ndim == 2 and v.dtype == np.float64 and v.flags.c_contiguous and _kernels.available():
        return float(_kernels.lowest(v))
    return float(_min(v, axis=None)) if v.size else np.inf


def _clears(min_v: float) -> bool:
    """Return whether the smallest ``v*`` proves every pair disjoint: ``min_v > 1 +
    CERT_TOL`` (NaN never does)."""
    return bool(min_v > 1.0 + CERT_TOL)


def _result(plan: FloatArray, loss: float, min_v: float, it: int, t0: float) -> AdjustResult:
    """Return the `AdjustResult` of the best plan of `adjust_plan` (started at ``t0``):
    its fields as given (`trusted_instance`: the frozen ``__init__``'s six assignments
    cost more than the search's other work around a compiled adjustment)."""
    # The margin is only the target: any plan with every v* > 1 is safe.
    return trusted_instance(
        AdjustResult,
        plan=plan,
        success=_clears(min_v),
        iterations=it,
        loss=float(loss),
        min_v=float(min_v),
        elapsed=_kernels.budget_clock() - t0,
    )


#: Most iterations of `_adjust_compiled` between two checks of the time budget (the
#: first check comes after `_FIRST_CHUNK`, then the chunks double up to this).
_CHUNK = 8
#: Iterations of `_adjust_compiled` before its first check of the time budget: two, so
#: that the usual adjustment (one Polyak step, then a plan that clears every pair) is one
#: compiled call; a step costs microseconds, so a spent budget is still seen at once.
_FIRST_CHUNK = 2


def _adjust_compiled(
    problem: PlanProblem,
    fast: tuple[Any, ...],
    p: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    mask: NDArray[np.bool_],
    margin: float,
    max_iter: int,
    t0: float,
    time_budget: float,
    overshoot: float,
) -> AdjustResult:
    """`adjust_plan`'s loop in compiled chunks (`zonoreach.adjust._kernels.polyak_run`).

    The same iterations, best plan and stops; the time budget is checked after 2, 6, 14,
    22, ... steps (chunks doubling from `_FIRST_CHUNK` up to `_CHUNK`) instead of after
    every step. The best
    plan's values become the problem's memo (`PlanProblem.evaluate`), as the last
    evaluation of the Python loop usually is.
    """
    best = p.copy()
    best_loss, best_v = np.inf, -np.inf
    v_best: Any = None
    it, chunk = 0, _FIRST_CHUNK
    while True:
        done, it, p, best_loss, best_v, v, g = _kernels.polyak_run(
            fast, p, lo, hi, mask, float(margin), float(overshoot), it, max_iter, chunk,
            best, best_loss, best_v, CERT_TOL,
        )  # fmt: skip
        if v.shape[0]:  # the best plan changed in this chunk
            v_best = (v, g)
        if done or _kernels.budget_clock() - t0 > time_budget:
            break
        it, chunk = it + 1, min(2 * chunk, _CHUNK)
    if v_best is not None:
        problem._remember(best, *v_best)
    return _result(best, best_loss, best_v, it, t0)


def intervention_weights(n_rows: int) -> FloatArray:
    """Return the row weights of `plan_distance`: ``n_rows`` for row 0, 1 for the others.

    The first input is the only one the robot applies now (the rest is the backup and is
    re-planned at the next step), so it weighs as much as all the other rows together
    plus one.

    Parameters
    ----------
    n_rows : int
        Rows of the plan (``>= 1``).

    Returns
    -------
    ndarray, shape (n_rows,)

    Examples
    --------
    >>> intervention_weights(4)
    array([4., 1., 1., 1.])
    """
    w = np.ones(int(n_rows))
    w[0] = float(n_rows)
    return w


def plan_distance(plan: FloatArray, reference: FloatArray, scale: FloatArray) -> float:
    """Return the intervention norm ``||plan - reference||``: weighted, first row most.

    ``d = sqrt( sum_h w_h sum_i ((plan_hi - reference_hi) / scale_i)^2 / (m sum_h w_h) )``
    with the row weights ``w`` of `intervention_weights` and ``scale`` the width of each
    input's box (``input_hi - input_lo``). ``d`` is dimensionless: 0 for the same plan, 1
    when every input moved across its whole box; a change of the first row alone by its
    whole box gives ``sqrt(N / (2 N - 1)) ~ 0.7``, of any other single row ``~0.7 / sqrt N``.
    Cost O(N m).

    Parameters
    ----------
    plan, reference : ndarray, shape (N, m)
    scale : ndarray, shape (m,)
        Positive input ranges (zero ranges count as 1).

    Returns
    -------
    float

    Examples
    --------
    >>> ref = np.zeros((3, 2))
    >>> first = ref.copy(); first[0, 0] = 1.0
    >>> last = ref.copy(); last[2, 0] = 1.0
    >>> scale = np.array([1.0, 1.0])
    >>> round(plan_distance(first, ref, scale), 3), round(plan_distance(last, ref, scale), 3)
    (0.548, 0.316)
    """
    a, b = np.asarray(plan, dtype=float), np.asarray(reference, dtype=float)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"plan and reference must have one shape (N, m), got {a.shape}, {b.shape}")
    if not a.size:
        return 0.0
    return _distance(a, b, np.where(np.asarray(scale, dtype=float) > 0, scale, 1.0))


def _distance(a: FloatArray, b: FloatArray, s: FloatArray) -> float:
    """`plan_distance` of trusted float plans ``a``, ``b`` (N, m), N >= 1, and positive
    scales ``s`` (m,)."""
    N = a.shape[0]
    diff = np.subtract(a, b)
    diff /= s
    diff *= diff
    # w = intervention_weights(N): N for row 0, 1 for the others (sum 2 N - 1). The sums
    # of ``ndarray.sum`` without its Python wrapper (the same reduction).
    d2 = float(N * _add(diff[0]) + _add(diff[1:], axis=None))
    return math.sqrt(d2 / (a.shape[1] * (2 * N - 1)))


def _qp_box(
    p: FloatArray,
    w: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    G: FloatArray,
    h: FloatArray,
    iters: int,
    compiled: bool | None = None,
) -> FloatArray:
    """Return ``argmin 1/2 sum w (x - p)^2`` s.t. ``G x >= h``, ``lo <= x <= hi`` (approx.).

    Accelerated projected gradient ascent (FISTA) on the dual of ``G x >= h``; the box
    stays in the primal, ``x(lam) = clip(p + G^T lam / w, lo, hi)``, and the step is
    ``1 / L`` with ``L = ||G diag(w)^-1/2||_2^2`` (`_top_eigenvalue`). Cost O(iters c n)
    for c constraints and n variables. The result may violate ``G x >= h`` slightly (or
    much, if the constraints are infeasible in the box): callers check it, or make it
    feasible by a ratio test.
    It runs compiled (`zonoreach.adjust._kernels.qp_box`, one call) when it can, else in
    NumPy (``compiled=False`` forces the NumPy reference; None chooses).
    """
    if _kernels.wanted(compiled):
        c = np.ascontiguousarray
        return _kernels.qp_box(  # type: ignore[no-any-return]
            c(p, dtype=float),
            c(w, dtype=float),
            c(lo, dtype=float),
            c(hi, dtype=float),
            c(G, dtype=float),
            c(h, dtype=float),
            int(iters),
        )
    x = np.minimum(np.maximum(p, lo), hi)
    if G.shape[0] == 0:
        return x
    Gw = G / w
    if not np.isfinite(Gw).all():
        return x
    L = _top_eigenvalue(G / np.sqrt(w))
    if not np.isfinite(L) or L <= 0.0:
        return x
    inv_L = 1.0 / L
    tol = 1e-7 * inv_L
    hL, GL = h * inv_L, G * inv_L  # lam_new = max(0, y + hL - GL x)
    lam = _qp_box_dual(p, lo, hi, Gw, hL, GL, tol, iters)
    return np.asarray(np.minimum(np.maximum(p + lam @ Gw, lo), hi))


def _top_eigenvalue(A: FloatArray, tol: float = 1e-9, max_iter: int = 100) -> float:
    """Return ``||A||_2^2``, the top eigenvalue of ``A^T A``, by the power iteration.

    From the all-ones vector, ``x <- A^T A x / ||A^T A x||`` until the estimate
    ``||A^T A x||`` changes by at most ``tol`` of itself (or ``max_iter`` rounds). The
    estimate never exceeds the true value; on the filter's QPs it is exact to ~1e-10
    after 3-11 rounds (an eigensolver of the Gram matrix costs 0.3 ms at 100 variables).
    A low estimate only lengthens the dual step: the QP's answer is a candidate that its
    callers check in every case.
    """
    x = np.full(A.shape[1], 1.0 / math.sqrt(A.shape[1]))
    prev = est = 0.0
    for _ in range(max_iter):
        y = (A @ x) @ A
        est = float(np.sqrt(y @ y))
        if not 0.0 < est < np.inf:
            return est
        x = y / est
        if abs(est - prev) <= tol * est:
            break
        prev = est
    return est


def _qp_box_dual(
    p: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    Gw: FloatArray,
    hL: FloatArray,
    GL: FloatArray,
    tol: float,
    iters: int,
) -> FloatArray:
    """Return the dual ``lam`` of `_qp_box` after its FISTA iterations (the NumPy reference)."""
    lam = np.zeros(Gw.shape[0])
    y, t = lam, 1.0
    z = np.empty_like(p)
    for _ in range(iters):
        np.dot(y, Gw, out=z)
        z += p
        np.maximum(z, lo, out=z)
        np.minimum(z, hi, out=z)
        lam_new = y + hL
        lam_new -= GL @ z
        np.maximum(lam_new, 0.0, out=lam_new)
        step = lam_new - lam
        if np.abs(step).max() <= tol:
            lam = lam_new
            break
        t_new = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
        y = lam_new + ((t - 1.0) / t_new) * step
        lam, t = lam_new, t_new
    return lam


@dataclass(frozen=True, eq=False)
class _Linearized:
    """The QP data of `PlanProblem` linearised at one plan (free entries only)."""

    cols: NDArray[np.bool_]  # flattened plan entries that may change
    w: FloatArray  # norm weights of those entries
    lo: FloatArray
    hi: FloatArray
    G: FloatArray  # (c, n_free): linearised v* rows of the kept pairs
    h: FloatArray  # (c,): G q >= h keeps every kept pair at its level
    at: FloatArray  # the free entries of the linearisation point


def _linearize(
    problem: PlanProblem,
    at: FloatArray,
    level: float,
    scale: FloatArray,
    keep_values: bool,
    compiled: bool | None = None,
) -> _Linearized | None:
    """Return the QP of a `PlanProblem` linearised at ``at`` (None: no adjustable row).

    Pairs whose linear lower bound stays above the level for every plan in the boxes
    are redundant and left out. ``keep_values``: a pair below ``level`` at ``at`` keeps
    its own value as level (so ``at`` itself is feasible). The rows are built compiled
    (`zonoreach.adjust._kernels.linear_rows`) when they can be; ``compiled=False``
    forces this NumPy reference.
    """
    static = _static_qp(problem, scale, at.shape)
    if static is None:
        return None
    cols, w, lo, hi, _, pos_rows = static
    a = at.ravel()[cols]
    v, grad = problem.evaluate(at)
    if _kernels.wanted(compiled):
        G, h, _ = _kernels.linear_rows(
            np.ascontiguousarray(v, dtype=float),
            np.ascontiguousarray(grad, dtype=float),
            pos_rows,
            np.ascontiguousarray(a),
            lo,
            hi,
            float(level),
            bool(keep_values),
        )
        return _Linearized(cols, w, lo, hi, G, h, a)
    ok = np.isfinite(v)
    k_idx = np.nonzero(ok)[0]
    rows = pos_rows[k_idx]  # (c, 2, n_free)
    g = grad[ok]
    G = g[:, :1] * rows[:, 0] + g[:, 1:] * rows[:, 1]
    v_ok = v[ok]
    lv = np.minimum(level, v_ok) if keep_values else level
    h = lv - v_ok + G @ a
    # min over the box of G q, per row: a pair that clears its level there is redundant.
    low = np.where(G > 0, G * lo, G * hi).sum(axis=1)
    need = low < h
    return _Linearized(cols, w, lo, hi, G[need], h[need], a)


def _qp_round(
    problem: PlanProblem,
    at: FloatArray,
    target: FloatArray,
    level: float,
    scale: FloatArray,
    qp_iter: int,
    pull: bool,
    compiled: bool | None = None,
) -> tuple[NDArray[np.bool_], FloatArray, float] | None:
    """Return one QP round of `linearized_plan` (``pull`` False) or `closest_safe_plan`.

    The QP linearised at ``at`` (`_linearize`; with ``pull`` every pair keeps its own
    value as level) towards ``target``, solved by `_qp_box`; with ``pull``, the step from
    ``at`` towards its solution shrunk by the ratio test so that every linear constraint
    holds (factor ``t``, times ``1 - 1e-9``). Returns the free entries, their new values
    and ``t`` (1 without ``pull``), or None when nothing is free. The rows and the QP are
    one compiled call with the ratio test (`zonoreach.adjust._kernels.qp_round`) when they
    can be; ``compiled=False`` forces the NumPy reference.
    """
    if _kernels.wanted(compiled):
        static = _static_qp(problem, scale, at.shape)
        if static is None:
            return None
        cols, w, lo, hi, take, pos_rows = static
        v, grad = problem.evaluate(at)
        c = np.ascontiguousarray
        a = np.array(at.reshape(-1)[take])  # (``cols``' entries: copies, as its gather makes)
        x, t = _kernels.qp_round(
            c(v, dtype=float), c(grad, dtype=float), pos_rows, a,
            np.array(target.reshape(-1)[take]), w, lo, hi, float(level), bool(pull),
            int(qp_iter),
        )  # fmt: skip
        return cols, x, float(t)
    lin = _linearize(problem, at, level, scale, keep_values=pull, compiled=False)
    if lin is None:
        return None
    x = target.reshape(-1)[lin.cols]
    x = _qp_box(x, lin.w, lin.lo, lin.hi, lin.G, lin.h, qp_iter, compiled=False)
    if not pull:
        return lin.cols, x, 1.0
    d = x - lin.at
    Gd, slack = lin.G @ d, np.maximum(lin.G @ lin.at - lin.h, 0.0)
    shrink = Gd < 0.0
    t = float(np.min(slack[shrink] / -Gd[shrink], initial=1.0)) if shrink.any() else 1.0
    t = min(t, 1.0) * (1.0 - 1e-9)
    return lin.cols, np.minimum(np.maximum(lin.at + t * d, lin.lo), lin.hi), t


def _qp_step(
    problem: PlanProblem,
    at: FloatArray,
    target: FloatArray,
    level: float,
    scale: FloatArray,
    qp_iter: int,
    pull: bool,
    values: bool = False,
) -> tuple[FloatArray, float] | None:
    """Return `_qp_round` as the plan it makes (``at`` with its free entries replaced by
    the round's) and its ``t``, or None when nothing is free.

    One compiled call (`zonoreach.adjust._kernels.qp_plan`: `_kernels.qp_round` and the
    copy) where the free entries are the plan's first ones (the usual case: only the
    braking tail is fixed); else `_qp_round` and the copy in NumPy (the same numbers).
    ``values``: the caller evaluates the plan next, and a problem with a compiled
    evaluation gets its values in the same call (`_kernels.qp_plan_values`, remembered:
    `PlanProblem.evaluate`, `PlanProblem._lowest_at`).
    """
    if _kernels.available():
        boxes = _box_qp(problem.lo, problem.hi, scale, at.shape)
        if boxes is None:
            return None
        cols, w, lo, hi, take = boxes
        if isinstance(take, slice):  # (the kernel takes the rows from the Jacobian)
            v, grad = problem.evaluate(at)
            c, plain = np.ascontiguousarray, _kernels.plain
            args = (
                c(v, dtype=float), c(grad, dtype=float), plain(problem._flat[1]), plain(at),
                plain(target), int(take.stop), w, lo, hi, float(level), bool(pull),
                int(qp_iter),
            )  # fmt: skip
            fast = problem._fast() if values else None
            if fast is not None:
                q, t, vq, gq, low = _kernels.qp_plan_values(*args, fast)
                problem._remember(q, vq, gq, float(low))
                return q, float(t)
            q, t = _kernels.qp_plan(*args)
            return q, float(t)
    step = _qp_round(problem, at, target, level, scale, qp_iter, pull)
    if step is None:
        return None
    cols, x, t = step
    q = at.copy()
    q.reshape(-1)[_take(cols)] = x  # (the entries ``cols``)
    return q, t


def _static_qp(
    problem: PlanProblem, scale: FloatArray, shape: tuple[int, ...]
) -> (
    tuple[
        NDArray[np.bool_], FloatArray, FloatArray, FloatArray, slice | NDArray[np.bool_], FloatArray
    ]
    | None
):
    """Return the plan-independent QP data of ``problem``: `_box_qp`'s free entries,
    weights, boxes and `_take` index, then the position Jacobian rows (K, 2, n_free);
    cached on the problem per ``scale``."""
    cache: dict[Any, Any] = problem.__dict__.setdefault("_qp_static", {})
    last = cache.get("last")
    if (
        last is not None
        and last[0] is scale
        and isinstance(scale, np.ndarray)
        and not scale.flags.writeable
    ):
        return last[1]  # type: ignore[no-any-return]  # the same read-only scale
    key = _positive_scale(scale)[1]
    if key in cache:
        cache["last"] = (scale, cache[key])
        return cache[key]  # type: ignore[no-any-return]
    boxes = _box_qp(problem.lo, problem.hi, scale, shape)
    out = None
    if boxes is not None:
        pos = problem._flat[1][:, boxes[4]]
        out = (*boxes, np.ascontiguousarray(pos.reshape(-1, 2, pos.shape[1]), dtype=float))
    cache[key] = out
    cache["last"] = (scale, out)
    return out


def _positive_scale(scale: FloatArray) -> tuple[FloatArray, bytes]:
    """Return the QP's scale (``scale``, zero ranges as 1) and its bytes: one pair per
    read-only ``scale`` (a filter's, the same step after step; `_SCALES`)."""
    hit = _recall(_SCALES, id(scale), (scale,))
    if hit is not _MISS:
        return hit  # type: ignore[no-any-return]
    sc = np.where(np.asarray(scale, dtype=float) > 0, scale, 1.0)
    return _keep(_SCALES, id(scale), (scale,), (sc, sc.tobytes()))  # type: ignore[no-any-return]


#: `_box_qp` of a filter's boxes and scale, by their identities and the plan's shape (`_recall`).
_BOXES: dict[Any, Any] = {}
#: `_take` of read-only free entries, by their identity (`_recall`).
_TAKES: dict[Any, Any] = {}


def _take(cols: NDArray[np.bool_]) -> slice | NDArray[np.bool_]:
    """Return an index of the free entries ``cols`` (a flat mask): ``slice(0, k)`` when
    they are the first ``k`` (the usual case: only the braking tail is fixed), which
    selects the same entries without gathering by the mask, else ``cols`` itself."""
    take = _recall(_TAKES, id(cols), (cols,))
    if take is _MISS:
        k = int(np.count_nonzero(cols))
        take = _keep(_TAKES, id(cols), (cols,), slice(0, k) if bool(cols[:k].all()) else cols)
    return take  # type: ignore[no-any-return]


#: `_static_qp`'s positive scales and their key, by the identity of a read-only scale.
_SCALES: dict[Any, Any] = {}


def _box_qp(
    lo: FloatArray, hi: FloatArray, scale: FloatArray, shape: tuple[int, ...]
) -> tuple[NDArray[np.bool_], FloatArray, FloatArray, FloatArray, slice | NDArray[np.bool_]] | None:
    """Return the free entries, their weights, their boxes and their `_take` index of the
    QP of plans of ``shape`` (K, m) in the boxes ``lo``, ``hi`` (K, m), in the norm of
    ``scale`` (m,) (`_positive_scale`); None: nothing is free.

    They depend on the boxes and the scale only: read-only boxes and scale (a filter's,
    the same arrays step after step) are cached by identity (the entry keeps them alive).
    """
    key, arrays = (id(lo), id(hi), id(scale), shape), (lo, hi, scale)
    hit = _recall(_BOXES, key, arrays)
    if hit is not _MISS:
        return hit  # type: ignore[no-any-return]
    sc = _positive_scale(scale)[0]
    K, m = shape
    free = np.any(lo < hi, axis=1)
    out = None
    if free.any():
        cols = np.repeat(free, m)
        w_rows = np.zeros(K)
        w_rows[free] = intervention_weights(int(free.sum()))
        w = (w_rows[:, None] / sc[None, :] ** 2).ravel()[cols]
        parts = (
            cols,
            w,
            np.ascontiguousarray(lo.ravel()[cols], dtype=float),
            np.ascontiguousarray(hi.ravel()[cols], dtype=float),
        )
        for arr in parts:
            arr.setflags(write=False)  # shared by every problem of these boxes
        out = (*parts, _take(cols))
    return _keep(_BOXES, key, arrays, out)  # type: ignore[no-any-return]


def linearized_plan(
    problem: PlanProblem,
    target: FloatArray,
    *,
    level: float,
    scale: FloatArray,
    qp_iter: int = 25,
) -> FloatArray:
    """Return the plan closest to ``target`` whose linearised ``v*`` all reach ``level``.

    One step of sequential quadratic programming from ``target`` itself: ``v*`` of each
    pair is a convex function of the tube centre (a gauge, or the emptiness LP's value as
    a function of its right-hand side), so its linearisation at ``target``,
    ``v(t) + dv/dc(t) . (c(q) - c(t))``, is a lower bound of ``v*(q)`` for every plan
    ``q``, and the centres are affine in the plan (SPEC.md §3.5). The QP

        min ||q - target||_W^2  s.t.  v_ko(t) + g_ko . J_k (q - t) >= level,  lo <= q <= hi

    (``W``: the `plan_distance` weights, the first row weighs most) is solved
    approximately (dual FISTA, ``qp_iter`` iterations), so the result is a candidate:
    with plan-invariant generators it is safe wherever the QP's constraints hold, and in
    every case it must be checked (`PlanProblem.evaluate`, then the filter's re-check).
    Pairs proven apart for every plan in the boxes give no constraint.

    Parameters
    ----------
    problem : PlanProblem
        Linearised at (or exact for) ``target``.
    target : ndarray, shape (K, m)
        The plan to stay close to (the planner's plan, inside the boxes).
    level : float
        Target ``v*`` (``1 + margin``).
    scale : ndarray, shape (m,)
        Input ranges of the norm (`plan_distance`).
    qp_iter : int, default 25
        Dual iterations.

    Returns
    -------
    ndarray, shape (K, m)
        Inside the boxes.

    Examples
    --------
    The wall of `PlanProblem`'s example, and a plan that clips its corner: the QP turns
    the plan a little more and slows it a little, and every ``v*`` then exceeds 1:

    >>> problem = wall_problem()  # PlanProblem's example: the integrator and the wall
    >>> corner = np.tile([1.0, 0.5], (5, 1))
    >>> bool(problem.evaluate(corner)[0].min() > 1)
    False
    >>> q = linearized_plan(problem, corner, level=1.02, scale=np.full(2, 2.0))
    >>> bool(problem.evaluate(q)[0].min() > 1), bool(q[0, 0] > 0.9)
    (True, True)
    """
    return _linearized(problem, target, level, scale, qp_iter)


def _linearized(
    problem: PlanProblem,
    target: FloatArray,
    level: float,
    scale: FloatArray,
    qp_iter: int = 25,
    values: bool = False,
) -> FloatArray:
    """Return `linearized_plan`; ``values``: evaluated at once where that is one compiled
    call with the QP (`_qp_step`), for a caller that judges it next (`PlanProblem._lowest_at`)."""
    p = np.minimum(np.maximum(np.asarray(target, dtype=float), problem.lo), problem.hi)
    step = _qp_step(problem, p, p, level, scale, qp_iter, pull=False, values=values)
    return p if step is None else step[0]


def closest_safe_plan(
    problem: PlanProblem,
    target: FloatArray,
    safe: FloatArray,
    *,
    level: float,
    scale: FloatArray,
    rounds: int = 2,
    qp_iter: int = 25,
) -> FloatArray:
    """Return a plan at least as close to ``target`` as ``safe``, keeping its ``v*`` bound.

    Minimal intervention (SPEC.md §4) from a known safe plan ``s``: each round solves the
    QP of `linearized_plan` linearised at ``s`` (each pair keeps ``min(level, v*(s))``,
    so ``s`` is feasible), moves from ``s`` towards its solution as far as every linear
    constraint holds (a ratio test: the result is feasible even though the QP is solved
    approximately), and re-linearises there. ``s`` stays feasible, so the distance to
    ``target`` in the `plan_distance` norm never grows from round to round. With
    plan-invariant generators (the affine model) every returned plan has
    ``v* >= min(level, v*(safe))`` for every pair, exactly up to rounding (the
    linearisation is a lower bound, see `linearized_plan`); for other models the bound
    holds for the linearisation only, and the plan must be re-checked with its own tube
    (as the filter always does).

    Parameters
    ----------
    problem : PlanProblem
        Linearised at (or exact for) ``safe``.
    target : ndarray, shape (K, m)
        As in `linearized_plan`.
    safe : ndarray, shape (K, m)
        A plan with every ``v* > 1`` (e.g. from `adjust_plan`).
    level : float
        Target ``v*`` (``1 + margin``).
    scale : ndarray, shape (m,)
        Input ranges of the norm (`plan_distance`).
    rounds : int, default 2
        Re-linearisations (each one evaluation of ``v*`` and one small QP).
    qp_iter : int, default 25
        Dual iterations per QP.

    Returns
    -------
    ndarray, shape (K, m)
        ``safe`` itself when no closer plan was found.

    Examples
    --------
    The wall of `PlanProblem`'s example: the gradient's safe plan backs away from the
    wall; the closest safe plan still drives towards it, slower:

    >>> problem = wall_problem()  # PlanProblem's example: the integrator and the wall
    >>> straight = np.tile([1.0, 0.0], (5, 1))
    >>> safe = adjust_plan(problem, straight, time_budget=1.0).plan
    >>> near = closest_safe_plan(problem, straight, safe, level=1.02, scale=np.full(2, 2.0))
    >>> bool(problem.evaluate(near)[0].min() > 1), bool(safe[0, 0] < 0 < near[0, 0])
    (True, True)
    """
    s = np.asarray(safe, dtype=float)
    p = np.minimum(np.maximum(np.asarray(target, dtype=float), problem.lo), problem.hi)
    for _ in range(rounds):
        if _same(s, p):
            break
        step = _qp_step(problem, s, p, level, scale, qp_iter, pull=True)
        if step is None:
            break
        q, t = step
        if t <= 1e-9:
            break
        if _same(q, s):
            break
        s = q
    return s
