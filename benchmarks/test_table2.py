"""Table II of the paper: collisions and clearance over many seeded closed-loop episodes.

Run with ``make bench`` (or ``pytest benchmarks/test_table2.py --benchmark-only -s``).
Every scenario (cubic world, house, JetRacer lab; randomised per episode) is driven by the
offline heuristic planner and by an adversarial planner that steers at the nearest
obstacle, behind each safety layer: none, a one-step filter (like the paper's LLM-AISF
comparison), and the zonoreach filter (whole tube plus braking). The zonoreach arm must
never collide; the unfiltered arm must (or the benchmark shows nothing).

The table is written to ``benchmarks/results/table2.md`` and ``table2.csv``. Size and
length can be changed with the environment variables ``ZONOREACH_TABLE2_EPISODES``
(default 10 per cell), ``ZONOREACH_TABLE2_MAX_STEPS`` (default 600: the cubic world's and
the lab's own limit; the house, whose limit is 1500, is cut to it) and
``ZONOREACH_TABLE2_WORKERS`` (default 2 processes).
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

from zonoreach.cli import PLANNERS
from zonoreach.sim.campaign import CampaignResult, run_campaign
from zonoreach.sim.episode import ARMS

OUT = Path(__file__).parent / "results"
SCENARIO_NAMES = ("cubic", "house", "jetracer")
EPISODES = int(os.environ.get("ZONOREACH_TABLE2_EPISODES", "10"))
MAX_STEPS = int(os.environ.get("ZONOREACH_TABLE2_MAX_STEPS", "600"))
WORKERS = int(os.environ.get("ZONOREACH_TABLE2_WORKERS", "2"))
SEED = 2024


def _per_arm(result: CampaignResult) -> str:
    lines = [
        "| arm | planner | episodes | collisions | min clearance [m] | goal rate |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for arm in ARMS:
        for planner in PLANNERS:
            recs = result.select(arm=arm, planner=planner)
            goal = sum(r.goal_reached for r in recs) / len(recs)
            lines.append(
                f"| {arm} | {planner} | {len(recs)} | {sum(r.collided for r in recs)} | "
                f"{min(r.min_clearance for r in recs):.3f} | {goal:.2f} |"
            )
    return "\n".join(lines)


def test_table2(benchmark) -> None:  # type: ignore[no-untyped-def]
    result: CampaignResult = benchmark.pedantic(
        run_campaign,
        args=(SCENARIO_NAMES, ARMS, PLANNERS, EPISODES, SEED),
        kwargs={"max_steps": MAX_STEPS, "workers": WORKERS},
        rounds=1,
        iterations=1,
    )
    steps = sum(r.n_steps for r in result.records)
    text = "\n".join(
        [
            "# Table II: closed-loop safety over seeded episodes",
            "",
            f"{len(result.records)} episodes ({EPISODES} per cell, randomised scenarios, "
            f"seed {SEED}), at most {MAX_STEPS} steps of 0.1 s each, {steps} control steps "
            f"in total; {result.wall_time:.0f} s wall time on {WORKERS} worker processes "
            f"({platform.processor() or platform.machine()}). Model: "
            f"{result.model} (lifted if available). Filter times are per control step, "
            "measured around `filter.step` (reach, check, adjustment and exact re-check).",
            "",
            "## Per arm and planner, over all scenarios",
            "",
            _per_arm(result),
            "",
            "## Per scenario",
            "",
            result.to_markdown(),
            "",
        ]
    )
    OUT.mkdir(exist_ok=True)
    (OUT / "table2.md").write_text(text)
    result.to_csv(OUT / "table2.csv")
    print("\n" + text)
    benchmark.extra_info.update(
        {f"collisions_{arm}": result.collisions(arm=arm) for arm in ARMS}
        | {"episodes": len(result.records), "steps": steps}
    )
    assert result.collisions(arm="zonoreach") == 0
    assert result.collisions(arm="none") > 0  # the benchmark can detect a collision
