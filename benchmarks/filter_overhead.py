"""The filter's own cost: one Table I step with the model's ``reach`` taken out.

Run from the repository root: ``python -m benchmarks.filter_overhead``. For the 5 x 10,
100 x 10 and 5 x 50 adjusting cells of `benchmarks.test_table1` (default LiftedReach),
prints the thread CPU time of a whole step and of the step with ``reach`` memoised (every
plan's tube computed once, so what is left is the filter: checks, adjustment, re-check),
plus the reach time per step. Thread CPU time is used because the machine is shared:
wall time under load measures the neighbours.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks.test_table1 import _filter, _fit, make_case


def main() -> None:
    model = _fit("lifted")
    reach = type(model).reach
    memo: dict[tuple[bytes, bytes], object] = {}
    spent = [0.0]

    def memo_reach(self, R0, plan):
        key = (R0.center.tobytes(), np.asarray(plan).tobytes())
        if key not in memo:
            memo[key] = reach(self, R0, plan)
        return memo[key]

    def timed_reach(self, R0, plan):
        t = time.thread_time()
        out = reach(self, R0, plan)
        spent[0] += time.thread_time() - t
        return out

    for n_obs, horizon in ((5, 10), (100, 10), (5, 50)):
        x0, plan, obstacles = make_case(model, n_obs, horizon, True)
        f = _filter(model)
        rounds = 200 if horizon == 10 else 20
        try:
            type(model).reach = memo_reach
            for _ in range(3):
                f.reset(x0)
                f.step(x0, plan, obstacles)
            own = []
            for _ in range(rounds):
                f.reset(x0)
                t = time.thread_time()
                res = f.step(x0, plan, obstacles)
                own.append(time.thread_time() - t)
            type(model).reach = timed_reach
            spent[0], full = 0.0, []
            for _ in range(rounds // 5):
                f.reset(x0)
                t = time.thread_time()
                f.step(x0, plan, obstacles)
                full.append(time.thread_time() - t)
        finally:
            type(model).reach = reach
        own_ms, full_ms = 1e3 * np.array(own), 1e3 * np.array(full)
        print(
            f"{n_obs:3d} obstacles x {horizon:2d} steps: filter without reach median "
            f"{np.median(own_ms):.3f} ms, p99 {np.percentile(own_ms, 99):.3f} ms | whole step "
            f"median {np.median(full_ms):.2f} ms, reach {1e3 * spent[0] / len(full):.2f} ms "
            f"| {res.status}, {res.iterations} iterations"
        )


if __name__ == "__main__":
    main()
