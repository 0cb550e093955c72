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

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from zonoreach._validation import FloatArray
from zonoreach.adjust.collision import CERT_TOL, PairEvaluator
from zonoreach.datadriven.reach import _flat_jacobians

__all__ = ["AdjustResult", "PlanProblem", "adjust_plan"]


_FLAT: dict[tuple[int, tuple[int, ...]], tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = {}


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

    Examples
    --------
    A single integrator ``x_+ = x + 0.1 u`` heading for a wall 0.4 m ahead:

    >>> from zonoreach.adjust import PairEvaluator
    >>> from zonoreach.datadriven import Dataset, LipschitzReach
    >>> from zonoreach.sets import Zonotope
    >>> rng = np.random.default_rng(0)
    >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
    >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
    ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
    >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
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
    _flat: tuple[FloatArray, FloatArray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        full, pos, _ = flat_jacobians(self.J, self.dims)
        object.__setattr__(self, "_flat", (full, pos))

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
        >>> from zonoreach.adjust import PairEvaluator
        >>> from zonoreach.datadriven import Dataset, LipschitzReach
        >>> from zonoreach.sets import Zonotope
        >>> rng = np.random.default_rng(0)
        >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
        >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
        ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
        >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
        >>> zero = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), np.zeros((5, 2)))
        >>> ev = PairEvaluator([G[:2] for G in zero.generators[1:]], wall)
        >>> problem = PlanProblem(C0=zero.centers, J=zero.jacobians, lo=np.full((5, 2), -1.0),
        ...     hi=np.full((5, 2), 1.0), evaluator=ev, dims=(0, 1))
        >>> straight = np.tile([1.0, 0.0], (5, 1))
        >>> bool(np.allclose(problem.centers(straight),
        ...     model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), straight).centers))
        True
        """
        return np.asarray(self.C0 + (self._flat[0] @ plan.ravel()).reshape(self.C0.shape))

    def evaluate(self, plan: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return ``v`` (K, O) and ``dv/dc`` (K, O, 2) of the checked sets for ``plan``.

        Parameters
        ----------
        plan : ndarray, shape (K, m)
            Inputs.

        Returns
        -------
        v : ndarray, shape (K, O)
            ``v*`` of sets ``R_1 .. R_K`` against each obstacle (disjoint iff ``> 1``).
        grad : ndarray, shape (K, O, 2)
            ``dv*/dc`` with respect to the position-plane centres.

        Examples
        --------
        >>> from zonoreach.adjust import PairEvaluator
        >>> from zonoreach.datadriven import Dataset, LipschitzReach
        >>> from zonoreach.sets import Zonotope
        >>> rng = np.random.default_rng(0)
        >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
        >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
        ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
        >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
        >>> zero = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), np.zeros((5, 2)))
        >>> ev = PairEvaluator([G[:2] for G in zero.generators[1:]], wall)
        >>> problem = PlanProblem(C0=zero.centers, J=zero.jacobians, lo=np.full((5, 2), -1.0),
        ...     hi=np.full((5, 2), 1.0), evaluator=ev, dims=(0, 1))
        >>> straight = np.tile([1.0, 0.0], (5, 1))
        >>> v, grad = problem.evaluate(straight)
        >>> v.shape, grad.shape, bool(v[-1, 0] < 1)
        ((5, 1), (5, 1, 2), True)
        """
        C = self.centers(plan)[1:, list(self.dims)]
        return self.evaluator.values(C)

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
        >>> from zonoreach.adjust import PairEvaluator
        >>> from zonoreach.datadriven import Dataset, LipschitzReach
        >>> from zonoreach.sets import Zonotope
        >>> rng = np.random.default_rng(0)
        >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
        >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
        ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
        >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
        >>> zero = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), np.zeros((5, 2)))
        >>> ev = PairEvaluator([G[:2] for G in zero.generators[1:]], wall)
        >>> problem = PlanProblem(C0=zero.centers, J=zero.jacobians, lo=np.full((5, 2), -1.0),
        ...     hi=np.full((5, 2), 1.0), evaluator=ev, dims=(0, 1))
        >>> straight = np.tile([1.0, 0.0], (5, 1))
        >>> loss, g, v = problem.loss_and_grad(straight, 0.02)
        >>> bool(loss > 0), g.shape, problem.loss_and_grad(np.zeros((5, 2)), 0.02)[0]
        (True, (5, 2), 0.0)
        """
        v, grad = self.evaluate(plan)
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
        Wall time (s).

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
        Wall-time budget (s).
    overshoot : float, default 2.0
        Polyak step multiplier (>1 steps past the linearised boundary, which converges in
        fewer iterations on these piecewise-linear losses). 2.0 took one iteration on every
        Table I cell (1.5 took two on four of them) with the same adjustment recall.
    adjustable : sequence of bool, shape (K,), optional
        Steps that may change (the braking tail may not); default: all with ``lo < hi``.

    Returns
    -------
    AdjustResult
        The best plan found (shape (K, m), inside the boxes), whether all its pairs have
        ``v* > 1``, the iterations spent, its loss, its smallest ``v*`` and the wall time.

    Examples
    --------
    Steer the plan of `PlanProblem`'s example around the wall:

    >>> from zonoreach.adjust import PairEvaluator
    >>> from zonoreach.datadriven import Dataset, LipschitzReach
    >>> from zonoreach.sets import Zonotope
    >>> rng = np.random.default_rng(0)
    >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
    >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
    ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
    >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    >>> zero = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), np.zeros((5, 2)))
    >>> ev = PairEvaluator([G[:2] for G in zero.generators[1:]], wall)
    >>> problem = PlanProblem(C0=zero.centers, J=zero.jacobians, lo=np.full((5, 2), -1.0),
    ...     hi=np.full((5, 2), 1.0), evaluator=ev, dims=(0, 1))
    >>> straight = np.tile([1.0, 0.0], (5, 1))
    >>> res = adjust_plan(problem, straight, time_budget=1.0)
    >>> res.success, bool(res.min_v > 1), res.plan.shape
    (True, True, (5, 2))
    >>> bool(np.all(problem.evaluate(res.plan)[0] > 1))
    True
    """
    t0 = time.perf_counter()
    p = np.clip(np.asarray(plan, dtype=float), problem.lo, problem.hi)
    mask = (
        np.any(problem.lo < problem.hi, axis=1)
        if adjustable is None
        else np.asarray(adjustable, dtype=bool)
    )
    best_p, best_loss, best_v = p, np.inf, -np.inf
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
        g = g * mask[:, None]
        # Components pushing against an active bound cannot move: leave them out of the
        # step length so the free components take the whole Polyak step.
        g = np.where(((p <= problem.lo) & (g > 0)) | ((p >= problem.hi) & (g < 0)), 0.0, g)
        gn = float(np.sum(g * g))
        if gn == 0.0 or time.perf_counter() - t0 > time_budget:
            break
        p = np.clip(p - overshoot * (loss / gn) * g, problem.lo, problem.hi)
    return AdjustResult(
        plan=best_p,
        # The margin is only the target: any plan with every v* > 1 is safe.
        success=bool(best_v > 1.0 + CERT_TOL),
        iterations=it,
        loss=float(best_loss),
        min_v=float(best_v),
        elapsed=time.perf_counter() - t0,
    )
