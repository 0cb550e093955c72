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
"""

from __future__ import annotations

import dataclasses
import queue
import threading
import time
import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zonoreach._validation import as_positive_int
from zonoreach.observation import Observation

__all__ = ["BackgroundPlanner", "DelayedPlanner", "rebase_plan"]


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


class _Rebasing:
    """The newest plan, the step of its observation, and the counters of both wrappers."""

    last_error: str | None
    last_reply: str | None

    def __init__(self, planner: Any, extra_horizon: int) -> None:
        if not callable(getattr(planner, "plan", None)):
            raise TypeError(
                f"planner must have a plan(observation) method, got {type(planner).__name__}"
            )
        self.planner = planner
        self.extra_horizon = as_positive_int(extra_horizon, "extra_horizon", minimum=0)
        self._reset_state()

    def _reset_state(self) -> None:
        self.last_error = None
        self.last_reply = None
        self.newest: NDArray[np.float64] | None = None
        self.newest_step: int | None = None
        self.last_step: int | None = None
        #: Age (steps) of the plan returned by each call (-1: no plan).
        self.ages: list[int] = []
        #: Inner-planner calls made, and how many of the answered ones gave no plan.
        self.requests = 0
        self.failures = 0
        self._inner_error: str | None = None

    def _ask(self, observation: Observation) -> Observation:
        """Return ``observation`` with the longer horizon the inner planner is asked for."""
        return dataclasses.replace(observation, horizon=observation.horizon + self.extra_horizon)

    def _accept(self, plan: Any, step: int) -> None:
        """Record the inner planner's answer to the observation of ``step``."""
        error = getattr(self.planner, "last_error", None)
        self.last_reply = getattr(self.planner, "last_reply", None)
        P = None if plan is None else np.asarray(plan, dtype=float)
        if P is None or P.ndim != 2 or P.shape[0] == 0:
            self.failures += 1
            self._inner_error = str(error) if error is not None else "planner returned None"
            return  # the previous plan stays the newest
        self._inner_error = None
        self.newest, self.newest_step = P, step

    def _current(self, step: int, horizon: int) -> NDArray[np.float64] | None:
        """Return the newest plan re-based to ``step``, or None with the reason."""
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

    Parameters
    ----------
    planner : object
        The inner planner, ``plan(observation) -> (M, m) | None``.
    latency_steps : int
        Latency L in control steps (>= 0); 0 is the synchronous loop exactly.
    extra_horizon : int, optional
        Extra inputs asked of the inner planner; default ``2 L - 1``, because a plan
        arrives at age L and is followed until the next one arrives, at age 2 L, so every
        re-based plan still holds ``horizon`` inputs.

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
    """

    def __init__(self, planner: Any, latency_steps: int, *, extra_horizon: int | None = None):
        self.latency_steps = as_positive_int(latency_steps, "latency_steps", minimum=0)
        if extra_horizon is None:
            # A plan arrives at age L and is replaced at age 2 L: it must last 2 L - 1 steps.
            extra_horizon = max(2 * self.latency_steps - 1, 0)
        super().__init__(planner, extra_horizon)

    def _reset_state(self) -> None:
        super()._reset_state()
        self._pending: tuple[Any, int] | None = None  # (plan, step of its observation)

    def __repr__(self) -> str:
        return f"DelayedPlanner({self.planner!r}, latency_steps={self.latency_steps})"

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the newest arrived plan re-based to ``observation.step``, or None.

        Parameters
        ----------
        observation : Observation
            Current observation; ``observation.step`` is the control step.

        Returns
        -------
        ndarray, shape (<= observation.horizon, m) or None
        """
        step = self._step_of(observation)
        if self._pending is not None and step >= self._pending[1] + self.latency_steps:
            self._accept(*self._pending)
            self._pending = None
        if self._pending is None:
            self.requests += 1
            self._pending = (self.planner.plan(self._ask(observation)), step)
            if self.latency_steps == 0:
                self._accept(*self._pending)
                self._pending = None
        return self._current(step, int(observation.horizon))


def _background_loop(jobs: queue.SimpleQueue[Any], results: queue.SimpleQueue[Any]) -> None:
    """Run ``(planner, observation, step)`` jobs one at a time until a None arrives."""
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

    def __init__(self, planner: Any, *, extra_horizon: int = 29, realtime: bool = False):
        super().__init__(planner, extra_horizon)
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

        Parameters
        ----------
        observation : Observation
            Current observation; ``observation.step`` is the control step.

        Returns
        -------
        ndarray, shape (<= observation.horizon, m) or None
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
            self._jobs.put((self.planner, self._ask(observation), step, self._epoch))
        return self._current(step, int(observation.horizon))

    def close(self, timeout: float = 5.0) -> None:
        """Stop the background thread after its current request (waits up to ``timeout``)."""
        thread = self._thread
        self._jobs.put(None)
        if thread is not None:
            thread.join(timeout)
        self._thread = None
        self._in_flight = False
