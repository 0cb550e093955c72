"""The adjustment search on a grid of cases: a git revision's `_search.py` against today's.

A scripted measurement (not a unit test), for issue 16's long horizons. Each case is one
filter step of a plan into a box: horizons (sim robot 10, 30, 50; ``--own``: the lag
unicycle of `benchmarks.own_robot`, 10, 20, 30), the box ahead at 0.3 / 0.5 / 0.7 of the
planned path, offset 0 / 0.06 / 0.12 m aside, half-width 0.08 / 0.15 m, headings 0 / 1
rad, 0 or 4 boxes aside, and straight or turning (0.3 rad/s) plans: 144 cases a horizon.
The filter has iteration budgets only (``time_budget=60``), so both searches take the
same path on any machine. Printed per horizon: tubes computed a step (the filter's own
included), the step's mean time (ms), the summed distance of the applied plans to the
planner's (`plan_distance`, a shortened plan padded with braking), how many cases came
closer or farther, and the status transitions (old, new; "prefix": an adjusted plan
shortened by the filter's prefixes).

Run from the repository root::

    PYTHONPATH=src python -m benchmarks.search_grid [--rev REV] [--own] [--loose]
    PYTHONPATH=src python -m benchmarks.search_grid --rev REV --table1 [ROUNDS]

``--rev`` (default ``HEAD``) is the revision whose `zonoreach/adjust/_search.py` is the
"old" search (the rest of the package is today's); ``--loose``: ``strict_coverage=False``.
``--table1``: Table I's adjusting cells 5 x 10 and 5 x 50 (`benchmarks.test_table1`, its
filter and time budget), the old and the new search interleaved step by step in one
process: median and p99 (ms), status, iterations, tubes and the plan's ``min v*``.
"""

from __future__ import annotations

import argparse
import collections
import itertools
import subprocess
import sys
import time
import types
from typing import Any

import numpy as np

from zonoreach.adjust import SafetyFilter, _search
from zonoreach.adjust.adjustment import plan_distance
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle
from zonoreach.sim.episode import make_model

X0_HW = [0.01, 0.01, 0.002, 0.002]
COUNT = {"reach": 0}


def old_search(rev: str) -> types.ModuleType:
    """Return ``rev``'s `_search` module (importing today's other modules)."""
    path = "src/zonoreach/adjust/_search.py"
    src = subprocess.run(
        ["git", "show", f"{rev}:{path}"], capture_output=True, text=True, check=True
    ).stdout
    mod = types.ModuleType("old_search")
    mod.__file__ = path
    sys.modules["old_search"] = mod
    exec(compile(src, path, "exec"), mod.__dict__)
    return mod


def count_reaches(mod: types.ModuleType) -> None:
    """Count `Search.reach` calls of ``mod`` (the filter's tubes go through it too)."""
    reach = mod.Search.reach

    def counted(self: Any, R0: Any, plan: Any) -> Any:
        COUNT["reach"] += 1
        return reach(self, R0, plan)

    mod.Search.reach = counted


class Cases:
    """The grid's filters and cases for one robot."""

    def __init__(self, own: bool, loose: bool) -> None:
        self.own, self.loose = own, loose
        if own:
            from benchmarks import own_robot

            self.box, self.model = own_robot.fit()
            self.x0_hw = own_robot.X0_HW
            self.horizons = (10, 20, 30)
        else:
            self.robot = Unicycle()
            self.model = make_model(self.robot, "lifted", samples=600, seed=0)
            self.x0_hw = X0_HW
            self.horizons = (10, 30, 50)

    def filter(self) -> SafetyFilter:
        lo, hi = (
            (self.box.input_lo, self.box.input_hi)
            if self.own
            else (
                self.robot.input_lo,
                self.robot.input_hi,
            )
        )
        return SafetyFilter(
            self.model,
            lo,
            hi,
            first_step_hi=[0.1, 0.5],
            x0_halfwidth=self.x0_hw,
            time_budget=60.0,
            strict_coverage=not self.loose,
        )

    def case(self, H: int, frac: float, dy: float, w: float, head: float, n_side: int, om: float):
        """Return ``(filter, x0, plan, boxes)``: a box ``frac`` along the planned centres."""
        f = self.filter()
        if self.own:
            x0 = np.array([0.0, 0.0, np.cos(head), np.sin(head), 0.1])
        else:
            x0 = self.robot.state_from_pose(0.0, 0.0, head)
        plan = np.tile([0.5, om], (H, 1))
        plan[0, 0] = 0.1
        tube = self.model.reach(f.initial_set(x0), np.vstack([plan, np.zeros((1, 2))]))
        c = tube.centers[:, :2]
        k = 1 + int(round(frac * (len(c) - 2)))
        ahead = c[min(k + 1, len(c) - 1)] - c[k - 1]
        ahead = ahead / (np.linalg.norm(ahead) + 1e-12)
        boxes = [Zonotope.box(c[k] + 0.1 * ahead + dy * np.array([-ahead[1], ahead[0]]), [w, w])]
        side = np.zeros(len(x0))
        side[:2] = [-np.sin(head), np.cos(head)]
        reach_y = max(Z.support(side) for Z in tube.sets)
        R = np.array([[np.cos(head), -np.sin(head)], [np.sin(head), np.cos(head)]])
        for i in range(n_side):
            sign = 1.0 if i % 2 == 0 else -1.0
            boxes.append(Zonotope.box(R @ [0.2 + 0.3 * i, sign * (reach_y + 0.4)], [0.1, 0.1]))
        return f, x0, plan, boxes


def run(cases: Cases, old: types.ModuleType | None, args: tuple) -> tuple[str, float, float, int]:
    """Return ``(status, distance, seconds, tubes)`` of one step (``old``: the old search)."""
    f, x0, plan, boxes = cases.case(*args)
    if old is not None:
        f._search.__class__ = getattr(old, type(f._search).__name__)
    COUNT["reach"] = 0
    t = time.perf_counter()
    r = f.step(x0, plan, boxes)
    dt = time.perf_counter() - t
    full = np.clip(np.vstack([plan, np.zeros((1, 2))]), *f.config.inputs.bounds(plan.shape[0]))
    applied, status = r.plan, r.status
    if applied.shape[0] < full.shape[0]:  # a shortened plan brakes after its prefix
        brake = np.tile(f.config.inputs.brake, (full.shape[0] - applied.shape[0], 1))
        applied = np.vstack([applied, brake])
        status = "prefix"
    scale = f.config.inputs.scale
    d = plan_distance(applied, full, scale) if r.status != "backup" else np.inf
    return status, d, dt, COUNT["reach"]


def table1(old: types.ModuleType, rounds: int) -> None:
    """Print Table I's 5 x 10 and 5 x 50 adjusting cells, old and new search interleaved."""
    from benchmarks.test_table1 import _filter, make_case

    model = make_model(Unicycle(), "lifted", samples=600, seed=0)
    for H in (10, 50):
        x0, plan, boxes = make_case(model, 5, H, True)
        filters = {"old": _filter(model), "new": _filter(model)}
        filters["old"]._search.__class__ = old.Search
        times: dict[str, list[float]] = {k: [] for k in filters}
        info = {}
        for i in range(rounds + 10):  # 10 warm-up rounds
            for k, f in filters.items():
                f.reset(x0)
                COUNT["reach"] = 0
                t = time.perf_counter()
                r = f.step(x0, plan, boxes)
                if i >= 10:
                    times[k].append(time.perf_counter() - t)
                info[k] = (r.status, r.iterations, COUNT["reach"], round(r.min_v, 4))
        for k, ts in times.items():
            print(
                f"5 x {H} {k}: median {1e3 * np.median(ts):.2f} ms, p99 "
                f"{1e3 * np.percentile(ts, 99):.2f} ms (status, iterations, tubes, min v*) "
                f"{info[k]}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="HEAD")
    ap.add_argument("--own", action="store_true")
    ap.add_argument("--loose", action="store_true")
    ap.add_argument("--table1", nargs="?", type=int, const=200, default=None)
    opts = ap.parse_args()
    old = old_search(opts.rev)
    count_reaches(old)
    count_reaches(_search)
    if opts.table1 is not None:
        table1(old, opts.table1)
        return
    cases = Cases(opts.own, opts.loose)
    grid = list(
        itertools.product(
            cases.horizons,
            (0.3, 0.5, 0.7),
            (0.0, 0.06, 0.12),
            (0.08, 0.15),
            (0.0, 1.0),
            (0, 4),
            (0.0, 0.3),
        )
    )
    run(cases, old, grid[0])  # warm-up (kernels, caches)
    run(cases, None, grid[0])
    tot: dict[int, collections.Counter] = {H: collections.Counter() for H in cases.horizons}
    trans: dict[int, collections.Counter] = {H: collections.Counter() for H in cases.horizons}
    for args in grid:
        H = args[0]
        o, n = run(cases, old, args), run(cases, None, args)
        T = tot[H]
        T["cases"] += 1
        T["tubes_old"] += o[3]
        T["tubes_new"] += n[3]
        T["ms_old"] += 1e3 * o[2]
        T["ms_new"] += 1e3 * n[2]
        trans[H][(o[0], n[0])] += 1
        if np.isfinite(o[1]) and np.isfinite(n[1]):
            T["d_old"] += o[1]
            T["d_new"] += n[1]
            T["closer"] += n[1] < o[1] - 1e-9
            T["farther"] += n[1] > o[1] + 1e-9
    for H in cases.horizons:
        T, c = tot[H], tot[H]["cases"]
        print(
            f"H={H}: {c} cases | tubes/step old {T['tubes_old'] / c:.2f} new "
            f"{T['tubes_new'] / c:.2f} | ms/step old {T['ms_old'] / c:.2f} new "
            f"{T['ms_new'] / c:.2f} | distance sum old {T['d_old']:.3f} new {T['d_new']:.3f}, "
            f"closer {T['closer']} farther {T['farther']}"
        )
        print("   statuses (old, new):", dict(trans[H]))


if __name__ == "__main__":
    main()
