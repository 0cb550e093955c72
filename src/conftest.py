"""Shared doctest fixtures of the library's docstrings (pytest's ``doctest_namespace``).

Many examples in `zonoreach.adjust` need the same small world: a planar single integrator
``x+ = x + 0.1 u`` (fitted from 40 random transitions) and a wall 0.4 m ahead of the
origin. They get it as ``integrator_model`` and ``wall`` (and ``Zonotope``) instead of
re-building it in each docstring; its recipe is spelled out once, in `SafetyFilter`'s
class docstring.
"""

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _integrator_world(doctest_namespace: dict) -> None:
    from zonoreach.datadriven import Dataset, LipschitzReach
    from zonoreach.sets import Zonotope

    rng = np.random.default_rng(0)
    X, U = rng.uniform(-1, 1, (2, 40)), rng.uniform(-1, 1, (2, 40))
    doctest_namespace["integrator_model"] = LipschitzReach.fit(
        Dataset(X, X + 0.1 * U, U),
        Zonotope.box([0.0, 0.0], [1e-3, 1e-3]),
        invariant_dims=(0, 1),
    )
    doctest_namespace["wall"] = [Zonotope.box([0.45, 0.0], [0.05, 0.3])]
    doctest_namespace["Zonotope"] = Zonotope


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
