"""Order reduction and constraint reduction: tightness (area) and time on reach tubes.

Run with ``make bench`` or
``pytest benchmarks/test_reduction.py --benchmark-only -s`` (``-s`` prints
the area tables).

* Order reduction: LipschitzReach tubes of the unicycle (600 offline samples, 10 steps)
  from R0 half-widths (0.25, 0.25, 0.01, 0.01) as in the paper ("paper") and
  (0.02, 0.02, 0.002, 0.002) ("tight"), with girard / pca / combastel at orders
  2 / 5 / 10 / 20. Reported per case: the summed position-plane area of R_1 .. R_10 and
  the area of R_10, as ratios to girard order 20, and the time of one ``reach``.
* Constraint reduction: position-plane sets R_2, R_5, R_8, R_10 of the paper-R0 girard-20
  tube, each cut by three half-spaces (three constraints), reduced to 2 / 1 / 0
  constraints with propagation or LP bounds; area ratio to the unreduced ConZonotope
  (and that of simply dropping the cuts), and time.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from tests.sets.lp import lp_point, support_lp

from zonoreach.datadriven import LipschitzReach
from zonoreach.sets import ConZonotope, Zonotope
from zonoreach.sets.reduction import REDUCTION_METHODS
from zonoreach.sim.data import collect_data
from zonoreach.sim.robots import Unicycle

ORDERS = (2, 5, 10, 20)
HORIZON = 10
# Initial-set half-widths (px, py, cos, sin): the paper's defaults, and a well-localised robot.
R0_HALFWIDTHS = {"paper": (0.25, 0.25, 0.01, 0.01), "tight": (0.02, 0.02, 0.002, 0.002)}
_MODELS: dict[tuple[str, int], LipschitzReach] = {}


def _setup(r0: str = "paper") -> tuple[Unicycle, Zonotope, np.ndarray]:
    rob = Unicycle()
    x0 = rob.state_from_pose(np.array([0.0]), np.array([0.0]), np.array([0.3]))[0]
    R0 = Zonotope.box(x0, R0_HALFWIDTHS[r0])
    plan = np.column_stack([np.full(HORIZON, 0.3), 0.3 * np.sin(np.arange(HORIZON) / 3.0)])
    return rob, R0, plan


def _model(method: str, order: int) -> LipschitzReach:
    key = (method, order)
    if key not in _MODELS:
        rob, _, _ = _setup()
        ds = collect_data(rob, rng=0)
        _MODELS[key] = LipschitzReach.fit(
            ds, Zonotope.box(*rob.noise_box), invariant_dims=(0, 1), reduction=method, order=order
        )
    return _MODELS[key]


def _areas(model: LipschitzReach, r0: str) -> tuple[float, float]:
    _, R0, plan = _setup(r0)
    tube = model.reach(R0, plan)
    areas = [S.area() for S in tube.project((0, 1))[1:]]
    return float(sum(areas)), float(areas[-1])


@pytest.fixture(scope="module")
def area_table() -> dict[tuple[str, str, int], tuple[float, float]]:
    return {}


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("method", REDUCTION_METHODS)
@pytest.mark.parametrize("r0", list(R0_HALFWIDTHS))
def test_order_reduction_tubes(benchmark, area_table, r0, method, order):
    model = _model(method, order)
    _, R0, plan = _setup(r0)

    def setup() -> tuple[tuple[Zonotope, np.ndarray], dict[str, object]]:
        # The tube generators are cached per initial set; clear so each round reduces.
        model._cache.clear()
        return (R0, plan), {}

    tube = benchmark.pedantic(model.reach, setup=setup, rounds=30, warmup_rounds=2)
    base = _areas(_model("girard", 20), r0)
    total, final = _areas(model, r0)
    ratio, ratio_final = total / base[0], final / base[1]
    area_table[(r0, method, order)] = (ratio, ratio_final)
    benchmark.extra_info.update(
        area_sum=total,
        area_final=final,
        ratio_sum=ratio,
        ratio_final=ratio_final,
        max_generators=max(S.n_generators for S in tube.sets),
    )
    assert all(S.n_generators <= order * 4 for S in tube.sets[1:])
    assert np.isfinite(ratio) and ratio > 0.5
    if (method, order) == ("girard", 20):
        assert ratio == pytest.approx(1.0)
    cells = [k for k in area_table if k[0] == r0]
    if len(cells) == len(REDUCTION_METHODS) * len(ORDERS):
        print(f"\nR0 {r0}: area ratio to girard order 20 (sum over R_1..R_10 / R_10 only)")
        for m in REDUCTION_METHODS:
            row = "  ".join(
                f"o{o}: {area_table[(r0, m, o)][0]:.3f}/{area_table[(r0, m, o)][1]:.3f}"
                for o in ORDERS
            )
            print(f"  {m:10s} {row}")


def _area(C: ConZonotope) -> float:
    """Area of a 2-D ConZonotope: exact for zonotopes, else vertices by tight support LPs.

    (Not ``ConZonotope.area()``: with many tiny generators its vertex search can run away.)
    """
    if C.n_constraints == 0:
        return C.drop_constraints().area()
    scale = float(np.abs(C.generators).sum())
    tol = 1e-9 * max(scale, 1e-12)
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    V = [lp_point(C, d) for d in dirs]
    i = 0
    # Each pass certifies edge i as a facet or inserts the support point beyond it.
    while i < len(V) and len(V) < 2000:
        a, b = V[i], V[(i + 1) % len(V)]
        e = b - a
        nrm = np.array([e[1], -e[0]])
        if np.linalg.norm(nrm) <= tol:
            V.pop((i + 1) % len(V)) if len(V) > 1 else None
            continue
        nrm = nrm / np.linalg.norm(nrm)
        x = lp_point(C, nrm)
        if nrm @ x > nrm @ a + tol:
            V.insert(i + 1, x)
        else:
            i += 1
    P = np.array(V)
    x, y = P[:, 0], P[:, 1]
    return float(0.5 * abs(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def _cut_sets() -> list[ConZonotope]:
    """Position sets R_2, R_5, R_8, R_10 of the girard-20 tube, each cut by 3 half-spaces."""
    _, R0, plan = _setup("paper")
    tube = _model("girard", 20).reach(R0, plan)
    rng = np.random.default_rng(7)
    out = []
    for k in (2, 5, 8, 10):
        Z = tube.sets[k].project((0, 1))
        C = Z.to_conzonotope()
        for _ in range(3):
            h = rng.normal(size=2)
            top = float(h @ Z.center + np.abs(Z.generators.T @ h).sum())
            C = C.intersect_halfspace(h, float(h @ Z.center) + 0.4 * (top - h @ Z.center))
        out.append(C)
    return out


@pytest.mark.parametrize("keep", [2, 1, 0])
@pytest.mark.parametrize("bounds", ["propagation", "lp"])
def test_constraint_reduction(benchmark, bounds, keep):
    sets = _cut_sets()

    def run() -> list[ConZonotope]:
        return [C.reduce_constraints(keep, bounds=bounds) for C in sets]

    # LP bounds cost O(p) LPs per elimination (seconds here): fewer rounds.
    rounds = 5 if bounds == "propagation" else 1
    reduced = benchmark.pedantic(run, rounds=rounds, warmup_rounds=0)
    ratios = [_area(R) / _area(C) for R, C in zip(reduced, sets, strict=True)]
    D = np.random.default_rng(0).normal(size=(20, 2))
    for R, C in zip(reduced, sets, strict=True):
        assert R.n_constraints <= keep
        assert np.all(support_lp(R, D) >= support_lp(C, D) - 1e-9)
    hull = [C.drop_constraints().area() / _area(C) for C in sets]
    benchmark.extra_info.update(
        area_ratios=[round(r, 4) for r in ratios],
        hull_ratios=[round(r, 4) for r in hull],
        constraints_before=[C.n_constraints for C in sets],
    )
    print(
        f"\n{bounds:11s} keep={keep}: area ratio {np.round(ratios, 3).tolist()} "
        f"(zonotope hull: {np.round(hull, 3).tolist()})"
    )


def test_reduction_timing_sanity() -> None:
    """Not a benchmark: one reach per method finishes quickly (guards gross regressions)."""
    _, R0, plan = _setup()
    for method in REDUCTION_METHODS:
        model = _model(method, 20)
        t = time.perf_counter()
        model.reach(R0, plan)
        assert time.perf_counter() - t < 5.0
