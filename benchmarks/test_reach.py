"""Fit and reach times of the affine (`LipschitzReach`) and lifted (`LiftedReach`) models.

Run: ``PYTHONPATH=src .venv/bin/python -m pytest benchmarks/test_reach.py --benchmark-only
-q -p no:cacheprovider -p no:doctest``.

* fit: unicycle data from `collect_data` with 600 samples (the paper's) and 10^4 samples
  (12 trajectories), ``invariant_dims=(0, 1)``, default options (the Lipschitz estimate
  over all sample pairs dominates both fits).
* reach: one tube from ``R0 = box(x0, (0.05, 0.05, 0.01, 0.01))`` for horizons
  3 / 5 / 10 / 50 under a varying admissible plan, models fitted on 600 samples.
  `LipschitzReach` caches its plan-independent generators per initial-set shape, so its
  repeated calls (as in a filter step) cost the centre recursion only ("lipschitz");
  "lipschitz-cold" clears that cache before every call. `LiftedReach` recomputes every
  set (its generators depend on the plan).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from zonoreach.datadriven import UNICYCLE_FEATURES, Dataset, LiftedReach, LipschitzReach
from zonoreach.sets import Zonotope
from zonoreach.sim.data import collect_data
from zonoreach.sim.robots import Unicycle

if TYPE_CHECKING:
    from pytest_benchmark.fixture import BenchmarkFixture

ROBOT = Unicycle()
W = Zonotope.box(*ROBOT.noise_box)
_DATA: dict[int, Dataset] = {}


def _data(samples: int) -> Dataset:
    if samples not in _DATA:
        _DATA[samples] = collect_data(ROBOT, samples, rng=0)
    return _DATA[samples]


def _fit(kind: str, data: Dataset) -> LipschitzReach | LiftedReach:
    if kind == "lipschitz":
        return LipschitzReach.fit(data, W, invariant_dims=(0, 1))
    return LiftedReach.fit(data, W, features=UNICYCLE_FEATURES, invariant_dims=(0, 1))


@pytest.mark.parametrize("samples", [600, 10_000])
@pytest.mark.parametrize("kind", ["lipschitz", "lifted"])
def test_fit(benchmark: BenchmarkFixture, kind: str, samples: int) -> None:
    benchmark.group = f"fit T={samples}"
    data = _data(samples)
    rounds = 3 if samples > 1000 else 10
    model = benchmark.pedantic(_fit, args=(kind, data), rounds=rounds, iterations=1)
    assert model.n_states == 4


@pytest.mark.parametrize("horizon", [3, 5, 10, 50])
@pytest.mark.parametrize("kind", ["lipschitz", "lipschitz-cold", "lifted"])
def test_reach(benchmark: BenchmarkFixture, kind: str, horizon: int) -> None:
    benchmark.group = f"reach N={horizon}"
    model = _fit(kind.removesuffix("-cold"), _data(600))
    R0 = Zonotope.box(ROBOT.state_from_pose(0.3, -0.2, 0.7), [0.05, 0.05, 0.01, 0.01])
    rng = np.random.default_rng(horizon)
    plan = rng.uniform(ROBOT.input_lo + [0.0, 0.01], ROBOT.input_hi - 0.01, size=(horizon, 2))
    if kind == "lipschitz-cold":  # first call for this initial-set shape: no cached generators
        assert isinstance(model, LipschitzReach)
        cache = model._cache
        tube = benchmark.pedantic(
            model.reach, args=(R0, plan), setup=cache.clear, rounds=200, iterations=1
        )
    else:
        tube = benchmark(model.reach, R0, plan)
    assert len(tube.sets) == horizon + 1
