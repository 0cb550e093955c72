"""Planner latency: plans that arrive some control steps after the observation they answer.

A real LLM takes seconds per reply (4.4-4.7 s for a 135M model on two CPU cores; the
paper's GPT-4o loop ran at <= 1.5 Hz) while the control loop runs at ``1 / dt`` = 10 Hz.
The robot must not wait: it keeps following its verified plan while the planner thinks,
and when a plan arrives it is *re-based*: a plan made from the observation of step ``s``
and used at step ``t`` is shifted by ``k = t - s`` (its first ``k`` inputs belong to the
past). The safety filter then checks the re-based plan like any other; it never knows
about latency.

Two wrappers, both planners themselves (``plan(observation) -> (N, m) | None``):

- `DelayedPlanner` models a latency of exactly ``latency_steps`` control steps,
  deterministically (the inner planner is called synchronously, its plan is held back):
  what `run_episode` uses with ``planner_latency=L``, so that Table II can compare
  latencies of 0, 5 and 15 steps reproducibly. ``latency_steps=0`` is exactly the
  synchronous loop.
- `BackgroundPlanner` runs a real (slow) planner in one background thread, one request at
  a time; each call returns at once with the newest plan, re-based by the steps elapsed
  since its observation. With ``realtime=True`` each call first waits for the step's wall
  clock time (``step * dt``), so a simulated episode runs at the robot's real rate and an
  LLM's latency in seconds becomes a latency in steps.

Both ask the inner planner for ``horizon + extra_horizon`` inputs (default ``2 L - 1``
for a latency L: a plan is followed from age L until the next arrives at age 2 L), so
that a plan still holds ``horizon`` inputs once it is re-based, and both return at most
``horizon`` rows. This module never imports `zonoreach.llm`.

**Latency compensation** (``nominal=``). A plan made for the pose of step ``s`` and
followed from step ``s + L`` steers from where the robot *was*: its first L inputs are
dropped, and the rest turns and speeds up for a pose the robot has long left, so the
filter brakes or adjusts it and the planner then reacts to that (measured on the
HeuristicPlanner behind the zonoreach filter at L = 15: 33-47 % of the steps frozen, mean
speed 51-62 % of the synchronous loop's, goals 0-33 %, 3 seeds per scenario). Given a
nominal model of the robot (anything with ``rollout(x0, inputs) -> (k + 1, n)`` states,
e.g. a `zonoreach.sim.Robot` without noise), the wrappers instead ask the planner about
the *predicted* observation of step ``s + L`` (`predict_observation`): the state reached
by following the plan the robot is on, and the same scan re-expressed in that pose's
frame. Its plan starts at step ``s + L``, exactly when it arrives, so nothing of it is
dropped. A wrong prediction costs progress only: the filter checks every plan from the
true state, and it never knows about latency (its guarantee does not depend on it).
"""

from __future__ import annotations

import dataclasses
import math
import queue
import threading
import time
import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import as_positive_int
from zonoreach.observation import Observation

__all__ = ["BackgroundPlanner", "DelayedPlanner", "predict_observation", "rebase_plan"]


def rebase_plan(plan: Any, age: int, horizon: int) -> NDArray[np.float64] | None:
    """Return ``plan`` made ``age`` steps ago as seen now: rows ``age .. age + horizon - 1``.

    Parameters
    ----------
    plan : array_like, shape (M, m)
        Inputs from the step the plan was made, first row first.
    age : int
        Steps elapsed since (>= 0).
    horizon : int
        Most rows to return (>= 1).

    Returns
    -------
    ndarray, shape (min(M - age, horizon), m), or None
        A copy; None when the plan is used up (``age >= M``).

    Raises
    ------
    ValueError
        If ``plan`` is not 2-D, ``age < 0`` or ``horizon < 1``.

    Examples
    --------
    >>> p = [[0.1, 0.0], [0.2, 0.0], [0.3, 0.0], [0.4, 0.0]]
    >>> rebase_plan(p, 1, 2)
    array([[0.2, 0. ],
           [0.3, 0. ]])
    >>> rebase_plan(p, 3, 2), rebase_plan(p, 4, 2)
    (array([[0.4, 0. ]]), None)
    """
    P = np.asarray(plan, dtype=float)
    if P.ndim != 2:
        raise ValueError(f"plan must have shape (M, m), got {P.shape}")
    k = as_positive_int(age, "age", minimum=0)
    n = as_positive_int(horizon, "horizon")
    if k >= P.shape[0]:
        return None
    return P[k : k + n].copy()


def predict_observation(observation: Observation, state: Any, step: int) -> Observation:
    """Return ``observation`` as it would look from ``state`` at ``step``.

    The pose becomes ``state``; every lidar hit keeps its world position and is
    re-expressed in the new pose's frame (range and bearing from there); a beam without a
    hit keeps its world direction and the maximum range. The beams are sorted by angle
    (wrapped to ``(-pi, pi]``); a hit farther than the maximum range from the new pose
    reads as no hit. Goal, bounds, horizon, ``dt`` and input names are unchanged. This is
    what a planner is asked about when its plan will only arrive at ``step``: the world
    as the robot will see it then, as far as the scan of today tells (an approximation:
    what the new pose would newly see, or no longer see, is not known).

    Parameters
    ----------
    observation : Observation
        The observation the prediction starts from.
    state : array_like, shape (n,)
        Predicted state ``[px, py, cos psi, sin psi]`` (m, m, -, -).
    step : int
        Control step the prediction is for (>= 0).

    Returns
    -------
    Observation

    Raises
    ------
    TypeError
        ``observation`` is not an `Observation`.
    ValueError
        ``state`` has the wrong shape or is not finite, or ``step < 0``.

    Examples
    --------
    A wall 1 m ahead, seen from 0.4 m further on: 0.6 m ahead.

    >>> obs = Observation(state=np.array([0.0, 0, 1, 0]), goal=np.array([2.0, 0]),
    ...     goal_radius=0.1, lidar_ranges=np.array([3.5, 1.0, 3.5]),
    ...     lidar_angles=np.array([-0.5, 0.0, 0.5]), lidar_max_range=3.5, horizon=2,
    ...     input_lo=np.zeros(2), input_hi=np.ones(2))
    >>> p = predict_observation(obs, [0.4, 0.0, 1.0, 0.0], 15)
    >>> p.step, p.lidar_ranges.round(3).tolist(), p.lidar_angles.round(3).tolist()
    (15, [3.5, 0.6, 3.5], [-0.5, 0.0, 0.5])
    """
    if not isinstance(observation, Observation):
        raise TypeError(f"observation must be an Observation, got {type(observation).__name__}")
    x_now = np.asarray(observation.state, dtype=float)
    try:
        x_new = np.asarray(state, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("state must be a numeric array") from None
    if x_new.shape != x_now.shape or x_new.size < 4 or not np.all(np.isfinite(x_new)):
        raise ValueError(f"state must be a finite array of shape {x_now.shape}, got {x_new.shape}")
    k = as_positive_int(step, "step", minimum=0)
    ranges = np.asarray(observation.lidar_ranges, dtype=float)
    angles = np.asarray(observation.lidar_angles, dtype=float)
    r_max = float(observation.lidar_max_range)
    th_now = math.atan2(x_now[3], x_now[2])
    th_new = math.atan2(x_new[3], x_new[2])
    world = th_now + angles
    hit = ranges < r_max
    pts = x_now[:2] + ranges[hit, None] * np.column_stack([np.cos(world[hit]), np.sin(world[hit])])
    d = pts - x_new[:2]
    new_ranges = np.full(ranges.shape, r_max)
    new_ranges[hit] = np.minimum(np.hypot(d[:, 0], d[:, 1]), r_max)
    new_angles = world - th_new
    new_angles[hit] = np.arctan2(d[:, 1], d[:, 0]) - th_new
    new_angles = np.arctan2(np.sin(new_angles), np.cos(new_angles))
    order = np.argsort(new_angles, kind="stable")
    return dataclasses.replace(
        observation,
        state=x_new.copy(),
        lidar_ranges=new_ranges[order],
        lidar_angles=new_angles[order],
        step=k,
    )


class _Rebasing:
    """The newest plan, the step it starts at, and the counters of both wrappers.

    A plan's *origin* is the step its first row is meant for: the step of the observation
    it answers, or, with a ``nominal`` model, the step of the predicted observation.
    """

    last_error: str | None
    last_reply: str | None

    def __init__(self, planner: Any, extra_horizon: int, nominal: Any = None) -> None:
        if not callable(getattr(planner, "plan", None)):
            raise TypeError(
                f"planner must have a plan(observation) method, got {type(planner).__name__}"
            )
        if nominal is not None and not callable(getattr(nominal, "rollout", None)):
            raise TypeError(
                "nominal must be None or have a rollout(x0, inputs) method, "
                f"got {type(nominal).__name__}"
            )
        self.planner = planner
        self.nominal = nominal
        self.extra_horizon = as_positive_int(extra_horizon, "extra_horizon", minimum=0)
        self._reset_state()

    def _reset_state(self) -> None:
        self.last_error = None
        self.last_reply = None
        self.newest: NDArray[np.float64] | None = None
        self.newest_step: int | None = None
        self.last_step: int | None = None
        #: Answered plans whose origin is still in the future, (plan, origin), by origin.
        self._queued: list[tuple[NDArray[np.float64], int]] = []
        #: Age (steps) of the plan returned by each call (-1: no plan).
        self.ages: list[int] = []
        #: Inner-planner calls made, and how many of the answered ones gave no plan.
        self.requests = 0
        self.failures = 0
        self._inner_error: str | None = None

    def _expected_inputs(self, step: int, count: int, m: int) -> NDArray[np.float64]:
        """Return the inputs the robot is expected to apply at ``step .. step + count - 1``.

        The rows of the plan it follows at each of those steps (a queued plan from its
        origin on, the newest before), zeros where there is none (the backup brakes).
        """
        out = np.zeros((count, m))
        for j in range(count):
            t = step + j
            due = [q for q in self._queued if q[1] <= t]
            if due:
                plan, origin = due[-1]
            elif self.newest is not None and self.newest_step is not None:
                plan, origin = self.newest, self.newest_step
            else:
                continue
            i = t - origin
            if 0 <= i < plan.shape[0] and plan.shape[1] == m:
                out[j] = plan[i]
        return out

    def _ask(self, observation: Observation, lead: int = 0) -> Observation:
        """Return the observation the inner planner is asked about, with the longer horizon.

        Without a nominal model (or ``lead == 0``): ``observation`` itself. With one: the
        observation predicted ``lead`` steps ahead (`predict_observation`), from the
        nominal rollout of the inputs the robot is expected to apply meanwhile.
        """
        horizon = observation.horizon + self.extra_horizon
        if self.nominal is None or lead == 0:
            return dataclasses.replace(observation, horizon=horizon)
        lo = np.asarray(observation.input_lo, dtype=float)
        hi = np.asarray(observation.input_hi, dtype=float)
        inputs = np.clip(self._expected_inputs(int(observation.step), lead, lo.shape[0]), lo, hi)
        x = np.asarray(self.nominal.rollout(np.asarray(observation.state, dtype=float), inputs))
        predicted = predict_observation(observation, x[-1], int(observation.step) + lead)
        return dataclasses.replace(predicted, horizon=horizon)

    def _accept(self, plan: Any, origin: int) -> None:
        """Record the inner planner's answer, a plan whose first row is for step ``origin``."""
        error = getattr(self.planner, "last_error", None)
        self.last_reply = getattr(self.planner, "last_reply", None)
        P = None if plan is None else np.asarray(plan, dtype=float)
        if P is None or P.ndim != 2 or P.shape[0] == 0:
            self.failures += 1
            self._inner_error = str(error) if error is not None else "planner returned None"
            return  # the previous plan stays the newest
        self._inner_error = None
        self._queued.append((P, origin))
        self._queued.sort(key=lambda q: q[1])

    def _current(self, step: int, horizon: int) -> NDArray[np.float64] | None:
        """Return the newest plan re-based to ``step``, or None with the reason."""
        while self._queued and self._queued[0][1] <= step:
            self.newest, self.newest_step = self._queued.pop(0)
        if self.newest is None or self.newest_step is None:
            self.ages.append(-1)
            self.last_error = self._inner_error or "no plan has arrived yet"
            return None
        age = step - self.newest_step
        plan = rebase_plan(self.newest, age, horizon)
        if plan is None:
            self.ages.append(-1)
            self.last_error = f"the newest plan (from step {self.newest_step}) is used up" + (
                f"; the planner failed: {self._inner_error}" if self._inner_error else ""
            )
            return None
        self.ages.append(age)
        self.last_error = None
        return plan

    def _step_of(self, observation: Observation) -> int:
        if not isinstance(observation, Observation):
            raise TypeError(f"observation must be an Observation, got {type(observation).__name__}")
        step = int(observation.step)
        if self.last_step is not None and step <= self.last_step:
            self.reset()  # a new episode (steps restart)
        self.last_step = step
        return step

    def reset(self) -> None:
        """Forget every plan (called automatically when the observation's step goes back)."""
        self._reset_state()


class DelayedPlanner(_Rebasing):
    """A planner whose plans arrive ``latency_steps`` control steps after their observation.

    Deterministic model of latency: at step ``s`` with no request pending, the inner
    planner is called on the observation of step ``s`` (asked for ``horizon +
    extra_horizon`` inputs) and its plan is held back until step ``s + latency_steps``;
    then the next request is made from that step's observation. At every step the newest
    arrived plan is returned re-based to the step (`rebase_plan`): the robot follows it
    while the next one is on its way. Before the first plan arrives, or once the newest is
    used up, ``plan`` returns None (the safety filter's backup plan runs).

    With a ``nominal`` model the latency is compensated: the inner planner is asked about
    the observation predicted for step ``s + L`` (`predict_observation`: the nominal
    rollout of the plan the robot follows until then, and the scan seen from there), and
    its plan is followed from its first row when it arrives at ``s + L``.

    Parameters
    ----------
    planner : object
        The inner planner, ``plan(observation) -> (M, m) | None``.
    latency_steps : int
        Latency L in control steps (>= 0); 0 is the synchronous loop exactly.
    extra_horizon : int, optional
        Extra inputs asked of the inner planner so that every re-based plan still holds
        ``horizon`` inputs until the next one arrives. Default ``2 L - 1`` (a plan arrives
        at age L and is replaced at age 2 L), or ``L - 1`` with a ``nominal`` model (it
        arrives at age 0 and is replaced at age L).
    nominal : object, optional
        Nominal model of the robot for the prediction: ``nominal.rollout(x0, inputs)``
        returns the states ``(k + 1, n)`` visited from ``x0`` under ``inputs`` ``(k, m)``
        (a `zonoreach.sim.Robot` does, noise-free). None (default): no compensation.

    Attributes
    ----------
    ages : list of int
        Age in steps of the plan returned at each call (-1: none).
    requests, failures : int
        Inner-planner calls made, and those (answered) that gave no plan.

    Examples
    --------
    >>> import numpy as np
    >>> class Count:
    ...     calls = 0
    ...     def plan(self, obs):
    ...         Count.calls += 1
    ...         return np.column_stack([obs.step + np.arange(obs.horizon), np.zeros(obs.horizon)])
    >>> obs = Observation(state=np.array([0.0, 0, 1, 0]), goal=np.array([1.0, 0]),
    ...     goal_radius=0.1, lidar_ranges=np.ones(3), lidar_angles=np.zeros(3),
    ...     lidar_max_range=3.5, horizon=2, input_lo=np.zeros(2), input_hi=np.ones(2))
    >>> p = DelayedPlanner(Count(), 2)
    >>> [None if (r := p.plan(dataclasses.replace(obs, step=t))) is None else r[:, 0].tolist()
    ...  for t in range(5)]
    [None, None, [2.0, 3.0], [3.0, 4.0], [4.0, 5.0]]
    >>> p.extra_horizon  # the inner planner is asked for 2 + 3 inputs
    3
    >>> p.ages, Count.calls
    ([-1, -1, 2, 3, 2], 3)

    With a nominal model the planner answers for the step its plan arrives at (here a
    robot that moves by its first input each step), so no row of a plan is wasted:

    >>> class Walk:
    ...     def rollout(self, x0, inputs):
    ...         x = [np.asarray(x0, dtype=float)]
    ...         for u in inputs:
    ...             x.append(x[-1] + [u[0], 0, 0, 0])
    ...         return np.array(x)
    >>> Count.calls = 0
    >>> p = DelayedPlanner(Count(), 2, nominal=Walk())
    >>> [None if (r := p.plan(dataclasses.replace(obs, step=t))) is None else r[:, 0].tolist()
    ...  for t in range(5)]
    [None, None, [2.0, 3.0], [3.0, 4.0], [4.0, 5.0]]
    >>> p.extra_horizon, p.ages
    (1, [-1, -1, 0, 1, 0])
    """

    def __init__(
        self,
        planner: Any,
        latency_steps: int,
        *,
        extra_horizon: int | None = None,
        nominal: Any = None,
    ):
        self.latency_steps = as_positive_int(latency_steps, "latency_steps", minimum=0)
        if extra_horizon is None:
            # Without prediction a plan arrives at age L and is replaced at age 2 L: it
            # must last 2 L - 1 steps; with prediction it arrives at age 0.
            lasts = self.latency_steps if nominal is not None else 2 * self.latency_steps
            extra_horizon = max(lasts - 1, 0)
        super().__init__(planner, extra_horizon, nominal)

    def _reset_state(self) -> None:
        super()._reset_state()
        # (plan, step it arrives at, step its first row is for)
        self._pending: tuple[Any, int, int] | None = None

    def __repr__(self) -> str:
        extra = "" if self.nominal is None else f", nominal={self.nominal!r}"
        return f"DelayedPlanner({self.planner!r}, latency_steps={self.latency_steps}{extra})"

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the newest arrived plan re-based to ``observation.step``, or None.

        The call of `zonoreach.llm.Planner.plan`, with ``observation.step`` as the control
        step. The plan returned holds the newest plan's rows from this step on, at most
        ``observation.horizon`` of them (shape (<= horizon, m)); None comes with the reason
        in ``last_error``.
        """
        step = self._step_of(observation)
        L = self.latency_steps
        if self._pending is not None and step >= self._pending[1]:
            self._accept(self._pending[0], self._pending[2])
            self._pending = None
        if self._pending is None:
            self.requests += 1
            asked = self._ask(observation, L)
            self._pending = (self.planner.plan(asked), step + L, int(asked.step))
            if L == 0:
                self._accept(self._pending[0], self._pending[2])
                self._pending = None
        return self._current(step, int(observation.horizon))


def _background_loop(jobs: queue.SimpleQueue[Any], results: queue.SimpleQueue[Any]) -> None:
    """Run ``(planner, observation, origin, epoch)`` jobs one at a time until a None arrives."""
    while True:
        job = jobs.get()
        if job is None:
            return
        planner, obs, step, epoch = job
        try:
            plan = planner.plan(obs)
        except Exception as exc:  # an unreliable planner must not kill the thread
            plan = None
            try:
                planner.last_error = f"planner raised {type(exc).__name__}: {exc}"
            except AttributeError:
                pass
        results.put((plan, step, epoch))


class BackgroundPlanner(_Rebasing):
    """Run a slow planner in one background thread; every call returns at once.

    At each call: if the inner planner has answered since the last call, its plan becomes
    the newest; if no request is in flight, one is started from this observation (asked
    for ``horizon + extra_horizon`` inputs); then the newest plan is returned re-based by
    the steps elapsed since its observation (`rebase_plan`). Never more than one request
    is in flight, and there is one thread per wrapper.

    Parameters
    ----------
    planner : object
        The inner planner, e.g. an ``OpenAIPlanner`` (its own timeout bounds each call).
    extra_horizon : int, optional
        Extra inputs asked of the inner planner: twice the latency in steps it is
        expected to have, minus one (default 29: a latency of 1.5 s at dt = 0.1 s; see
        `DelayedPlanner`).
    realtime : bool, optional
        If True, a call for step ``t`` first sleeps until ``t * observation.dt`` seconds
        after step 0 (the loop runs at the robot's rate, as on hardware). Without it a
        simulated loop runs as fast as it can, and the latency in steps is whatever the
        planner's seconds amount to at that speed.
    nominal : object, optional
        Nominal model for latency compensation (see `DelayedPlanner`): the request made
        at step ``s`` asks about the observation predicted for ``s + lead_steps``, and its
        plan is followed from step ``s + lead_steps`` on (re-based by its lateness if it
        arrives later; held until then if it arrives earlier).
    lead_steps : int, default 15
        The latency in steps the prediction expects (only used with ``nominal``).

    Examples
    --------
    >>> import numpy as np
    >>> class Slow:
    ...     def plan(self, obs):
    ...         time.sleep(0.25)
    ...         return np.tile([0.2, 0.0], (obs.horizon, 1))
    >>> obs = Observation(state=np.array([0.0, 0, 1, 0]), goal=np.array([1.0, 0]),
    ...     goal_radius=0.1, lidar_ranges=np.ones(3), lidar_angles=np.zeros(3),
    ...     lidar_max_range=3.5, horizon=2, input_lo=np.zeros(2), input_hi=np.ones(2))
    >>> p = BackgroundPlanner(Slow(), extra_horizon=5, realtime=True)
    >>> out = [p.plan(dataclasses.replace(obs, step=t)) for t in range(5)]
    >>> out[0] is None, out[-1].shape, p.ages[-1] >= 2
    (True, (2, 2), True)
    >>> p.close()
    """

    def __init__(
        self,
        planner: Any,
        *,
        extra_horizon: int = 29,
        realtime: bool = False,
        nominal: Any = None,
        lead_steps: int = 15,
    ):
        super().__init__(planner, extra_horizon, nominal)
        self.lead_steps = as_positive_int(lead_steps, "lead_steps", minimum=0)
        if not isinstance(realtime, bool):
            raise TypeError(f"realtime must be a bool, got {type(realtime).__name__}")
        self.realtime = realtime
        self._jobs: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._results: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._in_flight: bool = False

    def _reset_state(self) -> None:
        super()._reset_state()
        self._t0: float | None = None
        # Results of requests made before a reset (a previous episode) are dropped.
        self._epoch: int = getattr(self, "_epoch", -1) + 1

    def __repr__(self) -> str:
        return (
            f"BackgroundPlanner({self.planner!r}, extra_horizon={self.extra_horizon}, "
            f"realtime={self.realtime})"
        )

    @property
    def in_flight(self) -> bool:
        """Return whether a request is running in the background."""
        return self._in_flight

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the newest plan re-based to ``observation.step`` (never blocks on it).

        Parameters and return value as in `DelayedPlanner.plan`.
        """
        step = self._step_of(observation)
        if self.realtime:
            now = time.monotonic()
            if self._t0 is None or step == 0:
                self._t0 = now - step * float(observation.dt)
            wait = self._t0 + step * float(observation.dt) - now
            if wait > 0:
                time.sleep(wait)
        while True:
            try:
                plan, origin, epoch = self._results.get_nowait()
            except queue.Empty:
                break
            self._in_flight = False
            if epoch == self._epoch:
                self._accept(plan, origin)
        if not self._in_flight:
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(
                    target=_background_loop,
                    args=(self._jobs, self._results),
                    name="zonoreach-background-planner",
                    daemon=True,
                )
                self._thread.start()
                weakref.finalize(self, self._jobs.put, None)
            self._in_flight = True
            self.requests += 1
            asked = self._ask(observation, self.lead_steps if self.nominal is not None else 0)
            self._jobs.put((self.planner, asked, int(asked.step), self._epoch))
        return self._current(step, int(observation.horizon))

    def close(self, timeout: float = 5.0) -> None:
        """Stop the background thread after its current request (waits up to ``timeout``)."""
        thread = self._thread
        self._jobs.put(None)
        if thread is not None:
            thread.join(timeout)
        self._thread = None
        self._in_flight = False
