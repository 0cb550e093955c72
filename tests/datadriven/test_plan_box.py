"""`LiftedReach.reach_box` and `PlanBoxTube`: one tube for every plan in a box."""

from typing import Any

import numpy as np
import pytest

from zonoreach.adjust import SafetyFilter, check_tube
from zonoreach.datadriven import LiftedReach, audit_tube
from zonoreach.datadriven.lifted import BICYCLE_FEATURES, UNICYCLE_FEATURES
from zonoreach.datadriven.reach import PlanBoxTube
from zonoreach.sets import Zonotope
from zonoreach.sim import KinematicBicycle, Unicycle, collect_data

R0_HW = [0.02, 0.02, 0.004, 0.004]


@pytest.fixture(scope="module", params=["unicycle", "bicycle"])
def case(request: Any) -> tuple[Any, LiftedReach]:
    if request.param == "unicycle":
        robot: Any = Unicycle()
        model = LiftedReach.fit(
            collect_data(robot, rng=0),
            Zonotope.box(*robot.noise_box),
            features=UNICYCLE_FEATURES,
            invariant_dims=(0, 1),
        )
    else:
        robot = KinematicBicycle()
        model = LiftedReach.fit(
            collect_data(robot, rng=0),
            Zonotope.box(*robot.noise_box),
            features=BICYCLE_FEATURES,
            invariant_dims=(0, 1),
        )
    return robot, model


def _box(robot: Any, rng: np.random.Generator, N: int, width: np.ndarray) -> tuple[Any, Any]:
    lo_u = robot.input_lo + np.array([0.0, 0.01])
    hi_u = robot.input_hi - 0.01  # keep the input zonotopes inside the input box
    mid = rng.uniform(lo_u, hi_u, size=(N, 2))
    return np.clip(mid - width, lo_u, hi_u), np.clip(mid + width, lo_u, hi_u)


@pytest.mark.parametrize("N", [3, 8])
def test_every_plan_of_the_box_stays_in_its_tube(case: Any, N: int) -> None:
    robot, model = case
    rng = np.random.default_rng(N)
    R0 = Zonotope.box(robot.state_from_pose(0.3, -0.2, rng.uniform(-np.pi, np.pi)), R0_HW)
    lo, hi = _box(robot, rng, N, np.array([0.05, 0.1]))
    box = model.reach_box(R0, lo, hi)
    assert box.coverage.covered
    plans = [
        lo,
        hi,
        rng.uniform(lo, hi),
        rng.uniform(lo, hi),
        np.where(rng.random(lo.shape) < 0.5, lo, hi),
    ]
    for u in plans:  # corners of the box included
        res = audit_tube(
            robot, R0, u, box.tube_at(u), n=600, rng=rng, input_halfwidth=model.input_halfwidth
        )
        assert res.n_misses == 0, res.worst_violation


def test_a_point_box_is_the_plain_tube(case: Any) -> None:
    robot, model = case
    rng = np.random.default_rng(1)
    R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.7), R0_HW)
    plan, _ = _box(robot, rng, 6, np.zeros(2))
    box, tube = model.reach_box(R0, plan, plan), model.reach(R0, plan)
    at = box.tube_at(plan)
    for Zb, Zt in zip(at.sets, tube.sets, strict=True):
        np.testing.assert_allclose(Zb.center, Zt.center, atol=1e-12)
        np.testing.assert_allclose(Zb.generators, Zt.generators, atol=1e-12)
    assert not np.any(box.jacobians)  # no room to move: no plan symbols


def test_plans_translate_the_sets_linearly(case: Any) -> None:
    robot, model = case
    rng = np.random.default_rng(2)
    R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, -1.0), R0_HW)
    lo, hi = _box(robot, rng, 5, np.array([0.05, 0.1]))
    box = model.reach_box(R0, lo, hi)
    u1, u2 = rng.uniform(lo, hi), rng.uniform(lo, hi)
    t1, t2, tm = box.tube_at(u1), box.tube_at(u2), box.tube_at((u1 + u2) / 2)
    np.testing.assert_allclose(tm.centers, (t1.centers + t2.centers) / 2, atol=1e-12)
    for a, b in zip(t1.sets, t2.sets, strict=True):
        assert a.generators is b.generators  # shared: the filter's caches key on them
    # The symbols' generators track the true sensitivity: the noise-free rollouts of two
    # nearby plans differ by about J (u2 - u1).
    x1, x2 = R0.center.copy(), R0.center.copy()
    du = 0.2 * (u2 - u1)
    for j in range(5):
        x1, x2 = robot.step(x1, u1[j]), robot.step(x2, u1[j] + du[j])
    pred = np.tensordot(box.jacobians[-1], du, axes=([0, 2], [0, 1]))
    np.testing.assert_allclose(x2 - x1, pred, atol=0.2 * np.abs(pred).max() + 1e-4)


def test_box_errors(case: Any) -> None:
    robot, model = case
    R0 = Zonotope.box(robot.state_from_pose(0.0, 0.0, 0.0), R0_HW)
    lo, hi = np.zeros((3, 2)), np.full((3, 2), 0.1)
    with pytest.raises(ValueError, match="plan_lo must be <= plan_hi"):
        model.reach_box(R0, hi, lo)
    with pytest.raises(ValueError, match="plan_hi"):
        model.reach_box(R0, lo, np.zeros((2, 2)))
    with pytest.raises(TypeError, match="R0"):
        model.reach_box("R0", lo, hi)  # type: ignore[arg-type]
    box = model.reach_box(R0, lo, hi)
    assert isinstance(box, PlanBoxTube) and box.horizon == 3
    with pytest.raises(ValueError, match="box"):
        box.tube_at(np.full((3, 2), 0.2))
    assert box.contains_plan(np.full((3, 2), 0.05)) and not box.contains_plan(np.ones((3, 2)))


def test_filter_adjusts_inside_trust_regions(case: Any) -> None:
    robot, model = case
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    common: dict[str, Any] = dict(first_step_hi=[0.1, robot.input_hi[1]], x0_halfwidth=R0_HW)
    # An iteration budget, not a time budget: the test must not depend on the machine.
    f = SafetyFilter(
        model, robot.input_lo, robot.input_hi, trust_region="auto", time_budget=60.0, **common
    )
    wall = [Zonotope.box([0.4, 0.0], [0.05, 0.3])]
    res = f.step(x0, np.tile([0.5, 0.0], (10, 1)), wall)
    assert res.status == "adjusted", res.reason
    assert res.tube.plan_invariant_generators  # the box tube of the last trust region
    # Independent checks of the accepted plan: the LP on its tube, and the true robot.
    assert check_tube(res.tube, wall, method="lp").safe
    audit = audit_tube(
        robot,
        f.initial_set(x0),
        res.plan,
        res.tube,
        n=500,
        rng=0,
        input_halfwidth=model.input_halfwidth,
    )
    assert audit.n_misses == 0
    with pytest.raises(ValueError, match="trust_region"):
        SafetyFilter(model, robot.input_lo, robot.input_hi, trust_region="wide")
    with pytest.raises(ValueError, match="trust_region"):
        SafetyFilter(model, robot.input_lo, robot.input_hi, trust_region=[-1.0, 0.1])
