"""Where a compiled `LiftedReach.reach` spends its time: the kernel's steps, its call, Python.

Run: ``PYTHONPATH=src .venv/bin/python -m pytest benchmarks/test_lifted_overhead.py
--benchmark-only -q -p no:cacheprovider -p no:doctest``.

Table I's model (`zonoreach.sim.episode.make_model` of the unicycle, 600 samples, the
sim's features) and the safety filter's call of Table I: its initial set (half-widths
0.01, 0.01, 0.002, 0.002) and a 10-step plan plus the braking row (11 steps). Timed in
the same process, interleaved round by round (the machine is shared): the whole
``reach``, the bare kernel call `zonoreach.datadriven._kernels.reach_steps` on prepared
arguments, and the same call with an empty plan (the compiled call and the kernel's
set-up, no step).
``extra_info`` holds their medians in µs, ``kernel_us_per_step`` = (kernel - empty
call) / steps and ``python_us_per_call`` = reach - kernel (validation, output arrays,
the tube's N + 1 zonotopes). No timed assertions; the compiled tube is checked against
the NumPy reference.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING

import numpy as np

from zonoreach.adjust import SafetyFilter
from zonoreach.datadriven import _kernels
from zonoreach.sim import Unicycle
from zonoreach.sim.episode import make_model

if TYPE_CHECKING:
    from pytest_benchmark.fixture import BenchmarkFixture

ROBOT = Unicycle()
MODEL = dataclasses.replace(make_model(ROBOT, "lifted", samples=600, seed=0), backend="numba")
FILTER = SafetyFilter(
    MODEL, ROBOT.input_lo, ROBOT.input_hi, x0_halfwidth=[0.01, 0.01, 0.002, 0.002]
)
R0 = FILTER.initial_set(ROBOT.state_from_pose(0.0, 0.0, 0.0))
PLAN = np.vstack([np.tile([0.5, 0.0], (10, 1)), np.zeros((1, 2))])


def _kernel_args(plan: np.ndarray) -> tuple[object, ...]:
    """The arguments `_Kernel.reach` passes to `reach_steps` (fresh output arrays)."""
    k = MODEL._engine_ready().kernel
    assert k is not None
    N, n, m, d = plan.shape[0], k.n, k.m, k.d
    return (
        0,
        plan.copy(),
        R0.center.copy(),
        R0.generators.copy(),
        k.ints,
        k.fconst,
        k.iconst,
        np.empty((N + 1, n)),
        np.empty((N + 1, n)),
        np.empty((N, k.row)),
        np.empty(N + 1, dtype=np.int64),
        np.empty((N, d + 1)),
        np.empty(N),
        np.empty(N),
        np.zeros((N + 1, N, n, m)),
        np.zeros(d + m),
    )


def test_lifted_reach_overhead(benchmark: BenchmarkFixture) -> None:
    benchmark.group = "lifted reach parts"
    fast = MODEL.reach(R0, PLAN)
    ref = dataclasses.replace(MODEL, backend="numpy").reach(R0, PLAN)
    for a, b in zip(fast.sets, ref.sets, strict=True):
        np.testing.assert_allclose(a.generators, b.generators, rtol=1e-12, atol=1e-12)
    full, empty = _kernel_args(PLAN), _kernel_args(np.zeros((0, 2)))
    assert _kernels.reach_steps(*full) == _kernels.DONE
    times: dict[str, list[float]] = {"reach": [], "kernel": [], "empty": []}
    for _ in range(2000):
        for name, call in (
            ("reach", lambda: MODEL.reach(R0, PLAN)),
            ("kernel", lambda: _kernels.reach_steps(*full)),
            ("empty", lambda: _kernels.reach_steps(*empty)),
        ):
            t = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - t)
    us = {name: float(np.median(t)) * 1e6 for name, t in times.items()}
    benchmark.extra_info.update(
        steps=PLAN.shape[0],
        reach_us=us["reach"],
        kernel_us=us["kernel"],
        empty_call_us=us["empty"],
        kernel_us_per_step=(us["kernel"] - us["empty"]) / PLAN.shape[0],
        python_us_per_call=us["reach"] - us["kernel"],
    )
    tube = benchmark.pedantic(MODEL.reach, args=(R0, PLAN), rounds=200, warmup_rounds=5)
    assert len(tube.sets) == PLAN.shape[0] + 1
