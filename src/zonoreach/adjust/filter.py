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

Minimal intervention (SPEC.md §4): an adjusted plan is the closest verified plan to the
planner's that the adjustment finds, in the norm of `plan_distance` (the first input weighs
as much as all the others together, plus one). The adjustment first tries one quadratic
program linearised at the planner's plan (`linearized_plan`), then the projected-gradient
iteration (`adjust_plan`, with restarts), whose safe plan is pulled back towards the
planner's (`closest_safe_plan`); of the plans that pass the exact check, the closest one is
kept. `FilterResult.intervention` reports that distance and `FilterResult.clipped` how far
the planner's plan lay outside the input boxes. A plan that had to be clipped is "adjusted",
never "verified": "verified" means the planner's own plan was applied.

If the current initial set ``R_0`` is not proven disjoint from an obstacle (the robot is in
collision, or closer to an obstacle than its localisation error), the precondition of the
theorem fails: the status is "unsafe", whatever is applied. The filter then does what it
does at any step (it applies the first input of a plan whose sets ``R_1 .. R_K`` it proves
clear, else the backup input), so that a robot can still leave an obstacle it touches;
nothing proves the current position safe.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    FloatArray,
    as_nonnegative_float,
    as_positive_int,
    as_vector,
    frozen,
    readonly,
)
from zonoreach.adjust.adjustment import (
    AdjustResult,
    PlanProblem,
    adjust_plan,
    closest_safe_plan,
    flat_jacobians,
    linearized_plan,
    plan_distance,
)
from zonoreach.adjust.collision import (
    CERT_TOL,
    CollisionReport,
    PairEvaluator,
    TubeSide,
    _box_hull,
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

__all__ = ["PAPER_FIRST_STEP_V_MAX", "PAPER_X0_HALFWIDTH", "FilterResult", "SafetyFilter"]

Status = Literal["verified", "adjusted", "backup", "unsafe"]

#: The paper's initial-set half-widths for ``[px, py, cos psi, sin psi]`` (SPEC.md §7).
PAPER_X0_HALFWIDTH = (0.25, 0.25, 0.01, 0.01)
"""The paper's initial-set half-widths for ``[px, py, cos psi, sin psi]`` (SPEC.md §7)."""

#: The paper's cap on the first step's speed (m/s), ``v_1 <= 0.1`` (SPEC.md §4): a preset
#: (`SafetyFilter.paper`), not a default, since the robot applies only first steps and so
#: never drives faster than this.
PAPER_FIRST_STEP_V_MAX = 0.1
"""The paper's first-step speed cap (m/s); used by `SafetyFilter.paper` only."""


@dataclass(frozen=True, eq=False)
class FilterResult:
    """What `SafetyFilter.step` decided.

    Attributes
    ----------
    status : {"verified", "adjusted", "backup", "unsafe"}
        "verified": the planner's plan, unchanged, passed the exact check. "adjusted": a
        plan the filter changed (clipped into the input boxes and/or adjusted) passed it.
        "backup": no plan passed; ``u`` is the next input of the last verified plan.
        "unsafe": ``R_0`` itself is not proven disjoint from an obstacle (in collision,
        or closer than the localisation error); ``u`` is chosen as for the other statuses
        (a plan whose ``R_1 .. R_K`` passed, else the backup), see ``reason``.
    u : ndarray, shape (m,)
        Input to apply now (a copy).
    plan : ndarray, shape (L, m)
        The verified plan ``u`` comes from (braking tail included); read-only.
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
    intervention : float
        Distance (`zonoreach.adjust.plan_distance`, dimensionless, first input weighted
        most) between the planner's plan as given and the plan applied from here on (the
        rows of ``plan`` from ``plan_index``, braking past its end), over the planner's
        rows. 0 for "verified"; ``nan`` when the planner gave no usable plan.
    clipped : float
        Distance, in the same norm, between the planner's plan and its projection into the
        input boxes (0: it lay inside; ``nan``: no usable plan). A plan asking for 4.5 m/s
        in a 0.5 m/s box has ``clipped`` of order 4, and is never "verified".

    Examples
    --------
    >>> model = integrator_model  # x+ = x + 0.1 u, and a wall 0.4 m ahead (src/conftest.py)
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
    intervention: float = float("nan")
    clipped: float = float("nan")


def _clear(v: FloatArray) -> bool:
    """Return whether every pair's ``v*`` proves it disjoint (``v* > 1 + CERT_TOL``)."""
    return bool(v.size == 0 or np.all(v > 1.0 + CERT_TOL))


def _x0_halfwidth(value: Any, n: int) -> FloatArray:
    """Return the initial-set half-widths (n,), validated; None means the paper's (n = 4)."""
    if value is None:
        if n != len(PAPER_X0_HALFWIDTH):
            raise ValueError(
                f"x0_halfwidth is required for a model with {n} states (the default is the "
                f"paper's {PAPER_X0_HALFWIDTH} for [px, py, cos psi, sin psi])"
            )
        value = PAPER_X0_HALFWIDTH
    hw = as_vector(value, "x0_halfwidth")
    if hw.shape[0] == 1 and n != 1:
        hw = np.full(n, float(hw[0]))
    if hw.shape[0] != n:
        raise ValueError(
            f"x0_halfwidth must be a float or have one entry per state ({n}), got {hw.shape[0]}"
        )
    if np.any(hw < 0):
        raise ValueError("x0_halfwidth must be >= 0")
    return hw.copy()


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
    pulled: bool = False  # already pulled back towards the planner's plan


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
        Input box of every plan step (TurtleBot3: ``[0, -0.5]`` to ``[0.5, 0.5]``). By
        default every step, the first included, may use the whole box (full speed).
    first_step_lo, first_step_hi : array_like, shape (m,), optional
        Tighter box for the first step (the paper's ``v in [0, 0.1]`` is the preset
        `SafetyFilter.paper`, not a default: it caps the robot at 0.1 m/s).
    n_brake : int
        Braking inputs appended to every candidate plan (>= 1 for the guarantee).
    brake_input : array_like, shape (m,), optional
        The braking input (default zeros: ``v = 0, omega = 0``); it must lie in the
        input box.
    x0_halfwidth : float or array_like of shape (n,), optional
        Half-widths of the initial set ``<x, diag(x0_halfwidth)>`` (the localisation
        error; a float applies to every state). Default (None): the paper's
        `PAPER_X0_HALFWIDTH` ``(0.25, 0.25, 0.01, 0.01)``, for 4-state models only; any
        other model must be given its own.
    margin : float
        ``kappa``: adjustment targets ``v* > 1 + margin`` (acceptance needs only ``v* > 1``).
    max_iter : int
        Adjustment iteration budget per step.
    time_budget : float
        Wall-time budget (s) of the *adjustment* of one step, counted from its start: no
        restart, pull-back or re-linearisation starts once it is spent, and the gradient
        iteration stops at it (the first QP step and one gradient evaluation always run,
        so a stage in progress may overrun it by one tube). Not bounded by it: the ``R_0``
        check, the tube and exact check of the proposed plan, and the exact re-check of
        the accepted one. Their cost grows with the tube sets times the obstacles whose
        box hulls can meet the tube; obstacles proven apart by box hulls cost a few numpy
        operations each, so a thousand far obstacles add milliseconds, not seconds.
    dims : pair of int
        Position-plane coordinates of the state (distinct, in ``[0, n)``).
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
    adjusted to pass it; with no plan, the filter falls back on the last verified plan.
    (Other examples of `zonoreach.adjust` reuse this world as ``integrator_model`` and
    ``wall``, from ``src/conftest.py``.)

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
    x0_halfwidth: Any = None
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
    _hull_cache: dict[int, tuple[Any, FloatArray]] = field(
        init=False, default_factory=dict, repr=False
    )
    _last_hulls: tuple[Any, FloatArray] | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.model, ReachModel):
            raise TypeError(
                "model must be a reach model (LipschitzReach, LiftedReach, ...), "
                f"got {type(self.model).__name__}"
            )
        n, m = self.model.n_states, self.model.n_inputs
        # Copies, frozen: a caller's later change to its arrays never changes the filter.
        self.input_lo = readonly(as_vector(self.input_lo, "input_lo", m).copy())
        self.input_hi = readonly(as_vector(self.input_hi, "input_hi", m).copy())
        if np.any(self.input_lo > self.input_hi):
            raise ValueError("input_lo must be <= input_hi")
        self.first_step_lo = readonly(
            self.input_lo.copy()
            if self.first_step_lo is None
            else np.maximum(as_vector(self.first_step_lo, "first_step_lo", m), self.input_lo)
        )
        self.first_step_hi = readonly(
            self.input_hi.copy()
            if self.first_step_hi is None
            else np.minimum(as_vector(self.first_step_hi, "first_step_hi", m), self.input_hi)
        )
        if np.any(self.first_step_lo > self.first_step_hi):
            raise ValueError("first_step_lo must be <= first_step_hi")
        self.n_brake = as_positive_int(self.n_brake, "n_brake", minimum=0)
        self.brake_input = readonly(
            np.zeros(m)
            if self.brake_input is None
            else as_vector(self.brake_input, "brake_input", m).copy()
        )
        if np.any(self.brake_input < self.input_lo) or np.any(self.brake_input > self.input_hi):
            raise ValueError(
                f"brake_input {self.brake_input.tolist()} must lie in the input box "
                f"{self.input_lo.tolist()} .. {self.input_hi.tolist()}"
            )
        self.x0_halfwidth = readonly(_x0_halfwidth(self.x0_halfwidth, n))
        # R_0's generators, as `Zonotope.box` builds them (zero half-widths dropped).
        self._G0 = Zonotope.box(np.zeros(n), self.x0_halfwidth).generators
        self.margin = as_nonnegative_float(self.margin, "margin")
        self.max_iter = as_positive_int(self.max_iter, "max_iter", minimum=0)
        self.time_budget = as_nonnegative_float(self.time_budget, "time_budget")
        try:
            self.dims = tuple(int(d) for d in self.dims)
        except (TypeError, ValueError):
            raise TypeError(f"dims must be a pair of ints, got {self.dims!r}") from None
        if len(self.dims) != 2 or any(d < 0 or d >= n for d in self.dims):
            raise ValueError(f"dims must be two state coordinates in [0, {n}), got {self.dims}")
        if self.dims[0] == self.dims[1]:
            raise ValueError(f"dims must be two distinct state coordinates, got {self.dims}")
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
            tr = np.asarray(self.trust_region, dtype=float)
            if tr.ndim == 0:
                tr = np.full(m, float(tr))
            self.trust_region = readonly(as_vector(tr, "trust_region", m).copy())
            if np.any(self.trust_region < 0):
                raise ValueError("trust_region must be >= 0")
        self.reset()

    # ------------------------------------------------------------------ public
    @classmethod
    def paper(cls, model: ReachModel, **overrides: Any) -> SafetyFilter:
        """Return the paper's TurtleBot3 filter (SPEC.md §4, §7): a reproduction preset.

        Input box ``v in [0, 0.5]`` m/s, ``omega in [-0.5, 0.5]`` rad/s, the first step
        capped at ``v <= 0.1`` (`PAPER_FIRST_STEP_V_MAX`), initial-set half-widths
        `PAPER_X0_HALFWIDTH`, one braking step. The first-step cap limits the robot to
        0.1 m/s (only first steps are applied), which is why it is not the default.

        Parameters
        ----------
        model : ReachModel
            A 4-state, 2-input reach model of the unicycle ``[px, py, cos psi, sin psi]``.
        **overrides
            Any other `SafetyFilter` argument, or a replacement for the preset's.

        Returns
        -------
        SafetyFilter

        Examples
        --------
        >>> from zonoreach.datadriven import Dataset, LipschitzReach
        >>> rng = np.random.default_rng(0)
        >>> psi = rng.uniform(-np.pi, np.pi, 300)  # a unicycle's transitions, dt = 0.1 s
        >>> X = np.vstack([rng.uniform(-1, 1, (2, 300)), np.cos(psi), np.sin(psi)])
        >>> U = rng.uniform([[0.0], [-0.5]], [[0.5], [0.5]], (2, 300))
        >>> turned = psi + 0.1 * U[1]
        >>> Xp = np.vstack([X[:2] + 0.1 * U[0] * X[2:], np.cos(turned), np.sin(turned)])
        >>> model = LipschitzReach.fit(Dataset(X, Xp, U), Zonotope.box(np.zeros(4),
        ...     np.full(4, 1e-4)), invariant_dims=(0, 1))
        >>> f = SafetyFilter.paper(model)
        >>> f.first_step_hi.tolist(), f.input_hi.tolist(), f.x0_halfwidth.tolist()
        ([0.1, 0.5], [0.5, 0.5], [0.25, 0.25, 0.01, 0.01])
        """
        kw: dict[str, Any] = {
            "input_lo": (0.0, -0.5),
            "input_hi": (0.5, 0.5),
            "first_step_hi": (PAPER_FIRST_STEP_V_MAX, 0.5),
            "x0_halfwidth": PAPER_X0_HALFWIDTH,
            "n_brake": 1,
        }
        kw.update(overrides)
        return cls(model, **kw)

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
        >>> model = integrator_model  # x+ = x + 0.1 u, and a wall 0.4 m ahead (src/conftest.py)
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
        brake = readonly(np.tile(self.brake_input, (max(self.n_brake, 1), 1)))
        self._verified = _Verified(plan=brake, step=-1)
        self._step = 0

    @property
    def verified_plan(self) -> FloatArray:
        """The last verified plan (braking tail included), read-only."""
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
        >>> model = integrator_model  # x+ = x + 0.1 u, and a wall 0.4 m ahead (src/conftest.py)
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
        >>> model = integrator_model  # x+ = x + 0.1 u, and a wall 0.4 m ahead (src/conftest.py)
        >>> f = SafetyFilter(model, [-1.0, -1.0], [1.0, 1.0], x0_halfwidth=0.02, n_brake=2,
        ...     time_budget=1.0)
        >>> r = f.step([0.0, 0.0], [[1.0, 0.0]] * 5, wall)    # straight into the wall
        >>> r.status, r.report.safe
        ('adjusted', True)
        >>> bool(r.u[0] > 0.5), bool(0.0 < r.intervention < 0.5), r.clipped   # keeps moving
        (True, True, 0.0)
        >>> bool(r.tube.sets[-1].contains([0.5, 0.0]))
        False
        >>> f.step([0.0, 0.0], [[np.nan, 0.0]], wall).status       # malformed: no raise
        'backup'
        """
        t_start = time.perf_counter()
        xv = as_vector(x, "x", self.model.n_states)
        obs = validate_obstacles(obstacles)
        timings = {"reach": 0.0, "check": 0.0, "adjust": 0.0, "recheck": 0.0}
        contact = self._r0_contact(xv, obs)
        P, reason = self._sanitize(plan)
        result: FilterResult | None = None
        if P is not None:
            try:
                result = self._try_plan(xv, P, obs, timings, t_start)
            except _ModelRefused as exc:
                result, reason = None, f"the reach model refused the plan: {exc}"
            if result is not None and result.status == "backup":
                reason = result.reason
                result = self._backup(reason or "no plan", timings, t_start, result, P)
        if result is None:
            result = self._backup(reason or "no plan", timings, t_start, None, P)
        if contact is not None:
            # The theorem's precondition fails: never "verified", whatever is applied.
            why = contact if result.reason is None else f"{contact}; {result.reason}"
            result = replace(result, status="unsafe", reason=why)
        self._step += 1
        return result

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
        # apart for all of them are never evaluated during the adjustment, and obstacles
        # apart from every set for all of them are left out of the problem (`_near`). That
        # is a proof for the tube at ``plan`` (its centres lie in the box), and for every
        # plan in the boxes with plan-invariant generators; the re-check relies on it only
        # there (`_final_report`).
        mid, rad = (lo + hi) / 2.0, (hi - lo) / 2.0
        c_mid = C0 + (full @ mid.ravel()).reshape(shape)
        c_rad = (abs_full @ rad.ravel()).reshape(shape)
        gens, side = self._tube_side(tube, sel)
        c_lo, c_hi = (c_mid - c_rad)[sel][:, dims], (c_mid + c_rad)[sel][:, dims]
        keep = self._near(gens, c_lo, c_hi, obs)
        evaluator = PairEvaluator(
            gens,
            obs if keep is None else tuple(obs[i] for i in keep),
            backend=self.backend,
            center_lo=c_lo,
            center_hi=c_hi,
            tube_side=side,
            gauge_cache=self._gauges if tube.plan_invariant_generators else None,
        )
        if sel.shape[0] != J.shape[0] - 1:  # a lookahead: only the checked rows
            rows = np.concatenate([[0], sel])
            C0, J = C0[rows], J[rows]
        problem = PlanProblem(
            C0=C0,
            J=J,
            lo=lo,
            hi=hi,
            evaluator=evaluator,
            dims=tuple(self.dims),
            obstacle_index=keep,
        )
        return problem, gens

    def _hulls(self, obs: tuple[Any, ...]) -> FloatArray:
        """Return the box hulls ``[lo_x, lo_y, hi_x, hi_y]`` (O, 4) of the obstacles.

        Cached by obstacle identity (obstacles are immutable; an entry keeps its obstacle
        alive, so an identity never repeats): a map's obstacles cost one look-up a step.
        """
        last = self._last_hulls
        if last is not None and (
            last[0] is obs
            or (len(last[0]) == len(obs) and all(a is b for a, b in zip(last[0], obs, strict=True)))
        ):  # the same obstacles as the last call (a map's, step after step)
            return last[1]
        out = np.empty((len(obs), 4))
        cache = self._hull_cache
        for i, ob in enumerate(obs):
            hit = cache.get(id(ob))
            if hit is None or hit[0] is not ob:
                if len(cache) > 4096:
                    cache.clear()
                lo, hi = _box_hull(ob)
                hit = (ob, np.concatenate([lo, hi]))
                cache[id(ob)] = hit
            out[i] = hit[1]
        self._last_hulls = (obs, out)
        return out

    def _near(
        self,
        gens: list[FloatArray],
        c_lo: FloatArray,
        c_hi: FloatArray,
        obs: tuple[Any, ...],
    ) -> NDArray[np.intp] | None:
        """Return the obstacles whose box hull meets a set's for some centre in the box.

        The others are proven disjoint from every checked set whose centre lies in
        ``[c_lo, c_hi]`` (K, 2) (a box-hull test, never a distance heuristic), so many
        far obstacles cost O(O) numpy work per step, not an LP or gauge table each.
        None: all are kept.
        """
        if not obs:
            return None
        H = self._hulls(obs)
        r = np.array([np.abs(G).sum(axis=1) for G in gens]).reshape(len(gens), 2)
        lo_R, hi_R = (c_lo - r)[:, None], (c_hi + r)[:, None]  # (K, 1, 2)
        apart = np.any((lo_R > H[None, :, 2:]) | (H[None, :, :2] > hi_R), axis=2)  # (K, O)
        near = ~np.all(apart, axis=0)
        if near.all():
            return None
        return np.flatnonzero(near)

    def _expand(
        self, report: CollisionReport, keep: NDArray[np.intp] | None, obs: tuple[Any, ...]
    ) -> CollisionReport:
        """Return ``report`` (over the obstacles ``keep``) over all obstacles ``obs``.

        The others were proven disjoint by box hulls (`_near`): ``inf``, method "box",
        which `CollisionReport.verify` re-checks.
        """
        if keep is None:
            return report
        K, O = report.v.shape[0], len(obs)
        v = np.full((K, O), np.inf)
        grad = np.zeros((K, O, 2))
        method = np.full((K, O), "box", dtype="<U5")
        v[:, keep], grad[:, keep], method[:, keep] = report.v, report.grad, report.method
        # The dropped pairs' proof is re-made on the report's own sets (outward-rounded box
        # hulls), so a pair `_near` let through by rounding is never called disjoint.
        H = self._hulls(obs)
        hulls = [_box_hull(report._sets[int(k)].project(report.dims)) for k in report.steps]
        lo_R = np.array([h[0] for h in hulls]).reshape(K, 1, 2)
        hi_R = np.array([h[1] for h in hulls]).reshape(K, 1, 2)
        proven = np.any((lo_R > H[None, :, 2:]) | (H[None, :, :2] > hi_R), axis=2)
        proven[:, keep] = report.disjoint
        lam: list[list[FloatArray | None]] = [[None] * O for _ in range(K)]
        for k in range(K):
            for j, o in enumerate(keep):
                lam[k][int(o)] = report.lam[k][j]
        return CollisionReport(
            v=readonly(v),
            grad=readonly(grad),
            steps=report.steps,
            lam=tuple(tuple(row) for row in lam),
            method=method,
            dims=report.dims,
            _sets=report._sets,
            _obstacles=obs,
            _proven=frozen(proven),
        )

    def _report(
        self, problem: PlanProblem, tube: ReachTube, sel: np.ndarray, obs: tuple[Any, ...]
    ) -> CollisionReport:
        """Return the exact report of ``tube`` with ``problem``'s evaluator, over ``obs``."""
        report = evaluate_report(problem.evaluator, tube, sel, tuple(self.dims))
        return self._expand(report, problem.obstacle_index, obs)

    def _check(self, tube: ReachTube, sel: np.ndarray, obs: tuple[Any, ...]) -> CollisionReport:
        """Return `check_tube` of ``tube``'s sets ``sel``; far obstacles by box hulls."""
        dims = list(self.dims)
        gens = [tube.sets[int(k)].generators[dims] for k in sel]
        c = tube.centers[sel][:, dims]
        keep = self._near(gens, c, c, obs)
        sub = obs if keep is None else tuple(obs[i] for i in keep)
        report = check_tube(tube, sub, self.dims, steps=sel, backend=self.backend)
        return self._expand(report, keep, obs)

    def _adjust(
        self,
        ctx: _Step,
        tube: ReachTube,
        problem: PlanProblem,
        gens: list[FloatArray],
        start: FloatArray,
        iterations: int,
        cap: int,
        target: FloatArray | None = None,
    ) -> _Attempt:
        """Run the projected-gradient adjustment from ``start`` until ``cap`` iterations.

        Affine models: one exact problem. Otherwise the tube is re-computed and the
        problem re-linearised around the current plan (first around ``start``) until the
        linearisation says safe or the budgets are spent. With a ``target``, a plan the
        linearisation calls safe is first pulled back towards it (`closest_safe_plan`,
        one more iteration) and judged by its own tube; the gradient's plan is judged
        only if that fails, so the pull-back costs no extra tube when it succeeds.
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
            if res.success and target is not None and not self._spent(ctx):
                # One round where a new tube judges it anyway; two where it is exact.
                q = closest_safe_plan(
                    problem,
                    target,
                    candidate,
                    level=1.0 + 0.5 * self.margin,
                    scale=self._scale,
                    rounds=2 if invariant else 1,
                )
                iterations += 1
                if not np.array_equal(q, candidate):
                    att = self._judge(ctx, tube, problem, gens, q, iterations)
                    if att.safe:
                        att.pulled = True
                        return att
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
        raw = np.concatenate([P, np.tile(self.brake_input, (self.n_brake, 1))])
        full = np.clip(raw, lo, hi)
        if self.lookahead is not None:
            full, raw = full[: max(self.lookahead, 1)], raw[: max(self.lookahead, 1)]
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
            report = self._report(problem, tube, sel, obs)
        timings["check"] = time.perf_counter() - t
        # "verified" only for the planner's own plan: a clipped one was changed.
        status: Status = "verified" if np.array_equal(full, raw) else "adjusted"
        boxed = False
        iterations = 0
        candidate = full
        if not safe:
            t = time.perf_counter()
            status = "adjusted"
            ctx = _Step(R0, lo, hi, sel, obs, t)
            chosen, iterations = self._search(ctx, tube, problem, gens, full)
            candidate, tube, problem, gens = chosen.plan, chosen.tube, chosen.problem, chosen.gens
            boxed = chosen.box is not None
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
            # The problem's obstacle subset is a proof for this tube when its generators
            # are plan-invariant, or the problem was built at this very plan / box.
            proof = tube.plan_invariant_generators or boxed or checked is tube
            if same and proof:
                report = self._report(problem, tube, sel, obs)
            else:
                report = self._check(tube, sel, obs)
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
        candidate = readonly(candidate)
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
            intervention=self._intervention(candidate, 0, P, pad=False),
            clipped=self._clipped(P),
        )

    def _search(
        self,
        ctx: _Step,
        tube: ReachTube,
        problem: PlanProblem,
        gens: list[FloatArray],
        target: FloatArray,
    ) -> tuple[_Attempt, int]:
        """Return the closest safe plan to ``target`` found (else the best try) and iterations.

        1. One QP linearised at ``target`` (`linearized_plan`, one iteration): when the
           linearisation is consistent (a plan that grazes an obstacle) its plan is the
           closest one to first order. 2. If it does not verify: the projected-gradient
           attempts with restarts, as many as the budgets allow. 3. Pull-backs towards
           ``target`` (`closest_safe_plan`) from the safe plan found and from the braking
           plan (the "slow down" side, which the gradient may not explore). Of the plans
           that verify, the moving ones first, the closest is kept (`_ranking`). Pull-backs
           after a successful QP step are made only where they are cheap (plan-invariant
           generators: no new tube) or the QP's plan stops the robot. Every "safe" here is
           the exact evaluation of the plan's own tube (or of its box tube).
        """
        invariant = tube.plan_invariant_generators
        boxes = (
            not invariant
            and self.trust_region is not None
            and "plan_box" in model_capabilities(self.model)
        )
        level = 1.0 + 0.5 * self.margin
        safe: list[_Attempt] = []
        iterations = 0
        if not boxes and self.max_iter > 0:
            q = linearized_plan(problem, target, level=1.0 + self.margin, scale=self._scale)
            iterations = 1
            if _clear(problem.evaluate(q)[0]):  # the linearisation says safe: judge it
                att = self._judge(ctx, tube, problem, gens, q, iterations)
                if att.safe:
                    safe.append(att)
        qp_step = bool(safe)
        chosen: _Attempt | None = safe[0] if safe else None
        if not safe:
            brake = np.tile(self.brake_input, (target.shape[0], 1))
            starts = [target] + [
                np.clip((1 - a) * target + a * brake, ctx.lo, ctx.hi) for a in self.restarts
            ]
            # The first safe attempt, else the first attempt (the plan nearest the proposal).
            for i, start in enumerate(starts):
                # Every start gets a share of the iterations; unused ones carry over.
                cap = iterations + (self.max_iter - iterations) // (len(starts) - i)
                att = self._adjust(ctx, tube, problem, gens, start, iterations, cap, target)
                iterations = att.iterations
                if chosen is None or att.safe:
                    chosen = att
                if att.safe:
                    safe.append(att)
                    break
                if iterations >= self.max_iter or self._spent(ctx):
                    break
        assert chosen is not None
        if not safe:
            return chosen, iterations
        rank = self._ranking(problem, target)
        stops = rank(chosen)[0]
        if (not qp_step or invariant or stops) and not chosen.pulled and not self._spent(ctx):
            pulled = self._pull_back(ctx, chosen, target, level)
            iterations += 1
            if pulled is not None and pulled.safe:
                safe.append(pulled)
        chosen = min(safe, key=rank)
        # The braking plan's side ("slow down"), which the gradient may not explore: where
        # it costs no tube (plan-invariant generators), or the robot would stop anyway.
        if (invariant or rank(chosen)[0]) and not boxes and not self._spent(ctx):
            seed = self._braking(ctx, tube, problem, gens)
            if seed.safe:
                safe.append(seed)
                pulled = self._pull_back(ctx, seed, target, level)
                iterations += 1
                if pulled is not None and pulled.safe:
                    safe.append(pulled)
                chosen = min(safe, key=rank)
        if rank(chosen)[0] and not self._spent(ctx):
            # Every plan found stops the robot though the planner's moves: spend most of
            # the margin to find one that keeps moving (acceptance needs only v* > 1).
            pulled = self._pull_back(ctx, chosen, target, 1.0 + 0.1 * self.margin)
            iterations += 1
            if pulled is not None and pulled.safe:
                safe.append(pulled)
                chosen = min(safe, key=rank)
        chosen.iterations = iterations
        return chosen, iterations

    def _braking(
        self, ctx: _Step, tube: ReachTube, problem: PlanProblem, gens: list[FloatArray]
    ) -> _Attempt:
        """Return the all-braking plan (inside the boxes), judged exactly."""
        brake = np.clip(np.tile(self.brake_input, (ctx.lo.shape[0], 1)), ctx.lo, ctx.hi)
        return self._judge(ctx, tube, problem, gens, brake, 0)

    def _ranking(
        self, problem: PlanProblem, target: FloatArray
    ) -> Callable[[_Attempt], tuple[bool, float]]:
        """Return the sort key of safe attempts: (stops though the planner moves, distance).

        A plan *stops* when its first step moves the position centre by less than 1 % of
        what the planner's first step moves it (and the planner's moves it by more than
        0.1 mm): a verified plan that keeps moving is always preferred to one that stops
        (SPEC.md §4), whatever their distances to the planner's plan.
        """
        dims = list(self.dims)

        def step(att: _Attempt) -> float:
            c = att.problem.centers(att.plan)
            return float(np.linalg.norm(c[1, dims] - c[0, dims]))

        c = problem.centers(target)
        ref = float(np.linalg.norm(c[1, dims] - c[0, dims]))

        def key(att: _Attempt) -> tuple[bool, float]:
            stops = ref > 1e-4 and step(att) < 0.01 * ref
            return stops, plan_distance(att.plan, target, self._scale)

        return key

    def _spent(self, ctx: _Step) -> bool:
        return time.perf_counter() - ctx.t0 >= self.time_budget

    def _judge(
        self,
        ctx: _Step,
        tube: ReachTube,
        problem: PlanProblem,
        gens: list[FloatArray],
        plan: FloatArray,
        iterations: int,
    ) -> _Attempt:
        """Return ``plan`` judged exactly: with ``problem`` if its generators are the plan's
        own (plan-invariant), else with the plan's own tube and a problem built from it."""
        if not tube.plan_invariant_generators:
            tube = self._reach(ctx.R0, plan)
            problem, gens = self._problem(tube, plan, ctx.lo, ctx.hi, ctx.sel, ctx.obs)
        v, _ = problem.evaluate(plan)
        min_v = float(v.min()) if v.size else np.inf
        return _Attempt(plan, tube, problem, gens, _clear(v), min_v, iterations)

    def _pull_back(
        self, ctx: _Step, att: _Attempt, target: FloatArray, level: float
    ) -> _Attempt | None:
        """Return `closest_safe_plan` from the safe attempt ``att`` towards ``target``, judged.

        For models whose generators depend on the plan, a pulled-back plan that fails its
        own exact check gets one more try half-way back to ``att.plan``.
        """
        problem = att.problem
        q = closest_safe_plan(problem, target, att.plan, level=level, scale=self._scale)
        if np.array_equal(q, att.plan):
            return None
        if att.box is not None:  # exact in the box: its tube holds for every plan in it
            v, _ = problem.evaluate(q)
            min_v = float(v.min()) if v.size else np.inf
            return _Attempt(
                q, att.box.tube_at(q), problem, att.gens, _clear(v), min_v, att.iterations, att.box
            )
        res = self._judge(ctx, att.tube, problem, att.gens, q, att.iterations)
        if res.safe or att.tube.plan_invariant_generators or self._spent(ctx):
            return res
        return self._judge(ctx, att.tube, problem, att.gens, 0.5 * (q + att.plan), att.iterations)

    @property
    def _scale(self) -> FloatArray:
        """Input ranges of the intervention norm (`plan_distance`)."""
        return np.asarray(self.input_hi - self.input_lo)

    def _intervention(self, plan: FloatArray, index: int, P: FloatArray, pad: bool = True) -> float:
        """Return `plan_distance` of the rows applied from ``plan[index]`` on to ``P``.

        Past its end a plan is braking (``pad``); without ``pad`` only the rows it has are
        compared (a lookahead filter keeps fewer rows than the planner gave).
        """
        rows = plan[index : index + P.shape[0]]
        if pad and rows.shape[0] < P.shape[0]:
            tail = np.tile(self.brake_input, (P.shape[0] - rows.shape[0], 1))
            rows = np.concatenate([rows, tail]) if rows.size else tail
        n = rows.shape[0]
        return plan_distance(rows, P[:n], self._scale) if n else float("nan")

    def _clipped(self, P: FloatArray) -> float:
        """Return `plan_distance` of ``P`` to its projection into the input boxes."""
        lo, hi = self._bounds(P.shape[0])
        return plan_distance(np.clip(P, lo[: P.shape[0]], hi[: P.shape[0]]), P, self._scale)

    def _r0_contact(self, x: FloatArray, obs: tuple[Any, ...]) -> str | None:
        """Return why ``R_0`` is not proven disjoint from every obstacle (None: it is).

        A box-hull test clears most obstacles; the rest get the exact gauge (or LP).
        """
        if not obs:
            return None
        dims = list(self.dims)
        c = x[dims]
        G = self._G0[dims]
        r = np.abs(G).sum(axis=1)
        hulls = self._hulls(obs)
        near = ~np.any((c - r > hulls[:, 2:]) | (hulls[:, :2] > c + r), axis=1)
        if not near.any():
            return None
        idx = np.flatnonzero(near)
        ev = PairEvaluator([G], [obs[i] for i in idx], backend=self.backend)
        v = ev.evaluate(c[None, :])[0][0]
        if np.all(v > 1.0 + CERT_TOL):
            return None
        j = int(np.argmin(v))
        return (
            f"R_0 meets obstacle {int(idx[j])} (v* {float(v[j]):.3f} <= 1): the robot is in "
            "collision or closer to it than x0_halfwidth"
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
        P: FloatArray | None,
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
            intervention=float("nan") if P is None else self._intervention(ver.plan, idx, P),
            clipped=float("nan") if P is None else self._clipped(P),
        )
