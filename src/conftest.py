"""Shared doctest fixtures of the library's docstrings (pytest's ``doctest_namespace``).

Many examples need the same small model, dataset or observation. They get it from here,
by name, instead of re-building it in each docstring; each recipe is spelled out once in
the docstring named below, and the examples that use a fixture say so in a comment.

- ``integrator_model`` and ``wall`` (and ``Zonotope``), for `zonoreach.adjust`: a planar
  single integrator ``x+ = x + 0.1 u`` (fitted from 40 random transitions) and a wall
  0.4 m ahead of the origin (recipe: `SafetyFilter`'s class docstring);
  ``wall_problem()`` returns a fresh `PlanProblem` of the integrator's 5-step tube from a
  2 cm box against that wall, plans in ``[-1, 1]`` (recipe: `PlanProblem`'s class docstring).
- ``linear_model``: a `LipschitzReach` fitted to 80 noisy transitions of the 2-state,
  1-input ``x+ = A x + B u`` with ``A = [[1, 0.1], [0, 0.9]]``, ``B = [[0], [0.1]]``
  (recipe: `LipschitzReach`'s class docstring); ``linear_system`` is that system, noise-free,
  as a black box (``A``, ``B`` and ``step_many(X, U, rng=None)``, states as rows).
- ``bilinear_model``: a `LiftedReach` fitted to 60 noisy transitions of the scalar
  ``x+ = x + 0.1 x u`` with the features ``1, x, u, x u`` (recipe: `LiftedReach`'s class
  docstring).
- ``local_model``: a `LocalReach` fitted to 300 noisy transitions of the same scalar
  system (recipe: `LocalStep`'s class docstring, `zonoreach.experimental.local`).
- ``unicycle_data``: a `Dataset` of 600 noisy unicycle transitions (dt = 0.1 s) from the
  origin at headings all around (recipe: `zonoreach.experimental.local`'s module docstring).
- ``matrix_model``: a `LinearDataDrivenReach` fitted to 40 noisy transitions of
  ``x+ = A x + B u`` with ``A = [[0.9, 0.1], [0, 0.8]]``, ``B = [[0], [1]]`` (recipe:
  `LinearDataDrivenReach`'s class docstring).
- ``open_field(horizon, ...)``: an `Observation` of a unicycle at the origin heading +x,
  the goal 1 m ahead (``goal=``) and nothing in sight: 3 lidar rays at -0.5, 0, 0.5 rad
  (``angles=``) all at the 3.5 m maximum range; inputs ``v in [0, 0.5]`` m/s and
  ``omega in [-0.5, 0.5]`` rad/s.
- ``Still`` and ``Straight``: the constant planners of the `zonoreach.sim` examples
  (recipe: `zonoreach.sim.episode`'s module docstring).

The models are built once per session (they are immutable; their caches only memoise).
"""

from typing import Any

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _integrator_world(doctest_namespace: dict) -> None:
    from zonoreach.datadriven import Dataset, LipschitzReach
    from zonoreach.sets import Zonotope

    rng = np.random.default_rng(0)
    X, U = rng.uniform(-1, 1, (2, 200)), rng.uniform(-1, 1, (2, 200))
    doctest_namespace["integrator_model"] = LipschitzReach.fit(
        Dataset(X, X + 0.1 * U, U),
        Zonotope.box([0.0, 0.0], [1e-3, 1e-3]),
        invariant_dims=(0, 1),
    )
    doctest_namespace["wall"] = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    doctest_namespace["Zonotope"] = Zonotope
    doctest_namespace["wall_problem"] = lambda: _wall_problem(
        doctest_namespace["integrator_model"], doctest_namespace["wall"]
    )


def _wall_problem(model: Any, wall: Any) -> Any:
    """A fresh `PlanProblem` of the integrator's 5-step tube from a 2 cm box against the wall
    (recipe: `PlanProblem`'s class docstring)."""
    from zonoreach.adjust.adjustment import PlanProblem
    from zonoreach.adjust.collision import PairEvaluator
    from zonoreach.sets import Zonotope

    zero = model.reach(Zonotope.box([0.0, 0.0], [0.02, 0.02]), np.zeros((5, 2)))
    ev = PairEvaluator([G[:2] for G in zero.generators[1:]], wall)
    return PlanProblem(
        C0=zero.centers,
        J=zero.jacobians,
        lo=np.full((5, 2), -1.0),
        hi=np.full((5, 2), 1.0),
        evaluator=ev,
        dims=(0, 1),
    )


def _linear_model() -> Any:
    from zonoreach.datadriven import Dataset, LipschitzReach
    from zonoreach.sets import Zonotope

    rng = np.random.default_rng(0)
    A, B = np.array([[1.0, 0.1], [0.0, 0.9]]), np.array([[0.0], [0.1]])
    X, U = rng.uniform(-1, 1, (2, 300)), rng.uniform(-1, 1, (1, 300))
    data = Dataset(X, A @ X + B @ U + rng.uniform(-0.01, 0.01, (2, 300)), U)
    return LipschitzReach.fit(data, Zonotope.box([0.0, 0.0], [0.01, 0.01]))


class _LinearSystem:
    """The noise-free ``x+ = A x + B u`` of ``linear_model``, as a black box."""

    A = np.array([[1.0, 0.1], [0.0, 0.9]])
    B = np.array([[0.0], [0.1]])

    def step_many(self, X, U, rng=None):  # type: ignore[no-untyped-def]
        return X @ self.A.T + U @ self.B.T


def _bilinear_model() -> Any:
    from zonoreach.datadriven import Dataset
    from zonoreach.datadriven.lifted import LiftedReach
    from zonoreach.sets import Zonotope

    rng = np.random.default_rng(0)
    X, U = rng.uniform(-1, 1, (1, 200)), rng.uniform(-1, 1, (1, 200))
    data = Dataset(X, X + 0.1 * X * U + rng.uniform(-1e-3, 1e-3, (1, 200)), U)
    return LiftedReach.fit(
        data,
        Zonotope.box([0.0], [1e-3]),
        features=[(), (0,), (1,), (0, 1)],
        invariant_dims=(),
        unit_dims=(),
    )


def _local_model() -> Any:
    from zonoreach.datadriven import Dataset
    from zonoreach.experimental.local import LocalReach
    from zonoreach.sets import Zonotope

    rng = np.random.default_rng(0)
    X, U = rng.uniform(-1, 1, (1, 300)), rng.uniform(-1, 1, (1, 300))
    data = Dataset(X, X + 0.1 * X * U + rng.uniform(-1e-3, 1e-3, (1, 300)), U)
    return LocalReach.fit(data, Zonotope.box([0.0], [1e-3]), invariant_dims=(), unit_dims=())


def _unicycle_data() -> Any:
    from zonoreach.datadriven import Dataset

    rng = np.random.default_rng(0)
    psi, U = rng.uniform(-np.pi, np.pi, 600), rng.uniform([0, -0.5], [0.5, 0.5], (600, 2))
    X = np.stack([np.zeros(600), np.zeros(600), np.cos(psi), np.sin(psi)])
    turn = psi + 0.1 * U[:, 1]
    Xp = np.stack([0.1 * U[:, 0] * X[2], 0.1 * U[:, 0] * X[3], np.cos(turn), np.sin(turn)])
    return Dataset(X, Xp + rng.uniform(-1e-4, 1e-4, Xp.shape), U.T)


def _matrix_model() -> Any:
    from zonoreach.datadriven import Dataset
    from zonoreach.experimental.linear import LinearDataDrivenReach
    from zonoreach.sets import Zonotope

    rng = np.random.default_rng(0)
    A, B = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[0.0], [1.0]])
    X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (1, 40))
    Xp = A @ X + B @ U + rng.uniform(-0.01, 0.01, (2, 40))
    return LinearDataDrivenReach.fit(Dataset(X, Xp, U), Zonotope.box([0.0, 0.0], [0.01, 0.01]))


def _open_field(horizon: int, goal: Any = (1.0, 0.0), angles: Any = (-0.5, 0.0, 0.5)) -> Any:
    from zonoreach.observation import Observation

    angles = np.asarray(angles, dtype=float)
    return Observation(
        state=np.array([0.0, 0.0, 1.0, 0.0]),
        goal=np.asarray(goal, dtype=float),
        goal_radius=0.1,
        lidar_ranges=np.full(angles.shape, 3.5),
        lidar_angles=angles,
        lidar_max_range=3.5,
        horizon=horizon,
        input_lo=np.array([0.0, -0.5]),
        input_hi=np.array([0.5, 0.5]),
    )


@pytest.fixture(scope="session", autouse=True)
def _shared_examples(doctest_namespace: dict) -> None:
    doctest_namespace["linear_model"] = _linear_model()
    doctest_namespace["linear_system"] = _LinearSystem()
    doctest_namespace["bilinear_model"] = _bilinear_model()
    doctest_namespace["local_model"] = _local_model()
    doctest_namespace["unicycle_data"] = _unicycle_data()
    doctest_namespace["matrix_model"] = _matrix_model()
    doctest_namespace["open_field"] = _open_field


class _Still:
    """A planner that always asks for zero inputs (the robot stands still)."""

    def plan(self, obs):  # type: ignore[no-untyped-def]
        return np.zeros((obs.horizon, 2))


class _Straight:
    """A planner that always drives straight ahead at 0.1 m/s."""

    def plan(self, obs):  # type: ignore[no-untyped-def]
        return np.tile([0.1, 0.0], (obs.horizon, 1))


@pytest.fixture(autouse=True)
def _constant_planners(doctest_namespace: dict) -> None:
    # The constant planners of the zonoreach.sim examples, spelled out once in
    # `zonoreach.sim.episode`'s module docstring.
    doctest_namespace["Still"] = _Still
    doctest_namespace["Straight"] = _Straight
