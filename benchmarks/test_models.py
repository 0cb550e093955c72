"""Affine (paper) versus lifted reach model on the Table II scenarios (issue 6).

For each scenario and model: the tube area over the Monte-Carlo hull after the scenario's
horizon (at the start state, straight plan), and closed-loop episodes with the offline
heuristic planner behind the zonoreach filter: goal rate, path length, backup share and
collisions. Written to ``benchmarks/results/models.md``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from benchmarks._tables import table_writer
from zonoreach.cli import heuristic_planner
from zonoreach.datadriven import audit_tube
from zonoreach.sim import SCENARIOS, make_filter, make_model, run_episode
from zonoreach.sim.arms import make_robot

OUT = Path(__file__).parent / "results" / "models.md"
ROWS: list[str] = []
EPISODES = 3
MAX_STEPS = 700


@pytest.mark.parametrize("scenario", ["cubic", "house", "jetracer"])
@pytest.mark.parametrize("kind", ["affine", "scheduled", "lifted"])
def test_model_comparison(benchmark, scenario, kind):
    sc = SCENARIOS[scenario](seed=0)
    robot = make_robot(sc)
    model = make_model(robot, kind)
    f = make_filter("zonoreach", model, sc)
    R0 = f.initial_set(sc.start)
    plan = np.tile([0.5, 0.0], (sc.horizon, 1))
    plan[0, 0] = 0.1
    tube = model.reach(R0, plan)
    audit = audit_tube(robot, R0, plan, tube, n=1000, rng=0, input_halfwidth=model.input_halfwidth)
    assert audit.sound
    last = tube.sets[-1].project((0, 1)).area()
    ratio = last / ConvexHull(audit.states[:, -1, :2]).volume

    def episodes():
        out = []
        for seed in range(EPISODES):
            s = SCENARIOS[scenario].build(seed=seed, randomize=True)
            filt = make_filter("zonoreach", model, s)
            out.append(
                run_episode(
                    s, make_robot(s), heuristic_planner(), filt, rng=seed, max_steps=MAX_STEPS
                )
            )
        return out

    records = benchmark.pedantic(episodes, rounds=1, iterations=1)
    assert not any(r.collided for r in records)
    goal = np.mean([r.goal_reached for r in records])
    path = np.mean([r.path_length for r in records])
    remaining = np.mean([r.final_goal_distance for r in records])
    backup = np.mean([r.status_counts.get("backup", 0) / max(r.n_steps, 1) for r in records])
    ms = np.mean([r.mean_filter_time for r in records]) * 1e3
    ROWS.append(
        f"| {scenario} | {kind} | {sc.horizon} | {ratio:.2f} | {audit.n_misses} | {goal:.2f} | "
        f"{path:.2f} | {remaining:.2f} | {backup:.2f} | {ms:.1f} |"
    )


_write = table_writer(
    OUT,
    f"{EPISODES} randomised episodes per row, at most {MAX_STEPS} steps, heuristic planner,"
    " zonoreach filter; 1,000 Monte-Carlo rollouts for the area ratio.",
    "| scenario | model | horizon | tube/hull area | misses | goal rate | path (m) | "
    "left to goal (m) | backup share | filter (ms) |",
    ROWS,
    sort=True,
)
