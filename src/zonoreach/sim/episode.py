"""Closed-loop episodes: planner, safety filter and black-box robot in a loop (paper Alg. 1).

One control step of `run_episode` at state ``x_k``:

1. ``obs = world.observation(x_k, lidar, horizon, input bounds, dt, k, rng)`` (pose, goal,
   lidar scan);
2. ``plan = planner.plan(obs)``: any object with ``plan(observation) -> (N, m) | None``
   (`zonoreach.llm` planners, or your own; this module never imports `zonoreach.llm`);
3. ``result = filter.step(x_k, plan, obstacles)``: a `zonoreach.adjust.SafetyFilter`, or
   `Unfiltered` for the baseline without a safety layer;
4. ``x_{k+1} = robot.step(x_k, result.u, rng)``.

The episode is judged with the world's exact geometry (`World.clearance` of the true
positions), never with the filter's sets, so a collision is recorded whether or not the
filter believed the plan safe. Clearance is judged at the sample times, as the reach tube
is (the paper's tube is a discrete-time object).

The three filter arms of Table II (`make_filter`):

* ``"none"``: `Unfiltered`, the planner's first input clipped to the input box, braking
  when the planner gives no usable plan;
* ``"one-step"``: `SafetyFilter` with ``lookahead=1, n_brake=0``: only the next set
  ``R_1`` is checked (like the paper's LLM-AISF comparison);
* ``"zonoreach"``: `SafetyFilter` on the whole tube plus one braking step (SPEC.md §4).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import (
    FloatArray,
    as_nonnegative_float,
    as_positive_int,
    as_vector,
    readonly,
)
from zonoreach.adjust.filter import SafetyFilter
from zonoreach.datadriven.local import ScheduledReach
from zonoreach.datadriven.reach import LipschitzReach, ReachModel
from zonoreach.observation import Observation
from zonoreach.sets import ConZonotope, Zonotope
from zonoreach.sim.data import collect_data
from zonoreach.sim.latency import DelayedPlanner
from zonoreach.sim.lidar import Lidar, obstacles_from_lidar
from zonoreach.sim.robots import KinematicBicycle, Robot, Unicycle
from zonoreach.sim.scenarios import Scenario
from zonoreach.sim.world import World

__all__ = [
    "ARMS",
    "MODEL_KINDS",
    "PRESETS",
    "SIM_X0_HALFWIDTH",
    "EpisodeRecord",
    "TubeSnapshot",
    "Unfiltered",
    "UnfilteredResult",
    "make_filter",
    "make_model",
    "make_robot",
    "run_episode",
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

ObstacleSource = Literal["map", "lidar"]
PlanObstacle = Zonotope | ConZonotope


# ---------------------------------------------------------------------- protocols
class StepResult(Protocol):
    """What `run_episode` reads from a filter step (`FilterResult`, `UnfilteredResult`)."""

    @property
    def status(self) -> str: ...

    @property
    def u(self) -> FloatArray: ...

    @property
    def plan(self) -> FloatArray: ...

    @property
    def plan_index(self) -> int: ...

    @property
    def verified_step(self) -> int: ...

    @property
    def tube(self) -> Any: ...

    @property
    def min_v(self) -> float: ...

    @property
    def iterations(self) -> int: ...

    @property
    def reason(self) -> str | None: ...


class StepFilter(Protocol):
    """A safety layer: ``reset`` at the start of an episode, then one ``step`` per sample."""

    def reset(self, x0: Any = None) -> None: ...

    def step(self, x: Any, plan: Any, obstacles: Any) -> StepResult: ...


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
    from zonoreach.datadriven.lifted import BICYCLE_FEATURES, UNICYCLE_FEATURES

    return BICYCLE_FEATURES if isinstance(robot, KinematicBicycle) else UNICYCLE_FEATURES


def make_model(robot: Robot, kind: str = "auto", samples: int = 600, seed: int = 0) -> ReachModel:
    """Return a reach model fitted to ``samples`` offline transitions of ``robot``.

    The data come from `collect_data` (random admissible inputs, headings spread over the
    circle, noisy; every trajectory starts from a heading vector of norm 0.97 or 1.03, so
    the data show the robot re-normalising it, which the lifted model's ``unit_dims``
    needs); the noise zonotope is ``W = Zonotope.box(*robot.noise_box)``; positions are
    translation invariant (``invariant_dims=(0, 1)``, SPEC.md §3b), tested at fit time.
    Models are cached per thread for each (robot, kind, samples, seed), so repeated
    episodes reuse one fit.

    Parameters
    ----------
    robot : Robot
        The black box to record.
    kind : {"auto", "affine", "lifted", "scheduled"}
        ``"affine"``: `zonoreach.datadriven.LipschitzReach` (paper Alg. 2).
        ``"lifted"``: `zonoreach.datadriven.lifted.LiftedReach` (monomial features, much
        tighter tubes for these bilinear robots). ``"scheduled"``:
        `zonoreach.datadriven.ScheduledReach` (affine fits per heading window: the
        fastest filter steps, wider tubes than lifted). ``"auto"``: lifted when
        available, else affine.
    samples : int, default 600
        Offline transitions (the paper's 600).
    seed : int, default 0
        Seed of the data collection.

    Returns
    -------
    ReachModel
        An object with ``reach(R0, plan)``, ``n_states`` and ``n_inputs``.

    Raises
    ------
    TypeError
        ``robot`` is not a `Robot` or ``seed`` not an int.
    ValueError
        Unknown ``kind`` or too few ``samples``.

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
        try:
            _lifted_features(robot)
            kind = "lifted"
        except ImportError:
            kind = "affine"
    cache: dict[tuple[Any, ...], ReachModel] | None = getattr(_MODELS, "cache", None)
    if cache is None:
        cache = {}
        _MODELS.cache = cache
    key = (type(robot).__name__, repr(robot), kind, n_samples, int(seed))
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
        from zonoreach.datadriven.lifted import LiftedReach

        model = LiftedReach.fit(
            data, W, features=_lifted_features(robot), invariant_dims=(0, 1), unit_dims=(2, 3)
        )
    elif kind == "scheduled":
        model = ScheduledReach.fit(data, W)
    else:
        model = LipschitzReach.fit(data, W, invariant_dims=(0, 1))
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


# ---------------------------------------------------------------------- records
@dataclass(frozen=True, eq=False)
class TubeSnapshot:
    """The reach tube a filter checked at one step, projected to the position plane.

    Attributes
    ----------
    step : int
        Control step.
    sets : tuple of Zonotope
        ``R_0 .. R_K`` in the position plane (2-D).
    accepted : bool
        Whether the plan of this tube was accepted (status verified or adjusted).

    Examples
    --------
    `run_episode` fills ``EpisodeRecord.tubes`` with these; one built by hand from two
    position-plane boxes (m):

    >>> from zonoreach.sets import Zonotope
    >>> snap = TubeSnapshot(3, (Zonotope.box([0.0, 0.0], [0.01, 0.01]),
    ...                         Zonotope.box([0.01, 0.0], [0.02, 0.02])), True)
    >>> snap.step, len(snap.sets), snap.sets[1].dim, snap.accepted
    (3, 2, 2, True)
    """

    step: int
    sets: tuple[Zonotope, ...]
    accepted: bool


@dataclass(frozen=True, eq=False)
class EpisodeRecord:
    """Everything one closed-loop episode did, judged with the exact world geometry.

    T is the number of steps taken; per-step arrays have length T and row ``k`` describes
    the step from ``trajectory[k]`` to ``trajectory[k + 1]``.

    Attributes
    ----------
    trajectory : ndarray, shape (T + 1, n)
        True states ``x_0 .. x_T``.
    inputs : ndarray, shape (T, m)
        Inputs applied.
    statuses : tuple of str, length T
        Filter status per step (``"verified"``, ``"adjusted"``, ``"backup"``; the
        unfiltered arm reports ``"unchecked"`` or ``"brake"``).
    clearance : ndarray, shape (T + 1,)
        `World.clearance` of each true position (m); negative means a collision.
    goal : ndarray, shape (2,)
        Goal position (m).
    goal_reached : bool
        Whether the episode ended inside the goal disk.
    collided : bool
        Whether any clearance is negative (the episode stops at the first one).
    stuck : bool
        The goal was not reached, at least ``stuck_window`` steps were taken, and the
        distance to the goal shrank by less than ``stuck_progress`` over the last
        ``stuck_window`` steps (a flag only: episodes stop only at the goal, at a collision
        or after ``max_steps``).
    termination : {"goal", "collision", "max_steps"}
    filter_times, planner_times : ndarray, shape (T,)
        Wall time of each ``filter.step`` / ``planner.plan`` call (s).
    planner_failures : int
        Steps where the planner returned None (or raised).
    planner_errors : tuple of (str or None), length T
        The planner's ``last_error`` (or the exception) on failed steps.
    plan_index, verified_step : ndarray of int, shape (T,)
        Where each applied input came from: row ``plan_index`` of the plan verified at
        filter step ``verified_step`` (-1: the initial braking plan, or unfiltered).
    min_v : ndarray, shape (T,)
        Smallest ``v*`` the filter computed each step (``nan`` if nothing was checked).
    iterations : ndarray of int, shape (T,)
        Adjustment iterations per step.
    reasons : tuple of (str or None), length T
        Why a step fell back to the backup plan (or braked).
    tubes : tuple of TubeSnapshot
        A few accepted tubes (every ``record_tubes_every`` steps) for plotting.
    results : tuple or None
        The filter's full per-step results (`FilterResult`) if ``keep_results``.
    scenario, arm, planner : str
        Labels (may be empty).
    seed : int or None
        Label of the random seed the episode was run with (informational).
    wall_time : float
        Wall time of the whole episode (s).

    Examples
    --------
    Five steps of an unfiltered straight drive at 0.1 m/s (``dt`` = 0.1 s) towards an
    obstacle 0.8 m away:

    >>> import numpy as np
    >>> from zonoreach.sim import Lidar, Obstacle, Unicycle, World
    >>> class Straight:
    ...     def plan(self, obs):
    ...         return np.tile([0.1, 0.0], (obs.horizon, 1))
    >>> world = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
    >>> rec = run_episode(Unicycle(), world, Straight(), Unfiltered([0, -0.5], [0.1, 0.5]),
    ...                   5, 0, x0=[0.0, 0.0, 1.0, 0.0], lidar=Lidar(5), horizon=3)
    >>> rec.n_steps, rec.termination, rec.status_counts, rec.collided
    (5, 'max_steps', {'unchecked': 5}, False)
    >>> rec.trajectory.shape, rec.inputs.shape, round(rec.path_length, 3)
    ((6, 4), (5, 2), 0.05)
    >>> round(float(rec.clearance[0]), 3)   # 0.8 m to the face minus the 0.105 m footprint
    0.695
    """

    trajectory: FloatArray
    inputs: FloatArray
    statuses: tuple[str, ...]
    clearance: FloatArray
    goal: FloatArray
    goal_reached: bool
    collided: bool
    stuck: bool
    termination: str
    filter_times: FloatArray
    planner_times: FloatArray
    planner_failures: int
    planner_errors: tuple[str | None, ...]
    plan_index: NDArray[np.int64]
    verified_step: NDArray[np.int64]
    min_v: FloatArray
    iterations: NDArray[np.int64]
    reasons: tuple[str | None, ...]
    tubes: tuple[TubeSnapshot, ...] = ()
    results: tuple[Any, ...] | None = None
    scenario: str = ""
    arm: str = ""
    planner: str = ""
    seed: int | None = None
    wall_time: float = 0.0

    @property
    def n_steps(self) -> int:
        """Return the number of steps T taken."""
        return int(self.inputs.shape[0])

    @property
    def min_clearance(self) -> float:
        """Return the smallest clearance over the trajectory (m)."""
        return float(self.clearance.min())

    @property
    def collision_step(self) -> int | None:
        """Return the first trajectory index with negative clearance, or None."""
        bad = np.flatnonzero(self.clearance < 0.0)
        return int(bad[0]) if bad.size else None

    @property
    def status_counts(self) -> dict[str, int]:
        """Return how many steps had each status, e.g. ``{"verified": 40, "backup": 2}``."""
        out: dict[str, int] = {}
        for s in self.statuses:
            out[s] = out.get(s, 0) + 1
        return out

    @property
    def mean_filter_time(self) -> float:
        """Return the mean filter time per step (s); ``nan`` without steps."""
        return float(self.filter_times.mean()) if self.filter_times.size else math.nan

    @property
    def p99_filter_time(self) -> float:
        """Return the 99th percentile of the filter time per step (s); ``nan`` without steps."""
        return float(np.percentile(self.filter_times, 99)) if self.filter_times.size else math.nan

    @property
    def path_length(self) -> float:
        """Return the length of the position polyline (m)."""
        d = np.diff(self.trajectory[:, :2], axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum())

    @property
    def final_goal_distance(self) -> float:
        """Return the distance from the last position to the goal (m)."""
        return float(np.hypot(*(self.trajectory[-1, :2] - self.goal)))


# ---------------------------------------------------------------------- the loop
def _check_rng(rng: Any) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, bool)):
        return np.random.default_rng(rng)
    raise TypeError(f"rng must be a numpy Generator, an int seed or None, got {type(rng).__name__}")


def _stuck(trajectory: FloatArray, goal: FloatArray, window: int, progress: float) -> bool:
    """Return whether the last ``window`` steps brought the robot less than ``progress``
    closer to the goal (False for episodes shorter than the window)."""
    if trajectory.shape[0] <= window:
        return False
    dist = np.hypot(*(trajectory[[-1 - window, -1], :2] - goal).T)
    return bool(dist[0] - dist[1] < progress)


def run_episode(
    robot: Robot,
    world: World,
    planner: Any,
    filter: StepFilter,
    max_steps: int | None = None,
    rng: np.random.Generator | int | None = None,
    *,
    scenario: Scenario | None = None,
    obstacle_source: ObstacleSource = "map",
    record_tubes_every: int = 25,
    x0: Any = None,
    lidar: Lidar | None = None,
    horizon: int | None = None,
    detection_distance: float | None = None,
    keep_results: bool = False,
    stuck_window: int = 100,
    stuck_progress: float = 0.05,
    labels: tuple[str, str, str] = ("", "", ""),
    seed_label: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    planner_latency: int = 0,
) -> EpisodeRecord:
    """Return the record of one closed-loop episode (paper Alg. 1).

    Each step: observation -> ``planner.plan`` -> ``filter.step`` -> ``robot.step`` (see the
    module docstring). The episode stops when the goal is reached, at the first collision
    (negative `World.clearance`), or after ``max_steps`` steps.

    Obstacles given to the filter: with ``obstacle_source="map"``, every obstacle of the
    world including the walls, inflated by the footprint (`World.inflated_obstacles`); the
    filter proves for itself which pairs it can skip, nothing is dropped by distance. With
    ``"lidar"``, the zonotopes `obstacles_from_lidar` builds from each scan within the
    detection distance, inflated by the footprint: an estimate, not a guarantee (it can
    miss thin, occluded or out-of-view obstacles).

    Parameters
    ----------
    robot : Robot
        The black box being driven.
    world : World
        Obstacles, goal and footprint; also the ground truth for collisions.
    planner : object
        Has ``plan(observation) -> array (N, m) | None``; ``last_error`` is read (if
        present) when it returns None. An exception from ``plan`` counts as a failure.
    filter : SafetyFilter or Unfiltered
        Has ``reset(x0)`` and ``step(x, plan, obstacles)``; it is reset first.
    max_steps : int, optional
        Step limit; default ``scenario.max_steps``.
    rng : numpy Generator, int or None
        Source of the process noise and the lidar noise.
    scenario : Scenario, optional
        Supplies the defaults of ``max_steps``, ``x0``, ``lidar``, ``horizon`` and
        ``detection_distance``, and the scenario label.
    obstacle_source : {"map", "lidar"}
    record_tubes_every : int, default 25
        Keep the position-plane tube of the first accepted plan at or after every this
        many steps (0 keeps none).
    x0 : array_like, shape (n,), optional
        Initial state (default ``scenario.start``).
    lidar : Lidar, optional
        Sensor (default ``scenario.lidar``).
    horizon : int, optional
        Plan length asked from the planner (default ``scenario.horizon``).
    detection_distance : float, optional
        For ``obstacle_source="lidar"`` (default ``scenario.detection_distance`` or 1 m).
    keep_results : bool, default False
        Also keep every step's full filter result (tubes, reports; memory heavy).
    stuck_window : int, default 100
        Steps over which `EpisodeRecord.stuck` measures progress.
    stuck_progress : float, default 0.05
        Progress towards the goal (m) below which the episode counts as stuck.
    labels : (str, str, str)
        ``(scenario, arm, planner)`` labels for the record; an empty scenario label is
        replaced by ``scenario.name``.
    seed_label : int, optional
        Stored as `EpisodeRecord.seed`.
    progress : callable, optional
        Called as ``progress(step, max_steps)`` after every step.
    planner_latency : int, default 0
        Planner latency in control steps: with L > 0 the planner is wrapped in
        `zonoreach.sim.latency.DelayedPlanner`, so the plan answering the observation of
        step s arrives at step s + L, the robot follows the newest arrived plan meanwhile,
        and the filter checks that plan re-based to the current step (shifted by its age).

    Returns
    -------
    EpisodeRecord

    Raises
    ------
    TypeError, ValueError
        Bad arguments (the message names them), e.g. missing ``x0``/``lidar``/``horizon``
        without a scenario, or a planner without ``plan``.

    Examples
    --------
    >>> import numpy as np
    >>> from zonoreach.sim import Lidar, Obstacle, Unicycle, World
    >>> class Straight:
    ...     def plan(self, obs):
    ...         return np.tile([0.1, 0.0], (obs.horizon, 1))
    >>> world = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
    >>> rec = run_episode(Unicycle(), world, Straight(), Unfiltered([0, -0.5], [0.1, 0.5]),
    ...                   200, 0, x0=[0.0, 0.0, 1.0, 0.0], lidar=Lidar(5), horizon=3)
    >>> rec.collided, rec.termination, rec.trajectory.shape == (rec.n_steps + 1, 4)
    (True, 'collision', True)

    The same planner behind a `zonoreach.adjust.SafetyFilter` (model fitted to 120
    samples) stops short of the obstacle:

    >>> from zonoreach.adjust import SafetyFilter
    >>> from zonoreach.datadriven import LipschitzReach
    >>> from zonoreach.sets import Zonotope
    >>> from zonoreach.sim import collect_data
    >>> robot = Unicycle()
    >>> model = LipschitzReach.fit(collect_data(robot, 120, rng=0),
    ...                            Zonotope.box(*robot.noise_box), invariant_dims=(0, 1))
    >>> safe = SafetyFilter(model, robot.input_lo, robot.input_hi,
    ...                     x0_halfwidth=(0.02, 0.02, 0.01, 0.01), time_budget=1.0)
    >>> rec = run_episode(robot, world, Straight(), safe, 80, 0,
    ...                   x0=[0.0, 0.0, 1.0, 0.0], lidar=Lidar(5), horizon=3)
    >>> rec.collided, rec.termination, bool(rec.min_clearance > 0)
    (False, 'max_steps', True)
    """
    t_episode = time.perf_counter()
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a zonoreach.sim Robot, got {type(robot).__name__}")
    if not isinstance(world, World):
        raise TypeError(f"world must be a World, got {type(world).__name__}")
    if not callable(getattr(planner, "plan", None)):
        raise TypeError(
            f"planner must have a plan(observation) method, got {type(planner).__name__}"
        )
    if not (callable(getattr(filter, "step", None)) and callable(getattr(filter, "reset", None))):
        raise TypeError(f"filter must have step() and reset() methods, got {type(filter).__name__}")
    if scenario is not None and not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario or None, got {type(scenario).__name__}")
    if obstacle_source not in ("map", "lidar"):
        raise ValueError(f"obstacle_source must be 'map' or 'lidar', got {obstacle_source!r}")

    def _default(value: Any, attr: str, name: str) -> Any:
        if value is not None:
            return value
        if scenario is None:
            raise ValueError(f"{name} is required when no scenario is given")
        return getattr(scenario, attr)

    T_max = as_positive_int(_default(max_steps, "max_steps", "max_steps"), "max_steps", minimum=0)
    x = as_vector(_default(x0, "start", "x0"), "x0", robot.n_states).copy()
    sensor = _default(lidar, "lidar", "lidar")
    if not isinstance(sensor, Lidar):
        raise TypeError(f"lidar must be a Lidar, got {type(sensor).__name__}")
    N = as_positive_int(_default(horizon, "horizon", "horizon"), "horizon")
    if detection_distance is None:
        d_det = scenario.detection_distance if scenario is not None else 1.0
    else:
        d_det = as_nonnegative_float(detection_distance, "detection_distance")
    every = as_positive_int(record_tubes_every, "record_tubes_every", minimum=0)
    window = as_positive_int(stuck_window, "stuck_window")
    min_progress = as_nonnegative_float(stuck_progress, "stuck_progress")
    if not isinstance(keep_results, bool):
        raise TypeError(f"keep_results must be a bool, got {type(keep_results).__name__}")
    if len(labels) != 3 or not all(isinstance(s, str) for s in labels):
        raise TypeError("labels must be three strings (scenario, arm, planner)")
    gen = _check_rng(rng)
    latency = as_positive_int(planner_latency, "planner_latency", minimum=0)
    if latency:
        planner = DelayedPlanner(planner, latency, nominal=robot)

    map_obstacles: list[PlanObstacle] = list(world.inflated_obstacles())
    lo, hi = robot.input_lo, robot.input_hi
    m = robot.n_inputs
    filter.reset(x)

    states = [x.copy()]
    clear = [float(world.clearance(x[:2]))]
    inputs: list[FloatArray] = []
    statuses: list[str] = []
    f_times: list[float] = []
    p_times: list[float] = []
    p_errors: list[str | None] = []
    idx: list[int] = []
    ver: list[int] = []
    min_v: list[float] = []
    iters: list[int] = []
    reasons: list[str | None] = []
    tubes: list[TubeSnapshot] = []
    results: list[Any] = []
    failures = 0
    next_snapshot = 0
    termination = "collision" if clear[0] < 0.0 else "max_steps"
    reached = bool(world.reached_goal(x[:2]))
    if reached and termination != "collision":
        termination = "goal"

    k = 0
    while termination == "max_steps" and k < T_max:
        obs: Observation = world.observation(
            x, sensor, N, lo, hi, dt=robot.dt, step=k, rng=gen, input_names=robot.input_names
        )
        t = time.perf_counter()
        error: str | None = None
        try:
            plan = planner.plan(obs)
        except Exception as exc:  # an unreliable planner must not stop the safety loop
            plan, error = None, f"planner raised {type(exc).__name__}: {exc}"
        p_times.append(time.perf_counter() - t)
        if plan is None:
            failures += 1
            if error is None:
                err = getattr(planner, "last_error", None)
                error = str(err) if err is not None else "planner returned None"
        p_errors.append(error)

        if obstacle_source == "map":
            obstacles: list[PlanObstacle] = map_obstacles
        else:
            obstacles = list(
                obstacles_from_lidar(
                    obs.lidar_ranges,
                    obs.lidar_angles,
                    x,
                    d_det,
                    max_range=sensor.max_range,
                    noise=sensor.noise,
                    footprint_radius=world.robot_radius,
                    footprint_generators=world.footprint_generators,
                )
            )
        t = time.perf_counter()
        res = filter.step(x, plan, obstacles)
        f_times.append(time.perf_counter() - t)

        u = np.asarray(res.u, dtype=float)
        if u.shape != (m,):
            raise ValueError(f"filter returned an input of shape {u.shape}, expected ({m},)")
        accepted = res.status in ("verified", "adjusted")
        if every and accepted and k >= next_snapshot and res.tube is not None:
            tubes.append(TubeSnapshot(k, tuple(res.tube.project((0, 1))), True))
            next_snapshot = k + every
        x = robot.step(x, u, gen)

        inputs.append(u.copy())
        statuses.append(str(res.status))
        idx.append(int(res.plan_index))
        ver.append(int(res.verified_step))
        min_v.append(float(res.min_v))
        iters.append(int(res.iterations))
        reasons.append(res.reason)
        if keep_results:
            results.append(res)
        states.append(x.copy())
        c = float(world.clearance(x[:2]))
        clear.append(c)
        k += 1
        if c < 0.0:
            termination = "collision"
        elif bool(world.reached_goal(x[:2])):
            termination = "goal"
        if progress is not None:
            progress(k, T_max)

    traj = np.array(states)
    clearance = np.array(clear)
    goal = np.array(world.goal, dtype=float)
    reached = termination == "goal"
    return EpisodeRecord(
        trajectory=readonly(traj),
        inputs=readonly(np.array(inputs).reshape(len(inputs), m)),
        statuses=tuple(statuses),
        clearance=readonly(clearance),
        goal=readonly(goal),
        goal_reached=reached,
        collided=bool(np.any(clearance < 0.0)),
        stuck=(not reached) and _stuck(traj, goal, window, min_progress),
        termination=termination,
        filter_times=readonly(np.array(f_times, dtype=float)),
        planner_times=readonly(np.array(p_times, dtype=float)),
        planner_failures=failures,
        planner_errors=tuple(p_errors),
        plan_index=_int_array(idx),
        verified_step=_int_array(ver),
        min_v=readonly(np.array(min_v, dtype=float)),
        iterations=_int_array(iters),
        reasons=tuple(reasons),
        tubes=tuple(tubes),
        results=tuple(results) if keep_results else None,
        scenario=labels[0] or (scenario.name if scenario is not None else ""),
        arm=labels[1],
        planner=labels[2],
        seed=seed_label,
        wall_time=time.perf_counter() - t_episode,
    )


def _int_array(values: Sequence[int]) -> NDArray[np.int64]:
    arr = np.array(values, dtype=np.int64)
    arr.setflags(write=False)
    return arr
