"""What the adjustment tests share: the planar integrator, its random scenes, and v* by LPs.

`integrator_model` (the fixture in tests/adjust/conftest.py) is the `LipschitzReach` of
the `Integrator` black box; `random_scene` (`random_scenes`: many) draws the initial set
and obstacle the gradient and linearisation tests check it on; `lp_values` is the
independent ``v*`` those tests compare the adjustment's values against.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from zonoreach.datadriven import Dataset, LipschitzReach
from zonoreach.sets import Zonotope, solve_emptiness

#: Time step of the integrator (s).
DT = 0.1


class Integrator:
    """A planar single integrator black box x+ = x + dt u + w (strongly steerable)."""

    input_lo = np.array([-0.5, -0.5])
    input_hi = np.array([0.5, 0.5])
    noise = 1e-4

    def step_many(self, X: Any, U: Any, rng: np.random.Generator | None = None) -> Any:
        W = 0.0 if rng is None else rng.uniform(-self.noise, self.noise, size=X.shape)
        return X + DT * U + W


def fit_integrator() -> LipschitzReach:
    """The `LipschitzReach` of 400 random `Integrator` transitions (seed 0): states in
    ``[-1, 1]^2``, inputs in ``[-0.5, 0.5]^2``, W the noise box, input half-width 5 mm/s."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, size=(400, 2))
    U = rng.uniform(-0.5, 0.5, size=(400, 2))
    Xp = Integrator().step_many(X, U, rng)
    W = Zonotope.box([0.0, 0.0], [Integrator.noise, Integrator.noise])
    return LipschitzReach.fit(
        Dataset(X.T, Xp.T, U.T), W, invariant_dims=(0, 1), input_halfwidth=0.005
    )


def random_scene(rng: np.random.Generator) -> tuple[Zonotope, list[Zonotope]]:
    """A 1 cm box around a point within 0.2 m of the origin, and one box obstacle (half-
    widths 5-20 cm) centred in ``[0, 0.4]^2``: near enough that some plans touch it."""
    R0 = Zonotope.box(rng.uniform(-0.2, 0.2, 2), [0.01, 0.01])
    return R0, [Zonotope.box(rng.uniform(0.0, 0.4, 2), rng.uniform(0.05, 0.2, 2))]


def random_scenes(
    seed: int, count: int
) -> Iterator[tuple[np.random.Generator, Zonotope, list[Zonotope]]]:
    """Yield ``count`` `random_scene` draws of one generator seeded ``seed``, each with the
    generator (the caller draws its plans from it between scenes)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (rng, *random_scene(rng))


def lp_values(model: Any, R0: Zonotope, plan: Any, obstacles: list[Zonotope]) -> Any:
    """Independent ``v*``: a fresh tube and one emptiness LP per (set, obstacle) pair, in
    the order set 1 with every obstacle, set 2, ..."""
    tube = model.reach(R0, plan)
    out = []
    for Z in tube.sets[1:]:
        for ob in obstacles:
            C = Z.project((0, 1)) & ob
            out.append(solve_emptiness(C.A, C.b).v)
    return np.array(out)
