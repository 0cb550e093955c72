"""The safety filter of paper Alg. 1 with the theorem's induction made explicit.

Every step, the incoming plan (clipped to the input boxes) gets ``n_brake`` braking inputs
appended; its whole tube, braking tail and last set included, must be proven disjoint from
every obstacle. If it is not, the plan is adjusted (`adjust_plan`) and re-checked exactly.
A plan that passes becomes the new *verified plan* and its first input is applied. If none
passes (or the planner gave no plan), the next unused input of the last verified plan is
applied ("backup"); its tube was verified when it was accepted, and it ends in braking, so
the robot stays inside sets that were proven collision-free (the induction of the paper's
theorem). At `SafetyFilter.reset` the verified plan is all braking. Once a backup plan is
used up, the braking input is held: the robot has stopped.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from zonoreach._validation import FloatArray, as_nonnegative_float, as_positive_int, as_vector
from zonoreach.adjust.adjustment import AdjustResult, PlanProblem, adjust_plan, flat_jacobians
from zonoreach.adjust.collision import (
    CERT_TOL,
    CollisionReport,
    PairEvaluator,
    TubeSide,
    check_tube,
    evaluate_report,
    validate_obstacles,
)
from zonoreach.datadriven.reach import (
    PlanBoxTube,
    ReachModel,
    ReachTube,
    TubeCoverage,
    model_capabilities,
)
from zonoreach.sets import Zonotope

__all__ = ["PAPER_X0_HALFWIDTH", "FilterResult", "SafetyFilter"]

Status = Literal["verified", "adjusted", "backup"]

#: The paper's initial-set half-widths for ``[px, py, cos psi, sin psi]`` (SPEC.md §7).
PAPER_X0_HALFWIDTH = (0.25, 0.25, 0.01, 0.01)
"""The paper's initial-set half-widths for ``[px, py, cos psi, sin psi]`` (SPEC.md §7)."""


@dataclass(frozen=True, eq=False)
class FilterResult:
    """What `SafetyFilter.step` decided.

    Attributes
    ----------
    status : {"verified", "adjusted", "backup"}
    u : ndarray, shape (m,)
        Input to apply now.
    plan : ndarray, shape (L, m)
        The verified plan ``u`` comes from (braking tail included).
    plan_index : int
        Index of ``u`` in ``plan``; ``plan_index >= len(plan)`` means the plan is used up
        and ``u`` is the braking input.
    verified_step : int
        Filter step at which ``plan`` was verified (-1: the braking plan of `reset`).
    tube : ReachTube or None
        Tube of the plan checked this step (the accepted one, or the last rejected one).
    report : CollisionReport or None
        Exact check of ``tube`` (None when no plan was checked).
    min_v : float
        Smallest ``v*`` of ``report`` (``nan`` when nothing was checked).
    iterations : int
        Adjustment iterations spent.
    timings : dict of str to float
        Seconds spent in ``reach``, ``check``, ``adjust``, ``recheck`` and ``total``.
    reason : str or None
        Why the status is "backup" (malformed plan, planner failure, unsafe, ...).
    coverage : TubeCoverage or None
    step : int
        Index of this filter step since `reset`.

    Examples
    --------
    >>> from zonoreach.datadriven import Dataset, LipschitzReach
    >>> rng = np.random.default_rng(0)
    >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
    >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
    ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
    >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    >>> f = SafetyFilter(model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2,
    ...     time_budget=1.0)
    >>> r = f.step([0.0, 0.0], [[1.0, 0.0]] * 3, wall)
    >>> r.status, r.u, r.plan_index, r.report.safe, r.plan.shape
    ('verified', array([1., 0.]), 0, True, (5, 2))
    """

    status: Status
    u: FloatArray
    plan: FloatArray
    plan_index: int
    verified_step: int
    tube: ReachTube | None
    report: CollisionReport | None
    min_v: float
    iterations: int
    timings: dict[str, float]
    reason: str | None
    coverage: TubeCoverage | None
    step: int


def _clear(v: FloatArray) -> bool:
    """Return whether every pair's ``v*`` proves it disjoint (``v* > 1 + CERT_TOL``)."""
    return bool(v.size == 0 or np.all(v > 1.0 + CERT_TOL))


class _ModelRefused(Exception):
    """The reach model raised ValueError for a plan (e.g. `LocalReach` without data)."""


@dataclass(frozen=True)
class _Step:
    """What every adjustment attempt of one filter step shares."""

    R0: Zonotope
    lo: FloatArray  # input boxes of the whole plan (N + n_brake, m)
    hi: FloatArray
    sel: np.ndarray  # the checked tube sets
    obs: tuple[Any, ...]
    t0: float  # start of the adjustment (its time budget)


@dataclass
class _Attempt:
    """One adjustment attempt: its plan, the tube and problem it was checked with."""

    plan: FloatArray
    tube: ReachTube
    problem: PlanProblem
    gens: list[FloatArray]
    safe: bool
    min_v: float
    iterations: int
    box: PlanBoxTube | None = None


@dataclass
class _Verified:
    plan: FloatArray
    step: int
    next_index: int = 0


@dataclass
class SafetyFilter:
    """Make any plan safe, or fall back to the last plan that was proven safe.

    Parameters
    ----------
    model : ReachModel
        Data-driven reach model (`LipschitzReach.fit`, `LiftedReach.fit`, ...).
    input_lo, input_hi : array_like, shape (m,)
        Input box of every plan step (TurtleBot3: ``[0, -0.5]`` to ``[0.5, 0.5]``).
    first_step_lo, first_step_hi : array_like, shape (m,), optional
        Tighter box for the first step (the paper: ``v in [0, 0.1]``).
    n_brake : int
        Braking inputs appended to every candidate plan (>= 1 for the guarantee).
    brake_input : array_like, shape (m,), optional
        The braking input (default zeros: ``v = 0, omega = 0``).
    x0_halfwidth : array_like, shape (n,)
        Half-widths of the initial set ``<x, diag(x0_halfwidth)>`` (the localisation error;
        default the paper's ``(0.25, 0.25, 0.01, 0.01)``).
    margin : float
        ``kappa``: adjustment targets ``v* > 1 + margin`` (acceptance needs only ``v* > 1``).
    max_iter : int
        Adjustment iteration budget per step.
    time_budget : float
        Adjustment time budget per step (s).
    dims : pair of int
        Position-plane coordinates of the state.
    strict_coverage : bool, default True
        Treat a tube that leaves the data's coverage (`TubeCoverage.covered` False) as
        unverified (fail-closed, SPEC.md §3c): its error bounds are estimates only near
        the data. False accepts such tubes (for experiments only).
    lookahead : int, optional
        Check only the first ``lookahead`` sets of each tube (a deliberately weaker
        baseline such as a one-step filter; None checks the whole tube).
    max_relinearizations : int
        For models whose generators depend on the plan: how many times the adjustment
        re-computes the tube and re-linearises around the current plan.
    trust_region : "auto", array_like of shape (m,), or None
        For models with ``reach_box`` (`LiftedReach`): a colliding plan is adjusted in the
        box ``plan +- trust_region`` (clipped to the input boxes), whose tube holds for
        every plan in it (`zonoreach.datadriven.PlanBoxTube`), so each adjustment is
        exact there and needs no re-check tube; leaving the box costs a new box tube.
        ``"auto"``: a tenth of the input range. None (default): re-linearise the
        centre-only chain rule instead, which was faster on the Table I cases (they need
        changes larger than a small box, and a large box makes a wide, slow tube).
    restarts : sequence of float, default (0.5, 1.0)
        When the gradient from the proposed plan finds no safe plan (the loss is not
        convex: it may point at a bound, e.g. "faster" at full speed), the adjustment starts
        again from ``(1 - a) plan + a brake`` for each ``a`` in turn (1.0: the braking
        plan), within the same iteration and time budgets. ``()`` disables restarts.
    backend : str, optional
        LP backend for constrained obstacles.

    Examples
    --------
    A single integrator ``x_+ = x + 0.1 u`` (learnt from 40 samples) in front of a wall
    0.4 m ahead. A short plan is safe as proposed; a long one would hit the wall and is
    adjusted to pass it; with no plan, the filter falls back on the last verified plan:

    >>> from zonoreach.datadriven import Dataset, LipschitzReach
    >>> rng = np.random.default_rng(0)
    >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
    >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
    ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
    >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    >>> f = SafetyFilter(model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2,
    ...     time_budget=1.0)
    >>> f.step([0.0, 0.0], [[1.0, 0.0]] * 3, wall).status
    'verified'
    >>> r = f.step([0.0, 0.0], [[1.0, 0.0]] * 5, wall)
    >>> r.status, r.report.safe, bool(r.min_v > 1)
    ('adjusted', True, True)
    >>> r = f.step([0.0, 0.0], None, wall)
    >>> r.status, r.reason, bool(np.array_equal(r.u, f.verified_plan[1]))
    ('backup', 'planner returned no plan', True)

    `zonoreach.sim.run_episode` runs the filter in a closed loop with a simulated robot.
    """

    model: ReachModel
    input_lo: Any
    input_hi: Any
    first_step_lo: Any = None
    first_step_hi: Any = None
    n_brake: int = 1
    brake_input: Any = None
    x0_halfwidth: Any = PAPER_X0_HALFWIDTH
    margin: float = 0.02
    max_iter: int = 50
    time_budget: float = 0.05
    dims: Sequence[int] = (0, 1)
    strict_coverage: bool = True
    lookahead: int | None = None
    backend: str | None = None
    max_relinearizations: int = 5
    restarts: Sequence[float] = (0.5, 1.0)
    trust_region: Any = None
    _verified: _Verified = field(init=False, repr=False)
    _step: int = field(init=False, default=0, repr=False)
    _sides: dict[Any, tuple[Any, Any, TubeSide]] = field(
        init=False, default_factory=dict, repr=False
    )
    _gauges: dict[Any, Any] = field(init=False, default_factory=dict, repr=False)
    _box_cache: dict[int, tuple[FloatArray, FloatArray]] = field(
        init=False, default_factory=dict, repr=False
    )
    _G0: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.model, ReachModel):
            raise TypeError(
                "model must be a reach model (LipschitzReach, LiftedReach, ...), "
                f"got {type(self.model).__name__}"
            )
        n, m = self.model.n_states, self.model.n_inputs
        self.input_lo = as_vector(self.input_lo, "input_lo", m)
        self.input_hi = as_vector(self.input_hi, "input_hi", m)
        if np.any(self.input_lo > self.input_hi):
            raise ValueError("input_lo must be <= input_hi")
        self.first_step_lo = (
            self.input_lo
            if self.first_step_lo is None
            else np.maximum(as_vector(self.first_step_lo, "first_step_lo", m), self.input_lo)
        )
        self.first_step_hi = (
            self.input_hi
            if self.first_step_hi is None
            else np.minimum(as_vector(self.first_step_hi, "first_step_hi", m), self.input_hi)
        )
        if np.any(self.first_step_lo > self.first_step_hi):
            raise ValueError("first_step_lo must be <= first_step_hi")
        self.n_brake = as_positive_int(self.n_brake, "n_brake", minimum=0)
        self.brake_input = (
            np.zeros(m)
            if self.brake_input is None
            else as_vector(self.brake_input, "brake_input", m)
        )
        hw = np.broadcast_to(np.asarray(self.x0_halfwidth, dtype=float), (n,))
        self.x0_halfwidth = as_vector(hw, "x0_halfwidth", n)
        if np.any(self.x0_halfwidth < 0):
            raise ValueError("x0_halfwidth must be >= 0")
        # R_0's generators, as `Zonotope.box` builds them (zero half-widths dropped).
        self._G0 = Zonotope.box(np.zeros(n), self.x0_halfwidth).generators
        self.margin = as_nonnegative_float(self.margin, "margin")
        self.max_iter = as_positive_int(self.max_iter, "max_iter", minimum=0)
        self.time_budget = as_nonnegative_float(self.time_budget, "time_budget")
        self.dims = tuple(int(d) for d in self.dims)
        if len(self.dims) != 2 or any(d < 0 or d >= n for d in self.dims):
            raise ValueError(f"dims must be two state coordinates in [0, {n}), got {self.dims}")
        if self.lookahead is not None:
            self.lookahead = as_positive_int(self.lookahead, "lookahead")
        try:
            blends = tuple(float(a) for a in self.restarts)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"restarts must be a sequence of numbers: {exc}") from None
        if any(not 0.0 < a <= 1.0 for a in blends):
            raise ValueError(f"restarts must lie in (0, 1], got {list(blends)}")
        self.restarts = blends
        if isinstance(self.trust_region, str):
            if self.trust_region != "auto":
                raise ValueError(
                    f"trust_region must be 'auto', an array or None, got {self.trust_region!r}"
                )
            self.trust_region = 0.1 * (self.input_hi - self.input_lo)
        elif self.trust_region is not None:
            tr = np.broadcast_to(np.asarray(self.trust_region, dtype=float), (m,))
            self.trust_region = as_vector(tr, "trust_region", m)
            if np.any(self.trust_region < 0):
                raise ValueError("trust_region must be >= 0")
        self.reset()

    # ------------------------------------------------------------------ public
    def reset(self, x0: Any = None) -> None:
        """Start an episode: the verified plan becomes ``n_brake`` braking inputs.

        Parameters
        ----------
        x0 : array_like, shape (n,), optional
            Initial state; only validated (the braking plan does not depend on it).

        Raises
        ------
        ValueError
            If ``x0`` is given with the wrong shape or non-finite entries.

        Examples
        --------
        >>> from zonoreach.datadriven import Dataset, LipschitzReach
        >>> rng = np.random.default_rng(0)
        >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
        >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
        ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
        >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
        >>> f = SafetyFilter(model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2,
        ...     time_budget=1.0)
        >>> _ = f.step([0.0, 0.0], [[1.0, 0.0]] * 3, wall)
        >>> f.verified_plan.shape
        (5, 2)
        >>> f.reset([0.0, 0.0])
        >>> f.verified_plan
        array([[0., 0.],
               [0., 0.]])
        """
        if x0 is not None:
            as_vector(x0, "x0", self.model.n_states)
        brake = np.tile(self.brake_input, (max(self.n_brake, 1), 1))
        self._verified = _Verified(plan=brake, step=-1)
        self._step = 0

    @property
    def verified_plan(self) -> FloatArray:
        """The last verified plan (braking tail included)."""
        return self._verified.plan

    def initial_set(self, x: Any) -> Zonotope:
        """Return ``R_0 = <x, diag(x0_halfwidth)>``.

        Parameters
        ----------
        x : array_like, shape (n,)
            Measured state.

        Returns
        -------
        Zonotope
            The initial set of the tubes checked at ``x`` (zero half-widths dropped).

        Raises
        ------
        ValueError
            If ``x`` has the wrong shape or non-finite entries.

        Examples
        --------
        >>> from zonoreach.datadriven import Dataset, LipschitzReach
        >>> rng = np.random.default_rng(0)
        >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
        >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
        ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
        >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
        >>> f = SafetyFilter(model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2,
        ...     time_budget=1.0)
        >>> f.initial_set([1.0, 2.0]).interval()
        Interval(dim=2, lo=[0.98, 1.98], hi=[1.02, 2.02])
        """
        xv = as_vector(x, "x", self.model.n_states)
        return Zonotope._trusted(xv, self._G0)

    def step(self, x: Any, plan: Any, obstacles: Any) -> FilterResult:
        """Return the input to apply at state ``x`` given a proposed plan and obstacles.

        Parameters
        ----------
        x : array_like, shape (n,)
            Measured state.
        plan : array_like, shape (N, m), or None
            Proposed inputs; None (planner failed) or a malformed plan (wrong shape, NaN,
            inf) never raises: the filter applies the backup plan and records why.
        obstacles : sequence of Zonotope or ConZonotope
            Obstacles in the position plane, inflated by the robot footprint.

        Returns
        -------
        FilterResult
            ``status`` ("verified", "adjusted" or "backup"), the input ``u`` (m,) to apply,
            the verified plan it comes from, the checked tube and its report.

        Raises
        ------
        ValueError
            If ``x`` has the wrong shape or an obstacle is not 2-D.
        TypeError
            If an obstacle is not a Zonotope or ConZonotope.

        Examples
        --------
        >>> from zonoreach.datadriven import Dataset, LipschitzReach
        >>> rng = np.random.default_rng(0)
        >>> X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
        >>> model = LipschitzReach.fit(Dataset(X, X + 0.1 * U, U),  # x+ = x + 0.1 u
        ...     Zonotope.box([0.0, 0.0], [1e-3, 1e-3]), invariant_dims=(0, 1))
        >>> wall = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
        >>> f = SafetyFilter(model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2,
        ...     time_budget=1.0)
        >>> r = f.step([0.0, 0.0], [[1.0, 0.0]] * 5, wall)    # straight into the wall
        >>> r.status, r.report.safe
        ('adjusted', True)
        >>> r.tube.sets[1].contains([0.1, 0.1]) and not r.tube.sets[-1].contains([0.5, 0.0])
        True
        >>> f.step([0.0, 0.0], [[np.nan, 0.0]], wall).status       # malformed: no raise
        'backup'
        """
        t_start = time.perf_counter()
        xv = as_vector(x, "x", self.model.n_states)
        obs = validate_obstacles(obstacles)
        timings = {"reach": 0.0, "check": 0.0, "adjust": 0.0, "recheck": 0.0}
        P, reason = self._sanitize(plan)
        result: FilterResult | None = None
        if P is not None:
            try:
                result = self._try_plan(xv, P, obs, timings, t_start)
            except _ModelRefused as exc:
                result, reason = None, f"the reach model refused the plan: {exc}"
            if result is not None and result.status != "backup":
                self._step += 1
                return result
            if result is not None:
                reason = result.reason
        backup = self._backup(reason or "no plan", timings, t_start, result)
        self._step += 1
        return backup

    # ------------------------------------------------------------------ internals
    def _sanitize(self, plan: Any) -> tuple[FloatArray | None, str | None]:
        if plan is None:
            return None, "planner returned no plan"
        try:
            P = np.asarray(plan, dtype=float)
        except (TypeError, ValueError) as exc:
            return None, f"plan is not numeric: {exc}"
        m = self.model.n_inputs
        if P.ndim != 2 or P.shape[1] != m or P.shape[0] == 0:
            return None, f"plan must have shape (N, {m}) with N >= 1, got {P.shape}"
        if not np.all(np.isfinite(P)):
            return None, "plan contains NaN or inf"
        return P, None

    def _bounds(self, N: int) -> tuple[FloatArray, FloatArray]:
        """Return the read-only input boxes of an N-step plan plus its braking tail."""
        hit = self._box_cache.get(N)
        if hit is not None:
            return hit
        lo = np.tile(self.input_lo, (N + self.n_brake, 1))
        hi = np.tile(self.input_hi, (N + self.n_brake, 1))
        lo[0], hi[0] = self.first_step_lo, self.first_step_hi
        lo[N:], hi[N:] = self.brake_input, self.brake_input
        lo.setflags(write=False)
        hi.setflags(write=False)
        if len(self._box_cache) > 64:
            self._box_cache.clear()
        self._box_cache[N] = (lo, hi)
        return lo, hi

    def _tube_side(self, tube: ReachTube, sel: np.ndarray) -> tuple[list[FloatArray], TubeSide]:
        """Return the checked sets' position generators and the tube half of the gauge table.

        Tubes with plan-invariant generators share them across plans (models cache the
        very arrays), so both are cached, keyed by the identity of the sets' generator
        arrays; the cache entry keeps those arrays alive, so an identity never repeats.
        """
        dims = list(self.dims)
        src = [tube.sets[int(k)].generators for k in sel]
        if not tube.plan_invariant_generators:
            gens = [G[dims] for G in src]
            return gens, TubeSide(gens, merge="axis")
        key = tuple(id(G) for G in src)
        hit = self._sides.get(key)
        if hit is not None and all(a is b for a, b in zip(hit[0], src, strict=True)):
            return hit[1], hit[2]
        gens = [G[dims] for G in src]
        side = TubeSide(gens)
        if len(self._sides) > 64:
            self._sides.clear()
        self._sides[key] = (src, gens, side)
        return gens, side

    def _checked_steps(self, K: int) -> np.ndarray:
        last = K if self.lookahead is None else min(self.lookahead, K)
        return np.arange(1, last + 1)

    def _reach(self, R0: Zonotope, plan: FloatArray) -> ReachTube:
        """Return ``model.reach(R0, plan)``; a ValueError of the model is `_ModelRefused`.

        A model may refuse a plan (`LocalReach` with too little data near it): that is an
        unverified plan, not an error of the caller.
        """
        try:
            return self.model.reach(R0, plan)
        except ValueError as exc:
            raise _ModelRefused(str(exc)) from exc

    def _reach_box(self, R0: Zonotope, lo: FloatArray, hi: FloatArray) -> PlanBoxTube:
        """Return ``model.reach_box(R0, lo, hi)``, refusals as in `_reach`."""
        try:
            return self.model.reach_box(R0, lo, hi)  # type: ignore[attr-defined, no-any-return]
        except ValueError as exc:
            raise _ModelRefused(str(exc)) from exc

    def _problem(
        self,
        tube: ReachTube,
        plan: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        sel: np.ndarray,
        obs: tuple[Any, ...],
    ) -> tuple[PlanProblem, list[FloatArray]]:
        """Return the adjustment problem linearised at ``plan`` and the checked generators.

        With the affine model the linearisation is exact for every plan and the tube half
        of the gauge table is cached across steps; otherwise it holds near ``plan`` only.
        """
        dims = list(self.dims)
        J = tube.jacobians
        full, _, abs_full = flat_jacobians(J, self.dims)
        shape = tube.centers.shape
        C0 = tube.centers - (full @ plan.ravel()).reshape(shape)
        # Box of every admissible centre (of the linearisation): pairs whose box hulls stay
        # apart for all of them are never evaluated during the adjustment. The final check
        # does not use this box, so it stays exact for non-affine models too.
        mid, rad = (lo + hi) / 2.0, (hi - lo) / 2.0
        c_mid = C0 + (full @ mid.ravel()).reshape(shape)
        c_rad = (abs_full @ rad.ravel()).reshape(shape)
        gens, side = self._tube_side(tube, sel)
        evaluator = PairEvaluator(
            gens,
            obs,
            backend=self.backend,
            center_lo=(c_mid - c_rad)[sel][:, dims],
            center_hi=(c_mid + c_rad)[sel][:, dims],
            tube_side=side,
            gauge_cache=self._gauges if tube.plan_invariant_generators else None,
        )
        if sel.shape[0] != J.shape[0] - 1:  # a lookahead: only the checked rows
            rows = np.concatenate([[0], sel])
            C0, J = C0[rows], J[rows]
        problem = PlanProblem(C0=C0, J=J, lo=lo, hi=hi, evaluator=evaluator, dims=tuple(self.dims))
        return problem, gens

    def _adjust(
        self,
        ctx: _Step,
        tube: ReachTube,
        problem: PlanProblem,
        gens: list[FloatArray],
        start: FloatArray,
        iterations: int,
        cap: int,
    ) -> _Attempt:
        """Run the projected-gradient adjustment from ``start`` until ``cap`` iterations.

        Affine models: one exact problem. Otherwise the tube is re-computed and the
        problem re-linearised around the current plan (first around ``start``) until the
        linearisation says safe or the budgets are spent.
        """
        invariant = tube.plan_invariant_generators
        if (
            not invariant
            and self.trust_region is not None
            and "plan_box" in model_capabilities(self.model)
        ):
            return self._adjust_in_boxes(ctx, start, iterations, cap)
        if not invariant and not np.array_equal(start, tube.plan):
            tube = self._reach(ctx.R0, start)
            problem, gens = self._problem(tube, start, ctx.lo, ctx.hi, ctx.sel, ctx.obs)
        candidate = start
        rounds = 1 if invariant else self.max_relinearizations
        safe, min_v = False, -np.inf
        for _ in range(rounds):
            res, budget = self._polyak(ctx, problem, candidate, iterations, cap)
            iterations += res.iterations
            candidate, safe, min_v = res.plan, res.success, res.min_v
            if invariant:
                break
            # Judge the candidate by its own tube (the linearisation is only local).
            tube = self._reach(ctx.R0, candidate)
            problem, gens = self._problem(tube, candidate, ctx.lo, ctx.hi, ctx.sel, ctx.obs)
            v_now, _ = problem.evaluate(candidate)
            safe = _clear(v_now)
            min_v = float(v_now.min()) if v_now.size else np.inf
            if safe or iterations >= cap or budget <= 0:
                break
        return _Attempt(candidate, tube, problem, gens, safe, min_v, iterations)

    def _polyak(
        self, ctx: _Step, problem: PlanProblem, start: FloatArray, iterations: int, cap: int
    ) -> tuple[AdjustResult, float]:
        """Return `adjust_plan` from ``start`` within the step's budgets, and the time left."""
        budget = self.time_budget - (time.perf_counter() - ctx.t0)
        res = adjust_plan(
            problem,
            start,
            margin=self.margin,
            max_iter=max(cap - iterations, 0),
            time_budget=max(budget, 0.0),
        )
        return res, budget

    def _adjust_in_boxes(
        self, ctx: _Step, start: FloatArray, iterations: int, cap: int
    ) -> _Attempt:
        """`_adjust` with box tubes: exact in each trust region, a new box when it fails."""
        candidate = start
        att: _Attempt | None = None
        for _ in range(self.max_relinearizations):
            box_lo = np.clip(candidate - self.trust_region, ctx.lo, ctx.hi)
            box_hi = np.clip(candidate + self.trust_region, ctx.lo, ctx.hi)
            box = self._reach_box(ctx.R0, box_lo, box_hi)
            tube = box.tube_at(candidate)
            problem, gens = self._problem(tube, candidate, box_lo, box_hi, ctx.sel, ctx.obs)
            res, budget = self._polyak(ctx, problem, candidate, iterations, cap)
            iterations += res.iterations
            candidate = res.plan
            # Exact: the box tube holds for the candidate, which stays in the box.
            att = _Attempt(
                candidate,
                box.tube_at(candidate),
                problem,
                gens,
                res.success,
                res.min_v,
                iterations,
                box,
            )
            if res.success or iterations >= cap or budget <= 0:
                break
        assert att is not None
        return att

    def _try_plan(
        self,
        x: FloatArray,
        P: FloatArray,
        obs: tuple[Any, ...],
        timings: dict[str, float],
        t_start: float,
    ) -> FilterResult | None:
        N = P.shape[0]
        lo, hi = self._bounds(N)
        full = np.clip(np.concatenate([P, np.tile(self.brake_input, (self.n_brake, 1))]), lo, hi)
        if self.lookahead is not None:
            full = full[: max(self.lookahead, 1)]
            lo, hi = lo[: full.shape[0]], hi[: full.shape[0]]
        R0 = self.initial_set(x)
        t = time.perf_counter()
        tube = self._reach(R0, full)
        timings["reach"] = time.perf_counter() - t
        sel = self._checked_steps(full.shape[0])

        t = time.perf_counter()
        problem, gens = self._problem(tube, full, lo, hi, sel, obs)
        v0, _ = problem.evaluate(full)
        safe = _clear(v0)
        if safe:
            # The exact check with certificates: the accepted plan's report (no re-check).
            report = evaluate_report(problem.evaluator, tube, sel, tuple(self.dims))
        timings["check"] = time.perf_counter() - t
        status: Status = "verified"
        iterations = 0
        candidate = full
        if not safe:
            t = time.perf_counter()
            status = "adjusted"
            ctx = _Step(R0, lo, hi, sel, obs, t)
            brake = np.tile(self.brake_input, (full.shape[0], 1))
            starts = [full] + [np.clip((1 - a) * full + a * brake, lo, hi) for a in self.restarts]
            # The first safe attempt, else the first attempt (the plan nearest the proposal).
            chosen: _Attempt | None = None
            for i, start in enumerate(starts):
                # Every start gets a share of the iterations; unused ones carry over.
                cap = iterations + (self.max_iter - iterations) // (len(starts) - i)
                att = self._adjust(ctx, tube, problem, gens, start, iterations, cap)
                iterations = att.iterations
                if chosen is None or att.safe:
                    chosen = att
                if att.safe:
                    break
                if iterations >= self.max_iter or time.perf_counter() - t >= self.time_budget:
                    break
            assert chosen is not None
            candidate, tube, problem, gens = chosen.plan, chosen.tube, chosen.problem, chosen.gens
            timings["adjust"] = time.perf_counter() - t
            if not chosen.safe and tube.plan_invariant_generators:
                return self._rejected(
                    tube,
                    None,
                    float(v0.min()),
                    iterations,
                    timings,
                    t_start,
                    f"no safe adjustment found (min v* {chosen.min_v:.3f}, "
                    f"{iterations} iterations)",
                )
        # Exact re-check of the accepted plan: its own tube (computed from scratch unless
        # the last tube is already the candidate's), and v* of every pair (the exact 2-D
        # gauge, or the LP) at its centres. The evaluator is reused when it was built from
        # exactly these generators (always with the affine model).
        t = time.perf_counter()
        if status == "adjusted":
            checked = tube
            if not np.array_equal(tube.plan, candidate):
                tube = self._reach(R0, candidate)
            dims = list(self.dims)
            same = all(
                tube.sets[k].generators is checked.sets[k].generators
                or np.array_equal(tube.sets[k].generators[dims], g)
                for k, g in zip(sel, gens, strict=True)
            )
            if same:
                report = evaluate_report(problem.evaluator, tube, sel, tuple(self.dims))
            else:
                report = check_tube(tube, obs, self.dims, steps=sel, backend=self.backend)
        timings["recheck"] = time.perf_counter() - t
        if not report.safe:
            return self._rejected(
                tube,
                report,
                report.min_v,
                iterations,
                timings,
                t_start,
                f"re-check failed (min v* {report.min_v:.6f})",
            )
        if self.strict_coverage and not tube.coverage.covered:
            return self._rejected(
                tube,
                report,
                report.min_v,
                iterations,
                timings,
                t_start,
                f"tube leaves the data (max excess {tube.coverage.max_excess:.3f})",
            )
        self._verified = _Verified(plan=candidate, step=self._step, next_index=1)
        timings["total"] = time.perf_counter() - t_start
        return FilterResult(
            status=status,
            u=candidate[0].copy(),
            plan=candidate,
            plan_index=0,
            verified_step=self._step,
            tube=tube,
            report=report,
            min_v=report.min_v,
            iterations=iterations,
            timings=timings,
            reason=None,
            coverage=tube.coverage,
            step=self._step,
        )

    def _rejected(
        self,
        tube: ReachTube,
        report: CollisionReport | None,
        min_v: float,
        iterations: int,
        timings: dict[str, float],
        t_start: float,
        reason: str,
    ) -> FilterResult:
        return FilterResult(
            status="backup",
            u=np.zeros(0),
            plan=np.zeros((0, 0)),
            plan_index=0,
            verified_step=-1,
            tube=tube,
            report=report,
            min_v=min_v,
            iterations=iterations,
            timings=timings,
            reason=reason,
            coverage=tube.coverage,
            step=self._step,
        )

    def _backup(
        self,
        reason: str,
        timings: dict[str, float],
        t_start: float,
        rejected: FilterResult | None,
    ) -> FilterResult:
        ver = self._verified
        idx = ver.next_index
        u = ver.plan[idx].copy() if idx < ver.plan.shape[0] else self.brake_input.copy()
        ver.next_index = idx + 1
        timings["total"] = time.perf_counter() - t_start
        return FilterResult(
            status="backup",
            u=u,
            plan=ver.plan,
            plan_index=idx,
            verified_step=ver.step,
            tube=rejected.tube if rejected else None,
            report=rejected.report if rejected else None,
            min_v=rejected.min_v if rejected else float("nan"),
            iterations=rejected.iterations if rejected else 0,
            timings=timings,
            reason=reason,
            coverage=rejected.coverage if rejected else None,
            step=self._step,
        )
