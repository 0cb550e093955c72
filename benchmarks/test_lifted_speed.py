"""Speed of `LiftedReach.reach` (the array fast path) against its step-by-step reference.

Run: ``PYTHONPATH=src .venv/bin/python -m pytest benchmarks/test_lifted_speed.py
--benchmark-only -q -p no:cacheprovider -p no:doctest``.

Unicycle model fitted on 600 samples (`collect_data`, ``invariant_dims=(0, 1)``, default
options), the safety filter's initial set ``box(x0, (0.01, 0.01, 0.002, 0.002))`` and
plans of horizon 3 / 10 / 30 (admissible inputs, braking in the last step). The
reference is `LiftedReach._reference_reach`, the same recursion step by step with the
validating generic functions (the implementation `reach` had before its fast path). Both
are timed in the same process, interleaved round by round (the machine is shared, so
timings drift); ``extra_info`` holds their medians in ms, the ratio ``speedup`` and the
one-off cost of the precomputation on a model's first `reach` (``setup_ms``). No timed
assertions; the tubes of both paths are checked to agree.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING

import numpy as np
import pytest

from zonoreach.datadriven.lifted import LiftedReach, _Engine
from zonoreach.sets import Zonotope
from zonoreach.sim.data import collect_data
from zonoreach.sim.robots import Unicycle

if TYPE_CHECKING:
    from pytest_benchmark.fixture import BenchmarkFixture

ROBOT = Unicycle()
MODEL = LiftedReach.fit(
    collect_data(ROBOT, 600, rng=0), Zonotope.box(*ROBOT.noise_box), invariant_dims=(0, 1)
)
R0 = Zonotope.box(ROBOT.state_from_pose(0.0, 0.0, 0.3), [0.01, 0.01, 0.002, 0.002])


def _plan(horizon: int) -> np.ndarray:
    rng = np.random.default_rng(horizon)
    plan = rng.uniform(ROBOT.input_lo + [0.0, 0.01], ROBOT.input_hi - 0.01, size=(horizon, 2))
    plan[-1] = 0.0  # the filter's braking step
    return plan


def _median_ms(times: list[float]) -> float:
    return float(np.median(times)) * 1e3


@pytest.mark.parametrize("horizon", [3, 10, 30])
def test_lifted_reach_speed(benchmark: BenchmarkFixture, horizon: int) -> None:
    benchmark.group = "lifted reach"
    plan = _plan(horizon)
    fast, ref = MODEL.reach(R0, plan), MODEL._reference_reach(R0, plan)
    for a, b in zip(fast.sets, ref.sets, strict=True):
        np.testing.assert_allclose(a.generators, b.generators, rtol=0, atol=1e-12)
    rounds = 60 if horizon > 10 else 150
    t_fast, t_ref = [], []
    for _ in range(rounds):  # interleaved: both see the same load
        t = time.perf_counter()
        MODEL.reach(R0, plan)
        t_fast.append(time.perf_counter() - t)
        t = time.perf_counter()
        MODEL._reference_reach(R0, plan)
        t_ref.append(time.perf_counter() - t)
    setup = []
    for _ in range(10):
        fresh = dataclasses.replace(MODEL)  # no cached step data
        t = time.perf_counter()
        _Engine(fresh)
        setup.append(time.perf_counter() - t)
    benchmark.extra_info.update(
        horizon=horizon,
        fast_ms=_median_ms(t_fast),
        reference_ms=_median_ms(t_ref),
        speedup=_median_ms(t_ref) / _median_ms(t_fast),
        setup_ms=_median_ms(setup),
    )
    tube = benchmark.pedantic(
        MODEL.reach, args=(R0, plan), rounds=rounds, iterations=1, warmup_rounds=3
    )
    assert len(tube.sets) == horizon + 1
