"""Minimal intervention (SPEC.md §4): the filter keeps the verified plan closest to the
planner's, never stops a robot that has a verified plan that keeps moving, and reports how
far it moved the plan and how much it clipped it."""

import numpy as np
import pytest

from zonoreach.adjust import SafetyFilter, adjust_plan, check_tube, plan_distance
from zonoreach.adjust.adjustment import PlanProblem, closest_safe_plan, linearized_plan
from zonoreach.adjust.collision import PairEvaluator
from zonoreach.adjust.filter import PAPER_FIRST_STEP_V_MAX
from zonoreach.sets import Zonotope
from zonoreach.sim import Unicycle, make_model

from .cases import lp_values, random_scenes


@pytest.fixture(scope="module")
def unicycle_model():
    # The sim's default (lifted) model: the affine fit covers no sim tube (fail-closed).
    return make_model(Unicycle(), "lifted")


def _problem(model, R0, K, obstacles, lo, hi):
    zero = model.reach(R0, np.zeros((K, 2)))
    ev = PairEvaluator([G[:2] for G in zero.generators[1:]], obstacles)
    return PlanProblem(
        C0=zero.centers,
        J=zero.jacobians,
        lo=np.full((K, 2), lo),
        hi=np.full((K, 2), hi),
        evaluator=ev,
        dims=(0, 1),
    )


def test_plan_distance_weighs_the_first_input_most():
    ref = np.zeros((4, 2))
    scale = np.array([0.5, 1.0])
    first, last = ref.copy(), ref.copy()
    first[0, 0], last[3, 0] = 0.5, 0.5
    assert plan_distance(first, ref, scale) > plan_distance(last, ref, scale) > 0.0
    assert plan_distance(ref, ref, scale) == 0.0
    # Closed form: every entry across its whole box is 1.
    assert plan_distance(np.tile([0.5, 1.0], (4, 1)), ref, scale) == pytest.approx(1.0)
    # The first row alone weighs as much as the other rows together, plus one.
    rest = ref.copy()
    rest[1:, 0] = 0.5
    d_first, d_rest = plan_distance(first, ref, scale), plan_distance(rest, ref, scale)
    assert d_first**2 == pytest.approx(4 / 3 * d_rest**2)
    with pytest.raises(ValueError, match="shape"):
        plan_distance(ref, np.zeros((3, 2)), scale)


def test_linearisation_is_a_lower_bound_of_the_lp(integrator_model):
    # The design rests on v* being convex in the centre: the linearisation at any plan is
    # a lower bound everywhere. Checked here against independent LPs.
    model = integrator_model
    checked = 0
    for rng, R0, obs in random_scenes(3, 40):
        prob = _problem(model, R0, 4, obs, -0.5, 0.5)
        s = rng.uniform(-0.5, 0.5, (4, 2))
        v_s, g_s = prob.evaluate(s)
        c_s = prob.centers(s)[1:, :2]
        for _ in range(5):
            q = rng.uniform(-0.5, 0.5, (4, 2))
            lin = v_s[:, 0] + np.einsum("ki,ki->k", g_s[:, 0], prob.centers(q)[1:, :2] - c_s)
            assert np.all(lp_values(model, R0, q, obs) >= lin - 1e-6)
            checked += 1
    assert checked == 200


def test_closest_safe_plan_is_safe_and_never_farther(integrator_model):
    model = integrator_model
    rng = np.random.default_rng(4)
    scale = np.array([1.0, 1.0])
    improved = 0
    for _ in range(30):
        R0 = Zonotope.box(rng.uniform(-0.1, 0.1, 2), [0.01, 0.01])
        obs = [Zonotope.box(rng.uniform(0.1, 0.3, 2), rng.uniform(0.05, 0.1, 2))]
        prob = _problem(model, R0, 5, obs, -0.5, 0.5)
        target = np.tile(0.5 * (obs[0].center - R0.center) / np.linalg.norm(obs[0].center), (5, 1))
        res = adjust_plan(prob, target, max_iter=50, time_budget=60.0)
        if not res.success:
            continue
        near = closest_safe_plan(prob, target, res.plan, level=1.02, scale=scale)
        v_safe = prob.evaluate(res.plan)[0].min()
        assert np.all(lp_values(model, R0, near, obs) >= min(1.02, v_safe) - 1e-6)
        d_near = plan_distance(near, target, scale)
        assert d_near <= plan_distance(res.plan, target, scale) + 1e-12
        improved += d_near < 0.8 * plan_distance(res.plan, target, scale)
    assert improved >= 10  # the pull-back matters, not only never hurts


def test_linearized_plan_is_safe_where_its_constraints_hold(integrator_model):
    model = integrator_model
    R0 = Zonotope.box([0.0, 0.0], [0.02, 0.02])
    wall = [Zonotope.box([0.2, -0.06], [0.05, 0.1])]
    prob = _problem(model, R0, 5, wall, -0.5, 0.5)
    corner = np.tile([0.5, 0.1], (5, 1))  # clips the wall's corner
    assert prob.evaluate(corner)[0].min() < 0.8
    q = linearized_plan(prob, corner, level=1.02, scale=np.ones(2))
    assert np.all(lp_values(model, R0, q, wall) > 1.0)
    assert q[0, 0] > 0.4 and q[0, 1] > 0.1  # it bends the plan; it does not stop it


def test_filter_keeps_the_closest_of_a_brute_force_family(integrator_model):
    # Straight at a wall: among the plans "the planner's plan with every speed scaled by
    # a" (a on a fine grid, each checked by LPs), the filter's plan is at least as close.
    model = integrator_model
    wall = [Zonotope.box([0.25, 0.0], [0.05, 0.4])]
    f = SafetyFilter(
        model, [-0.5, -0.5], [0.5, 0.5], n_brake=2, x0_halfwidth=0.01, time_budget=60.0
    )
    x = np.zeros(2)
    plan = np.tile([0.5, 0.0], (6, 1))
    r = f.step(x, plan, wall)
    assert r.status == "adjusted" and r.report.safe and r.report.verify()
    tube = model.reach(f.initial_set(x), r.plan)
    assert check_tube(tube, wall, method="lp").safe
    scale = np.ones(2)
    best = np.inf
    for a in np.linspace(0.0, 1.0, 201):
        cand = np.vstack([a * plan, np.zeros((2, 2))])
        if check_tube(model.reach(f.initial_set(x), cand), wall, method="lp").safe:
            best = min(best, plan_distance(cand[:6], plan, scale))
    assert np.isfinite(best)
    assert r.intervention <= best + 1e-9
    assert r.intervention == pytest.approx(plan_distance(r.plan[:6], plan, scale))
    assert r.u[0] > 0.1  # it keeps moving towards the wall, slower
    assert best < plan_distance(np.zeros((6, 2)), plan, scale)  # stopping is farther


def test_unicycle_keeps_moving_where_a_forward_plan_verifies(unicycle_model):
    # The case: a box ahead and a full-speed plan. The gradient's plan stops the
    # robot and turns it (v = 0, omega = 0.5); the filter must keep it moving, closer to
    # the planner's plan than that. The search is local (v* is not convex in the plan):
    # against the best constant plan of an LP-checked grid it is within a factor 1.6.
    model = unicycle_model
    robot = Unicycle()
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    box = [Zonotope.box([0.2, 0.0], [0.05, 0.3])]
    hw = [0.01, 0.01, 0.002, 0.002]
    f = SafetyFilter(model, robot.input_lo, robot.input_hi, x0_halfwidth=hw, time_budget=60.0)
    plan = np.tile([0.5, 0.0], (3, 1))
    R0 = f.initial_set(x0)
    assert not check_tube(model.reach(R0, np.vstack([plan, [[0.0, 0.0]]])), box).safe
    r = f.step(x0, plan, box)
    assert r.status == "adjusted"
    assert r.u[0] > 0.1
    assert check_tube(model.reach(R0, r.plan), box, method="lp").safe
    scale = robot.input_hi - robot.input_lo
    best = np.inf
    for v in np.linspace(0.0, 0.5, 11):
        for w in np.linspace(-0.5, 0.5, 11):
            cand = np.vstack([np.tile([v, w], (3, 1)), [[0.0, 0.0]]])
            if check_tube(model.reach(R0, cand), box, method="lp").safe:
                best = min(best, plan_distance(cand[:3], plan, scale))
    stop_turn = np.tile([0.0, 0.5], (3, 1))
    assert r.intervention < plan_distance(stop_turn, plan, scale)
    assert r.intervention <= 1.6 * best


def test_clipped_plans_are_adjusted_and_report_the_amount(integrator_model):
    # An input box inside the data's (its corners are covered; the data's own corners at
    # +-0.5 are sparse, so fail-closed coverage would refuse them).
    f = SafetyFilter(integrator_model, [-0.4, -0.4], [0.4, 0.4], x0_halfwidth=0.01)
    far = [Zonotope.box([5.0, 5.0], [0.1, 0.1])]
    r = f.step(np.zeros(2), [[0.2, 0.1]] * 4, far)
    assert (r.status, r.clipped, r.intervention) == ("verified", 0.0, 0.0)
    r = f.step(np.zeros(2), [[3.6, 3.6]] * 7, far)  # 9 times the box
    assert r.status == "adjusted" and r.iterations == 0
    np.testing.assert_array_equal(r.u, [0.4, 0.4])
    assert r.clipped == pytest.approx(4.0) and r.intervention == pytest.approx(4.0)
    r = f.step(np.zeros(2), None, far)
    assert np.isnan(r.clipped) and np.isnan(r.intervention)


def test_full_speed_by_default_and_the_paper_preset(unicycle_model):
    robot = Unicycle()
    f = SafetyFilter(unicycle_model, robot.input_lo, robot.input_hi, x0_halfwidth=0.01)
    np.testing.assert_array_equal(f.first_step_hi, robot.input_hi)
    np.testing.assert_array_equal(f.first_step_lo, robot.input_lo)
    x0 = robot.state_from_pose(0.0, 0.0, 0.0)
    r = f.step(x0, [[0.5, 0.0]] * 3, [])
    assert r.status == "verified" and r.u[0] == 0.5
    p = SafetyFilter.paper(unicycle_model)
    assert p.first_step_hi.tolist() == [PAPER_FIRST_STEP_V_MAX, 0.5]
    assert p.x0_halfwidth.tolist() == [0.25, 0.25, 0.01, 0.01]
    r = p.step(x0, [[0.5, 0.0]] * 3, [])
    assert r.status == "adjusted" and r.u[0] == pytest.approx(0.1) and r.clipped > 0
    assert SafetyFilter.paper(unicycle_model, n_brake=3).n_brake == 3
