"""Table I of the paper: one full safety-filter step, 3/5 obstacles x 3/5/10-step plans.

Run with ``make bench`` (or ``pytest benchmarks/test_table1.py --benchmark-only``). Every
cell is timed for a plan that collides and must be adjusted, and for a plan that is
already safe, and compared with the paper's figures (i5-1235U) and with a paper-faithful
baseline run in this process (`paper_baseline.paper_step`). The tables are written to
``benchmarks/results/table1.md``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from benchmarks.paper_baseline import baseline_ms
from zonoreach.adjust import SafetyFilter
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle
from zonoreach.sim.episode import make_model

PAPER_SECONDS = {
    (3, 3): 0.04,
    (3, 5): 0.10,
    (3, 10): 0.16,
    (5, 3): 0.08,
    (5, 5): 0.16,
    (5, 10): 0.22,
}
RESULTS: dict[tuple[str, str, int, int], dict[str, float]] = {}
OUT = Path(__file__).parent / "results" / "table1.md"
X0_HW = [0.01, 0.01, 0.002, 0.002]


MODELS = ("lifted", "scheduled")


def _fit(kind: str):
    """Return the reach model ``kind`` fitted to the paper's 600 offline samples.

    Exactly the sim's model (`zonoreach.sim.make_model`: its data collection, features,
    ``invariant_dims=(0, 1)`` and ``unit_dims``), so Table I times what the episodes run.
    """
    return make_model(Unicycle(), kind, samples=600, seed=0)


_MODELS: dict[str, object] = {}


@pytest.fixture(scope="module", params=MODELS)
def model(request):
    if request.param not in _MODELS:
        _MODELS[request.param] = _fit(request.param)
    return request.param, _MODELS[request.param]


def _filter(model) -> SafetyFilter:
    robot = Unicycle()
    return SafetyFilter(
        model, robot.input_lo, robot.input_hi, first_step_hi=[0.1, 0.5], x0_halfwidth=X0_HW
    )


def make_case(model, n_obstacles: int, horizon: int, colliding: bool):
    """Return ``(x0, plan, obstacles)``: a straight plan, one box ahead, the rest aside."""
    robot = Unicycle()
    f = _filter(model)
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    plan = np.tile([0.5, 0.0], (horizon, 1))
    plan[0, 0] = 0.1  # inside the paper's first-step box: a clipped plan is "adjusted"
    full = np.vstack([plan, np.zeros((1, 2))])
    tube = model.reach(f.initial_set(x0), full)
    reach_x = max(Z.support(np.array([1.0, 0.0, 0.0, 0.0])) for Z in tube.sets)
    reach_y = max(Z.support(np.array([0.0, 1.0, 0.0, 0.0])) for Z in tube.sets)
    start_x = tube.sets[1].support(np.array([1.0, 0.0, 0.0, 0.0]))
    ahead = (start_x + 0.6 * (reach_x - start_x) + 0.1) if colliding else reach_x + 0.3
    obstacles = [Zonotope.box([ahead, 0.05], [0.1, 0.15])]
    for i in range(n_obstacles - 1):
        side = 1.0 if i % 2 == 0 else -1.0
        obstacles.append(Zonotope.box([0.2 + 0.3 * i, side * (reach_y + 0.4)], [0.1, 0.1]))
    return x0, plan, obstacles


def _p99(samples) -> float:
    return float(np.percentile(np.asarray(samples), 99))


@pytest.mark.parametrize("n_obstacles", [3, 5])
@pytest.mark.parametrize("horizon", [3, 5, 10])
@pytest.mark.parametrize("case", ["adjust", "safe"])
def test_table1_cell(benchmark, model, n_obstacles, horizon, case):
    expected = "adjusted" if case == "adjust" else "verified"
    _bench_cell(benchmark, model, n_obstacles, horizon, case, expected, rounds=300)


@pytest.mark.parametrize(("n_obstacles", "horizon"), [(100, 10), (5, 50)])
def test_large_cell(benchmark, model, n_obstacles, horizon):
    """Issue 16's scaling targets as cells: 100 obstacles x 10 steps, 5 obstacles x 50 steps."""
    _bench_cell(benchmark, model, n_obstacles, horizon, "adjust", None, rounds=30)


def _bench_cell(benchmark, model, n_obstacles, horizon, case, expected, rounds):
    kind, reach_model = model
    x0, plan, obstacles = make_case(reach_model, n_obstacles, horizon, case == "adjust")
    f = _filter(reach_model)

    def one_step():
        f.reset(x0)
        return f.step(x0, plan, obstacles)

    result = one_step()
    if expected is not None and kind == "lifted":
        # The experimental scheduled model may leave the data ("covered" = no) and back up.
        assert result.status == expected, result.reason
    benchmark.pedantic(one_step, rounds=rounds, iterations=1, warmup_rounds=min(10, rounds))
    data = benchmark.stats.stats.data
    median = float(np.median(data))
    row = {
        "median_ms": 1e3 * median,
        "p99_ms": 1e3 * _p99(data),
        "iterations": float(result.iterations),
        "covered": float(_checked_tube(result).coverage.covered),
    }
    if (n_obstacles, horizon) in PAPER_SECONDS:
        # Paper-faithful baseline in the same process.
        robot = Unicycle()
        R0 = f.initial_set(x0)
        row["paper_ratio"] = PAPER_SECONDS[(n_obstacles, horizon)] / median
        row["baseline_ms"] = baseline_ms(
            reach_model, R0, plan, obstacles, robot.input_lo, robot.input_hi
        )
        row["baseline_ratio"] = 1e-3 * row["baseline_ms"] / median
    RESULTS[(kind, case, n_obstacles, horizon)] = row
    benchmark.extra_info.update(row)
    benchmark.extra_info["status"] = result.status


def _checked_tube(result):
    """Return the tube this step checked: the applied one, or on backup the rejected one."""
    if result.status == "backup" and result.rejected_tube is not None:
        return result.rejected_tube
    return result.tube


def test_scaling_curve(benchmark, model):
    """Step time (adjusting case) against obstacle count and horizon."""
    kind, reach_model = model
    benchmark.pedantic(_scaling, args=(kind, reach_model), rounds=1, iterations=1)


def _scaling(kind: str, model) -> None:
    rows = []
    for n_obs in (1, 3, 10, 30, 100):
        x0, plan, obstacles = make_case(model, n_obs, 10, True)
        rows.append(("obstacles", n_obs, 10, _time_step(model, x0, plan, obstacles)))
    for horizon in (1, 3, 10, 30, 50):
        x0, plan, obstacles = make_case(model, 5, horizon, True)
        rows.append(("horizon", 5, horizon, _time_step(model, x0, plan, obstacles)))
    RESULTS[(kind, "scaling", 0, 0)] = {"rows": rows}  # type: ignore[dict-item]


def _time_step(model, x0, plan, obstacles, rounds: int = 30) -> tuple[float, str, bool]:
    f = _filter(model)
    times, status, covered = [], "", False
    for _ in range(rounds):
        f.reset(x0)
        t = time.perf_counter()
        res = f.step(x0, plan, obstacles)
        times.append(time.perf_counter() - t)
        tube = _checked_tube(res)
        status, covered = res.status, bool(tube is not None and tube.coverage.covered)
    return 1e3 * float(np.median(times)), status, covered


@pytest.fixture(scope="module", autouse=True)
def _write_table_at_end():
    yield
    if RESULTS:
        write_table()


def write_table() -> None:
    """Write the collected cells and the scaling sweeps to ``results/table1.md``."""
    lines = [
        "Times on this 2-core machine; paper: i5-1235U. `covered`: the checked tube stays",
        "within the data (SPEC.md §3c). Models: `lifted` = LiftedReach (the default),",
        "`scheduled` = zonoreach.experimental.ScheduledReach (affine fits per heading window;",
        "its whole tubes leave the data here, so its steps fall back on the longest plan",
        "prefix that verifies (`SafetyFilter(prefixes=True)`), which costs the extra time",
        "shown, or on the backup: kept for comparison).",
        "",
        "Each filter step: its time and what it did.",
        "",
        "| model | case | obstacles | horizon | median (ms) | p99 (ms) | iterations | covered |",
        "|---|---|---|---|---|---|---|---|",
    ]
    cells = [(key, r) for key, r in sorted(RESULTS.items()) if key[1] != "scaling"]
    for (kind, case, n, h), r in cells:
        lines.append(
            f"| {kind} | {case} | {n} | {h} | {r['median_ms']:.3f} | {r['p99_ms']:.3f} | "
            f"{r['iterations']:.0f} | {'yes' if r['covered'] else 'no'} |"
        )
    # The comparison is a second table: twelve columns in one do not fit a page.
    lines += [
        "",
        "The same medians against the paper and the paper-faithful baseline (x: times faster).",
        "",
        "| model | case | obstacles | horizon | median (ms) | paper (s) | x paper | "
        "baseline (ms) | x baseline |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for (kind, case, n, h), r in cells:
        if (n, h) not in PAPER_SECONDS:
            continue  # the large cells: no paper figure, no baseline
        lines.append(
            f"| {kind} | {case} | {n} | {h} | {r['median_ms']:.3f} | "
            f"{PAPER_SECONDS[(n, h)]:.2f} | {r['paper_ratio']:.0f} | "
            f"{r['baseline_ms']:.1f} | {r['baseline_ratio']:.0f} |"
        )
    sweeps = [(k, r) for (k, case, _, _), r in sorted(RESULTS.items()) if case == "scaling"]
    if sweeps:
        lines += [
            "",
            "Scaling: one colliding plan, more obstacles (horizon 10) or a longer horizon "
            "(5 obstacles).",
            "",
            "| model | sweep | obstacles | horizon | median (ms) | status | covered |",
            "|---|---|---|---|---|---|---|",
        ]
        for kind, r in sweeps:
            for sweep, n, h, (ms, status, covered) in r["rows"]:  # type: ignore[misc]
                lines.append(
                    f"| {kind} | {sweep} | {n} | {h} | {ms:.3f} | {status} | "
                    f"{'yes' if covered else 'no'} |"
                )
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
