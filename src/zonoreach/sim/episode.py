"""Closed-loop episodes: planner, safety filter and black-box robot in a loop (paper Alg. 1).

One control step of `run_episode` at state ``x_k``:

1. ``obs = observe(world, x_k, lidar, horizon, input bounds, dt, k, rng)`` (pose, goal,
   lidar scan; `zonoreach.sim.lidar.observe`);
2. ``plan = planner.plan(obs)``: any object with ``plan(observation) -> (N, m) | None``
   (`zonoreach.llm` planners, or your own; this module never imports `zonoreach.llm`);
3. ``result = filter.step(x_k, plan, obstacles)``: a `zonoreach.adjust.SafetyFilter`, or
   `zonoreach.sim.arms.Unfiltered` for the baseline without a safety layer;
4. ``x_{k+1} = robot.step(x_k, result.u, rng)``.

The episode is judged with the world's exact geometry (`World.clearance` of the true
positions), never with the filter's sets, so a collision is recorded whether or not the
filter believed the plan safe. Clearance is judged at the sample times, as the reach tube
is (the paper's tube is a discrete-time object).

How an episode runs (step limit, start, sensor, obstacle source, what is recorded) is an
`EpisodeConfig`; what the arms of Table II put into the loop (robot, model, filter) is
`zonoreach.sim.arms`.

The examples of `zonoreach.sim` drive with two constant planners (the doctests get them
from ``src/conftest.py``):

    class Straight:  # straight ahead at 0.1 m/s
        def plan(self, obs):
            return np.tile([0.1, 0.0], (obs.horizon, 1))

    class Still:  # zero inputs: the robot stands still
        def plan(self, obs):
            return np.zeros((obs.horizon, 2))
"""

from __future__ import annotations

import dataclasses
import math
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
    as_rng,
    as_vector,
    readonly,
)
from zonoreach.observation import Observation
from zonoreach.sets import ConZonotope, Zonotope

# Compatibility: the arms lived here before zonoreach.sim.arms (not part of __all__).
from zonoreach.sim.arms import (  # noqa: F401
    ARMS,
    FIRST_STEP_V_MAX,
    MODEL_KINDS,
    PRESETS,
    REPRODUCIBLE_TIME_BUDGET,
    SIM_X0_HALFWIDTH,
    Unfiltered,
    UnfilteredResult,
    make_filter,
    make_model,
    make_robot,
)
from zonoreach.sim.latency import DelayedPlanner
from zonoreach.sim.lidar import Lidar, _observe_with, obstacles_from_lidar
from zonoreach.sim.robots import Robot
from zonoreach.sim.scenarios import Scenario
from zonoreach.sim.world import World

__all__ = [
    "EpisodeConfig",
    "EpisodeRecord",
    "TubeSnapshot",
    "run_episode",
]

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
    >>> from zonoreach.sim.arms import Unfiltered
    >>> world = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
    >>> cfg = EpisodeConfig(max_steps=5, x0=[0.0, 0.0, 1.0, 0.0], lidar=Lidar(5), horizon=3)
    >>> rec = run_episode(world, Unicycle(), Straight(), Unfiltered([0, -0.5], [0.1, 0.5]),
    ...                   cfg, rng=0)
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


# ---------------------------------------------------------------------- configuration
@dataclass(frozen=True, eq=False)
class EpisodeConfig:
    """How `run_episode` runs one episode: limits, start, sensor, obstacles, recording.

    Every ``None`` field is taken from the scenario given to `run_episode`; without a
    scenario (a bare `World`), ``max_steps``, ``x0``, ``lidar`` and ``horizon`` are required.
    The values are validated here (the message names the field; ``x0`` is stored as a
    read-only array and checked against the robot's state dimension when the episode
    starts). Configs compare by identity (``x0`` is an array).

    Attributes
    ----------
    max_steps : int, optional
        Step limit (default ``scenario.max_steps``).
    x0 : array_like, shape (n,), optional
        Initial state (default ``scenario.start``).
    lidar : Lidar, optional
        Sensor (default ``scenario.lidar``).
    horizon : int, optional
        Plan length asked from the planner (default ``scenario.horizon``).
    detection_distance : float, optional
        For ``obstacle_source="lidar"`` (default ``scenario.detection_distance``, or 1 m).
    obstacle_source : {"map", "lidar"}, default "map"
        What the filter is given: every obstacle of the world including the walls,
        inflated by the footprint (`World.inflated_obstacles`; the filter proves for itself
        which pairs it can skip), or the zonotopes `obstacles_from_lidar` builds from each
        scan within the detection distance, inflated by the footprint (an estimate, not a
        guarantee: it can miss thin, occluded or out-of-view obstacles).
    record_tubes_every : int, default 25
        Keep the position-plane tube of the first accepted plan at or after every this
        many steps (0 keeps none).
    keep_results : bool, default False
        Also keep every step's full filter result (tubes, reports; memory heavy).
    stuck_window : int, default 100
        Steps over which `EpisodeRecord.stuck` measures progress.
    stuck_progress : float, default 0.05
        Progress towards the goal (m) below which the episode counts as stuck.
    labels : (str, str, str), default ("", "", "")
        ``(scenario, arm, planner)`` labels for the record; an empty scenario label is
        replaced by ``scenario.name``.
    seed_label : int, optional
        Stored as `EpisodeRecord.seed`.
    planner_latency : int, default 0
        Planner latency in control steps: with L > 0 the planner is wrapped in
        `zonoreach.sim.latency.DelayedPlanner`, so the plan answering the observation of
        step s arrives at step s + L, the robot follows the newest arrived plan meanwhile,
        and the filter checks that plan re-based to the current step (shifted by its age).

    Raises
    ------
    TypeError, ValueError
        A field of the wrong type or range.

    Examples
    --------
    >>> cfg = EpisodeConfig(max_steps=50, obstacle_source="lidar")
    >>> cfg.max_steps, cfg.record_tubes_every, cfg.x0 is None
    (50, 25, True)
    >>> EpisodeConfig(obstacle_source="radar")
    Traceback (most recent call last):
    ValueError: obstacle_source must be 'map' or 'lidar', got 'radar'
    """

    max_steps: int | None = None
    x0: Any = None
    lidar: Lidar | None = None
    horizon: int | None = None
    detection_distance: float | None = None
    obstacle_source: ObstacleSource = "map"
    record_tubes_every: int = 25
    keep_results: bool = False
    stuck_window: int = 100
    stuck_progress: float = 0.05
    labels: tuple[str, str, str] = ("", "", "")
    seed_label: int | None = None
    planner_latency: int = 0

    def __post_init__(self) -> None:
        if self.obstacle_source not in ("map", "lidar"):
            raise ValueError(
                f"obstacle_source must be 'map' or 'lidar', got {self.obstacle_source!r}"
            )
        if self.lidar is not None and not isinstance(self.lidar, Lidar):
            raise TypeError(f"lidar must be a Lidar, got {type(self.lidar).__name__}")
        if not isinstance(self.keep_results, bool):
            raise TypeError(f"keep_results must be a bool, got {type(self.keep_results).__name__}")
        labels = self.labels
        if len(labels) != 3 or not all(isinstance(s, str) for s in labels):
            raise TypeError("labels must be three strings (scenario, arm, planner)")
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("labels", tuple(labels))
        if self.x0 is not None:
            set_("x0", readonly(as_vector(self.x0, "x0")))
        if self.max_steps is not None:
            set_("max_steps", as_positive_int(self.max_steps, "max_steps", minimum=0))
        if self.horizon is not None:
            set_("horizon", as_positive_int(self.horizon, "horizon"))
        if self.detection_distance is not None:
            d = as_nonnegative_float(self.detection_distance, "detection_distance")
            set_("detection_distance", d)
        every = as_positive_int(self.record_tubes_every, "record_tubes_every", minimum=0)
        set_("record_tubes_every", every)
        set_("stuck_window", as_positive_int(self.stuck_window, "stuck_window"))
        set_("stuck_progress", as_nonnegative_float(self.stuck_progress, "stuck_progress"))
        set_("planner_latency", as_positive_int(self.planner_latency, "planner_latency", minimum=0))


@dataclass(frozen=True)
class _Setup:
    """An `EpisodeConfig` with the scenario's defaults filled in, checked for one robot."""

    max_steps: int
    x0: FloatArray
    lidar: Lidar
    horizon: int
    detection_distance: float


def _resolve(cfg: EpisodeConfig, scenario: Scenario | None, robot: Robot) -> _Setup:
    """Return the settings of one episode: the config's, else the scenario's."""

    def pick(value: Any, attr: str, name: str) -> Any:
        if value is not None:
            return value
        if scenario is None:
            raise ValueError(f"{name} is required when no scenario is given")
        return getattr(scenario, attr)

    T_max = as_positive_int(pick(cfg.max_steps, "max_steps", "max_steps"), "max_steps", minimum=0)
    x = as_vector(pick(cfg.x0, "start", "x0"), "x0", robot.n_states).copy()
    sensor = pick(cfg.lidar, "lidar", "lidar")
    if not isinstance(sensor, Lidar):
        raise TypeError(f"lidar must be a Lidar, got {type(sensor).__name__}")
    N = as_positive_int(pick(cfg.horizon, "horizon", "horizon"), "horizon")
    d_det = cfg.detection_distance
    if d_det is None:
        d_det = scenario.detection_distance if scenario is not None else 1.0
    return _Setup(T_max, x, sensor, N, float(d_det))


def _check_parts(
    world: Any, robot: Any, planner: Any, filter: Any
) -> tuple[World, Scenario | None]:
    """Return (world, scenario or None) after checking the four parts of an episode."""
    if isinstance(world, Scenario):
        scenario: Scenario | None = world
        world = world.world
    elif isinstance(world, World):
        scenario = None
    else:
        raise TypeError(
            f"world must be a World or a Scenario, got {type(world).__name__} "
            "(the order is run_episode(world, robot, planner, filter, config))"
        )
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a zonoreach.sim Robot, got {type(robot).__name__}")
    if not callable(getattr(planner, "plan", None)):
        raise TypeError(
            f"planner must have a plan(observation) method, got {type(planner).__name__}"
        )
    if not (callable(getattr(filter, "step", None)) and callable(getattr(filter, "reset", None))):
        raise TypeError(f"filter must have step() and reset() methods, got {type(filter).__name__}")
    return world, scenario


# ---------------------------------------------------------------------- the loop
def _stuck(trajectory: FloatArray, goal: FloatArray, window: int, progress: float) -> bool:
    """Return whether the last ``window`` steps brought the robot less than ``progress``
    closer to the goal (False for episodes shorter than the window)."""
    if trajectory.shape[0] <= window:
        return False
    dist = np.hypot(*(trajectory[[-1 - window, -1], :2] - goal).T)
    return bool(dist[0] - dist[1] < progress)


def _ask(planner: Any, obs: Observation) -> tuple[Any, str | None, float]:
    """Return (plan or None, error or None, seconds) of one planner call; never raises."""
    t = time.perf_counter()
    error: str | None = None
    try:
        plan = planner.plan(obs)
    except Exception as exc:  # an unreliable planner must not stop the safety loop
        plan, error = None, f"planner raised {type(exc).__name__}: {exc}"
    elapsed = time.perf_counter() - t
    if plan is None and error is None:
        err = getattr(planner, "last_error", None)
        error = str(err) if err is not None else "planner returned None"
    return plan, error, elapsed


@dataclass
class _Log:
    """The per-step lists an episode fills, and where it stands (termination)."""

    world: World
    every: int
    keep_results: bool
    states: list[FloatArray] = field(default_factory=list)
    clear: list[float] = field(default_factory=list)
    inputs: list[FloatArray] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    f_times: list[float] = field(default_factory=list)
    p_times: list[float] = field(default_factory=list)
    p_errors: list[str | None] = field(default_factory=list)
    idx: list[int] = field(default_factory=list)
    ver: list[int] = field(default_factory=list)
    min_v: list[float] = field(default_factory=list)
    iters: list[int] = field(default_factory=list)
    reasons: list[str | None] = field(default_factory=list)
    tubes: list[TubeSnapshot] = field(default_factory=list)
    results: list[Any] = field(default_factory=list)
    failures: int = 0
    next_snapshot: int = 0
    termination: str = "max_steps"

    def visit(self, x: FloatArray) -> None:
        """Record the state x and end the episode at a collision or at the goal."""
        self.states.append(x.copy())
        c = float(self.world.clearance(x[:2]))
        self.clear.append(c)
        if c < 0.0:
            self.termination = "collision"
        elif bool(self.world.reached_goal(x[:2])):
            self.termination = "goal"

    def planned(self, plan: Any, error: str | None, seconds: float) -> None:
        """Record one planner call."""
        self.p_times.append(seconds)
        if plan is None:
            self.failures += 1
        self.p_errors.append(error)

    def filtered(self, k: int, res: StepResult, u: FloatArray, seconds: float) -> None:
        """Record filter step k: its result, the input applied and the time it took."""
        self.f_times.append(seconds)
        accepted = res.status in ("verified", "adjusted")
        if self.every and accepted and k >= self.next_snapshot and res.tube is not None:
            self.tubes.append(TubeSnapshot(k, tuple(res.tube.project((0, 1))), True))
            self.next_snapshot = k + self.every
        self.inputs.append(u.copy())
        self.statuses.append(str(res.status))
        self.idx.append(int(res.plan_index))
        self.ver.append(int(res.verified_step))
        self.min_v.append(float(res.min_v))
        self.iters.append(int(res.iterations))
        self.reasons.append(res.reason)
        if self.keep_results:
            self.results.append(res)

    def record(
        self, cfg: EpisodeConfig, scenario: Scenario | None, m: int, t_start: float
    ) -> EpisodeRecord:
        """Return the `EpisodeRecord` of what was logged (wall time since ``t_start``)."""
        traj = np.array(self.states)
        clearance = np.array(self.clear)
        goal = np.array(self.world.goal, dtype=float)
        reached = self.termination == "goal"
        labels = cfg.labels
        return EpisodeRecord(
            trajectory=readonly(traj),
            inputs=readonly(np.array(self.inputs).reshape(len(self.inputs), m)),
            statuses=tuple(self.statuses),
            clearance=readonly(clearance),
            goal=readonly(goal),
            goal_reached=reached,
            collided=bool(np.any(clearance < 0.0)),
            stuck=(not reached) and _stuck(traj, goal, cfg.stuck_window, cfg.stuck_progress),
            termination=self.termination,
            filter_times=readonly(np.array(self.f_times, dtype=float)),
            planner_times=readonly(np.array(self.p_times, dtype=float)),
            planner_failures=self.failures,
            planner_errors=tuple(self.p_errors),
            plan_index=_int_array(self.idx),
            verified_step=_int_array(self.ver),
            min_v=readonly(np.array(self.min_v, dtype=float)),
            iterations=_int_array(self.iters),
            reasons=tuple(self.reasons),
            tubes=tuple(self.tubes),
            results=tuple(self.results) if self.keep_results else None,
            scenario=labels[0] or (scenario.name if scenario is not None else ""),
            arm=labels[1],
            planner=labels[2],
            seed=cfg.seed_label,
            wall_time=time.perf_counter() - t_start,
        )


def run_episode(
    world: World | Scenario,
    robot: Robot,
    planner: Any,
    filter: StepFilter,
    config: EpisodeConfig | None = None,
    *,
    rng: np.random.Generator | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> EpisodeRecord:
    """Return the record of one closed-loop episode (paper Alg. 1).

    Each step: observation -> ``planner.plan`` -> ``filter.step`` -> ``robot.step`` (see the
    module docstring). The episode stops when the goal is reached, at the first collision
    (negative `World.clearance`), or after ``max_steps`` steps.

    Parameters
    ----------
    world : World or Scenario
        Obstacles, goal and footprint; also the ground truth for collisions. A `Scenario`
        gives its world and the defaults of the config's ``None`` fields.
    robot : Robot
        The black box being driven.
    planner : object
        Has ``plan(observation) -> array (N, m) | None``; ``last_error`` is read (if
        present) when it returns None. An exception from ``plan`` counts as a failure.
    filter : SafetyFilter or Unfiltered
        Has ``reset(x0)`` and ``step(x, plan, obstacles)``; it is reset first.
    config : EpisodeConfig, optional
        How the episode runs (default ``EpisodeConfig()``: everything from the scenario).
    rng : numpy Generator, int or None
        Source of the process noise and the lidar noise (None: fresh entropy).
    progress : callable, optional
        Called as ``progress(step, max_steps)`` after every step.
    **options
        Fields of `EpisodeConfig` that replace the config's, e.g. ``max_steps=200``.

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
    ``Straight`` drives straight ahead at 0.1 m/s (module docstring); unfiltered, it
    hits the box:

    >>> import numpy as np
    >>> from zonoreach.sim import Lidar, Obstacle, Unicycle, World
    >>> from zonoreach.sim.arms import Unfiltered
    >>> world = World([Obstacle.box([1.0, 0.0], [0.2, 0.5])], goal=[2.0, 0.0])
    >>> cfg = EpisodeConfig(max_steps=200, x0=[0.0, 0.0, 1.0, 0.0], lidar=Lidar(5), horizon=3)
    >>> rec = run_episode(world, Unicycle(), Straight(), Unfiltered([0, -0.5], [0.1, 0.5]),
    ...                   cfg, rng=0)
    >>> rec.collided, rec.termination, rec.trajectory.shape == (rec.n_steps + 1, 4)
    (True, 'collision', True)

    The same planner behind a `zonoreach.adjust.SafetyFilter` (model fitted to 400
    samples) stops short of the obstacle; ``max_steps=80`` replaces the config's limit:

    >>> from zonoreach.adjust import SafetyFilter
    >>> from zonoreach.datadriven import LipschitzReach
    >>> from zonoreach.sets import Zonotope
    >>> from zonoreach.sim import collect_data
    >>> robot = Unicycle()
    >>> model = LipschitzReach.fit(collect_data(robot, 400, rng=0),
    ...                            Zonotope.box(*robot.noise_box), invariant_dims=(0, 1))
    >>> safe = SafetyFilter(model, robot.input_lo, robot.input_hi,
    ...                     x0_halfwidth=(0.02, 0.02, 0.01, 0.01), time_budget=1.0)
    >>> rec = run_episode(world, robot, Straight(), safe, cfg, rng=0, max_steps=80)
    >>> rec.collided, rec.termination, bool(rec.min_clearance > 0)
    (False, 'max_steps', True)
    """
    t_episode = time.perf_counter()
    world, scenario = _check_parts(world, robot, planner, filter)
    cfg = EpisodeConfig() if config is None else config
    if not isinstance(cfg, EpisodeConfig):
        raise TypeError(f"config must be an EpisodeConfig, got {type(cfg).__name__}")
    if options:
        try:
            cfg = dataclasses.replace(cfg, **options)
        except TypeError as exc:
            raise TypeError(f"run_episode got an unknown option: {exc}") from None
    setup = _resolve(cfg, scenario, robot)
    gen = as_rng(rng)
    if cfg.planner_latency:  # the one place the planner is wrapped for latency
        planner = DelayedPlanner(planner, cfg.planner_latency, nominal=robot)

    map_obstacles: list[PlanObstacle] = list(world.inflated_obstacles())
    m = robot.n_inputs
    x = setup.x0
    filter.reset(x)
    log = _Log(world, cfg.record_tubes_every, cfg.keep_results)
    log.visit(x)
    k = 0
    while log.termination == "max_steps" and k < setup.max_steps:
        obs = _observe_with(world, x, setup.lidar, setup.horizon, robot, k, gen)
        plan, error, seconds = _ask(planner, obs)
        log.planned(plan, error, seconds)
        obstacles = map_obstacles
        if cfg.obstacle_source == "lidar":
            obstacles = _lidar_obstacles(obs, x, setup, world)
        t = time.perf_counter()
        res = filter.step(x, plan, obstacles)
        seconds = time.perf_counter() - t
        u = np.asarray(res.u, dtype=float)
        if u.shape != (m,):
            raise ValueError(f"filter returned an input of shape {u.shape}, expected ({m},)")
        log.filtered(k, res, u, seconds)
        x = robot.step(x, u, gen)
        log.visit(x)
        k += 1
        if progress is not None:
            progress(k, setup.max_steps)
    return log.record(cfg, scenario, m, t_episode)


def _lidar_obstacles(
    obs: Observation, x: FloatArray, setup: _Setup, world: World
) -> list[PlanObstacle]:
    """Return the footprint-inflated zonotopes `obstacles_from_lidar` builds from a scan."""
    return list(
        obstacles_from_lidar(
            obs.lidar_ranges,
            obs.lidar_angles,
            x,
            setup.detection_distance,
            max_range=setup.lidar.max_range,
            noise=setup.lidar.noise,
            footprint_radius=world.robot_radius,
            footprint_generators=world.footprint_generators,
        )
    )


def _int_array(values: Sequence[int]) -> NDArray[np.int64]:
    arr = np.array(values, dtype=np.int64)
    arr.setflags(write=False)
    return arr
