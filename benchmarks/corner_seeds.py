"""One-step sets against the noise's corners, over many data sets per family robot.

Run from the repository root: ``python -m benchmarks.corner_seeds [seeds] [fresh]
[samples] [robots]`` (defaults 10, 300, 600, every robot; ``robots`` comma-separated).
For each robot of `tests.datadriven.blackboxes.FAMILY` and ``HOLDOUT`` with its whole
state observed, and each data seed ``0 .. seeds - 1``: fit `LiftedReach` (defaults, the
robot's features or, for the hold-out robots, the default ones;
``invariant_dims=(0, 1)``; ``sparse_data="allow"``, since sweeps below 100 transitions
per regressor measure what the default fit refuses) to ``samples`` transitions, draw
``fresh`` new transitions (seed ``100 + seed``), and count the successors
``f(x, u) + w``, for every vertex ``w`` of W, that fall outside ``R_1`` of the point
``x`` under ``u`` (covered steps only; containment decided exactly by
`contains_points`). The bound must hold at every vertex, so every count must be 0; the
unit test (tests/datadriven/test_lipschitz_rule.py) checks one data set per robot, this
sweep many. Prints a Markdown table and writes it to benchmarks/results/corner_seeds.md
(``samples`` 600) or corner_seeds_<samples>.md. No assertions: it measures.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
from tests.datadriven.blackboxes import FAMILY, HOLDOUT, contains_points

from zonoreach.datadriven import LiftedReach
from zonoreach.sets import Zonotope

RESULTS = Path(__file__).parent / "results" / "corner_seeds.md"
ROBOTS = {**FAMILY, **HOLDOUT}


def misses(name: str, seed: int, fresh: int, samples: int = 600) -> tuple[int, int]:
    """Return (successors outside R_1, successors checked) for one robot and data seed."""
    box = ROBOTS[name]()
    model = LiftedReach.fit(
        box.collect(samples, rng=seed),
        box.W,
        features=box.features or None,
        invariant_dims=(0, 1),
        sparse_data="allow",
    )
    data = box.collect(fresh, rng=100 + seed)
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=box.W.n_generators)))
    corners = box.W.center + signs @ box.W.generators.T
    out = total = 0
    for j in range(data.n_samples):
        x, u = data.X_minus[:, j], data.U_minus[:, j]
        tube = model.reach(Zonotope.point(x), u[None])
        if not tube.coverage.covered:
            continue
        successors = box.f(x[None], u[None])[0] + corners
        out += int((~contains_points(tube.sets[1], successors)).sum())
        total += len(successors)
    return out, total


def main(seeds: int = 10, fresh: int = 300, samples: int = 600, robots: str = "") -> None:
    names = robots.split(",") if robots else list(ROBOTS)
    lines = [
        f"Corner successors outside R_1, per data seed 0..{seeds - 1} ({samples} samples "
        f"per fit, {fresh} fresh transitions each, every vertex of W); must be 0.",
        "",
        "| robot | misses per seed | data sets with a miss |",
        "|---|---|---|",
    ]
    for name in names:
        if ROBOTS[name]().n_hidden:
            continue  # the true map needs the hidden state: not a one-step question
        counts = [misses(name, s, fresh, samples)[0] for s in range(seeds)]
        bad = sum(c > 0 for c in counts)
        lines.append(f"| {name} | {', '.join(map(str, counts))} | {bad}/{seeds} |")
        print(lines[-1], flush=True)
    out = RESULTS if samples == 600 else RESULTS.with_name(f"corner_seeds_{samples}.md")
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(*(int(a) for a in args[:3]), *args[3:4])
