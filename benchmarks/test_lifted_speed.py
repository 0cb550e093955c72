"""Speed of `LiftedReach.reach`: the compiled (numba) path against the NumPy reference.

Run: ``PYTHONPATH=src .venv/bin/python -m pytest benchmarks/test_lifted_speed.py
--benchmark-only -q -p no:cacheprovider -p no:doctest``.

Unicycle model fitted on 600 samples (`collect_data`, ``invariant_dims=(0, 1)``, default
options), the safety filter's initial set ``box(x0, (0.01, 0.01, 0.002, 0.002))`` and
plans of horizon 3 / 11 / 30 / 50 (admissible inputs, braking in the last step; 11 is
the filter's 10-step plan plus its braking row). Three paths of the same tube, timed in
the same process, interleaved round by round (the machine is shared, so timings drift):
``backend="numba"`` (the default's compiled kernels), ``backend="numpy"`` (the NumPy
`_Engine`, the reference of the compiled path) and `LiftedReach._reference_reach` (the
step-by-step recursion with the validating generic functions). ``extra_info`` holds
their medians in ms, the per-step time of the compiled path in µs, the ratios
``numpy_over_compiled`` and ``reference_over_compiled``, the one-off cost of a model's
first `reach` (``setup_ms``: step data and kernel arguments, compiled kernels already
loaded) and the seconds `zonoreach.datadriven._kernels.load` took in this process
(``load_s``: a compile on a cold cache, a cache load otherwise). No timed assertions;
the tubes of the paths are checked to agree.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING

import numpy as np
import pytest

from zonoreach.datadriven import _kernels
from zonoreach.datadriven.lifted import LiftedReach
from zonoreach.sets import Zonotope
from zonoreach.sim.data import collect_data
from zonoreach.sim.robots import Unicycle

if TYPE_CHECKING:
    from pytest_benchmark.fixture import BenchmarkFixture

ROBOT = Unicycle()
MODEL = LiftedReach.fit(
    collect_data(ROBOT, 600, rng=0), Zonotope.box(*ROBOT.noise_box), invariant_dims=(0, 1)
)
COMPILED = dataclasses.replace(MODEL, backend="numba")
NUMPY = dataclasses.replace(MODEL, backend="numpy")
R0 = Zonotope.box(ROBOT.state_from_pose(0.0, 0.0, 0.3), [0.01, 0.01, 0.002, 0.002])


def _plan(horizon: int) -> np.ndarray:
    rng = np.random.default_rng(horizon)
    plan = rng.uniform(ROBOT.input_lo + [0.0, 0.01], ROBOT.input_hi - 0.01, size=(horizon, 2))
    plan[-1] = 0.0  # the filter's braking step
    return plan


def _median_ms(times: list[float]) -> float:
    return float(np.median(times)) * 1e3


@pytest.mark.parametrize("horizon", [3, 11, 30, 50])
def test_lifted_reach_speed(benchmark: BenchmarkFixture, horizon: int) -> None:
    benchmark.group = "lifted reach"
    t = time.perf_counter()
    _kernels.load()
    first_load = _kernels.compile_seconds() or (time.perf_counter() - t)
    plan = _plan(horizon)
    fast, ref, slow = (
        COMPILED.reach(R0, plan),
        NUMPY.reach(R0, plan),
        MODEL._reference_reach(R0, plan),
    )
    for a, b in zip(fast.sets, ref.sets, strict=True):
        np.testing.assert_allclose(a.generators, b.generators, rtol=1e-12, atol=1e-12)
    for a, b in zip(fast.sets, slow.sets, strict=True):
        np.testing.assert_allclose(a.center, b.center, rtol=0, atol=1e-12)
    rounds = 40 if horizon > 11 else 120
    t_fast, t_numpy, t_ref = [], [], []
    for _ in range(rounds):  # interleaved: all see the same load
        t = time.perf_counter()
        COMPILED.reach(R0, plan)
        t_fast.append(time.perf_counter() - t)
        t = time.perf_counter()
        NUMPY.reach(R0, plan)
        t_numpy.append(time.perf_counter() - t)
        t = time.perf_counter()
        MODEL._reference_reach(R0, plan)
        t_ref.append(time.perf_counter() - t)
    setup = []
    for _ in range(10):
        fresh = dataclasses.replace(COMPILED)  # no cached step data
        t = time.perf_counter()
        fresh._engine_ready()
        setup.append(time.perf_counter() - t)
    fast_ms = _median_ms(t_fast)
    benchmark.extra_info.update(
        horizon=horizon,
        compiled_ms=fast_ms,
        compiled_us_per_step=1e3 * fast_ms / horizon,
        numpy_ms=_median_ms(t_numpy),
        reference_ms=_median_ms(t_ref),
        numpy_over_compiled=_median_ms(t_numpy) / fast_ms,
        reference_over_compiled=_median_ms(t_ref) / fast_ms,
        setup_ms=_median_ms(setup),
        load_s=first_load,
    )
    tube = benchmark.pedantic(
        COMPILED.reach, args=(R0, plan), rounds=rounds, iterations=1, warmup_rounds=3
    )
    assert len(tube.sets) == horizon + 1
