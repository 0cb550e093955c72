"""Monte-Carlo containment audit over the black-box family (issue 12), >= 1e5 rollouts/robot.

For every robot of `tests.datadriven.blackboxes.FAMILY` and every model (the public
`LiftedReach` and `LipschitzReach`, and `zonoreach.experimental.ScheduledReach`) fitted with
the robot's structure (``invariant_dims=(0, 1)``, the robot's lifted features; every other
option at its default, ``unit_dims="auto"`` for the lifted model): ``TUBES``
random 10-step tubes from data states, ``ROLLOUTS / TUBES`` rollouts each (a quarter at
corners), every state decided exactly (`contains_points`). Reported: covered tubes,
misses in covered tubes (the soundness claim: must be 0), and for the first covered tubes
the area at step 10 over the exact-model set (true Jacobians, no model error) and over the
Monte-Carlo hull. Written to ``benchmarks/results/audit_family.md``.

``ZONOREACH_AUDIT_ROLLOUTS`` overrides the rollouts per robot (default 100000).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from tests.datadriven.blackboxes import FAMILY, area, audit, exact_model_tube, hull_area

from benchmarks._tables import table_writer
from zonoreach.datadriven import LiftedReach, LipschitzReach
from zonoreach.experimental.local import ScheduledReach
from zonoreach.sets import Zonotope

OUT = Path(__file__).parent / "results" / "audit_family.md"
ROLLOUTS = int(os.environ.get("ZONOREACH_AUDIT_ROLLOUTS", "100000"))
TUBES = 20
HORIZON = 10
ROWS: list[str] = []


def _model(kind: str, box, data):
    if kind == "lifted":
        return LiftedReach.fit(data, box.W, features=box.features, invariant_dims=(0, 1))
    if kind == "affine":
        return LipschitzReach.fit(data, box.W, invariant_dims=(0, 1))
    return ScheduledReach.fit(data, box.W, invariant_dims=(0, 1))


@pytest.mark.parametrize("kind", ["lifted", "affine", "scheduled"])
@pytest.mark.parametrize("robot", sorted(FAMILY))
def test_family_audit(benchmark, robot, kind):
    box = FAMILY[robot]()
    data = box.collect(600, rng=0)
    try:
        model = _model(kind, box, data)
    except ValueError as exc:  # a refused fit is a sound outcome: report it
        ROWS.append(f"| {robot} | {kind} | fit refused: {str(exc)[:60]} | | | | |")
        return
    rng = np.random.default_rng(2)
    # Hidden states start as in the data (the tube speaks about the observed state only).
    pool = box.hidden_pool() if box.n_hidden else None
    per_tube = max(ROLLOUTS // TUBES, 1)

    def run():
        covered = misses = 0
        ex_ratio, mc_ratio = [], []
        for _ in range(TUBES):
            c = data.X_minus[:, rng.integers(data.n_samples)].copy()
            hw = np.full(box.n_observed, 0.01)
            hw[:2] = 0.05
            R0 = Zonotope.box(c, hw)
            plan = rng.uniform(box.input_lo, box.input_hi, (HORIZON, box.n_inputs))
            tube = model.reach(R0, plan)
            if not tube.coverage.covered:
                continue
            covered += 1
            res = audit(box, tube, R0, plan, model.input_halfwidth, per_tube, rng, hidden=pool)
            misses += res.n_misses
            if len(ex_ratio) < 5:
                exact = exact_model_tube(box, R0, plan, model.input_halfwidth)
                ex_ratio.append(area(tube.sets[-1]) / area(exact[-1]))
                mc_ratio.append(area(tube.sets[-1]) / hull_area(res.states[:, -1, :2]))
        return covered, misses, ex_ratio, mc_ratio

    covered, misses, ex_ratio, mc_ratio = benchmark.pedantic(run, rounds=1, iterations=1)
    ROWS.append(
        f"| {robot} | {kind} | {covered}/{TUBES} | {covered * per_tube} | {misses} | "
        f"{_median(ex_ratio)} | {_median(mc_ratio)} |"
    )
    assert misses == 0


def _median(values: list[float]) -> str:
    return f"{np.median(values):.2f}" if values else "-"


_write = table_writer(
    OUT,
    f"{TUBES} random {HORIZON}-step tubes per robot and model, {ROLLOUTS // TUBES} "
    f"rollouts per covered tube ({ROLLOUTS} per robot and model if every tube is "
    "covered), exact containment decisions. Misses must be 0 (covered tubes only).",
    "| robot | model | covered tubes | rollouts audited | misses | "
    "tube/exact-model area | tube/MC-hull area |",
    ROWS,
)
