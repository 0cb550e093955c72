"""Issue 16's figures on a robot and feature set the sim does not use.

Run from the repository root: ``python -m benchmarks.own_robot [rounds [obstacles
horizon]]`` (defaults 300, 5, 10). The robot is
the lag unicycle of `tests.datadriven.blackboxes` (dt 0.2 s, state
``[px, py, cos psi, sin psi, v_act]``, the actual speed lagging the command), fitted by
`LiftedReach` on 600 noisy transitions with an 18-monomial feature set of our choosing
(`FEATURES`). The filter step is Table I's adjusting case (a straight plan of ``horizon``
steps into a box, ``obstacles - 1`` more aside; `benchmarks.test_table1.make_case`'s
layout), timed over ``rounds`` steps after a warm-up, against the paper-faithful
baseline (`benchmarks.paper_baseline.paper_step`) in the same process (at 5 obstacles x
10 steps only: it takes seconds per step beyond). Prints the status, the step's median
and p99 (ms), its phases, and the baseline's median and ratio. No timed assertions.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from tests.datadriven.blackboxes import lag_unicycle

from benchmarks.paper_baseline import baseline_ms
from zonoreach.adjust import SafetyFilter
from zonoreach.datadriven import LiftedReach
from zonoreach.sets import Zonotope

#: Regressors ``z = [cos, sin, v_act, v_cmd, omega]``: the constant, the five of them,
#: heading times speed, command and turn rate, heading times speed times turn rate, and
#: the heading's squares and product (18 monomials).
FEATURES = (
    (),
    (0,),
    (1,),
    (2,),
    (3,),
    (4,),
    (0, 2),
    (1, 2),
    (0, 3),
    (1, 3),
    (0, 4),
    (1, 4),
    (0, 2, 4),
    (1, 2, 4),
    (0, 0),
    (1, 1),
    (0, 1),
    (2, 3),
)
X0_HW = [0.01, 0.01, 0.002, 0.002, 0.005]
N_OBSTACLES, HORIZON = 5, 10


def fit() -> tuple[object, LiftedReach]:
    """Return the lag unicycle and its `LiftedReach` (600 samples, `FEATURES`)."""
    box = lag_unicycle()
    data = box.collect(600, rng=0)
    return box, LiftedReach.fit(data, box.W, features=FEATURES, invariant_dims=(0, 1))


def make_filter(box, model) -> SafetyFilter:
    return SafetyFilter(
        model, box.input_lo, box.input_hi, first_step_hi=[0.1, 0.5], x0_halfwidth=X0_HW
    )


def make_case(box, model, n_obstacles: int = N_OBSTACLES, horizon: int = HORIZON):
    """Return ``(x0, plan, obstacles)`` as `benchmarks.test_table1.make_case` lays them out."""
    f = make_filter(box, model)
    x0 = np.array([0.0, 0.0, 1.0, 0.0, 0.1])
    plan = np.tile([0.5, 0.0], (horizon, 1))
    plan[0, 0] = 0.1
    tube = model.reach(f.initial_set(x0), np.vstack([plan, np.zeros((1, 2))]))
    ex, ey = np.eye(5)[0], np.eye(5)[1]
    reach_x = max(Z.support(ex) for Z in tube.sets)
    reach_y = max(Z.support(ey) for Z in tube.sets)
    start_x = tube.sets[1].support(ex)
    ahead = start_x + 0.6 * (reach_x - start_x) + 0.1
    obstacles = [Zonotope.box([ahead, 0.05], [0.1, 0.15])]
    for i in range(n_obstacles - 1):
        side = 1.0 if i % 2 == 0 else -1.0
        obstacles.append(Zonotope.box([0.2 + 0.3 * i, side * (reach_y + 0.4)], [0.1, 0.1]))
    return x0, plan, obstacles


def main(rounds: int = 300, n_obstacles: int = N_OBSTACLES, horizon: int = HORIZON) -> None:
    box, model = fit()
    x0, plan, obstacles = make_case(box, model, n_obstacles, horizon)
    f = make_filter(box, model)
    for _ in range(20):
        f.reset(x0)
        r = f.step(x0, plan, obstacles)
    times, phases = [], {}
    for _ in range(rounds):
        f.reset(x0)
        t = time.perf_counter()
        r = f.step(x0, plan, obstacles)
        times.append(time.perf_counter() - t)
        for k, v in r.timings.items():
            phases.setdefault(k, []).append(v)
    med, p99 = 1e3 * np.median(times), 1e3 * np.percentile(times, 99)
    print(f"lag unicycle, {len(FEATURES)} monomials, {n_obstacles} obstacles x {horizon} steps")
    print(f"status {r.status}, iterations {r.iterations}, min v* {r.min_v:.6f}, u {r.u}")
    print(f"step: median {med:.3f} ms, p99 {p99:.3f} ms ({rounds} rounds)")
    for k, v in phases.items():
        print(f"  {k}: median {1e3 * np.median(v):.3f} ms, p99 {1e3 * np.percentile(v, 99):.3f} ms")
    if (n_obstacles, horizon) == (N_OBSTACLES, HORIZON):
        b = baseline_ms(model, f.initial_set(x0), plan, obstacles, box.input_lo, box.input_hi)
        print(f"paper-faithful baseline: median {b:.1f} ms, {b / med:.0f}x the step's median")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:4]))
