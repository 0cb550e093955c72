"""Does the filter find a safe plan wherever one exists? (Issue: adjustment recall.)

Random scenarios: the unicycle at a random heading, a 10-step full-speed plan, one box of
random size 0.2-0.6 m ahead with a random lateral offset. A safe plan "exists" when one
of 133 structured plans (constant ``(v, omega)`` on a 6 x 7 grid, and full speed for j
steps then stop, j = 1..9, at 7 turn rates) has a tube, braking tail included, that the
filter verifies without adjusting. Recall = scenarios the filter made safe / scenarios
where such a plan exists. Written to ``results/recall.md``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from benchmarks.test_table1 import X0_HW, _fit
from zonoreach.adjust import SafetyFilter
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle

OUT = Path(__file__).parent / "results" / "recall.md"
HORIZON = 10


def _candidates() -> list[np.ndarray]:
    speeds, turns = np.linspace(0.0, 0.5, 6), np.linspace(-0.5, 0.5, 7)
    plans = [np.tile([v, w], (HORIZON, 1)) for v in speeds for w in turns]
    for j in range(1, HORIZON):
        for w in turns:
            p = np.zeros((HORIZON, 2))
            p[:j] = [0.5, w]
            plans.append(p)
    return plans


def _recall(kind: str, trials: int) -> dict[str, float]:
    robot = Unicycle()
    model = _fit(kind)
    common = dict(first_step_hi=[0.1, 0.5], x0_halfwidth=X0_HW)
    filt = SafetyFilter(model, robot.input_lo, robot.input_hi, **common)
    verify = SafetyFilter(model, robot.input_lo, robot.input_hi, max_iter=0, restarts=(), **common)
    rng = np.random.default_rng(0)
    exists = found = found_only = 0
    times = []
    for _ in range(trials):
        psi = rng.uniform(-np.pi, np.pi)
        x0 = robot.state_from_pose(0.0, 0.0, psi)
        ahead, left = np.array([np.cos(psi), np.sin(psi)]), np.array([-np.sin(psi), np.cos(psi)])
        centre = rng.uniform(0.2, 0.6) * ahead + rng.uniform(-0.15, 0.15) * left
        obstacles = [Zonotope.box(centre, rng.uniform(0.03, 0.15, 2))]
        filt.reset(x0)
        t = time.perf_counter()
        res = filt.step(x0, np.tile([0.5, 0.0], (HORIZON, 1)), obstacles)
        times.append(time.perf_counter() - t)
        made_safe = res.status != "backup"
        some = False
        for plan in _candidates():
            verify.reset(x0)
            if verify.step(x0, plan, obstacles).status == "verified":
                some = True
                break
        exists += some
        found += made_safe and some
        found_only += made_safe and not some
    return {
        "trials": trials,
        "exists": exists,
        "found": found,
        "found_only_by_filter": found_only,
        "recall": found / exists if exists else float("nan"),
        "median_ms": 1e3 * float(np.median(times)),
    }


def test_adjustment_recall(benchmark):
    rows = {}

    def run() -> None:
        rows["lifted"] = _recall("lifted", 40)
        rows["scheduled"] = _recall("scheduled", 80)

    benchmark.pedantic(run, rounds=1, iterations=1)
    lines = [
        "Random one-box scenarios, 10-step full-speed plan (see the module docstring).",
        "",
        "| model | scenarios | a safe plan exists | filter made it safe | recall | "
        "filter safe, none of the 133 | median step (ms) |",
        "|---|---|---|---|---|---|---|",
    ]
    for kind, r in rows.items():
        lines.append(
            f"| {kind} | {r['trials']} | {r['exists']} | {r['found']} | {r['recall']:.3f} | "
            f"{r['found_only_by_filter']} | {r['median_ms']:.2f} |"
        )
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
    benchmark.extra_info.update({k: v["recall"] for k, v in rows.items()})
    assert all(r["exists"] > 0 for r in rows.values())
