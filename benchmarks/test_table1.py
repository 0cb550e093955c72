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

from benchmarks.paper_baseline import paper_step
from zonoreach.adjust import SafetyFilter
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle, collect_data

PAPER_SECONDS = {
    (3, 3): 0.04,
    (3, 5): 0.10,
    (3, 10): 0.16,
    (5, 3): 0.08,
    (5, 5): 0.16,
    (5, 10): 0.22,
}
RESULTS: dict[tuple[str, int, int], dict[str, float]] = {}
OUT = Path(__file__).parent / "results" / "table1.md"
X0_HW = [0.01, 0.01, 0.002, 0.002]


def _fit(kind: str):
    robot = Unicycle()
    data = collect_data(robot, 600, rng=0)
    W = Zonotope.box(*robot.noise_box)
    if kind == "lifted":
        from zonoreach.datadriven.lifted import LiftedReach

        return LiftedReach.fit(data, W, invariant_dims=(0, 1))
    from zonoreach.datadriven import LipschitzReach

    return LipschitzReach.fit(data, W, invariant_dims=(0, 1))


def _kind() -> str:
    try:
        import zonoreach.datadriven.lifted  # noqa: F401
    except ImportError:
        return "affine"
    return "lifted"


@pytest.fixture(scope="module")
def model():
    return _fit(_kind())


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
    full = np.vstack([plan, np.zeros((1, 2))])
    full[0, 0] = 0.1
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
    x0, plan, obstacles = make_case(model, n_obstacles, horizon, case == "adjust")
    f = _filter(model)

    def one_step():
        f.reset(x0)
        return f.step(x0, plan, obstacles)

    result = one_step()
    expected = "adjusted" if case == "adjust" else "verified"
    assert result.status == expected, result.reason
    benchmark.pedantic(one_step, rounds=300, iterations=1, warmup_rounds=10)
    data = benchmark.stats.stats.data
    # Paper-faithful baseline in the same process.
    robot = Unicycle()
    lo = np.tile(robot.input_lo, (horizon, 1))
    hi = np.tile(robot.input_hi, (horizon, 1))
    hi[0, 0] = 0.1
    times = []
    for _ in range(5):
        t = time.perf_counter()
        paper_step(model, f.initial_set(x0), plan, obstacles, lo, hi)
        times.append(time.perf_counter() - t)
    median = float(np.median(data))
    RESULTS[(case, n_obstacles, horizon)] = {
        "median_ms": 1e3 * median,
        "p99_ms": 1e3 * _p99(data),
        "paper_ratio": PAPER_SECONDS[(n_obstacles, horizon)] / median,
        "baseline_ms": 1e3 * float(np.median(times)),
        "baseline_ratio": float(np.median(times)) / median,
        "iterations": float(result.iterations),
    }
    benchmark.extra_info.update(RESULTS[(case, n_obstacles, horizon)])


def test_scaling_curve(benchmark, model):
    """Step time (adjusting case) against obstacle count and horizon."""
    benchmark.pedantic(_scaling, args=(model,), rounds=1, iterations=1)


def _scaling(model) -> None:
    rows = []
    for n_obs in (1, 3, 10, 30, 100):
        x0, plan, obstacles = make_case(model, n_obs, 10, True)
        rows.append(("obstacles", n_obs, 10, _time_step(model, x0, plan, obstacles)))
    for horizon in (1, 3, 10, 30, 50):
        x0, plan, obstacles = make_case(model, 5, horizon, True)
        rows.append(("horizon", 5, horizon, _time_step(model, x0, plan, obstacles)))
    RESULTS[("scaling", 0, 0)] = {"rows": rows}  # type: ignore[dict-item]


def _time_step(model, x0, plan, obstacles, rounds: int = 30) -> tuple[float, str]:
    f = _filter(model)
    times, status = [], ""
    for _ in range(rounds):
        f.reset(x0)
        t = time.perf_counter()
        status = f.step(x0, plan, obstacles).status
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times)), status


@pytest.fixture(scope="module", autouse=True)
def _write_table_at_end():
    yield
    if RESULTS:
        write_table()


def write_table() -> None:
    """Write the collected cells and the scaling sweep to ``results/table1.md``."""
    lines = [f"Reach model: `{_kind()}`; times on this 2-core machine; paper: i5-1235U.", ""]
    lines.append(
        "| case | obstacles | horizon | median (ms) | p99 (ms) | iterations | paper (s) | "
        "x paper | baseline (ms) | x baseline |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|")
    for (case, n, h), r in sorted(RESULTS.items()):
        if case == "scaling":
            continue
        lines.append(
            f"| {case} | {n} | {h} | {r['median_ms']:.3f} | {r['p99_ms']:.3f} | "
            f"{r['iterations']:.0f} | {PAPER_SECONDS[(n, h)]:.2f} | {r['paper_ratio']:.0f} | "
            f"{r['baseline_ms']:.1f} | {r['baseline_ratio']:.0f} |"
        )
    scaling = RESULTS.get(("scaling", 0, 0))
    if scaling:
        lines += [
            "",
            "| sweep | obstacles | horizon | median (ms) | status |",
            "|---|---|---|---|---|",
        ]
        for sweep, n, h, (ms, status) in scaling["rows"]:  # type: ignore[misc]
            lines.append(f"| {sweep} | {n} | {h} | {ms:.3f} | {status} |")
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
