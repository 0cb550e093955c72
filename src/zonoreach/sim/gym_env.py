"""The navigation scenarios as a Gymnasium environment, and the safety filter as a wrapper.

`ZonoreachNavEnv` is one of the scenarios of `zonoreach.sim.scenarios` (by default a new
randomised layout every episode) driven by the scenario's black-box robot. An agent sees
its pose, the goal offset and the lidar scan, and sends either the next input or a whole
plan. `SafetyFilterWrapper` puts a `zonoreach.adjust.SafetyFilter` between the agent and
the robot: every action is turned into a plan, checked (and adjusted, or replaced by the
last verified plan) against the world's obstacles, and only the filtered input reaches
the robot. The wrapper reports what the filter did in ``info``, so safe-RL methods can
train through it (or learn from its interventions).

Observation (``float32``, shape ``(6 + B,)`` for a lidar with B beams)::

    [px, py, cos psi, sin psi, goal_dx, goal_dy, range_0, ..., range_{B-1}]

``(px, py)`` is the robot's position (m, world frame); ``psi = atan2(sin, cos)`` of the
robot's (noisy) heading vector, re-normalised so both entries lie in [-1, 1];
``goal_dx, goal_dy`` is the goal minus the position (m, world frame); the ranges (m) are the
scenario's lidar, beams from right (``-fov / 2``) to left, ``max_range`` when nothing is hit.

Action: ``action="input"``: a `Box` of the scenario's input bounds, shape (2,)
(``[v, omega]`` for the unicycle, ``[v, steering]`` for the bicycle); ``action="plan"``: a
`Box` of shape ``(horizon, 2)``, each row within the bounds, of which the bare environment
applies row 0. Actions outside the box are clipped to it; NaN or inf raises.

Reward (`NavReward`, per step)::

    progress * (d_k - d_{k+1}) - step_cost + goal_bonus * [goal] - collision_penalty * [collision]

with ``d`` the distance from the robot's centre to the goal (m). An episode terminates
when the footprint touches an obstacle or leaves the arena (`World.clearance` < 0: judged
with the exact geometry, never the filter's sets) or when the centre enters the goal
disk, and is truncated after ``max_steps`` steps.

Rendering: ``render_mode="rgb_array"`` (matplotlib, Agg canvas) or None.

Seeding: ``reset(seed=s)`` seeds the environment's generator (`gymnasium.Env.np_random`),
which draws the scenario seed of the episode (when randomised) and all process and lidar
noise, so a seed and a sequence of actions give one trajectory.

Importing this module registers the id ``"zonoreach/Nav-v0"`` with Gymnasium, so
``gymnasium.make("zonoreach/Nav-v0", scenario="house")`` works too. It needs the optional
dependency gymnasium (``pip install 'zonoreach[gym]'``); `zonoreach.sim` itself does not.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal, SupportsFloat, cast

import numpy as np
from numpy.typing import NDArray

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # tested with gymnasium hidden from sys.modules
    raise ImportError(
        "zonoreach.sim.gym_env needs gymnasium>=1.0; install it with: pip install 'zonoreach[gym]'"
    ) from exc

from zonoreach._validation import FloatArray, as_float_array, as_positive_int
from zonoreach.sets import ConZonotope, Zonotope
from zonoreach.sim.arms import ARMS, MODEL_KINDS, make_filter, make_model, make_robot
from zonoreach.sim.robots import Robot
from zonoreach.sim.scenarios import SCENARIOS, Scenario
from zonoreach.sim.world import World

__all__ = ["ENV_ID", "NavReward", "SafetyFilterWrapper", "ZonoreachNavEnv"]

ENV_ID = "zonoreach/Nav-v0"
"""Gymnasium id of `ZonoreachNavEnv` (registered when this module is imported)."""

#: Positions may leave the arena by at most one step before the episode terminates; the
#: observation box leaves this much room (m) around the bounds so observations stay in it.
_POSITION_MARGIN = 1.0

#: Scenarios drawn per environment are kept for this many seeds (a reset of a cached seed
#: skips the rejection sampling of `zonoreach.sim.scenarios`).
_SCENARIO_CACHE = 64

ActionKind = Literal["input", "plan"]
ObsArray = NDArray[np.float32]
ActArray = NDArray[np.floating[Any]]
ScenarioFactory = Callable[..., Scenario]


# ---------------------------------------------------------------------- reward
@dataclass(frozen=True)
class NavReward:
    """Return the reward of one step: progress toward the goal, minus a collision penalty.

    ``r = progress * (d_prev - d_next) - step_cost + goal_bonus * reached
    - collision_penalty * collided`` with ``d`` the centre-to-goal distance (m). With the
    defaults, driving 1 m toward the goal earns 10, reaching it 10 more, and a collision
    costs 20 (two metres of progress).

    Parameters
    ----------
    progress : float, default 10.0
        Reward per metre of goal distance gained (1/m).
    goal_bonus : float, default 10.0
        Reward on the step that enters the goal disk.
    collision_penalty : float, default 20.0
        Subtracted on the step that collides.
    step_cost : float, default 0.0
        Subtracted every step (a time penalty).

    Raises
    ------
    TypeError, ValueError
        A weight is not a finite real number.

    Examples
    --------
    >>> round(NavReward()(2.0, 1.95, collided=False, reached=False), 12)
    0.5
    >>> NavReward(collision_penalty=5.0)(1.0, 1.0, collided=True, reached=False)
    -5.0
    """

    progress: float = 10.0
    goal_bonus: float = 10.0
    collision_penalty: float = 20.0
    step_cost: float = 0.0

    def __post_init__(self) -> None:
        for name in ("progress", "goal_bonus", "collision_penalty", "step_cost"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
            if not math.isfinite(float(value)):
                raise ValueError(f"{name} must be finite, got {value}")
            object.__setattr__(self, name, float(value))

    def __call__(self, d_prev: float, d_next: float, *, collided: bool, reached: bool) -> float:
        """Return the reward of a step from goal distance ``d_prev`` to ``d_next`` (m)."""
        r = self.progress * (d_prev - d_next) - self.step_cost
        if reached:
            r += self.goal_bonus
        if collided:
            r -= self.collision_penalty
        return float(r)


# ---------------------------------------------------------------------- helpers
def _resolve_scenario(
    scenario: Any, randomize: Any
) -> tuple[ScenarioFactory | None, Scenario, bool]:
    """Return (factory or None, nominal scenario, randomize) for the constructor's arguments."""
    if randomize is not None and not isinstance(randomize, bool):
        raise TypeError(f"randomize must be a bool or None, got {type(randomize).__name__}")
    if isinstance(scenario, Scenario):
        if randomize:
            raise ValueError(
                "randomize=True needs a scenario name or factory; a Scenario instance is fixed"
            )
        return None, scenario, False
    if isinstance(scenario, str):
        if scenario not in SCENARIOS:
            raise ValueError(f"scenario must be one of {tuple(SCENARIOS)}, got {scenario!r}")
        factory: ScenarioFactory = SCENARIOS[scenario]
    elif callable(scenario):
        factory = scenario
    else:
        raise TypeError(
            "scenario must be a name in SCENARIOS, a Scenario or a factory "
            f"(seed, randomize) -> Scenario, got {type(scenario).__name__}"
        )
    nominal = factory(seed=None, randomize=False)
    if not isinstance(nominal, Scenario):
        raise TypeError(f"the scenario factory returned {type(nominal).__name__}, not a Scenario")
    return factory, nominal, True if randomize is None else randomize


def _signature(s: Scenario) -> tuple[Any, ...]:
    """What must not change between episodes (it fixes the spaces and the robot)."""
    return (
        s.robot,
        s.dt,
        s.lidar.n_beams,
        s.lidar.max_range,
        tuple(s.input_lo.tolist()),
        tuple(s.input_hi.tolist()),
        s.world.bounds,
    )


def _observation_box(s: Scenario) -> spaces.Box:
    B = s.lidar.n_beams
    if s.world.bounds is None:
        pos_lo, pos_hi = np.full(2, -np.inf), np.full(2, np.inf)
    else:
        x0, x1, y0, y1 = s.world.bounds
        pos_lo = np.array([x0, y0]) - _POSITION_MARGIN
        pos_hi = np.array([x1, y1]) + _POSITION_MARGIN
    span = pos_hi - pos_lo
    low = np.concatenate([pos_lo, [-1.0, -1.0], -span, np.zeros(B)])
    high = np.concatenate([pos_hi, [1.0, 1.0], span, np.full(B, s.lidar.max_range)])
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


# ---------------------------------------------------------------------- environment
class ZonoreachNavEnv(gymnasium.Env[ObsArray, ActArray]):
    """Return observations and rewards of one navigation scenario (a `gymnasium.Env`).

    See the module docstring for the observation layout, the action spaces, the reward
    and the termination rules.

    Parameters
    ----------
    scenario : str, Scenario or callable, default "cubic"
        A name in `SCENARIOS` (``"cubic"``, ``"house"``, ``"jetracer"``), a factory
        ``f(seed=..., randomize=...) -> Scenario`` like those, or a fixed `Scenario`.
        Every episode's scenario must keep the nominal one's robot, ``dt``, lidar, input
        bounds and arena bounds (they fix the spaces).
    action : {"input", "plan"}, default "input"
        ``"input"``: the action is the next input, shape (2,); ``"plan"``: the action is
        a plan of shape ``(horizon, 2)`` whose first row is applied.
    horizon : int, optional
        Plan length of ``action="plan"`` (and of the plans `SafetyFilterWrapper` builds);
        default the scenario's horizon.
    max_steps : int, optional
        Steps after which an episode is truncated; default the scenario's ``max_steps``.
    randomize : bool, optional
        Draw a new randomised layout (obstacles, start, goal) every episode. Default: True
        for a name or factory; a `Scenario` instance is always fixed.
    reward : NavReward, optional
        Reward weights (default `NavReward()`).
    render_mode : {"rgb_array"} or None, default None
        ``"rgb_array"`` makes `render` return an image (needs matplotlib).

    Attributes
    ----------
    action_space : gymnasium.spaces.Box
        float32, shape (2,) or ``(horizon, 2)``, the scenario's input bounds.
    observation_space : gymnasium.spaces.Box
        float32, shape ``(6 + n_beams,)``.

    Raises
    ------
    TypeError, ValueError
        A bad argument (the message names it).

    Examples
    --------
    >>> env = ZonoreachNavEnv("cubic")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, obs.dtype, env.action_space.shape
    ((43,), dtype('float32'), (2,))
    >>> obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0]))
    >>> bool(reward > 0), terminated, truncated, sorted(info)[:3]
    (True, False, False, ['applied_input', 'clearance', 'collision'])
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}
    # Narrowed from gymnasium's Space so users (and type checkers) see .low and .high.
    action_space: spaces.Box  # type: ignore[assignment]
    observation_space: spaces.Box  # type: ignore[assignment]

    def __init__(
        self,
        scenario: str | Scenario | ScenarioFactory = "cubic",
        *,
        action: ActionKind = "input",
        horizon: int | None = None,
        max_steps: int | None = None,
        randomize: bool | None = None,
        reward: NavReward | None = None,
        render_mode: str | None = None,
    ) -> None:
        factory, nominal, rand = _resolve_scenario(scenario, randomize)
        if action not in ("input", "plan"):
            raise ValueError(f"action must be 'input' or 'plan', got {action!r}")
        if reward is None:
            reward = NavReward()
        if not isinstance(reward, NavReward):
            raise TypeError(f"reward must be a NavReward or None, got {type(reward).__name__}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self._factory = factory
        self._nominal = nominal
        self.randomize: bool = rand
        self.action_kind: ActionKind = action
        self.horizon: int = (
            nominal.horizon if horizon is None else as_positive_int(horizon, "horizon")
        )
        self.max_steps: int = (
            nominal.max_steps if max_steps is None else as_positive_int(max_steps, "max_steps")
        )
        self.reward_fn: NavReward = reward
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / nominal.dt)}
        self._robot: Robot = make_robot(nominal)
        self._lo = np.array(nominal.input_lo, dtype=float)
        self._hi = np.array(nominal.input_hi, dtype=float)
        shape = (2,) if action == "input" else (self.horizon, 2)
        self.action_space = spaces.Box(
            np.broadcast_to(self._lo, shape).astype(np.float32),
            np.broadcast_to(self._hi, shape).astype(np.float32),
            dtype=np.float32,
        )
        self.observation_space = _observation_box(nominal)
        self._signature = _signature(nominal)
        self._scenarios: dict[int, Scenario] = {}
        self._scenario: Scenario = nominal
        self._scenario_seed: int | None = None
        self._obstacles: list[Zonotope | ConZonotope] | None = None
        self._state: FloatArray | None = None
        self._positions: list[FloatArray] = []
        self._steps = 0
        self._done = False
        self._figure: Any = None

    # ------------------------------------------------------------------ properties
    @property
    def scenario(self) -> Scenario:
        """Return the scenario of the current episode (the nominal one before `reset`)."""
        return self._scenario

    @property
    def world(self) -> World:
        """Return the world of the current episode (obstacles, goal, footprint)."""
        return self._scenario.world

    @property
    def robot(self) -> Robot:
        """Return the black-box robot the actions drive."""
        return self._robot

    @property
    def state(self) -> FloatArray:
        """Return a copy of the true state ``[px, py, cos psi, sin psi]``, shape (4,).

        Raises
        ------
        RuntimeError
            Before the first `reset`.
        """
        if self._state is None:
            raise RuntimeError("call reset() before reading the state")
        return self._state.copy()

    @property
    def needs_reset(self) -> bool:
        """Return whether `step` needs a `reset` first (never reset, or the episode ended)."""
        return self._state is None or self._done

    @property
    def filter_obstacles(self) -> list[Zonotope | ConZonotope]:
        """Return every obstacle of the current world (walls included) inflated by the
        footprint (`World.inflated_obstacles`): the obstacles a safety filter checks."""
        if self._obstacles is None:
            self._obstacles = self.world.inflated_obstacles()
        return self._obstacles

    @property
    def trajectory(self) -> FloatArray:
        """Return the positions of the current episode so far (m), shape (T + 1, 2)."""
        return np.array(self._positions, dtype=float).reshape(-1, 2)

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Return the name of each observation entry, e.g. ``("px", ..., "range_36")``."""
        beams = tuple(f"range_{i}" for i in range(self._nominal.lidar.n_beams))
        return ("px", "py", "cos_psi", "sin_psi", "goal_dx", "goal_dy") + beams

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsArray, dict[str, Any]]:
        """Return the first observation and info of a new episode.

        Parameters
        ----------
        seed : int, optional
            Seeds `np_random` (scenario draw and noise); None continues the generator.
        options : dict, optional
            ``{"scenario_seed": int}`` picks that randomised layout instead of drawing one
            (only with ``randomize=True``); no other keys are accepted.

        Returns
        -------
        observation : ndarray of float32, shape (6 + n_beams,)
        info : dict
            ``"state"`` (true state, (4,)), ``"clearance"`` (m), ``"goal_distance"`` (m),
            ``"scenario_seed"`` (int, or None for a fixed layout).

        Raises
        ------
        TypeError, ValueError
            Bad ``options``.
        RuntimeError
            The scenario factory changed the robot, lidar, bounds or inputs.
        """
        super().reset(seed=seed)
        opts = self._check_options(options)
        if self.randomize:
            assert self._factory is not None
            s_seed = opts.get("scenario_seed")
            if s_seed is None:
                s_seed = int(self.np_random.integers(0, 2**31 - 1))
            self._scenario = self._draw(s_seed)
            self._scenario_seed = s_seed
        else:
            self._scenario, self._scenario_seed = self._nominal, None
        self._obstacles = None
        self._state = np.array(self._scenario.start, dtype=float)
        self._positions = [self._state[:2].copy()]
        self._steps = 0
        self._done = False
        obs = self._observe(self._state)
        info = {
            "state": self._state.copy(),
            "clearance": float(self.world.clearance(self._state[:2])),
            "goal_distance": self._goal_distance(self._state),
            "scenario_seed": self._scenario_seed,
        }
        return obs, info

    def step(self, action: Any) -> tuple[ObsArray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Return observation, reward, terminated, truncated and info after one action.

        Parameters
        ----------
        action : array_like, shape (2,) or (horizon, 2)
            The next input (``action="input"``) or a plan whose first row is applied
            (``action="plan"``); clipped to the input bounds.

        Returns
        -------
        observation : ndarray of float32, shape (6 + n_beams,)
        reward : float
            `NavReward` of the step.
        terminated : bool
            Collision (footprint clearance < 0) or goal reached.
        truncated : bool
            ``max_steps`` steps taken without termination.
        info : dict
            ``"state"`` (true next state, (4,)), ``"applied_input"`` (the clipped input,
            (2,)), ``"clearance"`` (m), ``"goal_distance"`` (m), ``"collision"``,
            ``"goal_reached"`` (bool), ``"step"`` (steps taken).

        Raises
        ------
        TypeError, ValueError
            A non-numeric action, a wrong shape, NaN or inf.
        RuntimeError
            Before `reset`, or after the episode ended.
        """
        if self._state is None or self._done:
            raise RuntimeError("the episode has not started or has ended: call reset()")
        u = self._input(action)
        x = self._robot.step(self._state, u, self.np_random)
        d_prev = self._goal_distance(self._state)
        d_next = self._goal_distance(x)
        clearance = float(self.world.clearance(x[:2]))
        collided = clearance < 0.0
        reached = (not collided) and bool(self.world.reached_goal(x[:2]))
        reward = self.reward_fn(d_prev, d_next, collided=collided, reached=reached)
        self._state = x
        self._positions.append(x[:2].copy())
        self._steps += 1
        terminated = collided or reached
        truncated = (not terminated) and self._steps >= self.max_steps
        self._done = terminated or truncated
        info = {
            "state": x.copy(),
            "applied_input": u.copy(),
            "clearance": clearance,
            "goal_distance": d_next,
            "collision": collided,
            "goal_reached": reached,
            "step": self._steps,
        }
        return self._observe(x), reward, terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        """Return an RGB image of the world and the trajectory, or None without render mode.

        Returns
        -------
        ndarray of uint8, shape (480, 480, 3), or None
            With ``render_mode="rgb_array"``: obstacles, goal, path so far and the robot's
            footprint and heading.

        Raises
        ------
        ImportError
            matplotlib is not installed.
        """
        if self.render_mode is None:
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from zonoreach.sim.plotting import plot_pose

        if self._figure is None:
            # A pyplot-free figure: no global state, safe in worker processes.
            self._figure = Figure(figsize=(4.8, 4.8), dpi=100)
            FigureCanvasAgg(self._figure)
        fig = self._figure
        fig.clear()
        x = self._scenario.start if self._state is None else self._state
        path = self.trajectory if self._positions else None
        plot_pose(self.world, x, path, fig.add_axes((0.0, 0.0, 1.0, 1.0)))
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])

    def close(self) -> None:
        """Release the render figure (calling it twice is fine)."""
        self._figure = None
        super().close()

    # ------------------------------------------------------------------ internals
    def _check_options(self, options: Any) -> dict[str, Any]:
        if options is None:
            return {}
        if not isinstance(options, Mapping):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = set(options) - {"scenario_seed"}
        if unknown:
            raise ValueError(f"options has unknown keys {sorted(unknown)}; known: scenario_seed")
        out = dict(options)
        s = out.get("scenario_seed")
        if s is not None:
            if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
                raise TypeError(f"options['scenario_seed'] must be an int >= 0, got {s!r}")
            if not self.randomize:
                raise ValueError("options['scenario_seed'] needs randomize=True")
            out["scenario_seed"] = int(s)
        return out

    def _draw(self, seed: int) -> Scenario:
        s = self._scenarios.get(seed)
        if s is None:
            assert self._factory is not None
            s = self._factory(seed=seed, randomize=True)
            if not isinstance(s, Scenario):
                raise RuntimeError(f"the scenario factory returned {type(s).__name__}")
            if _signature(s) != self._signature:
                raise RuntimeError(
                    f"scenario drawn with seed {seed} changes the robot, dt, lidar, input "
                    "bounds or arena bounds of the nominal scenario"
                )
            if len(self._scenarios) >= _SCENARIO_CACHE:
                self._scenarios.clear()
            self._scenarios[seed] = s
        return s

    def _input(self, action: Any) -> FloatArray:
        a = as_float_array(action, "action")
        shape = self.action_space.shape
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action must be finite (no NaN or inf)")
        first = a if self.action_kind == "input" else a[0]
        return np.clip(first, self._lo, self._hi)

    def _goal_distance(self, x: FloatArray) -> float:
        g = self.world.goal
        return float(math.hypot(g[0] - x[0], g[1] - x[1]))

    def _observe(self, x: FloatArray) -> ObsArray:
        scan = self._scenario.lidar.scan(self.world, x, self.np_random)
        psi = math.atan2(x[3], x[2])
        g = self.world.goal
        head = [x[0], x[1], math.cos(psi), math.sin(psi), g[0] - x[0], g[1] - x[1]]
        return np.concatenate([head, scan.ranges]).astype(np.float32)


# ---------------------------------------------------------------------- wrapper
class SafetyFilterWrapper(gymnasium.Wrapper[ObsArray, ActArray, ObsArray, ActArray]):
    """Return the environment's steps with every action passed through a safety filter.

    Each `step` turns the action into a plan (``action="input"``: the input repeated
    over ``env.horizon`` steps; ``action="plan"``: the plan itself), calls
    ``filter.step(state, plan, env.filter_obstacles)`` (`zonoreach.adjust.SafetyFilter`,
    the obstacles of the map inflated by the footprint) and sends the filtered input to
    the environment: as the action for ``"input"``, or as the first row of the filtered
    plan (the rest of the verified plan, padded with braking) for ``"plan"``. The filter
    is reset on every `reset`. A NaN or inf in an action does not raise: the filter
    rejects the plan and applies its backup.

    Parameters
    ----------
    env : gymnasium.Env
        A `ZonoreachNavEnv`, possibly wrapped (e.g. by `gymnasium.make`).
    arm : {"zonoreach", "one-step", "none"}, default "zonoreach"
        Filter of `zonoreach.sim.make_filter`: the whole tube plus one braking step, only
        the next set, or no check (the first input clipped to the input box). All three
        use the whole input box (`make_filter`'s default preset ``"full"``); pass
        ``first_step_hi=[0.1, 0.5]`` for the paper's first-step cap.
    model : {"auto", "affine", "lifted", "scheduled"} or ReachModel, default "auto"
        Reach model: a kind for `zonoreach.sim.make_model` (fitted to 600 offline
        transitions of the environment's robot) or a fitted model.
    **filter_overrides
        Keyword arguments of `SafetyFilter` replacing `make_filter`'s defaults, e.g.
        ``first_step_hi=[0.1, 0.5]`` or ``max_iter=20``.

    Attributes
    ----------
    filter : SafetyFilter or Unfiltered
        The safety layer.
    last_result : FilterResult or None
        The filter's full result of the last step (tube, timings, report).

    Raises
    ------
    TypeError
        ``env`` does not unwrap to a `ZonoreachNavEnv`, or a bad model or override.
    ValueError
        Unknown ``arm`` or model kind.

    Notes
    -----
    ``info`` of `step` gains ``"filter_status"`` (``"verified"``, ``"adjusted"``,
    ``"backup"``; ``"unchecked"`` or ``"brake"`` for ``arm="none"``), ``"filter_min_v"``
    (smallest ``v*`` of the checked tube; > 1 means proven collision-free, ``inf``
    without nearby obstacles, ``nan`` when nothing was checked), ``"filter_reason"`` (why
    the backup was used, else None), ``"filter_iterations"`` (adjustment iterations) and
    ``"applied_action"`` (float64, what was sent to the environment; its first row is
    the input the robot executed).

    Examples
    --------
    >>> env = SafetyFilterWrapper(ZonoreachNavEnv("cubic"))
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0]))
    >>> info["filter_status"], info["applied_action"].tolist()
    ('verified', [0.5, 0.0])
    """

    def __init__(
        self,
        env: gymnasium.Env[ObsArray, ActArray],
        arm: str = "zonoreach",
        model: Any = "auto",
        **filter_overrides: Any,
    ) -> None:
        if not isinstance(env, gymnasium.Env):
            raise TypeError(f"env must be a gymnasium.Env, got {type(env).__name__}")
        base = env.unwrapped
        if not isinstance(base, ZonoreachNavEnv):
            raise TypeError(f"env must unwrap to a ZonoreachNavEnv, got {type(base).__name__}")
        if arm not in ARMS:
            raise ValueError(f"arm must be one of {ARMS}, got {arm!r}")
        super().__init__(env)
        self._base = base
        if isinstance(model, str):
            if model not in MODEL_KINDS:
                raise ValueError(
                    f"model must be one of {MODEL_KINDS} or a ReachModel, got {model!r}"
                )
            # The unfiltered arm never reads the model: skip the fit.
            model = None if arm == "none" else make_model(base.robot, model)
        self.filter = make_filter(arm, cast(Any, model), base.scenario, **filter_overrides)
        self.last_result: Any = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsArray, dict[str, Any]]:
        """Return the environment's `reset` (`ZonoreachNavEnv.reset`); the filter is reset too."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.filter.reset(self._base.state)
        self.last_result = None
        return obs, info

    def step(self, action: Any) -> tuple[ObsArray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Return the environment's `step` for the filtered action, with the filter's info.

        Parameters
        ----------
        action : array_like, shape (2,) or (horizon, 2)
            The agent's input or plan (NaN or inf make the filter brake or back up).

        Returns
        -------
        tuple
            ``(observation, reward, terminated, truncated, info)`` as in
            `ZonoreachNavEnv.step`, ``info`` extended as in the class Notes.

        Raises
        ------
        TypeError, ValueError
            A non-numeric action or a wrong shape.
        RuntimeError
            Before `reset`, or after the episode ended.
        """
        base = self._base
        if base.needs_reset:
            raise RuntimeError("the episode has not started or has ended: call reset()")
        a = as_float_array(action, "action")
        shape = base.action_space.shape
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape}, got {a.shape}")
        plan = np.tile(a, (base.horizon, 1)) if base.action_kind == "input" else a
        result = self.filter.step(base.state, plan, base.filter_obstacles)
        u = np.asarray(result.u, dtype=float)
        sent = u if base.action_kind == "input" else self._plan_action(result, u)
        obs, reward, terminated, truncated, info = self.env.step(sent)
        info = dict(info)
        info.update(
            filter_status=str(result.status),
            filter_min_v=float(result.min_v),
            filter_reason=result.reason,
            filter_iterations=int(result.iterations),
            applied_action=sent.copy(),
        )
        self.last_result = result
        return obs, reward, terminated, truncated, info

    def _plan_action(self, result: Any, u: FloatArray) -> FloatArray:
        """Return the filtered plan as a ``(horizon, 2)`` action: ``u``, then the rest of
        the plan it came from, then braking."""
        H = self._base.horizon
        rest = np.asarray(result.plan, dtype=float)[result.plan_index + 1 :][: H - 1]
        brake = np.asarray(self.filter.brake_input, dtype=float)
        pad = np.tile(brake, (H - 1 - rest.shape[0], 1))
        return np.vstack([u[None, :], rest.reshape(-1, u.shape[0]), pad])


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="zonoreach.sim.gym_env:ZonoreachNavEnv")
