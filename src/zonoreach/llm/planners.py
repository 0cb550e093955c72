"""Planners that propose an input sequence from an `Observation`.

Every planner has ``plan(observation) -> ndarray (N, 2) | None`` and keeps ``last_error``
and ``last_reply`` (the reason of the last failure and the raw text of the last reply).
``None`` means "no plan this step": the safety filter then falls back to its backup plan,
so the robot never waits on, or trusts, the planner (SPEC.md §5). All planners speak the
same text format: their plans go through `format_plan` / `parse_plan`.

- `OpenAIPlanner` asks any OpenAI-compatible chat-completions server (OpenAI, Ollama, vLLM,
  llama.cpp) under a hard wall-clock budget.
- `HeuristicPlanner` is the offline default: goal seeking with lidar-based slow-down and
  turn-away.
- `ReplayPlanner` replays recorded replies; `AdversarialPlanner` steers at the nearest
  obstacle at full speed (to exercise the safety filter in tests).
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zonoreach.observation import Observation

from .parser import PlanParseError, format_plan, parse_plan
from .prompt import _check_observation, build_prompt

__all__ = [
    "Planner",
    "OpenAIPlanner",
    "HeuristicPlanner",
    "ReplayPlanner",
    "AdversarialPlanner",
    "DEFAULT_MODEL",
    "DEFAULT_BASE_URL",
]

_log = logging.getLogger(__name__)

#: Model used when neither the ``model`` argument nor ``ZONOREACH_LLM_MODEL`` is set (paper).
DEFAULT_MODEL = "gpt-4o"
"""Model used when neither ``model`` nor ``ZONOREACH_LLM_MODEL`` is set."""
DEFAULT_BASE_URL = "https://api.openai.com/v1"
"""Server used when neither ``base_url`` nor an environment variable is set."""
# Sent when no key is configured: local servers (Ollama, llama.cpp, vLLM) ignore it, and
# the openai client refuses to start without some key.
_NO_KEY = "sk-no-key-configured"
# Extra time the worker thread is given beyond the budget before it is abandoned (s).
_JOIN_SLACK = 0.02


@runtime_checkable
class Planner(Protocol):
    """Anything that proposes an input sequence: ``plan(observation) -> (N, m) | None``.

    Attributes
    ----------
    last_error : str or None
        Why the last call returned None (None after a success).
    last_reply : str or None
        Raw text of the last reply (None if there was none).

    Examples
    --------
    >>> isinstance(HeuristicPlanner(), Planner)
    True
    """

    last_error: str | None
    last_reply: str | None

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return a plan of shape (observation.horizon, m), or None if there is none.

        Parameters
        ----------
        observation : Observation
            Current observation; ``observation.input_names`` names the m input
            components (``v`` in m/s, ``omega`` in rad/s for the unicycle).

        Returns
        -------
        ndarray, shape (observation.horizon, m) or None
            One input per row, first row applied first. None means "no plan this step"
            (the reason goes to ``last_error``); the safety filter then uses its backup.

        Raises
        ------
        TypeError, ValueError
            If ``observation`` is malformed. Planner failures (timeouts, unparsable
            replies) are not errors: they return None.

        Examples
        --------
        >>> import numpy as np
        >>> obs = Observation(
        ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([1.0, 0.0]),
        ...     goal_radius=0.1, lidar_ranges=np.full(3, 3.5),
        ...     lidar_angles=np.array([-0.5, 0.0, 0.5]), lidar_max_range=3.5, horizon=4,
        ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
        >>> planner: Planner = HeuristicPlanner()
        >>> planner.plan(obs).shape, planner.last_error
        ((4, 2), None)
        """
        ...


def _wrap(angle: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Return ``angle`` wrapped to (-pi, pi] (rad)."""
    return np.arctan2(np.sin(angle), np.cos(angle))


def _positive(value: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float > 0 (>= 0 with ``allow_zero``), else raise."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {x}")
    return x


def _text_to_plan(planner: _TextPlanner, text: str, horizon: int) -> NDArray[np.float64] | None:
    """Return ``parse_plan(text, horizon)``, or None with the reason in ``last_error``."""
    planner.last_reply = text
    try:
        plan = parse_plan(text, horizon)
    except PlanParseError as err:
        planner.last_error = f"unparsable reply: {err}"
        return None
    planner.last_error = None
    return plan


class _TextPlanner:
    """State shared by all planners: the last reply text and the last failure reason."""

    last_error: str | None
    last_reply: str | None

    def __init__(self) -> None:
        self.last_error = None
        self.last_reply = None


# --------------------------------------------------------------------------- heuristic


class HeuristicPlanner(_TextPlanner):
    """Offline goal-seeking planner that slows down and turns away from lidar obstacles.

    For each step of the horizon the planner predicts its own unicycle pose (Euler,
    ``dt`` of the observation) and, from the lidar hits re-expressed at that pose, sets

    - ``w = clip((slow_distance - front) / (slow_distance - stop_distance), 0, 1)``, where
      ``front`` is the nearest hit within ``±front_angle`` of the heading;
    - ``omega = (1 - w) * heading_gain * los + w * turn * omega_max``, turning towards the
      side (left/right) whose nearest hit is farther (ties: the side of the goal);
    - ``v = v_max * (1 - w) * max(0, cos los)``, capped at ``distance_gain * R`` so that it
      does not overshoot the goal, and 0 once ``R <= goal_radius``;

    then clips to ``[input_lo, input_hi]``. The plan is emitted as text with
    `format_plan` and returned through `parse_plan`, exactly like an LLM reply.

    Parameters
    ----------
    heading_gain : float, optional
        Proportional gain from line-of-sight angle to angular velocity (1/s), > 0.
    distance_gain : float, optional
        Cap on v per metre of remaining distance to the goal (1/s), > 0.
    slow_distance : float, optional
        Front clearance (m) below which the planner starts to slow down and turn away.
    stop_distance : float, optional
        Front clearance (m) at which it only turns (v = input_lo[0]); ``< slow_distance``.
    front_angle : float, optional
        Half-width of the cone (rad) in which lidar hits count as "ahead".
    noise_std : array_like, shape (2,) or scalar, optional
        Standard deviation of Gaussian noise added to ``[v, omega]`` before clipping; only
        used when ``rng`` is given.
    rng : numpy.random.Generator, optional
        Source of the noise. Without it the planner is deterministic.
    decimals : int, optional
        Decimals of the emitted text; None (default) keeps full precision.

    Examples
    --------
    >>> import numpy as np
    >>> obs = Observation(
    ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([2.0, 2.0]), goal_radius=0.1,
    ...     lidar_ranges=np.full(5, 3.5), lidar_angles=np.linspace(-np.pi / 4, np.pi / 4, 5),
    ...     lidar_max_range=3.5, horizon=3,
    ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
    >>> p = HeuristicPlanner().plan(obs)
    >>> p.shape, bool(p[0, 1] > 0)  # goal to the left: turn left
    ((3, 2), True)
    """

    def __init__(
        self,
        *,
        heading_gain: float = 1.5,
        distance_gain: float = 1.0,
        slow_distance: float = 1.0,
        stop_distance: float = 0.35,
        front_angle: float = math.radians(30.0),
        noise_std: ArrayLike = 0.0,
        rng: np.random.Generator | None = None,
        decimals: int | None = None,
    ) -> None:
        super().__init__()
        self.heading_gain = _positive(heading_gain, "heading_gain")
        self.distance_gain = _positive(distance_gain, "distance_gain")
        self.slow_distance = _positive(slow_distance, "slow_distance")
        self.stop_distance = _positive(stop_distance, "stop_distance", allow_zero=True)
        if self.stop_distance >= self.slow_distance:
            raise ValueError(
                f"stop_distance ({self.stop_distance}) must be < slow_distance "
                f"({self.slow_distance})"
            )
        self.front_angle = _positive(front_angle, "front_angle")
        try:
            noise = np.broadcast_to(np.asarray(noise_std, dtype=float), (2,)).copy()
        except (TypeError, ValueError):
            raise ValueError("noise_std must be a scalar or an array of shape (2,)") from None
        if not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise ValueError("noise_std must be finite and >= 0")
        self.noise_std = noise
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.rng = rng
        if decimals is not None and (
            isinstance(decimals, bool) or not isinstance(decimals, Integral) or decimals < 0
        ):
            raise ValueError(f"decimals must be None or an int >= 0, got {decimals!r}")
        self.decimals = decimals

    def __repr__(self) -> str:
        return (
            f"HeuristicPlanner(heading_gain={self.heading_gain}, "
            f"distance_gain={self.distance_gain}, slow_distance={self.slow_distance}, "
            f"stop_distance={self.stop_distance}, front_angle={self.front_angle:.4g})"
        )

    def _command(
        self,
        los: float,
        dist: float,
        hit_r: NDArray[np.float64],
        hit_a: NDArray[np.float64],
        goal_radius: float,
        lo: NDArray[np.float64],
        hi: NDArray[np.float64],
    ) -> tuple[float, float]:
        """Return ``(v, omega)`` for one predicted pose, before noise and clipping."""
        if dist <= goal_radius:
            return 0.0, 0.0
        ahead = np.abs(hit_a) <= self.front_angle
        front = float(hit_r[ahead].min()) if np.any(ahead) else math.inf
        span = self.slow_distance - self.stop_distance
        w = min(max((self.slow_distance - front) / span, 0.0), 1.0)
        turn = 0.0
        if w > 0.0:
            side = np.abs(hit_a) <= math.pi / 2
            left = hit_r[side & (hit_a > 0)]
            right = hit_r[side & (hit_a <= 0)]
            left_min = float(left.min()) if left.size else math.inf
            right_min = float(right.min()) if right.size else math.inf
            if left_min != right_min:
                turn = 1.0 if left_min > right_min else -1.0
            else:
                turn = 1.0 if los >= 0 else -1.0
        omega_max = float(hi[1]) if turn > 0 else float(lo[1])
        omega = (1.0 - w) * self.heading_gain * los + w * abs(turn) * omega_max
        v = float(hi[0]) * (1.0 - w) * max(0.0, math.cos(los))
        v = min(v, self.distance_gain * dist)
        return v, omega

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the heuristic plan for ``observation``, shape (horizon, 2).

        Parameters
        ----------
        observation : Observation
            Current observation; input 0 is v (m/s), input 1 is omega (rad/s).

        Returns
        -------
        ndarray, shape (observation.horizon, 2)
            Inputs within ``[input_lo, input_hi]``. Never None for a valid observation.

        Raises
        ------
        TypeError, ValueError
            If ``observation`` is malformed.

        Examples
        --------
        A wall 0.3 m ahead (closer than ``stop_distance``) and the goal straight ahead:
        the planner stops and turns instead of driving on.

        >>> import numpy as np
        >>> obs = Observation(
        ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([2.0, 0.0]),
        ...     goal_radius=0.1, lidar_ranges=np.array([3.5, 0.3, 3.5]),
        ...     lidar_angles=np.array([-0.5, 0.0, 0.5]), lidar_max_range=3.5, horizon=1,
        ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
        >>> HeuristicPlanner().plan(obs)
        array([[0. , 0.5]])
        """
        obs = _check_observation(observation)
        lo = np.asarray(obs.input_lo, dtype=float)
        hi = np.asarray(obs.input_hi, dtype=float)
        goal = np.asarray(obs.goal, dtype=float)
        ranges = np.asarray(obs.lidar_ranges, dtype=float)
        angles = np.asarray(obs.lidar_angles, dtype=float)
        pos = obs.position
        theta = obs.heading
        # Lidar hits as points in the world frame, so that they can be re-read from each
        # predicted pose; beams at max range carry no obstacle.
        hit = ranges < obs.lidar_max_range
        beam = theta + angles[hit]
        hits = pos + ranges[hit, None] * np.column_stack([np.cos(beam), np.sin(beam)])
        n = int(obs.horizon)
        plan = np.empty((n, 2))
        noisy = self.rng is not None and np.any(self.noise_std > 0)
        # The rollout is sequential: each step's command depends on the pose it predicts.
        for k in range(n):
            rel = hits - pos
            hit_r = np.hypot(rel[:, 0], rel[:, 1])
            hit_a = _wrap(np.arctan2(rel[:, 1], rel[:, 0]) - theta)
            d_goal = goal - pos
            los = float(_wrap(math.atan2(d_goal[1], d_goal[0]) - theta))
            dist = float(np.hypot(*d_goal))
            u = np.array(self._command(los, dist, hit_r, hit_a, obs.goal_radius, lo, hi))
            if noisy:
                assert self.rng is not None
                u = u + self.rng.normal(0.0, self.noise_std)
            u = np.clip(u, lo, hi)
            plan[k] = u
            pos = pos + u[0] * obs.dt * np.array([math.cos(theta), math.sin(theta)])
            theta = theta + u[1] * obs.dt
        return _text_to_plan(self, format_plan(plan, decimals=self.decimals), n)


# --------------------------------------------------------------------------- adversarial


class AdversarialPlanner(_TextPlanner):
    """Test planner that drives at full speed straight at the nearest lidar hit.

    The angular velocity turns the heading onto the nearest hit as fast as the bounds
    allow (``omega = clip(remaining_angle / dt, input_lo[1], input_hi[1])`` per step);
    the linear velocity is ``input_hi[0]`` throughout. With no hit it drives straight.
    It exists to show that the safety filter, not the planner, prevents collisions.

    Examples
    --------
    >>> import numpy as np
    >>> obs = Observation(
    ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([2.0, 0.0]), goal_radius=0.1,
    ...     lidar_ranges=np.array([3.5, 3.5, 0.8]), lidar_angles=np.array([-0.5, 0.0, 0.5]),
    ...     lidar_max_range=3.5, horizon=2,
    ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
    >>> AdversarialPlanner().plan(obs)
    array([[0.5, 0.5],
           [0.5, 0.5]])
    """

    def __repr__(self) -> str:
        return "AdversarialPlanner()"

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return a full-speed plan towards the nearest lidar hit, shape (horizon, 2).

        Parameters
        ----------
        observation : Observation
            Current observation.

        Returns
        -------
        ndarray, shape (observation.horizon, 2)
            Inputs within ``[input_lo, input_hi]``.

        Raises
        ------
        TypeError, ValueError
            If ``observation`` is malformed.

        Examples
        --------
        The nearest hit is 0.2 rad to the right; with ``dt = 0.1`` s the first step turns
        at the bound -0.5 rad/s (0.05 rad), and the turn rate is the leftover angle over
        ``dt`` once it fits:

        >>> import numpy as np
        >>> obs = Observation(
        ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([2.0, 0.0]),
        ...     goal_radius=0.1, lidar_ranges=np.array([3.5, 0.6, 1.2]),
        ...     lidar_angles=np.array([0.4, -0.2, 0.0]), lidar_max_range=3.5, horizon=5,
        ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
        >>> plan = AdversarialPlanner().plan(obs)
        >>> plan[:, 0], plan[:, 1].round(6)
        (array([0.5, 0.5, 0.5, 0.5, 0.5]), array([-0.5, -0.5, -0.5, -0.5,  0. ]))
        >>> float(plan[:, 1].sum() * obs.dt)  # total turn (rad) = bearing of the hit
        -0.2
        """
        obs = _check_observation(observation)
        lo = np.asarray(obs.input_lo, dtype=float)
        hi = np.asarray(obs.input_hi, dtype=float)
        ranges = np.asarray(obs.lidar_ranges, dtype=float)
        hit = ranges < obs.lidar_max_range
        remaining = 0.0
        if np.any(hit):
            remaining = float(np.asarray(obs.lidar_angles, dtype=float)[hit][ranges[hit].argmin()])
        n = int(obs.horizon)
        plan = np.empty((n, 2))
        plan[:, 0] = hi[0]
        # Sequential because each step turns by what the previous ones left over.
        for k in range(n):
            omega = min(max(remaining / obs.dt, lo[1]), hi[1])
            plan[k, 1] = omega
            remaining -= omega * obs.dt
        return _text_to_plan(self, format_plan(plan), n)


# --------------------------------------------------------------------------- replay


class ReplayPlanner(_TextPlanner):
    """Planner that returns recorded LLM replies, parsed, one per call and in order.

    Each call consumes one reply. An unparsable reply returns None (reason in
    ``last_error``); once the replies are exhausted every call returns None.

    Parameters
    ----------
    replies : sequence of str
        Recorded reply texts.

    Examples
    --------
    >>> import numpy as np
    >>> obs = Observation(
    ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([1.0, 0.0]), goal_radius=0.1,
    ...     lidar_ranges=np.full(3, 3.5), lidar_angles=np.array([-0.5, 0.0, 0.5]),
    ...     lidar_max_range=3.5, horizon=1,
    ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
    >>> p = ReplayPlanner(["LVel:[0.2] AVel:[0.1]", "sorry"])
    >>> p.plan(obs)
    array([[0.2, 0.1]])
    >>> p.plan(obs) is None, p.last_error
    (True, "unparsable reply: reply must start with 'LVel:[', got 'sorry'")
    >>> p.plan(obs) is None, p.last_error
    (True, 'no recorded replies left (2 used)')
    """

    def __init__(self, replies: Sequence[str]) -> None:
        super().__init__()
        if isinstance(replies, (str, bytes)) or not isinstance(replies, Sequence):
            raise TypeError("replies must be a sequence of str (not a single str)")
        bad = [i for i, r in enumerate(replies) if not isinstance(r, str)]
        if bad:
            raise TypeError(f"replies must contain only str; element {bad[0]} is not")
        self.replies: tuple[str, ...] = tuple(replies)
        self.index = 0

    def __repr__(self) -> str:
        return f"ReplayPlanner(<{len(self.replies)} replies, {self.remaining} left>)"

    @property
    def remaining(self) -> int:
        """Return the number of replies not yet used."""
        return len(self.replies) - self.index

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the next recorded reply parsed with ``observation.horizon``, or None.

        Parameters
        ----------
        observation : Observation
            Current observation (only its horizon is used).

        Returns
        -------
        ndarray, shape (observation.horizon, 2) or None
            None if the reply is unparsable or no replies are left.

        Raises
        ------
        TypeError, ValueError
            If ``observation`` is malformed.

        Examples
        --------
        >>> import numpy as np
        >>> obs = Observation(
        ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([1.0, 0.0]),
        ...     goal_radius=0.1, lidar_ranges=np.full(3, 3.5),
        ...     lidar_angles=np.array([-0.5, 0.0, 0.5]), lidar_max_range=3.5, horizon=2,
        ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
        >>> p = ReplayPlanner(["LVel:[0.2, 0.3] AVel:[0.0, -0.1]"])
        >>> p.plan(obs)
        array([[ 0.2,  0. ],
               [ 0.3, -0.1]])
        >>> p.remaining, p.plan(obs) is None
        (0, True)
        """
        obs = _check_observation(observation)
        if self.index >= len(self.replies):
            self.last_reply = None
            self.last_error = f"no recorded replies left ({len(self.replies)} used)"
            return None
        text = self.replies[self.index]
        self.index += 1
        return _text_to_plan(self, text, int(obs.horizon))


# --------------------------------------------------------------------------- OpenAI


def _import_openai() -> Any:
    """Return the ``openai`` module, or raise ImportError saying how to install it."""
    try:
        import openai
    except ImportError as exc:
        raise ImportError(
            "OpenAIPlanner needs the optional 'openai' package: pip install zonoreach[llm]"
        ) from exc
    return openai


def _env(*names: str) -> str | None:
    """Return the first non-empty environment variable among ``names``, else None."""
    for name in names:
        value = os.environ.get(name)
        if value:
            return value
    return None


@dataclass(frozen=True)
class _Attempt:
    """Outcome of one HTTP attempt: reply text, or an error and whether to retry."""

    text: str | None = None
    error: str | None = None
    retryable: bool = False
    retry_after: float | None = None


def _retry_after(exc: BaseException) -> float | None:
    """Return the server's Retry-After delay (s) attached to ``exc``, if any."""
    response = getattr(exc, "response", None)
    headers = getattr(response, "headers", None)
    if headers is None:
        return None
    for key, scale in (("retry-after-ms", 1e-3), ("retry-after", 1.0)):
        raw = headers.get(key)
        if raw is None:
            continue
        try:
            delay = float(raw) * scale
        except (TypeError, ValueError):
            continue
        if math.isfinite(delay) and delay >= 0:
            return delay
    return None


class OpenAIPlanner(_TextPlanner):
    """Planner that asks an OpenAI-compatible chat-completions server for the plan.

    Works with OpenAI, Ollama (``http://localhost:11434/v1``), vLLM and llama.cpp servers.
    Each `plan` call sends `build_prompt` (or ``prompt_builder``) as one user message and
    parses the reply with `parse_plan`. The whole call, retries and back-off included,
    is bounded by ``timeout`` seconds of wall-clock time; on any failure (timeout, HTTP
    error, connection refused, unparsable reply) it returns None and records the reason
    in ``last_error``.

    Configuration is resolved once, at construction, in this order (first wins):

    - ``base_url``: argument, ``ZONOREACH_LLM_BASE_URL``, ``OPENAI_BASE_URL``,
      `DEFAULT_BASE_URL`;
    - ``model``: argument, ``ZONOREACH_LLM_MODEL``, `DEFAULT_MODEL` (``"gpt-4o"``, paper);
    - ``api_key``: argument, ``ZONOREACH_LLM_API_KEY``, ``OPENAI_API_KEY``, else a
      placeholder (local servers need no key).

    Empty environment variables count as unset. The key is never printed or logged:
    ``repr`` shows ``api_key='***'`` and error messages are scrubbed of it.

    Parameters
    ----------
    model : str, optional
        Model name.
    base_url : str, optional
        Server URL including the ``/v1`` prefix.
    api_key : str, optional
        API key.
    temperature : float, optional
        Sampling temperature in [0, 2]; 0.1 as in the paper.
    timeout : float, optional
        Wall-clock budget of one `plan` call (s), > 0.
    max_retries : int, optional
        Retries after the first attempt (>= 0), only on HTTP 429, HTTP 5xx and connection
        errors, and only while the budget lasts.
    backoff : float, optional
        First back-off delay (s); doubles on each retry. A server's Retry-After header is
        honoured when it fits in the budget.
    max_tokens : int, optional
        Cap on the reply length (tokens); not sent when None.
    system_prompt : str, optional
        System message sent before the prompt.
    prompt_builder : callable, optional
        ``Observation -> str``; defaults to `build_prompt` (use ``functools.partial`` to
        pass its keyword overrides).

    Raises
    ------
    ImportError
        If the ``openai`` package is missing (``pip install zonoreach[llm]``).
    TypeError, ValueError
        If an argument is malformed.

    Examples
    --------
    >>> planner = OpenAIPlanner(model="llama3.1", base_url="http://127.0.0.1:11434/v1",
    ...                         api_key="secret")
    >>> planner
    OpenAIPlanner(model='llama3.1', base_url='http://127.0.0.1:11434/v1', api_key='***', \
temperature=0.1, timeout=5.0, max_retries=2)
    """

    def __init__(
        self,
        model: str | None = None,
        *,
        base_url: str | None = None,
        api_key: str | None = None,
        temperature: float = 0.1,
        timeout: float = 5.0,
        max_retries: int = 2,
        backoff: float = 0.2,
        max_tokens: int | None = None,
        system_prompt: str | None = None,
        prompt_builder: Callable[[Observation], str] | None = None,
    ) -> None:
        super().__init__()
        openai = _import_openai()
        for name, value in (
            ("model", model),
            ("base_url", base_url),
            ("api_key", api_key),
            ("system_prompt", system_prompt),
        ):
            if value is not None and not isinstance(value, str):
                raise TypeError(f"{name} must be a str or None, got {type(value).__name__}")
        self.model: str = model or _env("ZONOREACH_LLM_MODEL") or DEFAULT_MODEL
        self.base_url: str = (
            base_url or _env("ZONOREACH_LLM_BASE_URL", "OPENAI_BASE_URL") or DEFAULT_BASE_URL
        )
        key = api_key or _env("ZONOREACH_LLM_API_KEY", "OPENAI_API_KEY")
        self._has_key: bool = key is not None
        self._api_key: str = key if key is not None else _NO_KEY
        self.temperature: float = _positive(temperature, "temperature", allow_zero=True)
        if self.temperature > 2.0:
            raise ValueError(f"temperature must be in [0, 2], got {self.temperature}")
        self.timeout: float = _positive(timeout, "timeout")
        if isinstance(max_retries, bool) or not isinstance(max_retries, Integral):
            raise TypeError(f"max_retries must be an int, got {type(max_retries).__name__}")
        if max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {max_retries}")
        self.max_retries: int = int(max_retries)
        self.backoff: float = _positive(backoff, "backoff", allow_zero=True)
        if max_tokens is not None and (
            isinstance(max_tokens, bool) or not isinstance(max_tokens, Integral) or max_tokens < 1
        ):
            raise ValueError(f"max_tokens must be None or an int >= 1, got {max_tokens!r}")
        self.max_tokens: int | None = max_tokens
        self.system_prompt: str | None = system_prompt
        if prompt_builder is not None and not callable(prompt_builder):
            raise TypeError("prompt_builder must be callable")
        self._prompt_builder: Callable[[Observation], str] = prompt_builder or build_prompt
        self._openai: Any = openai
        # Retries are ours (max_retries=0) so that the whole call fits in the budget.
        self._client: Any = openai.OpenAI(
            api_key=self._api_key, base_url=self.base_url, max_retries=0, timeout=self.timeout
        )
        self.last_prompt: str | None = None
        self.last_attempts: int = 0
        self.last_latency: float | None = None

    def __repr__(self) -> str:
        key = "'***'" if self._has_key else "None"
        return (
            f"OpenAIPlanner(model={self.model!r}, base_url={self.base_url!r}, api_key={key}, "
            f"temperature={self.temperature}, timeout={self.timeout}, "
            f"max_retries={self.max_retries})"
        )

    __str__ = __repr__

    def _scrub(self, message: str) -> str:
        """Return ``message`` with the API key replaced by ``***``."""
        if self._api_key:
            message = message.replace(self._api_key, "***")
        return message

    def _classify(self, exc: BaseException) -> _Attempt:
        """Return the failed `_Attempt` for an exception raised by the openai client."""
        oa = self._openai
        if isinstance(exc, oa.APITimeoutError):
            return _Attempt(error="request timed out", retryable=True)
        if isinstance(exc, oa.APIConnectionError):
            cause = exc.__cause__ or exc
            return _Attempt(error=f"connection error: {cause}", retryable=True)
        if isinstance(exc, oa.APIStatusError):
            status = int(exc.status_code)
            retryable = status == 429 or status >= 500
            return _Attempt(
                error=f"HTTP {status}: {exc.message}",
                retryable=retryable,
                retry_after=_retry_after(exc) if retryable else None,
            )
        return _Attempt(error=f"unexpected {type(exc).__name__}: {exc}")

    def _request(self, prompt: str, budget: float) -> _Attempt:
        """Return the outcome of one request, waiting at most ``budget`` seconds."""
        messages: list[dict[str, str]] = []
        if self.system_prompt:
            messages.append({"role": "system", "content": self.system_prompt})
        messages.append({"role": "user", "content": prompt})
        extra: dict[str, Any] = {}
        if self.max_tokens is not None:
            extra["max_tokens"] = self.max_tokens
        box: list[_Attempt] = []

        def work() -> None:
            try:
                response = self._client.chat.completions.create(
                    model=self.model,
                    messages=messages,
                    temperature=self.temperature,
                    timeout=budget,
                    **extra,
                )
            except Exception as exc:  # every client failure becomes "no plan"
                box.append(self._classify(exc))
                return
            try:
                content = response.choices[0].message.content
            except (AttributeError, IndexError, TypeError):
                box.append(_Attempt(error="malformed response: no choices[0].message.content"))
                return
            if not isinstance(content, str):
                box.append(_Attempt(error="reply has no text content"))
                return
            box.append(_Attempt(text=content))

        # The HTTP timeout bounds each socket operation, not the whole exchange (a server
        # that trickles bytes could exceed it), so the request runs in a daemon thread that
        # is abandoned when the budget is spent.
        worker = threading.Thread(target=work, name="zonoreach-llm-request", daemon=True)
        worker.start()
        worker.join(budget + _JOIN_SLACK)
        if not box:
            return _Attempt(error=f"no reply within {budget:.3g} s")
        return box[0]

    def plan(self, observation: Observation) -> NDArray[np.float64] | None:
        """Return the server's plan for ``observation``, or None on any failure.

        Never blocks longer than ``timeout`` (plus a few milliseconds).

        Parameters
        ----------
        observation : Observation
            Current observation, turned into the prompt.

        Returns
        -------
        ndarray, shape (observation.horizon, 2) or None
            The parsed plan (not clipped), or None with the reason in ``last_error``.
            ``last_reply`` holds the raw reply, ``last_prompt`` the prompt sent,
            ``last_attempts`` the number of HTTP attempts and ``last_latency`` the
            elapsed time (s).

        Raises
        ------
        TypeError, ValueError
            If ``observation`` is malformed (a programming error, not a planner failure).

        Examples
        --------
        Nothing listens on port 9 (discard), so the connection is refused: the call
        returns None quickly and says why, instead of raising.

        >>> import numpy as np
        >>> obs = Observation(
        ...     state=np.array([0.0, 0.0, 1.0, 0.0]), goal=np.array([1.0, 0.0]),
        ...     goal_radius=0.1, lidar_ranges=np.full(3, 3.5),
        ...     lidar_angles=np.array([-0.5, 0.0, 0.5]), lidar_max_range=3.5, horizon=2,
        ...     input_lo=np.array([0.0, -0.5]), input_hi=np.array([0.5, 0.5]))
        >>> planner = OpenAIPlanner(base_url="http://127.0.0.1:9/v1", timeout=0.5,
        ...                         max_retries=0)
        >>> planner.plan(obs) is None, planner.last_error.startswith("connection error")
        (True, True)
        >>> planner.last_attempts, planner.last_latency <= 0.5 + 0.1
        (1, True)
        """
        obs = _check_observation(observation)
        start = time.monotonic()
        deadline = start + self.timeout
        prompt = self._prompt_builder(obs)
        self.last_prompt = prompt
        self.last_reply = None
        self.last_error = None
        self.last_attempts = 0
        result: NDArray[np.float64] | None = None
        while True:
            budget = deadline - time.monotonic()
            if budget <= 0:
                self.last_error = f"timeout: no reply within {self.timeout:.3g} s"
                break
            self.last_attempts += 1
            outcome = self._request(prompt, budget)
            if outcome.text is not None:
                result = _text_to_plan(self, outcome.text, int(obs.horizon))
                break
            error = self._scrub(outcome.error or "unknown error")
            retries_left = self.max_retries - (self.last_attempts - 1)
            if not outcome.retryable or retries_left <= 0:
                self.last_error = f"{error} (after {self.last_attempts} attempt(s))"
                break
            delay = self.backoff * 2.0 ** (self.last_attempts - 1)
            if outcome.retry_after is not None:
                delay = max(delay, outcome.retry_after)
            if time.monotonic() >= deadline:
                self.last_error = (
                    f"{error} (after {self.last_attempts} attempt(s); the {self.timeout:.3g} s "
                    "budget is spent)"
                )
                break
            if time.monotonic() + delay >= deadline:
                self.last_error = (
                    f"{error} (after {self.last_attempts} attempt(s); a retry in "
                    f"{delay:.3g} s would exceed the {self.timeout:.3g} s budget)"
                )
                break
            _log.debug("LLM request failed, retrying in %.3g s: %s", delay, error)
            time.sleep(delay)
        self.last_latency = time.monotonic() - start
        if result is None:
            _log.info("LLM planner returned no plan: %s", self.last_error)
        return result
