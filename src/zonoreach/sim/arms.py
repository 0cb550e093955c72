"""The arms of Table II: the factories of robot, reach model and safety layer, and `Unfiltered`.

Everything an experiment sets up before `zonoreach.sim.episode.run_episode` starts lives
here, so that the loop itself knows nothing about models or presets:

* `make_robot`: the black-box robot of a `Scenario` (`Unicycle` or `KinematicBicycle`);
* `make_model`: a reach model fitted to offline data of that robot, cached per thread;
* `make_filter`: the safety layer of one arm:

  - ``"none"``: `Unfiltered`, the planner's first input clipped to the input box, braking
    when the planner gives no usable plan;
  - ``"one-step"``: `SafetyFilter` with ``lookahead=1, n_brake=0``: only the next set
    ``R_1`` is checked (like the paper's LLM-AISF comparison);
  - ``"zonoreach"``: `SafetyFilter` on the whole tube plus one braking step (SPEC.md §4).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zonoreach._validation import FloatArray, as_positive_int, as_vector
from zonoreach.adjust.filter import SafetyFilter

# The reach models `make_model` fits, and their sparse-data option: its only imports
# from zonoreach.datadriven.
from zonoreach.datadriven.base import SparseData
from zonoreach.datadriven.fitting import check_sparse_data
from zonoreach.datadriven.lifted import BICYCLE_FEATURES, UNICYCLE_FEATURES, LiftedReach
from zonoreach.datadriven.reach import LipschitzReach, ReachModel
from zonoreach.experimental.local import ScheduledReach
from zonoreach.sets import Zonotope
from zonoreach.sim.data import collect_data
from zonoreach.sim.robots import KinematicBicycle, Robot, Unicycle
from zonoreach.sim.scenarios import Scenario

__all__ = [
    "ARMS",
    "FIRST_STEP_V_MAX",
    "MODEL_KINDS",
    "PRESETS",
    "REPRODUCIBLE_TIME_BUDGET",
    "SIM_X0_HALFWIDTH",
    "Unfiltered",
    "UnfilteredResult",
    "make_filter",
    "make_model",
    "make_robot",
]

ARMS: tuple[str, ...] = ("none", "one-step", "zonoreach")
"""The filter arms of Table II, from no safety layer to the full filter."""

MODEL_KINDS: tuple[str, ...] = ("auto", "affine", "lifted", "scheduled")
"""Reach-model kinds accepted by `make_model`."""

#: Initial-set half-widths for ``[px, py, cos psi, sin psi]`` used by `make_filter`. The
#: simulator hands the filter the true state, which is exact up to the process noise
#: (half-width 1e-4), so the paper's localisation error (0.25 m) would only inflate every
#: tube; these values keep a generous margin over the noise (SPEC.md §7: "use the true
#: localisation error of the scenario").
SIM_X0_HALFWIDTH: tuple[float, ...] = (0.01, 0.01, 0.002, 0.002)
"""Initial-set half-widths ``[px, py, cos psi, sin psi]`` of `make_filter` (see above)."""

#: The paper's cap on the first step's speed (m/s, SPEC.md §4), kept only by the
#: ``"paper"`` preset of `make_filter` (rows that reproduce the paper); the default preset
#: ``"full"`` lets every arm use the whole input box at every step.
FIRST_STEP_V_MAX = 0.1

PRESETS: tuple[str, ...] = ("full", "paper")
"""Presets of `make_filter`: ``"full"`` (whole input box) and ``"paper"`` (v <= 0.1 first)."""

#: Adjustment time budget of `make_filter` (s). It is deliberately so large that only the
#: iteration budget (``max_iter``) binds, so an episode's outcome never depends on how
#: busy the machine is and campaigns are reproducible on any executor. Pass
#: ``time_budget=0.05`` for the paper's real-time budget.
REPRODUCIBLE_TIME_BUDGET = 3600.0


# ---------------------------------------------------------------------- unfiltered arm
@dataclass(frozen=True, eq=False)
class UnfilteredResult:
    """What `Unfiltered.step` applied; the same field names as `FilterResult`.

    Attributes
    ----------
    status : {"unchecked", "brake"}
        ``"unchecked"``: the planner's first input (clipped) is applied without any check;
        ``"brake"``: the planner gave no usable plan, the robot brakes.
    u : ndarray, shape (m,)
        Input applied.
    plan : ndarray, shape (L, m)
        The clipped plan (``L = N``), or the braking input (``L = 1``).
    plan_index : int
        Always 0.
    verified_step : int
        Always -1 (nothing is verified).
    tube : None
    min_v : float
        ``nan`` (nothing is checked).
    iterations : int
        0.
    timings : dict of str to float
        ``{"total": seconds}``.
    reason : str or None
        Why the robot brakes.
    step : int
        Index of this step since `Unfiltered.reset`.

    Examples
    --------
    The first input of the plan is clipped to the box (0.3 -> 0.1 m/s); nothing else
    is checked:

    >>> r = Unfiltered([0.0, -0.5], [0.1, 0.5]).step([0.0, 0.0, 1.0, 0.0],
    ...                                             [[0.3, -0.2], [0.3, 0.0]], [])
    >>> r.status, r.u, r.plan.shape, r.verified_step, r.reason
    ('unchecked', array([ 0.1, -0.2]), (2, 2), -1, None)
    """

    status: str
    u: FloatArray
    plan: FloatArray
    plan_index: int
    verified_step: int
    tube: None
    min_v: float
    iterations: int
    timings: dict[str, float]
    reason: str | None
    step: int


@dataclass
class Unfiltered:
    """The baseline without a safety layer: apply the planner's first input, clipped.

    Parameters
    ----------
    input_lo, input_hi : array_like, shape (m,)
        Box the first input is clipped to. `make_filter` passes the filters' first-step box
        (the whole input box, or ``v <= 0.1`` m/s with the paper preset), so the three arms
        of Table II drive at the same speeds and differ only in what they check.
    brake_input : array_like, shape (m,), optional
        Input applied when the planner gives no usable plan (default zeros).

    Examples
    --------
    >>> f = Unfiltered([0.0, -0.5], [0.1, 0.5])
    >>> r = f.step([0.0, 0.0, 1.0, 0.0], [[0.4, 0.7], [0.4, 0.0]], [])
    >>> r.status, r.u.tolist()
    ('unchecked', [0.1, 0.5])
    >>> f.step([0.0, 0.0, 1.0, 0.0], None, []).status
    'brake'
    """

    input_lo: Any
    input_hi: Any
    brake_input: Any = None
    _step: int = field(init=False, default=0, repr=False)

    def __post_init__(self) -> None:
        self.input_lo = as_vector(self.input_lo, "input_lo")
        m = self.input_lo.shape[0]
        self.input_hi = as_vector(self.input_hi, "input_hi", m)
        if np.any(self.input_lo > self.input_hi):
            raise ValueError("input_lo must be <= input_hi")
        self.brake_input = (
            np.zeros(m)
            if self.brake_input is None
            else as_vector(self.brake_input, "brake_input", m)
        )

    def reset(self, x0: Any = None) -> None:
        """Start an episode (only the step counter is reset).

        Parameters
        ----------
        x0 : array_like, shape (n,), optional
            Initial state; accepted for compatibility with `SafetyFilter.reset` and
            ignored (nothing is checked, so no initial set is needed).

        Returns
        -------
        None

        Examples
        --------
        >>> f = Unfiltered([0.0, -0.5], [0.1, 0.5])
        >>> [f.step([0.0, 0.0, 1.0, 0.0], None, []).step for _ in range(2)]
        [0, 1]
        >>> f.reset([0.0, 0.0, 1.0, 0.0])
        >>> f.step([0.0, 0.0, 1.0, 0.0], None, []).step
        0
        """
        self._step = 0

    def step(self, x: Any, plan: Any, obstacles: Any) -> UnfilteredResult:
        """Return the planner's first input clipped to the box, or braking without a plan.

        Parameters
        ----------
        x : array_like, shape (n,)
            State (unused: nothing is checked).
        plan : array_like, shape (N, m), or None
            Proposed inputs; None or a malformed plan (wrong shape, NaN, inf) brakes.
        obstacles : sequence
            Ignored.

        Returns
        -------
        UnfilteredResult
            ``status="unchecked"`` with ``u = clip(plan[0])`` (input units, e.g. m/s and
            rad/s), or ``status="brake"`` with ``u = brake_input`` and the reason. A bad
            plan never raises: the robot brakes and ``reason`` says why.

        Examples
        --------
        >>> import numpy as np
        >>> f = Unfiltered([0.0, -0.5], [0.1, 0.5])
        >>> r = f.step([0.0, 0.0, 1.0, 0.0], [[np.nan, 0.0]], [])
        >>> r.status, r.u, r.reason
        ('brake', array([0., 0.]), 'plan contains NaN or inf')
        """
        t0 = time.perf_counter()
        m = self.input_lo.shape[0]
        reason: str | None = None
        P: FloatArray | None = None
        if plan is None:
            reason = "planner returned no plan"
        else:
            try:
                P = np.asarray(plan, dtype=float)
            except (TypeError, ValueError):
                reason = "plan is not numeric"
            else:
                if P.ndim != 2 or P.shape[1] != m or P.shape[0] == 0:
                    reason = f"plan must have shape (N, {m}) with N >= 1, got {P.shape}"
                elif not np.all(np.isfinite(P)):
                    reason = "plan contains NaN or inf"
        k = self._step
        self._step += 1
        if reason is not None or P is None:
            brake = np.asarray(self.brake_input, dtype=float)
            status, applied = "brake", brake[None, :].copy()
        else:
            status, applied = "unchecked", np.clip(P, self.input_lo, self.input_hi)
        return UnfilteredResult(
            status=status,
            u=applied[0].copy(),
            plan=applied,
            plan_index=0,
            verified_step=-1,
            tube=None,
            min_v=math.nan,
            iterations=0,
            timings={"total": time.perf_counter() - t0},
            reason=reason,
            step=k,
        )


# ---------------------------------------------------------------------- set-up helpers
def make_robot(scenario: Scenario) -> Robot:
    """Return the black-box robot of a scenario: `Unicycle` or `KinematicBicycle`.

    The robot's sample time and input box are the scenario's (``dt``, ``input_lo``,
    ``input_hi``); the process noise is the robot's default box (half-width 1e-4).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    Robot

    Raises
    ------
    TypeError
        ``scenario`` is not a `Scenario`.
    ValueError
        The scenario's input box is not ``[0, -a] .. [v_max, a]`` (what the robots model).

    Examples
    --------
    >>> from zonoreach.sim.scenarios import cubic_world, jetracer_lab
    >>> type(make_robot(cubic_world())).__name__, type(make_robot(jetracer_lab())).__name__
    ('Unicycle', 'KinematicBicycle')
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    lo, hi = scenario.input_lo, scenario.input_hi
    if lo[0] != 0.0 or lo[1] != -hi[1]:
        raise ValueError(
            f"scenario input box {lo.tolist()} .. {hi.tolist()} must be [0, -a] .. [v_max, a]"
        )
    if scenario.robot == "unicycle":
        return Unicycle(dt=scenario.dt, v_max=float(hi[0]), omega_max=float(hi[1]))
    return KinematicBicycle(dt=scenario.dt, v_max=float(hi[0]), steer_max=float(hi[1]))


# Fitted models, per thread: fitting is deterministic, and a thread-local cache keeps the
# models' own memo tables from being shared between threads of one executor.
_MODELS = threading.local()


def _lifted_features(robot: Robot) -> Any:
    return BICYCLE_FEATURES if isinstance(robot, KinematicBicycle) else UNICYCLE_FEATURES


def make_model(
    robot: Robot,
    kind: str = "auto",
    samples: int = 600,
    seed: int = 0,
    *,
    sparse_data: SparseData = "refuse",
) -> ReachModel:
    """Return a reach model fitted to ``samples`` offline transitions of ``robot``.

    The data come from `collect_data` (random admissible inputs, headings spread over the
    circle, noisy; every trajectory starts from a heading vector of norm 0.97 or 1.03, so
    the data show the robot re-normalising it, which the lifted model's ``unit_dims``
    needs); the noise zonotope is ``W = Zonotope.box(*robot.noise_box)``; positions are
    translation invariant (``invariant_dims=(0, 1)``, SPEC.md §3b), tested at fit time.
    Models are cached per thread for each (robot, kind, samples, seed, sparse_data), so
    repeated episodes reuse one fit.

    Parameters
    ----------
    robot : Robot
        The black box to record.
    kind : {"auto", "affine", "lifted", "scheduled"}
        ``"affine"``: `zonoreach.datadriven.LipschitzReach` (paper Alg. 2).
        ``"lifted"``: `zonoreach.datadriven.lifted.LiftedReach` (monomial features, much
        tighter tubes for these bilinear robots). ``"scheduled"``:
        `zonoreach.experimental.ScheduledReach` (affine fits per heading window: the
        fastest filter steps, wider tubes than lifted). ``"auto"``: lifted.
    samples : int, default 600
        Offline transitions (the paper's 600).
    seed : int, default 0
        Seed of the data collection.
    sparse_data : {"refuse", "allow"}, default "refuse"
        Passed to the fit (`zonoreach.datadriven.LiftedReach.fit`): these robots have 4
        regressors, so fewer than 400 ``samples`` are refused (ValueError) unless
        ``"allow"`` (a fit with `zonoreach.datadriven.fitting.SparseDataWarning`, for
        quick runs whose tubes need no guarantee). The scheduled model's windows are
        always sparse and ignore it.

    Returns
    -------
    ReachModel
        An object with ``reach(R0, plan)``, ``n_states`` and ``n_inputs``.

    Raises
    ------
    TypeError
        ``robot`` is not a `Robot` or ``seed`` not an int.
    ValueError
        Unknown ``kind``, too few ``samples`` (fewer than 400 unless
        ``sparse_data="allow"``), or a bad ``sparse_data``.

    Examples
    --------
    >>> from zonoreach.sim.robots import Unicycle
    >>> model = make_model(Unicycle(), kind="affine")
    >>> model.n_states, model.n_inputs, make_model(Unicycle(), kind="affine") is model
    (4, 2, True)
    """
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a zonoreach.sim Robot, got {type(robot).__name__}")
    if kind not in MODEL_KINDS:
        raise ValueError(f"kind must be one of {MODEL_KINDS}, got {kind!r}")
    n_samples = as_positive_int(samples, "samples")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int, got {type(seed).__name__}")
    if kind == "auto":
        kind = "lifted"
    cache: dict[tuple[Any, ...], ReachModel] | None = getattr(_MODELS, "cache", None)
    if cache is None:
        cache = {}
        _MODELS.cache = cache
    check_sparse_data(sparse_data)
    key = (type(robot).__name__, repr(robot), kind, n_samples, int(seed), sparse_data)
    model = cache.get(key)
    if model is not None:
        return model
    # The trajectories start as `collect_data` spreads them (headings around the circle,
    # random positions), but with heading vectors of norm 0.97 and 1.03 alternately: the
    # first transition of each then shows the robot re-normalising its heading, which is
    # what lets the lifted model normalise it (`LiftedReach.fit`, unit_dims) without the
    # hedge for data that cannot tell.
    gen = np.random.default_rng(int(seed))
    q = min(12, n_samples)
    psi = np.angle(np.exp(2j * np.pi * np.arange(q) / q))
    norm = np.where(np.arange(q) % 2 == 0, 0.97, 1.03)
    x0 = np.column_stack([gen.uniform(-1.0, 1.0, (q, 2)), norm * np.cos(psi), norm * np.sin(psi)])
    data = collect_data(robot, n_samples, rng=gen, n_trajectories=q, x0=x0)
    W = Zonotope.box(*robot.noise_box)
    if kind == "lifted":
        model = LiftedReach.fit(
            data,
            W,
            features=_lifted_features(robot),
            invariant_dims=(0, 1),
            unit_dims=(2, 3),
            sparse_data=sparse_data,
        )
    elif kind == "scheduled":
        model = ScheduledReach.fit(data, W, invariant_dims=(0, 1))
    else:
        model = LipschitzReach.fit(data, W, invariant_dims=(0, 1), sparse_data=sparse_data)
    cache[key] = model
    return model


def make_filter(
    arm: str, model: ReachModel, scenario: Scenario, preset: str = "full", **overrides: Any
) -> SafetyFilter | Unfiltered:
    """Return the safety layer of one Table II arm for a scenario.

    Settings shared by the filtered arms: input box ``scenario.input_lo .. input_hi``;
    ``x0_halfwidth`` = `SIM_X0_HALFWIDTH`; ``time_budget`` = `REPRODUCIBLE_TIME_BUDGET`
    (only ``max_iter`` binds, so episodes are reproducible). The first step may use the
    whole box (``preset="full"``, the default) or only ``v <= FIRST_STEP_V_MAX`` = 0.1 m/s
    (``preset="paper"``, as in the paper's experiments; every arm, the unfiltered one
    included, then drives at that speed, since the robot applies a fresh plan's first
    row at every step).

    * ``"none"``: `Unfiltered` clipping to the first-step box;
    * ``"one-step"``: `SafetyFilter` with ``lookahead=1, n_brake=0`` (checks only ``R_1``);
    * ``"zonoreach"``: `SafetyFilter` with the whole tube and ``n_brake=1``.

    Parameters
    ----------
    arm : {"none", "one-step", "zonoreach"}
    model : ReachModel
        Reach model (`make_model`); unused by ``"none"``.
    scenario : Scenario
        Supplies the input bounds.
    preset : {"full", "paper"}, default "full"
        First-step box: the whole input box, or the paper's ``v <= 0.1`` m/s.
    **overrides
        Keyword arguments of `SafetyFilter` (or of `Unfiltered` for ``"none"``) that replace
        the defaults above.

    Returns
    -------
    SafetyFilter or Unfiltered

    Raises
    ------
    ValueError
        Unknown ``arm`` or ``preset``.
    TypeError
        ``scenario`` is not a `Scenario`, or an override is not accepted by the arm.

    Examples
    --------
    >>> from zonoreach.sim.scenarios import cubic_world
    >>> from zonoreach.sim.robots import Unicycle
    >>> f = make_filter("zonoreach", make_model(Unicycle(), "affine"), cubic_world())
    >>> f.first_step_hi.tolist(), f.n_brake, f.lookahead
    ([0.5, 0.5], 1, None)
    >>> make_filter("zonoreach", f.model, cubic_world(), "paper").first_step_hi.tolist()
    [0.1, 0.5]
    >>> make_filter("none", f.model, cubic_world()).input_hi.tolist()
    [0.5, 0.5]
    >>> make_filter("one-step", f.model, cubic_world()).lookahead
    1
    """
    if arm not in ARMS:
        raise ValueError(f"arm must be one of {ARMS}, got {arm!r}")
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    lo = np.array(scenario.input_lo, dtype=float)
    hi = np.array(scenario.input_hi, dtype=float)
    first_hi = hi.copy()
    if preset == "paper":
        first_hi[0] = min(FIRST_STEP_V_MAX, hi[0])
    if arm == "none":
        kw: dict[str, Any] = {"input_lo": lo, "input_hi": first_hi}
        kw.update(overrides)
        return Unfiltered(**kw)
    kw = {
        "input_lo": lo,
        "input_hi": hi,
        "first_step_hi": first_hi,
        "x0_halfwidth": SIM_X0_HALFWIDTH,
        "n_brake": 1,
        "time_budget": REPRODUCIBLE_TIME_BUDGET,
    }
    if arm == "one-step":
        kw.update(lookahead=1, n_brake=0)
    kw.update(overrides)
    return SafetyFilter(model, **kw)
