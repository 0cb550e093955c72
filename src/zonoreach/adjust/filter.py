"""The safety filter of paper Alg. 1 with the theorem's induction made explicit.

Every step, the incoming plan (clipped to the input boxes) gets ``n_brake`` braking inputs
appended; its whole tube, braking tail and last set included, must be proven disjoint from
every obstacle. If it is not, the plan is adjusted (`adjust_plan`) and re-checked exactly.
A plan that passes becomes the new *verified plan* and its first input is applied. If none
passes (or the planner gave no plan), the next unused input of the last verified plan is
applied ("backup"); its tube was verified when it was accepted, and it ends in braking, so
the robot stays inside sets that were proven collision-free (the induction of the paper's
theorem). At `SafetyFilter.reset` the verified plan is all braking. Once a backup plan is
used up, the braking input is held: the robot has stopped. A robot the backup would stop
gets one more chance before that: the longest prefix of the planner's plan (half, a
quarter, ... of its steps) that passes with its own braking tail, as "adjusted". Every
tube grows with the model error while the robot waits, so a robot at rest close to an
obstacle may prove no plan of the planner's length safe, only a shorter one; without
prefixes it would brake for ever.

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

Layout: `SafetyFilter.step` is check -> adjust -> recheck. Its settings are validated once
into a frozen `zonoreach.adjust.config.FilterConfig`; the exact checks (obstacle tables,
adjustment problems, certified reports, all pairs in batch) are `zonoreach.adjust._checker`;
the adjustment strategy, chosen at construction, is `zonoreach.adjust._search`; a plan
that fails is an internal rejection, and the result then describes the backup plan applied.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Literal

import numpy as np

from zonoreach._validation import FloatArray, all_finite, as_vector, readonly, trusted_instance
from zonoreach.adjust import _kernels
from zonoreach.adjust._checker import Checked, Checker, ObstacleTable
from zonoreach.adjust._search import Attempt, ModelRefused, Step, make_search
from zonoreach.adjust.adjustment import _all, _clears, _distance, _same
from zonoreach.adjust.collision import CollisionReport, validate_obstacles
from zonoreach.adjust.config import FilterConfig
from zonoreach.datadriven.reach import ReachModel, ReachTube, TubeCoverage
from zonoreach.sets import Zonotope

__all__ = ["FilterResult", "SafetyFilter"]

Status = Literal["verified", "adjusted", "backup", "unsafe"]

#: The paper's initial-set half-widths for ``[px, py, cos psi, sin psi]`` (SPEC.md §7).
PAPER_X0_HALFWIDTH = (0.25, 0.25, 0.01, 0.01)
"""The paper's initial-set half-widths for ``[px, py, cos psi, sin psi]`` (SPEC.md §7);
also `SafetyFilter.PAPER_X0_HALFWIDTH`, used by `SafetyFilter.paper` only."""

#: The paper's cap on the first step's speed (m/s), ``v_1 <= 0.1`` (SPEC.md §4): a preset
#: (`SafetyFilter.paper`), not a default, since the robot applies only first steps and so
#: never drives faster than this.
PAPER_FIRST_STEP_V_MAX = 0.1
"""The paper's first-step speed cap (m/s); also `SafetyFilter.PAPER_FIRST_STEP_V_MAX`."""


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
        Tube of the plan applied (``plan``, braking tail included): checked this step, or
        on "backup" when ``plan`` was verified (at step ``verified_step``, from the state
        of then); None for the braking plan of `SafetyFilter.reset`.
    report : CollisionReport or None
        Exact check of ``tube`` (None with it).
    min_v : float
        Smallest ``v*`` of ``report`` (``nan`` without one).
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
    rejected_tube : ReachTube or None
        On "backup": the tube of the plan this step rejected (the planner's, or the best
        adjustment), when one was computed; None otherwise.
    rejected_report : CollisionReport or None
        On "backup": the exact check of ``rejected_tube``, when it got that far.
    rejected_min_v : float
        On "backup": the smallest ``v*`` of the rejected plan (``nan`` if none was checked).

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
    rejected_tube: ReachTube | None = None
    rejected_report: CollisionReport | None = None
    rejected_min_v: float = float("nan")


@dataclass(slots=True, eq=False)
class _Rejection:
    """Why no plan of this step was accepted (internal: the filter then applies the backup).

    ``tube`` and ``report`` are those of the rejected plan, when one was checked.
    """

    reason: str
    tube: ReachTube | None = None
    report: CollisionReport | None = None
    min_v: float = float("nan")
    iterations: int = 0


@dataclass(slots=True, eq=False)
class _Accepted:
    """A plan that passed the exact check (its tube, braking tail included)."""

    status: Status
    plan: FloatArray
    tube: ReachTube
    report: CollisionReport
    iterations: int
    shortened: bool = False  # a prefix of the planner's plan (`SafetyFilter._try_prefixes`)


@dataclass
class _Verified:
    """The last verified plan, its tube and report, and the next input to apply from it."""

    plan: FloatArray
    step: int
    tube: ReachTube | None = None
    report: CollisionReport | None = None
    next_index: int = 0


@dataclass(slots=True, eq=False)
class _Prepared:
    """The plan of one step, clipped into its boxes, and what its checks share."""

    R0: Zonotope
    full: FloatArray  # the plan clipped into the boxes, braking tail included
    lo: FloatArray
    hi: FloatArray
    sel: Any  # the checked tube sets
    unclipped: bool  # ``full`` is ``raw``: the planner's plan lay inside the boxes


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
    x0_halfwidth : float or array_like of shape (n,)
        Half-widths of the initial set ``<x, diag(x0_halfwidth)>`` (the localisation
        error; a float applies to every state). Required: there is no default, since it
        belongs to the robot (`SafetyFilter.paper` gives the paper's
        ``(0.25, 0.25, 0.01, 0.01)``, `SafetyFilter.PAPER_X0_HALFWIDTH`, to its unicycle).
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
    prefixes : bool, default True
        When no plan verifies and the backup has only braking left (the robot would
        stop), try the longest prefix of the plan (half its steps, a quarter, ..., one)
        with its braking tail (module doc). False brakes instead.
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
    >>> X, U = rng.uniform(-1, 1, (2, 200)), rng.uniform(-1, 1, (2, 200))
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

    Attributes
    ----------
    model : ReachModel
    config : FilterConfig
        Every setting, validated once and frozen (`zonoreach.adjust.config`); the
        arguments above are also read-only properties (``f.input_hi``, ...).
    """

    PAPER_X0_HALFWIDTH: ClassVar[tuple[float, ...]] = PAPER_X0_HALFWIDTH
    PAPER_FIRST_STEP_V_MAX: ClassVar[float] = PAPER_FIRST_STEP_V_MAX

    def __init__(
        self,
        model: ReachModel,
        input_lo: Any,
        input_hi: Any,
        first_step_lo: Any = None,
        first_step_hi: Any = None,
        n_brake: int = 1,
        brake_input: Any = None,
        x0_halfwidth: Any = None,
        margin: float = 0.02,
        max_iter: int = 50,
        time_budget: float = 0.05,
        dims: Any = (0, 1),
        strict_coverage: bool = True,
        lookahead: int | None = None,
        backend: str | None = None,
        max_relinearizations: int = 5,
        restarts: Any = (0.5, 1.0),
        trust_region: Any = None,
        prefixes: bool = True,
    ) -> None:
        if not isinstance(model, ReachModel):
            raise TypeError(
                "model must be a reach model (LipschitzReach, LiftedReach, ...), "
                f"got {type(model).__name__}"
            )
        self.model = model
        self.config = FilterConfig.build(
            model,
            input_lo=input_lo,
            input_hi=input_hi,
            first_step_lo=first_step_lo,
            first_step_hi=first_step_hi,
            n_brake=n_brake,
            brake_input=brake_input,
            x0_halfwidth=x0_halfwidth,
            margin=margin,
            max_iter=max_iter,
            time_budget=time_budget,
            dims=dims,
            strict_coverage=strict_coverage,
            lookahead=lookahead,
            backend=backend,
            max_relinearizations=max_relinearizations,
            restarts=restarts,
            trust_region=trust_region,
            prefixes=prefixes,
        )
        # R_0's generators, as `Zonotope.box` builds them (zero half-widths dropped).
        self._G0 = Zonotope.box(np.zeros(model.n_states), self.config.x0_halfwidth).generators
        self._x_shape = (model.n_states,)
        scale = self.config.inputs.scale
        self._scale = readonly(np.where(scale > 0, scale, 1.0))  # plan_distance's scales
        inputs = self.config.inputs
        self._tail = readonly(np.tile(inputs.brake, (inputs.n_brake, 1)))  # every plan's
        # The plan of `reset` (read-only: every episode can share it).
        self._brake_plan = readonly(np.tile(inputs.brake, (max(inputs.n_brake, 1), 1)))
        self._checker = Checker(self.config.check.dims, self.config.check.backend)
        self._search = make_search(model, self.config, self._checker)
        # Start of the current step's adjustment budget (`_try_plan`, `_try_prefixes`).
        self._adjust_t0: float | None = None
        # Load (or compile) the adjustment's kernels now, not in the first step (whose
        # time budget they would spend), and the model's reach engine (a lifted model's
        # compiled tube loads at its first reach: tens of ms, on a fresh machine seconds).
        _kernels.warm_filter()
        self._warm_model()
        self.reset()

    # ------------------------------------------------------------------ settings
    @property
    def input_lo(self) -> FloatArray:
        """Input box lower bounds (m,), read-only."""
        return self.config.inputs.lo

    @property
    def input_hi(self) -> FloatArray:
        """Input box upper bounds (m,), read-only."""
        return self.config.inputs.hi

    @property
    def first_step_lo(self) -> FloatArray:
        """First-step box lower bounds (m,), read-only."""
        return self.config.inputs.first_lo

    @property
    def first_step_hi(self) -> FloatArray:
        """First-step box upper bounds (m,), read-only."""
        return self.config.inputs.first_hi

    @property
    def brake_input(self) -> FloatArray:
        """The braking input (m,), read-only."""
        return self.config.inputs.brake

    @property
    def n_brake(self) -> int:
        """Braking inputs appended to every plan."""
        return self.config.inputs.n_brake

    @property
    def x0_halfwidth(self) -> FloatArray:
        """Half-widths (n,) of the initial set, read-only."""
        return self.config.x0_halfwidth

    @property
    def dims(self) -> tuple[int, int]:
        """Position-plane coordinates."""
        return self.config.check.dims

    @property
    def lookahead(self) -> int | None:
        """Checked sets per tube (None: all)."""
        return self.config.check.lookahead

    @property
    def margin(self) -> float:
        """``kappa``, the adjustment's target margin."""
        return self.config.adjust.margin

    @property
    def time_budget(self) -> float:
        """Wall-time budget (s) of one step's adjustment."""
        return self.config.adjust.time_budget

    # ------------------------------------------------------------------ public
    @classmethod
    def paper(cls, model: ReachModel, **overrides: Any) -> SafetyFilter:
        """Return the paper's TurtleBot3 filter (SPEC.md §4, §7): a reproduction preset.

        Input box ``v in [0, 0.5]`` m/s, ``omega in [-0.5, 0.5]`` rad/s, the first step
        capped at ``v <= 0.1`` (`PAPER_FIRST_STEP_V_MAX`), initial-set half-widths
        `PAPER_X0_HALFWIDTH` (both class attributes), one braking step. The first-step cap
        limits the robot to 0.1 m/s (only first steps are applied), which is why it is not
        the default.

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
        >>> psi = rng.uniform(-np.pi, np.pi, 400)  # a unicycle's transitions, dt = 0.1 s
        >>> X = np.vstack([rng.uniform(-1, 1, (2, 400)), np.cos(psi), np.sin(psi)])
        >>> U = rng.uniform([[0.0], [-0.5]], [[0.5], [0.5]], (2, 400))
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
        self._verified = _Verified(plan=self._brake_plan, step=-1)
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
            the verified plan it comes from, and the tube and report of that plan (on
            "backup", the rejected plan's are ``rejected_tube`` and ``rejected_report``).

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
        xv = self._state(x)
        table = self._checker.last_table(obstacles)
        if table is None:  # (not the very obstacles of the last step: validated)
            table = self._checker.obstacles(validate_obstacles(obstacles))
        timings = {"reach": 0.0, "check": 0.0, "adjust": 0.0, "recheck": 0.0}
        contact = self._checker.r0_contact(xv, self._G0, table)
        P, reason = self._sanitize(plan)
        outcome: _Accepted | _Rejection = _Rejection(reason or "no plan")
        self._adjust_t0 = None  # set by the step's first adjustment
        clipped = float("nan")
        if P is not None:
            prep = self._prepare(xv, P)
            clipped = self._clipped(P, prep)
            try:
                outcome = self._try_plan(prep, table, timings)
                if (
                    isinstance(outcome, _Rejection)
                    and self.config.adjust.prefixes
                    and self._backup_stops()
                ):
                    outcome = self._try_prefixes(xv, P, table, timings, outcome)
            except ModelRefused as exc:
                outcome = _Rejection(f"the reach model refused the plan: {exc}")
        if isinstance(outcome, _Accepted):
            result = self._accept(outcome, P, clipped, timings, t_start)
        else:
            result = self._backup(outcome, P, clipped, timings, t_start)
        if contact is not None:
            # The theorem's precondition fails: never "verified", whatever is applied.
            why = contact if result.reason is None else f"{contact}; {result.reason}"
            result = _filter_result({**vars(result), "status": "unsafe", "reason": why})
        self._step += 1
        return result

    # ------------------------------------------------------------------ the step
    def _try_plan(
        self, prep: _Prepared, table: ObstacleTable, timings: dict[str, float]
    ) -> _Accepted | _Rejection:
        """Check the planner's plan; if it fails, adjust it; re-check what will be applied.

        The adjustment's time budget starts at the step's first adjustment
        (``_adjust_t0``, on `_kernels.budget_clock`): a step's prefixes share it.
        """
        t = time.perf_counter()
        tube = self._search.reach(prep.R0, prep.full)
        timings["reach"] = time.perf_counter() - t
        # 1. check
        t = time.perf_counter()
        checked = self._checker.problem(tube, prep.full, prep.lo, prep.hi, prep.sel, table)
        min_v0 = checked.problem._lowest_at(prep.full)
        if _clears(min_v0):
            # The exact check with certificates: the accepted plan's report (no re-check).
            report = self._checker.report(checked, tube, prep.sel)
            timings["check"] = time.perf_counter() - t
            # "verified" only for the planner's own plan: a clipped one was changed.
            status: Status = "verified" if prep.unclipped else "adjusted"
            return self._final(status, prep.full, tube, report, 0)
        timings["check"] = time.perf_counter() - t
        # 2. adjust
        t = time.perf_counter()
        # (its fields as given: the frozen ``__init__``'s seven assignments cost more)
        ctx = trusted_instance(
            Step, R0=prep.R0, lo=prep.lo, hi=prep.hi, sel=prep.sel, table=table,
            t0=self._budget_start(), judged={},
        )  # fmt: skip
        start = Attempt(prep.full, tube, checked, False, min_v0, 0)
        chosen, iterations = self._search.run(ctx, start, prep.full)
        timings["adjust"] = time.perf_counter() - t
        if not chosen.safe and chosen.tube.plan_invariant_generators:
            return _Rejection(
                f"no safe adjustment found (min v* {chosen.min_v:.3f}, {iterations} iterations)",
                chosen.tube,
                None,
                min_v0,
                iterations,
            )
        # 3. recheck
        t = time.perf_counter()
        tube, report = self._recheck(prep, chosen)
        timings["recheck"] = time.perf_counter() - t
        return self._final("adjusted", chosen.plan, tube, report, iterations)

    def _budget_start(self) -> float:
        """Return the start of the step's adjustment budget (`_kernels.budget_clock`),
        set by its first caller: the plan's adjustment and its prefixes share it."""
        if self._adjust_t0 is None:
            self._adjust_t0 = _kernels.budget_clock()
        return self._adjust_t0

    def _backup_stops(self) -> bool:
        """Return whether the backup plan has nothing left but braking (the robot stops)."""
        ver = self._verified
        rest = ver.plan[ver.next_index :]
        return bool(_all(rest == self.config.inputs.brake, axis=None))

    def _try_prefixes(
        self,
        x: FloatArray,
        P: FloatArray,
        table: ObstacleTable,
        timings: dict[str, float],
        rejection: _Rejection,
    ) -> _Accepted | _Rejection:
        """Return the longest verified prefix of ``P`` (halving its length), else ``rejection``.

        Only when the backup would stop the robot: a robot at rest next to an obstacle
        can hold no plan of the planner's length, because every tube grows with the model
        error while the robot waits, and the filter would brake for ever. A prefix
        ``P[:k]`` gets the same braking tail and the same whole-tube check (adjusted as
        any plan): it is a shorter verified plan, after which the robot brakes, as after
        any verified plan (the induction of the module doc). Its status is "adjusted".
        The prefixes spend what is left of the adjustment time budget (``time_budget``)
        that the plan's own adjustment started: a step's adjustments share one budget
        (a prefix whose budget is spent still gets its check and one QP step).
        """
        k = P.shape[0] // 2
        self._budget_start()  # (the prefixes spend what is left of it)
        while k >= 1:
            part: dict[str, float] = dict.fromkeys(timings, 0.0)
            outcome = self._try_plan(self._prepare(x, P[:k]), table, part)
            for name, value in part.items():
                timings[name] += value
            if isinstance(outcome, _Accepted):
                return replace(outcome, status="adjusted", shortened=True)
            k //= 2
        return rejection

    def _prepare(self, x: FloatArray, P: FloatArray) -> _Prepared:
        """Return the plan with its braking tail, clipped into its boxes, and ``R_0``."""
        inputs = self.config.inputs
        lo, hi = inputs.bounds(P.shape[0])
        lookahead = self.config.check.lookahead
        rows = lo.shape[0] if lookahead is None else min(max(lookahead, 1), lo.shape[0])
        if _kernels.available():  # the NumPy lines below as one compiled call
            full, unclipped = _kernels.clip_plan(P, self._tail, lo, hi, rows)
        else:
            raw = np.concatenate([P, self._tail])
            full = np.minimum(np.maximum(raw, lo), hi)
            unclipped = _same(full[:rows], raw[:rows])
        if lookahead is not None:
            full, lo, hi = full[:rows], lo[:rows], hi[:rows]
        sel = self.config.check.checked_steps(full.shape[0])
        return _Prepared(Zonotope._trusted(x, self._G0), full, lo, hi, sel, bool(unclipped))

    def _recheck(self, prep: _Prepared, chosen: Attempt) -> tuple[ReachTube, CollisionReport]:
        """Return the tube and exact report of the plan to apply, braking tail included.

        Its own tube (computed from scratch unless the attempt's tube is already the
        plan's), and ``v*`` of every pair (the exact 2-D gauge, or the LP) at its centres.
        The attempt's evaluator is reused when it was built from exactly these generators
        and its obstacle subset is a proof for this tube: generators that do not depend
        on the plan, a box tube, or a problem built at this very tube.
        """
        tube = chosen.tube
        if not _same(tube.plan, chosen.plan):
            tube = self._search.reach(prep.R0, chosen.plan)
        checked: Checked = chosen.checked
        proof = tube.plan_invariant_generators or chosen.box is not None or tube is chosen.tube
        if proof and self._checker.same_generators(checked, tube, prep.sel):
            return tube, self._checker.report(checked, tube, prep.sel)
        return tube, self._checker.check(tube, prep.sel, checked.table)

    def _final(
        self,
        status: Status,
        plan: FloatArray,
        tube: ReachTube,
        report: CollisionReport,
        iterations: int,
    ) -> _Accepted | _Rejection:
        """Return the plan accepted, or rejected if its exact report or coverage fails."""
        if not report.safe:
            return _Rejection(
                f"re-check failed (min v* {report.min_v:.6f})",
                tube,
                report,
                report.min_v,
                iterations,
            )
        if self.config.check.strict_coverage and not tube.coverage.covered:
            return _Rejection(
                f"tube leaves the data (max excess {tube.coverage.max_excess:.3f})",
                tube,
                report,
                report.min_v,
                iterations,
            )
        return _Accepted(status, readonly(plan), tube, report, iterations)

    # ------------------------------------------------------------------ results
    def _accept(
        self, acc: _Accepted, P: Any, clipped: float, timings: dict[str, float], t_start: float
    ) -> FilterResult:
        self._verified = _Verified(acc.plan, self._step, acc.tube, acc.report, next_index=1)
        intervention = self._intervention(acc.plan, 0, P, pad=acc.shortened)
        timings["total"] = time.perf_counter() - t_start
        return _filter_result(
            {
                "status": acc.status,
                "u": acc.plan[0].copy(),
                "plan": acc.plan,
                "plan_index": 0,
                "verified_step": self._step,
                "tube": acc.tube,
                "report": acc.report,
                "min_v": acc.report.min_v,
                "iterations": acc.iterations,
                "timings": timings,
                "reason": None,
                "coverage": acc.tube.coverage,
                "step": self._step,
                "intervention": intervention,
                "clipped": clipped,
                "rejected_tube": None,
                "rejected_report": None,
                "rejected_min_v": float("nan"),
            }
        )

    def _backup(
        self,
        rej: _Rejection,
        P: FloatArray | None,
        clipped: float,
        timings: dict[str, float],
        t_start: float,
    ) -> FilterResult:
        """Return the next input of the last verified plan: the tube and report it has."""
        ver = self._verified
        idx = ver.next_index
        u = ver.plan[idx].copy() if idx < ver.plan.shape[0] else self.config.inputs.brake.copy()
        ver.next_index = idx + 1
        intervention = float("nan") if P is None else self._intervention(ver.plan, idx, P)
        timings["total"] = time.perf_counter() - t_start
        return _filter_result(
            {
                "status": "backup",
                "u": u,
                "plan": ver.plan,
                "plan_index": idx,
                "verified_step": ver.step,
                "tube": ver.tube,
                "report": ver.report,
                "min_v": ver.report.min_v if ver.report is not None else float("nan"),
                "iterations": rej.iterations,
                "timings": timings,
                "reason": rej.reason,
                "coverage": ver.tube.coverage if ver.tube is not None else None,
                "step": self._step,
                "intervention": intervention,
                "clipped": clipped,
                "rejected_tube": rej.tube,
                "rejected_report": rej.report,
                "rejected_min_v": rej.min_v,
            }
        )

    # ------------------------------------------------------------------ helpers
    def _warm_model(self) -> None:
        """Compute one tube of the braking plan from the zero state, and drop it: a model
        whose reach loads or compiles on first use (`LiftedReach`'s kernel) does so at
        construction, not in the first step. A pre-load only: a model that refuses this
        tube raises at its first real call instead. Its warnings are about this tube only
        and are dropped with it, except `CompiledPathWarning`: a model that falls back to
        NumPy says so once, when it first loads (here), and that must stay loud."""
        R0 = Zonotope._trusted(np.zeros(self.model.n_states), self._G0)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                self.model.reach(R0, self._brake_plan)
            except Exception:  # noqa: BLE001, S110 - the first real call reports
                pass
        for w in caught:
            if issubclass(w.category, _kernels.CompiledPathWarning):
                warnings.warn(w.message, stacklevel=3)

    def _state(self, x: Any) -> FloatArray:
        """Return the measured state ``x`` as a float vector (n,), validated.

        A float64 vector of the right length only needs its finiteness checked (the
        filter's own arrays and most callers'); anything else goes through `as_vector`.
        """
        if (
            type(x) is np.ndarray
            and x.dtype == np.float64
            and x.shape == self._x_shape
            and all_finite(x)
        ):
            return x
        return as_vector(x, "x", self.model.n_states)

    def _sanitize(self, plan: Any) -> tuple[FloatArray | None, str | None]:
        """Return the plan as a read-only float copy (N, m), or None and why it is not one.

        A copy of its own: C-contiguous and read-only whatever the caller passed, so that
        the filter's compiled calls always see the one array type they were loaded for.
        """
        if plan is None:
            return None, "planner returned no plan"
        try:
            P = np.array(plan, dtype=float)
        except (TypeError, ValueError) as exc:
            return None, f"plan is not numeric: {exc}"
        m = self.model.n_inputs
        if P.ndim != 2 or P.shape[1] != m or P.shape[0] == 0:
            return None, f"plan must have shape (N, {m}) with N >= 1, got {P.shape}"
        if not all_finite(P):
            return None, "plan contains NaN or inf"
        P.setflags(write=False)
        return P, None

    def _distance(self, a: FloatArray, b: FloatArray) -> float:
        """Return `plan_distance` of the trusted plans ``a``, ``b`` (N, m), N >= 1: one
        compiled call (`_kernels.plan_distance`, to a few ulps of the NumPy reference
        `zonoreach.adjust.adjustment._distance`) when it can be."""
        if _kernels.available():
            return float(_kernels.plan_distance(a, b, self._scale))
        return _distance(a, b, self._scale)

    def _intervention(self, plan: FloatArray, index: int, P: FloatArray, pad: bool = True) -> float:
        """Return `plan_distance` of the rows applied from ``plan[index]`` on to ``P``.

        Past its end a plan is braking (``pad``); without ``pad`` only the rows it has are
        compared (a lookahead filter keeps fewer rows than the planner gave).
        """
        rows = plan[index : index + P.shape[0]]
        if pad and rows.shape[0] < P.shape[0]:
            tail = np.tile(self.config.inputs.brake, (P.shape[0] - rows.shape[0], 1))
            rows = np.concatenate([rows, tail]) if rows.size else tail
        n = rows.shape[0]
        return self._distance(rows, P[:n]) if n else float("nan")

    def _clipped(self, P: FloatArray, prep: _Prepared) -> float:
        """Return `plan_distance` of ``P`` to its projection into the input boxes.

        ``prep.full`` is `_prepare`'s plan: its first rows are that projection, unless a
        lookahead cut them (0 if it is ``P`` itself: ``P`` lay inside the boxes).
        """
        N, full = P.shape[0], prep.full
        if full.shape[0] >= N:
            return 0.0 if prep.unclipped else self._distance(full[:N], P)
        lo, hi = self.config.inputs.bounds(N)
        return self._distance(np.minimum(np.maximum(P, lo[:N]), hi[:N]), P)


def _filter_result(fields: dict[str, Any]) -> FilterResult:
    """Return the `FilterResult` of ``fields`` (every field, by name): the dataclass's
    ``__init__`` without its 18 frozen assignments (the filter's own, trusted values)."""
    out = object.__new__(FilterResult)
    out.__dict__.update(fields)
    return out
