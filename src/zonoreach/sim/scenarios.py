"""The paper's three evaluation environments, optionally randomised per seed.

* `cubic_world`: the TurtleBot3 world with cubic obstacles (Gazebo ``turtlebot3_world``
  in spirit: a 3 x 3 grid of 0.3-0.5 m boxes between start and goal in a walled arena),
  37 beams over +-90 degrees, horizon 3, d = 1.0 m.
* `house_world`: a furnished house (outer walls, interior walls with doorways, box and
  polygon furniture), 19 beams over +-45 degrees, horizon 3, d = 1.0 m; the goal
  ``(-3, 4)`` is the one in the paper's prompt.
* `jetracer_lab`: a motion-capture lab with a few boxes, a kinematic-bicycle robot,
  horizon 5, d = 2.0 m.

Each scenario is described as data, a `ScenarioSpec` in `SCENARIOS` (obstacles, start,
goal, arena, sensor, horizon, robot kind, and how far randomisation may move things), and
one builder, `ScenarioSpec.build`, turns any of them into a frozen `Scenario`
(``SCENARIOS["cubic"].build(seed=3, randomize=True)``; the functions above are shorthands).
With ``randomize=True`` the movable obstacles'
positions and sizes and the start and goal are perturbed with ``np.random.default_rng(seed)``
and re-drawn until the start has a clearance margin, the goal lies clear of every
obstacle and a grid search proves a collision-free path for the footprint from start to
goal; the same seed always gives the same scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from zonoreach._validation import as_nonnegative_float, as_positive_int, as_vector, readonly
from zonoreach.observation import Observation
from zonoreach.sim.geometry import Obstacle, _field_equality
from zonoreach.sim.lidar import Lidar, _observe_with
from zonoreach.sim.world import World

__all__ = [
    "Jitter",
    "SCENARIOS",
    "STEP_LIMIT_FACTOR",
    "Scenario",
    "ScenarioSpec",
    "cubic_world",
    "house_world",
    "jetracer_lab",
]

FloatArray = NDArray[np.float64]

#: Smallest footprint clearance (m) of every scenario's start, nominal or randomised.
START_MARGIN = 0.3
#: Smallest footprint clearance (m) of every scenario's goal point.
GOAL_MARGIN = 0.1
#: Re-draws allowed before a randomised scenario gives up.
_MAX_TRIES = 200
#: Grid spacing (m) of the path-existence check on randomised scenarios.
_GRID = 0.05
#: Step limit of the built-in scenarios: this many times the steps needed to drive the
#: shortest collision-free path at full speed (`Scenario.step_limit`).
STEP_LIMIT_FACTOR = 2.0

_UNICYCLE_INPUTS = (("v", "omega"), (0.0, -0.5), (0.5, 0.5))
_BICYCLE_INPUTS = (("v", "steering"), (0.0, -0.4), (0.5, 0.4))


@_field_equality(hashable=False)
@dataclass(frozen=True, eq=False)
class Scenario:
    """A ready-to-run evaluation case: world, start, sensor and the filter's settings.

    Parameters
    ----------
    name : str
        Scenario name (``"cubic"``, ``"house"``, ``"jetracer"`` for the built-ins).
    world : World
        Obstacles, goal, footprint radius and walls.
    start : ndarray, shape (4,)
        Initial state ``[px, py, cos psi, sin psi]``.
    lidar : Lidar
        The robot's lidar.
    horizon : int
        Planning horizon N (steps).
    robot : {"unicycle", "bicycle"}
        Robot kind (`zonoreach.sim.robots.Unicycle` or ``KinematicBicycle``).
    detection_distance : float
        Obstacle detection distance d (m).
    dt : float
        Sample time (s).
    max_steps : int
        Episode length limit (steps).
    input_lo, input_hi : ndarray, shape (2,)
        Input bounds of the robot kind (filter bounds after the first step).
    input_names : tuple of str
        Names of the inputs.
    seed : int or None
        Seed the scenario was drawn with (None if not randomised or unseeded).
    randomized : bool
        Whether obstacles, start and goal were perturbed.
    path_length : float or None
        Length (m) of a short collision-free path of the footprint from start to goal
        (`World.shortest_path`, an upper bound on the shortest one within a few %); the
        built-in scenarios set it and derive ``max_steps`` from it (`step_limit`).

    Examples
    --------
    >>> s = cubic_world()
    >>> s.robot, s.horizon, s.lidar.n_beams, s.detection_distance
    ('unicycle', 3, 37, 1.0)
    >>> bool(s.world.clearance(s.start[:2]) >= 0.3)
    True
    """

    name: str
    world: World
    start: FloatArray
    lidar: Lidar
    horizon: int
    robot: str
    detection_distance: float
    dt: float = 0.1
    max_steps: int = 600
    input_lo: FloatArray = field(default_factory=lambda: np.array(_UNICYCLE_INPUTS[1]))
    input_hi: FloatArray = field(default_factory=lambda: np.array(_UNICYCLE_INPUTS[2]))
    input_names: tuple[str, ...] = _UNICYCLE_INPUTS[0]
    seed: int | None = None
    randomized: bool = False
    path_length: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.world, World):
            raise TypeError(f"world must be a World, got {type(self.world).__name__}")
        if not isinstance(self.lidar, Lidar):
            raise TypeError(f"lidar must be a Lidar, got {type(self.lidar).__name__}")
        if self.robot not in ("unicycle", "bicycle"):
            raise ValueError(f"robot must be 'unicycle' or 'bicycle', got {self.robot!r}")
        x = as_vector(self.start, "start", 4)
        if np.hypot(x[2], x[3]) == 0.0:
            raise ValueError("start has a zero heading vector")
        object.__setattr__(self, "start", readonly(x))
        object.__setattr__(self, "horizon", as_positive_int(self.horizon, "horizon"))
        object.__setattr__(self, "max_steps", as_positive_int(self.max_steps, "max_steps"))
        object.__setattr__(
            self,
            "detection_distance",
            as_nonnegative_float(self.detection_distance, "detection_distance"),
        )
        dt = as_nonnegative_float(self.dt, "dt")
        if dt == 0.0:
            raise ValueError("dt must be > 0")
        object.__setattr__(self, "dt", dt)
        lo = as_vector(self.input_lo, "input_lo", 2)
        hi = as_vector(self.input_hi, "input_hi", 2)
        if np.any(lo > hi):
            raise ValueError("input_lo must be <= input_hi")
        object.__setattr__(self, "input_lo", readonly(lo))
        object.__setattr__(self, "input_hi", readonly(hi))
        if len(self.input_names) != 2:
            raise ValueError("input_names must name the 2 inputs")
        object.__setattr__(self, "input_names", tuple(self.input_names))
        if self.path_length is not None:
            object.__setattr__(
                self, "path_length", as_nonnegative_float(self.path_length, "path_length")
            )

    def step_limit(self, speed: float | None = None, factor: float = STEP_LIMIT_FACTOR) -> int:
        """Return ``ceil(factor * path_length / (speed * dt))``: steps to allow an episode.

        Parameters
        ----------
        speed : float, optional
            Speed (m/s) the robot can keep; default the full speed ``input_hi[0]``. Pass
            the paper's first-step cap (0.1 m/s) for runs that keep it.
        factor : float, default `STEP_LIMIT_FACTOR` (2)
            Allowance over driving the shortest path at ``speed``.

        Returns
        -------
        int

        Raises
        ------
        ValueError
            The scenario has no ``path_length``, or ``speed``/``factor`` is not > 0.

        Examples
        --------
        >>> s = cubic_world()
        >>> s.step_limit() == s.max_steps, bool(abs(s.step_limit(0.1) - 5 * s.max_steps) < 5)
        (True, True)
        """
        if self.path_length is None:
            raise ValueError("scenario has no path_length; set it to derive a step limit")
        v = float(self.input_hi[0]) if speed is None else as_nonnegative_float(speed, "speed")
        f = as_nonnegative_float(factor, "factor")
        if v == 0.0 or f == 0.0:
            raise ValueError("speed and factor must be > 0")
        return max(1, math.ceil(f * self.path_length / (v * self.dt) - 1e-9))

    @property
    def goal(self) -> FloatArray:
        """Return the goal position ``world.goal`` (m), shape (2,)."""
        return self.world.goal

    def observation(self, state: Any = None, step: int = 0, rng: Any = None) -> Observation:
        """Return the planner's observation at ``state`` (default: the start).

        Parameters
        ----------
        state : array_like, shape (4,), optional
            Robot state; None uses `start`.
        step : int, default 0
            Control step index.
        rng : numpy Generator, int or None
            Lidar noise source.

        Returns
        -------
        Observation

        Examples
        --------
        >>> obs = jetracer_lab().observation()
        >>> obs.horizon, obs.input_names
        (5, ('v', 'steering'))
        """
        x = self.start if state is None else state
        return _observe_with(self.world, x, self.lidar, self.horizon, self, step, rng)


# ---------------------------------------------------------------------- helpers
def _state(px: float, py: float, psi: float) -> FloatArray:
    return np.array([px, py, np.cos(psi), np.sin(psi)])


def _check_args(seed: Any, randomize: Any) -> None:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
        raise TypeError(f"seed must be an int or None, got {type(seed).__name__}")
    if not isinstance(randomize, bool):
        raise TypeError(f"randomize must be a bool, got {type(randomize).__name__}")


@dataclass(frozen=True)
class Jitter:
    """How far a randomised scenario perturbs its movable parts (uniform draws)."""

    shift: float  # obstacle centre shift, uniform in [-shift, shift]^2 (m)
    scale: float  # obstacle size factor, uniform in [1 - scale, 1 + scale]
    rotate: float  # polygon rotation, uniform in [-rotate, rotate] (rad)
    start_shift: float  # start position shift (m)
    start_turn: float  # start heading change (rad)
    goal_shift: float  # goal position shift (m)


def _jitter_obstacle(o: Obstacle, rng: np.random.Generator, j: Jitter) -> Obstacle:
    shift = rng.uniform(-j.shift, j.shift, size=2)
    s = rng.uniform(1.0 - j.scale, 1.0 + j.scale, size=2)
    if o.kind == "box":
        assert o.halfwidth is not None
        return Obstacle.box(o.center + shift, o.halfwidth * s, o.name)
    a = rng.uniform(-j.rotate, j.rotate)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    c = o.center
    # One scale factor for polygons keeps their shape (and convexity) under the map.
    V = (o.vertices - c) @ R.T * s[0] + c + shift
    return Obstacle.polygon(V, o.name)


def _connected(world: World, a: FloatArray, b: FloatArray, h: float = _GRID) -> bool:
    """Return whether a collision-free path for the footprint joins a and b (a proof).

    Grid nodes with clearance > h / 2 are free; the segment between two 4-neighbouring free
    nodes is collision-free because each of its points is within h / 2 of an end. So if a
    and b (each clear by more than h / sqrt 2) snap to nodes of one 4-connected free
    component, the polyline a -> nodes -> b proves b reachable for the disk robot. The
    converse can fail only for passages narrower than about the grid spacing.
    """
    assert world.bounds is not None
    x0, x1, y0, y1 = world.bounds
    xs, ys = np.arange(x0, x1 + h / 2, h), np.arange(y0, y1 + h / 2, h)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    free = (world.clearance(np.stack([X.ravel(), Y.ravel()], axis=1)) > h / 2).reshape(X.shape)
    labels, _ = ndimage.label(free)
    ia = (int(np.rint((a[0] - x0) / h)), int(np.rint((a[1] - y0) / h)))
    ib = (int(np.rint((b[0] - x0) / h)), int(np.rint((b[1] - y0) / h)))
    return bool(labels[ia] != 0 and labels[ia] == labels[ib])


def _acceptable(world: World, start: FloatArray) -> bool:
    return bool(
        world.clearance(start[:2]) >= START_MARGIN
        and world.clearance(world.goal) >= GOAL_MARGIN
        and np.hypot(*(world.goal - start[:2])) >= 1.0 + world.goal_radius
        and _connected(world, start[:2], world.goal)
    )


def _draw(
    fixed: tuple[Obstacle, ...],
    movable: tuple[Obstacle, ...],
    start: tuple[float, float, float],
    goal: tuple[float, float],
    world_kwargs: dict[str, Any],
    seed: int | None,
    randomize: bool,
    jitter: Jitter,
) -> tuple[World, FloatArray]:
    """Return the nominal world and start, or a randomised draw that passes the margins."""
    if not randomize:
        world = World(fixed + movable, goal=np.asarray(goal, dtype=float), **world_kwargs)
        x0 = _state(*start)
        if not _acceptable(world, x0):  # pragma: no cover - guards the layouts below
            raise RuntimeError("nominal scenario violates its own start/goal margins")
        return world, x0
    rng = np.random.default_rng(seed)
    for _ in range(_MAX_TRIES):  # rejection sampling; a handful of draws suffices
        obs = tuple(_jitter_obstacle(o, rng, jitter) for o in movable)
        g = np.asarray(goal) + rng.uniform(-jitter.goal_shift, jitter.goal_shift, size=2)
        p = np.asarray(start[:2]) + rng.uniform(-jitter.start_shift, jitter.start_shift, size=2)
        psi = start[2] + rng.uniform(-jitter.start_turn, jitter.start_turn)
        world = World(fixed + obs, goal=g, **world_kwargs)
        x0 = _state(p[0], p[1], psi)
        if _acceptable(world, x0):
            return world, x0
    raise RuntimeError(f"no admissible randomised scenario after {_MAX_TRIES} draws")


# Path lengths of drawn worlds (worlds are immutable and hashable): a scenario rebuilt from
# the same seed does not search its grid again.
_PATH_CACHE: dict[tuple[World, bytes], float] = {}


def _geometry(world: World, x0: FloatArray, v_max: float, dt: float) -> dict[str, Any]:
    """Return the ``path_length`` and ``max_steps`` fields of a built-in scenario."""
    key = (world, x0[:2].tobytes())
    length = _PATH_CACHE.get(key)
    if length is None:
        P = world.shortest_path(x0[:2], world.goal, _GRID)
        length = float(np.hypot(*np.diff(P, axis=0).T).sum())
        if len(_PATH_CACHE) > 512:  # scenarios are cheap to redraw; bound the memory
            _PATH_CACHE.clear()
        _PATH_CACHE[key] = length
    steps = max(1, math.ceil(STEP_LIMIT_FACTOR * length / (v_max * dt) - 1e-9))
    return {"path_length": length, "max_steps": steps}


def _regular_polygon(
    center: tuple[float, float], radius: float, k: int, phase: float
) -> FloatArray:
    a = phase + 2.0 * np.pi * np.arange(k) / k
    return np.asarray(center) + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


# ---------------------------------------------------------------------- the builder
@dataclass(frozen=True, eq=False)
class ScenarioSpec:
    """A scenario described as data; `build` turns it into a `Scenario` (one builder for all).

    Attributes
    ----------
    name : str
        Scenario name (also the world's name).
    fixed : tuple of Obstacle
        Obstacles that randomisation never moves (interior walls).
    movable : tuple of Obstacle
        Obstacles that randomisation shifts, scales and (polygons) rotates.
    start : (float, float, float)
        Nominal start pose ``(px, py, psi)`` (m, m, rad).
    goal : (float, float)
        Nominal goal (m).
    bounds : (xmin, xmax, ymin, ymax)
        Arena walls (m).
    jitter : Jitter
        How far ``randomize=True`` perturbs the movable obstacles, start and goal.
    lidar : Lidar
        The robot's lidar.
    horizon : int
        Planning horizon N (steps).
    robot : {"unicycle", "bicycle"}
        Robot kind; fixes the input names and box.
    detection_distance : float
        Obstacle detection distance d (m).
    robot_radius : float, default 0.105
        Footprint radius (m).
    goal_radius : float, default 0.2
        Goal disk radius (m).
    wall_thickness : float, default 0.2
        Thickness of the arena's wall boxes (m).
    dt : float, default 0.1
        Sample time (s).

    Examples
    --------
    >>> spec = SCENARIOS["cubic"]
    >>> spec.name, len(spec.movable), spec.robot
    ('cubic', 9, 'unicycle')
    >>> spec.build() == cubic_world(), spec(seed=3, randomize=True) == spec.build(3, True)
    (True, True)
    """

    name: str
    fixed: tuple[Obstacle, ...]
    movable: tuple[Obstacle, ...]
    start: tuple[float, float, float]
    goal: tuple[float, float]
    bounds: tuple[float, float, float, float]
    jitter: Jitter
    lidar: Lidar
    horizon: int
    robot: str
    detection_distance: float
    robot_radius: float = 0.105
    goal_radius: float = 0.2
    wall_thickness: float = 0.2
    dt: float = 0.1

    def build(self, seed: int | None = None, randomize: bool = False) -> Scenario:
        """Return the scenario, nominal or (``randomize=True``) drawn from ``seed``.

        A randomised draw is re-drawn until the start has a clearance margin, the goal
        lies clear of every obstacle and a grid search proves a collision-free path for
        the footprint (see the module docstring); the same seed gives the same scenario.

        Parameters
        ----------
        seed : int or None
            Seed for ``randomize``.
        randomize : bool, default False
            Perturb the movable obstacles, the start and the goal by `jitter`.

        Returns
        -------
        Scenario

        Raises
        ------
        TypeError
            If ``seed`` is not an int or None, or ``randomize`` is not a bool.

        Examples
        --------
        >>> s = SCENARIOS["jetracer"].build(seed=1, randomize=True)
        >>> s.name, s.robot, s.randomized, s.seed
        ('jetracer', 'bicycle', True, 1)
        """
        _check_args(seed, randomize)
        world, x0 = _draw(
            self.fixed,
            self.movable,
            self.start,
            self.goal,
            {
                "goal_radius": self.goal_radius,
                "robot_radius": self.robot_radius,
                "bounds": self.bounds,
                "wall_thickness": self.wall_thickness,
                "name": self.name,
            },
            seed,
            randomize,
            self.jitter,
        )
        names, lo, hi = _UNICYCLE_INPUTS if self.robot == "unicycle" else _BICYCLE_INPUTS
        return Scenario(
            name=self.name,
            world=world,
            start=x0,
            lidar=self.lidar,
            horizon=self.horizon,
            robot=self.robot,
            detection_distance=self.detection_distance,
            dt=self.dt,
            **_geometry(world, x0, float(hi[0]), self.dt),
            input_lo=np.array(lo),
            input_hi=np.array(hi),
            input_names=names,
            seed=seed,
            randomized=randomize,
        )

    def __call__(self, seed: int | None = None, randomize: bool = False) -> Scenario:
        """Return ``self.build(seed, randomize)`` (a spec is a scenario factory)."""
        return self.build(seed, randomize)


# ---------------------------------------------------------------------- the scenarios
_CUBE_SIZES = (0.2, 0.25, 0.15)
_CUBE_GRID = (-1.1, 0.0, 1.1)
_JETRACER_START, _JETRACER_GOAL = (-2.3, -1.8), (2.2, 1.6)

#: The built-in scenarios by name, as data.
SCENARIOS: dict[str, ScenarioSpec] = {
    "cubic": ScenarioSpec(
        name="cubic",
        fixed=(),
        movable=tuple(
            Obstacle.box([x, y], [_CUBE_SIZES[(i + j) % 3]] * 2, f"cube_{i}{j}")
            for i, x in enumerate(_CUBE_GRID)
            for j, y in enumerate(_CUBE_GRID)
        ),
        start=(-2.0, -0.5, 0.0),
        goal=(2.0, 0.5),
        bounds=(-2.8, 2.8, -2.8, 2.8),
        jitter=Jitter(0.15, 0.25, 0.0, 0.2, 0.4, 0.25),
        lidar=Lidar(37, np.pi, 3.5),
        horizon=3,
        robot="unicycle",
        detection_distance=1.0,
    ),
    "house": ScenarioSpec(
        name="house",
        fixed=(
            Obstacle.box([-4.4, 1.5], [0.6, 0.075], "wall_hall_west"),
            Obstacle.box([-0.6, 1.5], [1.6, 0.075], "wall_hall_east"),
            Obstacle.box([1.0, 2.6], [0.075, 1.1], "wall_kitchen_south"),
            Obstacle.box([1.0, 5.1], [0.075, 0.4], "wall_kitchen_north"),
        ),
        movable=(
            Obstacle.box([-3.0, -2.35], [1.0, 0.4], "sofa"),
            Obstacle.box([-3.0, -0.8], [0.5, 0.3], "coffee_table"),
            Obstacle.box([1.0, -0.8], [0.45, 0.45], "dining_table"),
            Obstacle.polygon(_regular_polygon((-0.8, -2.2), 0.35, 4, np.pi / 6), "armchair"),
            Obstacle.box([-4.3, 4.4], [0.6, 0.9], "bed"),
            Obstacle.polygon(_regular_polygon((-1.0, 4.8), 0.25, 6, 0.0), "night_stand"),
            Obstacle.box([-0.2, 2.0], [0.6, 0.3], "wardrobe"),
            Obstacle.box([3.0, 3.0], [0.6, 0.3], "kitchen_island"),
            Obstacle.polygon([[3.5, 4.8], [4.8, 4.8], [4.8, 5.4], [3.2, 5.4]], "cabinet"),
        ),
        start=(2.5, -1.5, float(np.pi)),
        goal=(-3.0, 4.0),
        bounds=(-5.0, 5.0, -3.0, 5.5),
        wall_thickness=0.15,
        jitter=Jitter(0.15, 0.15, 0.3, 0.2, 0.4, 0.2),
        lidar=Lidar(19, np.pi / 2, 3.5),
        horizon=3,
        robot="unicycle",
        detection_distance=1.0,
    ),
    "jetracer": ScenarioSpec(
        name="jetracer",
        fixed=(),
        movable=(
            Obstacle.box([-1.0, -0.9], [0.2, 0.2], "box_1"),
            Obstacle.box([0.0, 0.3], [0.25, 0.25], "box_2"),
            Obstacle.box([1.2, -0.6], [0.2, 0.3], "box_3"),
            Obstacle.box([-0.6, 1.4], [0.2, 0.2], "box_4"),
        ),
        start=(
            *_JETRACER_START,
            float(
                np.arctan2(
                    _JETRACER_GOAL[1] - _JETRACER_START[1], _JETRACER_GOAL[0] - _JETRACER_START[0]
                )
            ),
        ),
        goal=_JETRACER_GOAL,
        bounds=(-3.0, 3.0, -2.5, 2.5),
        robot_radius=0.25,
        jitter=Jitter(0.3, 0.2, 0.0, 0.2, 0.3, 0.2),
        lidar=Lidar(37, np.pi, 3.5),
        horizon=5,
        robot="bicycle",
        detection_distance=2.0,
    ),
}
"""The built-in scenarios by name (``"cubic"``, ``"house"``, ``"jetracer"``), as data.

Each value is a `ScenarioSpec`; ``SCENARIOS[name].build(seed, randomize)`` (or calling
the spec) returns the `Scenario`.
"""


def cubic_world(seed: int | None = None, randomize: bool = False) -> Scenario:
    """Return the TurtleBot3 world with cubic obstacles (paper Fig. 2a).

    A 5.6 m x 5.6 m walled arena with a 3 x 3 grid of boxes (side 0.3-0.5 m, centres
    1.1 m apart) between the start ``(-2, -0.5)`` (the Gazebo spawn pose, facing +x) and
    the goal ``(2, 0.5)``; unicycle with footprint radius 0.105 m; 37 beams over +-90
    degrees; horizon 3; d = 1.0 m; dt = 0.1 s.

    Same as ``SCENARIOS["cubic"].build``: parameters, return value and errors as in
    `ScenarioSpec.build`. Here ``randomize=True`` perturbs the box centres (+-0.15 m), their
    sizes (+-25 %), the start (+-0.2 m, +-0.4 rad) and the goal (+-0.25 m).

    Examples
    --------
    >>> s = cubic_world(seed=3, randomize=True)
    >>> s == cubic_world(seed=3, randomize=True), len(s.world.obstacles)
    (True, 9)
    """
    return SCENARIOS["cubic"].build(seed, randomize)


def house_world(seed: int | None = None, randomize: bool = False) -> Scenario:
    """Return the furnished TurtleBot3 house (paper Fig. 2b).

    A 10 m x 8.5 m house (outer walls from the bounds, 0.15 m thick) with an interior wall
    at y = 1.5 m (a 1.6 m doorway at x in [-3.8, -2.2]) and a wall at x = 1 m between the
    bedroom and the kitchen (a 1 m doorway), furnished with boxes (sofa, tables, bed,
    wardrobe, kitchen island) and convex polygons (armchair, night stand, cabinet). The
    robot starts in the living room at ``(2.5, -1.5)`` facing -x; the goal is the
    paper's ``(-3, 4)`` in the bedroom. 19 beams over +-45 degrees; horizon 3;
    d = 1.0 m; dt = 0.1 s.

    Same as ``SCENARIOS["house"].build``: parameters, return value and errors as in
    `ScenarioSpec.build`. Here ``randomize=True`` perturbs the furniture (+-0.15 m, sizes
    +-15 %, polygons rotated +-0.3 rad), the start (+-0.2 m, +-0.4 rad) and the goal
    (+-0.2 m); the walls stay fixed.

    Examples
    --------
    >>> s = house_world()
    >>> s.lidar.n_beams, round(float(np.degrees(s.lidar.fov)))
    (19, 90)
    """
    return SCENARIOS["house"].build(seed, randomize)


def jetracer_lab(seed: int | None = None, randomize: bool = False) -> Scenario:
    """Return the JetRacer motion-capture lab (paper Fig. 2c).

    A 6 m x 5 m walled lab with four boxes between the start ``(-2.3, -1.8)`` (facing
    the goal) and the goal ``(2.2, 1.6)``. The robot is a kinematic bicycle whose state
    is its rear-axle centre, so its footprint disk (radius 0.25 m) must reach past the
    front axle. The lab has motion capture rather than a lidar in the paper; a 37-beam
    +-90 degree lidar is given so that planners see the same observation as elsewhere.
    Horizon 5; d = 2.0 m; dt = 0.1 s.

    Same as ``SCENARIOS["jetracer"].build``: parameters, return value and errors as in
    `ScenarioSpec.build`. Here ``randomize=True`` perturbs the box centres (+-0.3 m), their
    sizes (+-20 %), the start (+-0.2 m, +-0.3 rad) and the goal (+-0.2 m).

    Examples
    --------
    >>> s = jetracer_lab()
    >>> s.robot, s.horizon, s.detection_distance
    ('bicycle', 5, 2.0)
    """
    return SCENARIOS["jetracer"].build(seed, randomize)
